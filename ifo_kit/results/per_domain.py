"""The comparison per domain: every method's score beside the domain's survival level
(and, where it was run, the learner's ceiling on the env's own reward)."""

from __future__ import annotations

import math

from ifo_kit.results.selection import ceiling_runs, published_runs, survival_runs
from ifo_kit.results.uncertainty import mean_and_stderr

COMPARISON_COLUMNS = ("env_id", "steps", "method", "n_demos", "mean", "stderr", "n_seeds",
                      "survival", "survival_stderr", "survival_n", "margin", "margin_stderr")


def domain_rank(env_id: str) -> int:
    """Position of ``env_id`` in the paper's domain order (unknown domains last)."""
    from ifo_kit.domains import PAPER_DOMAINS

    return PAPER_DOMAINS.index(env_id) if env_id in PAPER_DOMAINS else len(PAPER_DOMAINS)


def comparison_table(table):
    """Per (domain, budget, method, demos) of the published runs: the normalised score
    over seeds beside the domain's survival level, in the paper's domain order.

    Columns (``COMPARISON_COLUMNS``): env_id, steps, method, n_demos; mean, stderr
    (over seeds, NaN for one), n_seeds; survival, survival_stderr, survival_n (the
    constant-reward control at the same domain and budget, NaN where not run); margin =
    mean - survival and margin_stderr (SEs in quadrature).
    """
    import numpy as np
    import pandas as pd

    from ifo_kit.methods import METHODS

    survival = {key: mean_and_stderr(rows["normalized_score"])
                for key, rows in survival_runs(table).groupby(["env_id", "steps"])}
    records = []
    for (env_id, steps, method, n), rows in published_runs(table).groupby(
            ["env_id", "steps", "method", "n_demos"]):
        mean, stderr, n_seeds = mean_and_stderr(rows["normalized_score"])
        s_mean, s_err, s_n = survival.get((env_id, steps), (np.nan, np.nan, 0))
        records.append({
            "env_id": env_id, "steps": int(steps), "method": method, "n_demos": int(n),
            "mean": mean, "stderr": stderr, "n_seeds": n_seeds, "survival": s_mean,
            "survival_stderr": s_err, "survival_n": s_n, "margin": mean - s_mean,
            "margin_stderr": float(np.hypot(stderr, s_err))})
    frame = pd.DataFrame(records, columns=list(COMPARISON_COLUMNS))
    order = list(METHODS)
    frame = frame.assign(
        _domain=frame["env_id"].map(domain_rank),
        _method=frame["method"].map(lambda m: order.index(m) if m in order else len(order)))
    return (frame.sort_values(["_domain", "env_id", "steps", "_method", "n_demos"])
            .drop(columns=["_domain", "_method"]).reset_index(drop=True))


def _pm(mean: float, stderr: float) -> str:
    if math.isnan(mean):
        return "n/a"
    return f"{mean:.3f}" if math.isnan(stderr) else f"{mean:.3f} ± {stderr:.3f}"


def comparison_markdown(table) -> str:
    """The comparison table as Markdown, one section per (domain, budget): each method's
    score (mean ± SE over seeds), seeds and margin over the survival level, the
    task-reward ceiling where it ran, then survival levels measured where no method ran.

    Args:
        table: a results table (``load_results``) or a ``comparison_table`` frame.
    """
    from ifo_kit.methods import ORACLE_METHODS

    frame = table if "margin" in table else comparison_table(table)
    alone = [] if "margin" in table else _survival_without_methods(table, frame)
    ceilings = {} if "margin" in table else {
        (env_id, int(steps)): mean_and_stderr(rows["normalized_score"])
        for (env_id, steps), rows in ceiling_runs(table).groupby(["env_id", "steps"])}
    if frame.empty and not alone:
        return "No published runs.\n"

    sections = []
    for (env_id, steps), rows in frame.groupby(["env_id", "steps"], sort=False):
        first = rows.iloc[0]
        survival = ("not measured (no constant-reward control at this budget)"
                    if first["survival_n"] == 0 else
                    f"{_pm(first['survival'], first['survival_stderr'])} "
                    f"({int(first['survival_n'])} constant-reward run(s))")
        ceiling = ""
        if (env_id, int(steps)) in ceilings:
            c_mean, c_err, c_n = ceilings[(env_id, int(steps))]
            ceiling = (f" The same PPO on the env's own reward (the task-reward control, "
                       f"not imitation): {_pm(c_mean, c_err)} ({c_n} run(s)).")
        lines = [f"**{env_id}**, {steps:,} env steps. Survival level: {survival}.{ceiling}",
                 "",
                 "| method | demos | seeds | normalised score | margin over survival |",
                 "|---|---:|---:|---:|---:|"]
        for _, row in rows.iterrows():
            name = f"{row['method']} (oracle)" if row["method"] in ORACLE_METHODS else \
                row["method"]
            margin = _pm(row["margin"], row["margin_stderr"])
            lines.append(f"| {name} | {row['n_demos']} | {row['n_seeds']} | "
                         f"{_pm(row['mean'], row['stderr'])} | {margin} |")
        sections.append("\n".join(lines))
    for env_id, steps, rows in alone:
        mean, stderr, n = mean_and_stderr(rows["normalized_score"])
        sections.append(f"**{env_id}**, {steps:,} env steps. Survival level: "
                        f"{_pm(mean, stderr)} ({n} constant-reward run(s)); no method has "
                        "run at this budget yet.")
    return "\n\n".join(sections) + "\n"


def _survival_without_methods(table, frame) -> list:
    """[(env_id, steps, control rows)] of survival levels where ``frame`` has no row."""
    measured = {(e, int(s)) for e, s in zip(frame["env_id"], frame["steps"])}
    found = [(env_id, int(steps), rows)
             for (env_id, steps), rows in survival_runs(table).groupby(["env_id", "steps"])
             if (env_id, int(steps)) not in measured]
    return sorted(found, key=lambda item: (domain_rank(item[0]), item[1]))
