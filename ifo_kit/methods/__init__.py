"""Imitation methods. Each method is one module, named after it (``gaifo_state`` for
``"gaifo-state"``), and ``ifo_kit.train.train_imitator`` dispatches on that name; the
other modules are shared parts (``runner``, ``callback``, ``options``, ``frame_replay``,
``absorbing``). The oracle references (``PRIVILEGED_METHODS``: ``gail``, D over (s_t,
a_t), and ``gaifo_state``, D over (s_t, s_{t+1})) read privileged expert data the paper
lacks; everything else is the paper's loop, with an MLP D over normalised features
(``ifo_kit.rewards.TransitionReward``)."""

#: the paper's method and its baselines: they see the expert's video only
VIDEO_METHODS = ("proprio", "gaifo", "bco", "tcn")
#: oracle references: they read the expert's proprioceptive states (and GAIL its actions)
PRIVILEGED_METHODS = ("gail", "gaifo-state")
#: the paper's comparison (its Figure 3): what the grid, the figures and the claims cover
COMPARISON_METHODS = VIDEO_METHODS + PRIVILEGED_METHODS
#: the paper's policy and video reward trained off-policy (SAC): the kit's extension;
#: ``gaifo-state-sac`` is its oracle (D over the expert's states)
OFF_POLICY_METHODS = ("proprio-sac", "gaifo-state-sac")
#: the paper's policy and loop, D over state transitions read off both videos by an
#: observer CNN that the imitator trains on its own (frame stack, state) pairs: video only
OBSERVER_METHODS = ("proprio-observer",)
METHODS = COMPARISON_METHODS + OFF_POLICY_METHODS + OBSERVER_METHODS
#: every method that reads the expert's proprioceptive data (a DemoSet, not video only)
ORACLE_METHODS = PRIVILEGED_METHODS + ("gaifo-state-sac",)


#: the methods whose module is not named after them
MODULES = {"proprio-observer": "observer"}


def module_name(method: str) -> str:
    """``"gaifo-state"`` -> ``"ifo_kit.methods.gaifo_state"`` (``MODULES`` where named)."""
    return f"ifo_kit.methods.{MODULES.get(method, method.replace('-', '_'))}"

#: the options class of each method that has one (``ImitationConfig.method_options``)
OPTIONS_CLASSES = {"tcn": "ifo_kit.methods.tcn:TCNOptions",
                   "bco": "ifo_kit.methods.bco:BCOOptions",
                   "proprio-sac": "ifo_kit.methods.proprio_sac:SACOptions",
                   "gaifo-state-sac": "ifo_kit.methods.proprio_sac:SACOptions",
                   "proprio-observer": "ifo_kit.methods.observer:ObserverOptions"}


def options_class(method: str):
    """The method's ``MethodOptions`` subclass, or ``None`` for a method without options
    (imported on demand: a method's module imports torch)."""
    import importlib

    if method not in OPTIONS_CLASSES:
        return None
    module, name = OPTIONS_CLASSES[method].split(":")
    return getattr(importlib.import_module(module), name)


def options_variant(method: str, options: dict | None = None) -> str:
    """The part of a run's ``variant`` (``results.variant_of``) that ``options`` make,
    e.g. ``"alpha=0.5;epochs=3"``; ``""`` for the defaults.

    Raises:
        ValueError: options for a method that has none, or keys its class refuses.
    """
    cls = options_class(method)
    if cls is None:
        if options:
            raise ValueError(f"{method} has no options (methods with options: "
                             f"{', '.join(OPTIONS_CLASSES)}), got {sorted(options)}")
        return ""
    return ";".join(cls.departures(options))
