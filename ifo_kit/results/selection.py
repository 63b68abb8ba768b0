"""Which rows of a results table count: *stale* rows (demos of an expert the kit no
longer ships), *published* runs (no control, no variant), *survival runs* (the
constant-reward control: the domain's survival level) and *ceiling runs* (the
task-reward control: the learner on the env's own reward).
"""

from __future__ import annotations


def shipped_expert(env_id: str) -> str | None:
    """Fingerprint of the expert the kit ships for ``env_id`` (None if it ships none)."""
    return _shipped_experts().get(env_id)


def _shipped_experts() -> dict:
    global _SHIPPED_EXPERTS
    if _SHIPPED_EXPERTS is None:
        from ifo_kit.experts import PRETRAINED_DIR, load_expert

        _SHIPPED_EXPERTS = {path.parent.name: load_expert(path.parent).fingerprint
                            for path in sorted(PRETRAINED_DIR.glob("*/policy.zip"))}
    return _SHIPPED_EXPERTS


_SHIPPED_EXPERTS: dict | None = None


def stale_rows(table):
    """Boolean Series: rows whose ``expert`` fingerprint is not the one the kit ships now
    for that domain (no fingerprint counts as stale where the kit ships an expert). Stale
    rows stay in the table but never enter a figure, a claim or a comparison."""
    import pandas as pd

    experts = table["expert"].fillna("").astype(str) if "expert" in table else \
        pd.Series("", index=table.index)
    shipped = table["env_id"].map(lambda env_id: shipped_expert(str(env_id)))
    return shipped.notna() & (experts != shipped.fillna(""))


def _current(table):
    """Rows made with the shipped experts (see :func:`stale_rows`)."""
    stale = table["stale"] if "stale" in table else stale_rows(table)
    return table[~stale.astype(bool)]


def published_runs(table):
    """Finished ("ok") current runs of the methods as published."""
    return _control_runs(table, "")


SURVIVAL_CONTROL = "constant-reward"


#: the policy of the survival-level control: the method's MLP over the state
SURVIVAL_POLICY_METHOD = "proprio"


def survival_runs(table, method: str = SURVIVAL_POLICY_METHOD):
    """Finished runs of the constant-reward control (+1 per step where episodes end on
    failure, -1 at a goal; no D, no demos): the domain's survival level.

    Args:
        method: whose policy ran the control: "proprio" (the state MLP: every figure's
            survival level) or e.g. "gaifo" (its CNN over frames)."""
    return _control_runs(table, SURVIVAL_CONTROL, method)


def _control_runs(table, control: str, method: str | None = None):
    """Finished current rows of ``control`` ("" = none) with no variant, run with
    ``method``'s policy (``None``: any)."""
    table = _current(table)
    variant = table["variant"].fillna("") if "variant" in table else ""
    keep = ((table["status"] == "ok") & (table["control"].fillna("") == control)
            & (variant == ""))
    return table[keep if method is None else keep & (table["method"] == method)]


CEILING_CONTROL = "task-reward"


def ceiling_runs(table, method: str = SURVIVAL_POLICY_METHOD):
    """Finished runs of the task-reward control (the method's learner paid the env's own
    reward, no D, no demos): the learner's ceiling on the budget, by convention.

    Args:
        method: whose learner ran it: "proprio" (PPO) or "proprio-sac" (SAC)."""
    return _control_runs(table, CEILING_CONTROL, method)
