"""Which rows of a results table count: current experts, published methods, controls.

A row is *stale* when its demonstrations came from an expert the kit no longer ships;
*published* when it ran a method as published (no control, no variant); a *survival run*
when it ran the constant-reward control, whose score is the domain's survival level; a
*ceiling run* when it ran the task-reward control, whose score is what the same learner
earns on the env's own reward (no imitation) in the same budget.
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
    """Boolean Series: rows whose demos came from another expert than the one the kit
    ships now for that domain (the ``expert`` column holds ``Expert.fingerprint``).

    A replaced expert makes every row of its domain stale: those scores are normalised
    against, and imitate, a different policy. Stale rows stay in the table (history) but
    never enter a figure, a claim or a comparison. A row with no fingerprint (a table from
    before fingerprints) is stale where the kit ships an expert, since its provenance
    cannot be checked; domains the kit ships no expert for are never stale.
    """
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
    """Finished ("ok") runs of the methods as published, with the shipped experts' demos:
    no controls, no variants, no stale rows."""
    table = _current(table)
    variant = table["variant"].fillna("") if "variant" in table else ""
    return table[(table["status"] == "ok") & (table["control"].fillna("") == "")
                 & (variant == "")]


SURVIVAL_CONTROL = "constant-reward"


#: the policy of the survival-level control: the method's MLP over the state
SURVIVAL_POLICY_METHOD = "proprio"


def survival_runs(table, method: str = SURVIVAL_POLICY_METHOD):
    """Finished runs of the constant-reward control (reward +1 per step where episodes end
    on failure, -1 where they end at a goal; no discriminator, no demonstration): what a
    policy earns by the episode's length alone. Its score is the domain's survival level.
    The control watches no video, but its score is normalised by the shipped expert's
    return, so its rows are stale too when that expert is replaced.

    Args:
        method: whose policy ran the control: "proprio" (the state MLP: the survival level
            every figure and margin uses) or, e.g., "gaifo" (its CNN over frames: what a
            pixel policy learns to earn in the same budget, reported beside GAIfO)."""
    return _control_runs(table, SURVIVAL_CONTROL, method)


def _control_runs(table, control: str, method: str):
    """Finished current rows of ``control`` run with ``method``'s policy, no variant."""
    table = _current(table)
    variant = table["variant"].fillna("") if "variant" in table else ""
    return table[(table["status"] == "ok") & (table["control"].fillna("") == control)
                 & (variant == "") & (table["method"] == method)]


CEILING_CONTROL = "task-reward"


def ceiling_runs(table, method: str = SURVIVAL_POLICY_METHOD):
    """Finished runs of the task-reward control: the method's policy and learner paid the
    env's own reward, no discriminator, no demonstration. Its score is what the learner
    earns from the task's reward on that budget, read above an imitator's as the survival
    level is read below it; a ceiling by convention, not by theorem (a learned reward can
    shape better than the task's: under SAC on Walker2d at 100k both learned rewards
    scored above it). Normalised by the shipped expert like every row, so stale too when
    that expert is replaced.

    Args:
        method: whose learner ran it: "proprio" (PPO, the comparison's ceiling) or
            "proprio-sac" (SAC)."""
    return _control_runs(table, CEILING_CONTROL, method)
