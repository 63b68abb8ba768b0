"""One look for every figure: a method's colour and label, the oracles' hatch, and the
lines a score is read against (survival level, the learner's ceiling, target, expert)."""

#: how a method is named in legends and axis labels
METHOD_LABELS = {"proprio": "proprio (paper)", "gaifo": "GAIfO", "bco": "BCO", "tcn": "TCN",
                 "gail": "GAIL (oracle: s, a)", "gaifo-state": "GAIfO-state (oracle: s, s')",
                 "proprio-sac": "proprio-sac (SAC)"}
#: one colour per method in every panel of every figure (matplotlib's tab10 colours)
METHOD_COLORS = {"proprio": "tab:blue", "gaifo": "tab:orange", "bco": "tab:green",
                 "tcn": "tab:red", "gail": "tab:purple", "gaifo-state": "tab:brown",
                 "proprio-sac": "tab:cyan"}
#: hatch of the oracles' bars: they read the expert's states (and GAIL its actions)
ORACLE_HATCH = "//"
#: the survival level: what the constant-reward control earns by staying alive
SURVIVAL_STYLE = {"color": "black", "ls": ":", "lw": 1.4}
#: the learner's ceiling: what the task-reward control earns on the env's own reward
CEILING_STYLE = {"color": "tab:olive", "ls": "-.", "lw": 1.4}
#: the ceiling's legend entry
CEILING_LABEL = "learner's ceiling (task-reward control, not imitation)"
#: the expert: normalised score 1.0
EXPERT_STYLE = {"color": "gray", "ls": "--", "lw": 0.8}
#: a target score
TARGET_STYLE = {"color": "tab:green", "ls": "-.", "lw": 1}
#: the survival level's legend entry
SURVIVAL_LABEL = "survival level (constant-reward control)"


def method_color(method: str) -> str:
    """The method's fixed colour (grey for a name the kit does not know)."""
    return METHOD_COLORS.get(method, "tab:gray")
