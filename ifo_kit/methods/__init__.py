"""Imitation methods. Each module is one method; ``ifo_kit.imitation.train_imitator``
dispatches on the method's name (module ``gaifo_state`` for ``"gaifo-state"``)."""

#: the paper's method and its baselines: they see the expert's video only
VIDEO_METHODS = ("proprio", "gaifo", "bco", "tcn")
#: oracle references: they read the expert's proprioceptive states (and GAIL its actions)
PRIVILEGED_METHODS = ("gail", "gaifo-state")
#: the paper's comparison (its Figure 3): what the grid, the figures and the claims cover
COMPARISON_METHODS = VIDEO_METHODS + PRIVILEGED_METHODS
#: the paper's policy and video reward trained off-policy (SAC): the kit's extension
OFF_POLICY_METHODS = ("proprio-sac",)
METHODS = COMPARISON_METHODS + OFF_POLICY_METHODS


def module_name(method: str) -> str:
    """``"gaifo-state"`` -> ``"ifo_kit.methods.gaifo_state"``."""
    return f"ifo_kit.methods.{method.replace('-', '_')}"
