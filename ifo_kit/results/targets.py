"""The kit's targets for the paper's method at the full budget, and where its runs stand.

A target is a normalised score that the **median over three seeds** must reach within a
number of env steps (each seed's score over 100 deterministic evaluation episodes); where
episodes end on failure it also asks for a margin over the constant-reward control on the
same budget. ``full_budget_markdown`` prints the README's table of the full-budget runs
with each target's verdict.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ifo_kit.results.records import demos_label
from ifo_kit.results.selection import SURVIVAL_CONTROL

#: the table of the method's runs at the full budget
FULL_BUDGET_TABLE = Path(__file__).parent / "full_budget.csv"

#: seeds whose median is compared with a target
TARGET_SEEDS = 3


@dataclasses.dataclass(frozen=True)
class Target:
    """What the method must reach on one domain: ``score`` (the median over seeds) within
    ``steps`` env steps, and ``margin`` over the constant-reward control's median (None
    where no survival level can be earned)."""

    score: float
    steps: int
    margin: float | None = None

    def describe(self) -> str:
        """E.g. ``≥ 0.9 within 1M, and ≥ 0.3 over the control``."""
        text = f"≥ {self.score:g} within {_steps(self.steps)}"
        return text + (f", and ≥ {self.margin:g} over the control" if self.margin else "")


#: the targets per domain (InvertedPendulum has none: the control reaches the expert)
TARGETS = {
    "InvertedDoublePendulum-v5": Target(0.9, 1_000_000),
    "MountainCarContinuous-v0": Target(0.9, 200_000),
    "Hopper-v5": Target(0.9, 1_000_000, margin=0.3),
    "Walker2d-v5": Target(0.8, 1_000_000, margin=0.3),
    "HalfCheetah-v5": Target(0.7, 1_000_000),
}


def median_verdict(scores, threshold: float, seeds: int = TARGET_SEEDS) -> str:
    """Whether the median over ``seeds`` seeds reaches ``threshold``, decided early only
    when the missing seeds cannot change it.

    Returns:
        "yes", "no, by X" (X = threshold - median), "no, by ≥ X" (decided before all
        seeds ran) or "open: n of 3 seeds".
    """
    scores = sorted(float(s) for s in scores)
    if len(scores) >= seeds:
        median = float(np.median(scores))
        return "yes" if median >= threshold else f"no, by {threshold - median:.3f}"
    needed = seeds // 2 + 1
    below = [s for s in scores if s < threshold]
    if len(below) >= needed:
        return f"no, by ≥ {threshold - below[needed - 1]:.3f}"
    if len(scores) - len(below) >= needed:
        return "yes"
    return f"open: {len(scores)} of {seeds} seeds"


def target_verdict(env_id: str, method_scores, control_scores=()) -> str:
    """The verdict of ``env_id``'s target on the method's (and the control's) seeds; "–"
    where the domain has no target."""
    target = TARGETS.get(env_id)
    if target is None:
        return "–"
    verdict = median_verdict(method_scores, target.score)
    if target.margin is None or verdict != "yes":
        return verdict
    if len(control_scores) == 0:
        return "score: yes; margin: the control was not run on this budget"
    margin = float(np.median(method_scores)) - float(np.median(control_scores))
    return "yes" if margin >= target.margin else f"margin: no, by {target.margin - margin:.3f}"


def _steps(steps: int) -> str:
    return f"{steps / 1e6:g}M" if steps >= 1_000_000 else f"{steps // 1000}k"


def _run_label(env_id: str, method: str, control: str, variant: str, stale: bool,
               n_demos: int = 10, fixed_horizon: bool = False) -> str:
    from ifo_kit.domains import get_spec
    from ifo_kit.methods import ORACLE_METHODS

    if control:
        label = f"control: {control}"
    else:
        label = method + (" (oracle)" if method in ORACLE_METHODS else "")
        if variant:
            label += f", `{variant}`"
        elif method == "proprio" and get_spec(env_id).method_disc:
            label += ", the domain's D"
    label += f", {demos_label(n_demos)}" if n_demos != 10 else ""
    label += ", fixed horizon" if fixed_horizon else ""
    return label + (" (stale: a replaced expert's demos)" if stale else "")


def full_budget_markdown(table) -> str:
    """One markdown line per (domain, run, env steps) of ``table`` (``load_results`` of
    ``FULL_BUDGET_TABLE``): each seed's score ± SE, their median, the mean true return,
    the share of episodes ended before the time limit and, on the method's own current
    rows within its target's budget, the target's verdict (oracles are never judged)."""
    from ifo_kit.domains import PAPER_DOMAINS
    from ifo_kit.methods import ORACLE_METHODS

    rows = table[table["status"] == "ok"].copy()
    order = {env_id: i for i, env_id in enumerate(PAPER_DOMAINS)}
    rows["_domain"] = rows["env_id"].map(lambda e: order.get(e, len(order)))
    rows["_kind"] = (rows["control"] != "").astype(int) * 2 + (rows["variant"] != "")
    rows["fixed_horizon"] = rows["fixed_horizon"].astype(str).str.lower() == "true"
    lines = ["| domain | run | env steps | seeds | normalised score per seed (± SE over "
             "episodes) | median | mean return | episodes ended before the time limit, per "
             "seed | target | met? | wall per run |",
             "|---|---|---:|---:|---|---:|---:|---|---|---|---|"]
    keys = ["_domain", "env_id", "stale", "_kind", "method", "control", "variant",
            "n_demos", "fixed_horizon", "steps"]
    for (_, env_id, stale, _, method, control, variant, n_demos, fixed_horizon, steps), \
            group in rows.groupby(keys, sort=True):
        group = group.sort_values("seed")
        scores = group["normalized_score"].astype(float)
        per_seed = ", ".join(f"{s:.3f} ± {e:.3f}" for s, e in
                             zip(scores, group["normalized_score_stderr"].astype(float)))
        target = TARGETS.get(env_id)
        judged = (not stale and not control and not variant and not fixed_horizon
                  and method not in ORACLE_METHODS and int(n_demos) == 10
                  and target is not None and int(steps) <= target.steps)
        controls = rows[(rows["env_id"] == env_id) & (rows["control"] == SURVIVAL_CONTROL)
                        & (rows["variant"] == "") & ~rows["stale"].astype(bool)
                        & (rows["steps"] == steps)]["normalized_score"].astype(float)
        walls = ", ".join(f"{w / 60:.0f}" for w in group["wall_seconds"].astype(float))
        ended = group["eval_terminated_fraction"].astype(float)
        ended_text = (", ".join("–" if np.isnan(f) else f"{f:.0%}" for f in ended)
                      if ended.notna().any() else "–")
        label = _run_label(env_id, method, control, variant, bool(stale), int(n_demos),
                           bool(fixed_horizon))
        lines.append(
            f"| {env_id} | {label} | "
            f"{_steps(int(steps))} | {', '.join(str(int(s)) for s in group['seed'])} | "
            f"{per_seed} | {float(np.median(scores)):.3f} | "
            f"{group['return_mean'].astype(float).mean():,.0f} | {ended_text} | "
            f"{target.describe() if judged else '–'} | "
            f"{target_verdict(env_id, scores.tolist(), controls.tolist()) if judged else '–'}"
            f" | {walls} min |")
    return "\n".join(lines)
