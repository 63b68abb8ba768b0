"""The report's result tables, generated from the committed result tables.

The report is ``docs/`` (one Markdown page per study, ``docs/index.md`` its table of
contents). Every table of results on its pages that the kit can print sits between two
markers::

    <!-- begin generated: comparison -->
    ...what :func:`render_block` ("comparison") returns...
    <!-- end generated: comparison -->

and the prose around it is written by hand. Each block lives on one page (:data:`PAGES`).
After a results row lands, ``python -m ifo_kit report`` rewrites the blocks in place;
``python -m ifo_kit report --check`` (and ``tests/test_readme.py``) fails while any block
differs from what the committed tables give, or is missing from its page, so a number in
the report cannot go stale unnoticed.

Blocks (:data:`BLOCKS`):

- ``grid-status``: cells done per domain of the lesson-budget comparison grid;
- ``comparison``: ``results.comparison_markdown`` of ``results/comparison.csv``;
- ``claims``: each of ``results.paper_claims`` with its verdict, counts and evidence;
- ``full-grid-status``, ``full-grid-cost``: the full-budget grid's cells done per domain,
  and the CPU hours its landed runs cost; ``full-grid-extra-seeds``: the bars that an
  undecidable comparison gives seeds beyond 0-2; ``full-grid-remaining``: the runs still
  to go and their CPU hours, estimated from the landed runs; ``full-grid-comparison``:
  every landed bar beside its survival level;
- ``aggregate``: ``results.aggregate`` over the comparison methods (IQM and 95% CI);
- ``study-Hopper-v5``, ``study-HalfCheetah-v5``: the discriminator study's table per domain
  (``study.study_markdown`` of ``study.shipped_study``);
- ``substeps-HalfCheetah-v5``: the render-substeps lever with and without D's random
  shift (``study.substeps_study``, in the study's table form);
- ``full-budget``: the method's runs at the full budget, with each domain's target and
  its verdict (``results.targets.full_budget_markdown`` of ``results/full_budget.csv``);
- ``walker-1m-levers``: the method's D levers on Walker2d at 1M env steps (the paper's
  D, a slower D, random shift, a stack stride, a gradient penalty, the penalty with a
  replay of older imitator stacks:
  ``study.full_budget_study``, in the study's table form, and each seed);
- ``reward-probe-Walker2d-v5``: what the final D of those runs pays for films of other
  policies (``reward_probe.probe_markdown`` of ``results/reward_probe.csv``);
- ``reward-probe-over-training-Walker2d-v5``: what the D kept at each curve point of the
  penalty-with-replay runs paid the expert and the learner of that point, by quarter of
  training (``reward_probe.over_training_markdown`` of
  ``results/reward_probe_over_training.csv``); ``reward-probe-over-training-paper-Walker2d-v5``
  the same of the paper's D's runs that kept their D's;
- ``reward-probe-final-ranking-Walker2d-v5``: how well the final D of each run that kept
  its policies ranks them, beside the run's score (``reward_probe.final_ranking_markdown``
  of ``results/reward_probe_final_ranking.csv``);
- ``proprio-sac``: the off-policy route's runs and controls, in the same form
  (``results/proprio_sac.csv``);
- ``sac-levers-Walker2d-v5``: D's levers under the off-policy route on Walker2d at 100k env
  steps (``study.sac_levers_study``, in the study's table form, and each seed);
- ``sac-oracle-Walker2d-v5``: the same SAC with D over video and with D over the expert's
  states, on Walker2d at 100k env steps (``study.sac_oracle_study``, likewise).

Two places state the claims' verdicts in prose rather than in a block, and the report
rewrites those words too (:func:`update_verdict_statements`): the README's claims table
(``| claim | lesson budget | full budget |``) and the cell ``full-budget-verdicts`` of
notebook 05.
"""

from __future__ import annotations

import re
from pathlib import Path

from ifo_kit.research.grid_queue import (estimated_hours, hours_a_run, run_order_block,
                                        run_rates)
from ifo_kit.results.full_grid import cell_key, figure3_rows

#: the repository root (the kit's checkout)
ROOT = Path(__file__).resolve().parents[2]
#: the kit's README, the front door
README = ROOT / "README.md"
#: the report's folder: one page per study
DOCS = ROOT / "docs"

_BEGIN = "<!-- begin generated: {} -->"
_END = "<!-- end generated: {} -->"
_MARKER = re.compile(r"<!-- (begin|end) generated: ([\w.-]+) -->")


def grid_status_markdown() -> str:
    """Per domain of the paper: its lesson budget and the grid's cells done / in all (the
    method with 1 and 10 demos, the other methods and the constant-reward control with 10;
    seeds 0-2), counted in the shipped comparison table."""
    from ifo_kit.compare import grid_cells, grid_plan
    from ifo_kit.domains import DOMAINS, PAPER_DOMAINS
    from ifo_kit.methods import COMPARISON_METHODS
    from ifo_kit.results import SHIPPED_TABLE

    seeds = [0, 1, 2]
    cells = grid_cells(PAPER_DOMAINS, ["proprio"], [1, 10], seeds, None, "full",
                       budget="lesson")
    cells += grid_cells(PAPER_DOMAINS, [m for m in COMPARISON_METHODS if m != "proprio"],
                        [10], seeds, None, "full", controls=["constant-reward"],
                        budget="lesson")
    plan = grid_plan(cells, SHIPPED_TABLE)
    lines = ["| domain | lesson budget | cells done / of the grid |", "|---|---:|---:|"]
    for env_id in PAPER_DOMAINS:
        rows = plan[plan["env_id"] == env_id]
        lines.append(f"| {env_id} | {DOMAINS[env_id].lesson_steps // 1000}k | "
                     f"{rows['done'].sum()} / {rows['cells'].sum()} |")
    return "\n".join(lines)


def comparison_block() -> str:
    """The per-domain comparison tables of the shipped table."""
    from ifo_kit.results import SHIPPED_TABLE, comparison_markdown, load_results

    return comparison_markdown(load_results(SHIPPED_TABLE))


def claim_line(number: int, claim: str, verdict) -> str:
    """One claim's headline, e.g. ``1. *claim*: **undecidable** (7 win, 0 loss, 2 ties at
    the ceiling, 8 undecidable of 17 compared cells).``"""
    from ifo_kit.results import TIE

    counts = verdict.counts
    final = sum(e.final for e in verdict.evidence)
    final = f" ({final} of them final)" if final else ""
    return (f"{number}. *{claim}*: **{verdict.verdict}** ({counts['win']} win, "
            f"{counts['loss']} loss, {counts[TIE]} ties at the ceiling, "
            f"{counts['undecidable']} undecidable{final} of {len(verdict.evidence)} compared "
            "cells).")


def claims_block() -> str:
    """The paper's three claims on the shipped table: headline and evidence lines."""
    from ifo_kit.results import SHIPPED_TABLE, load_results, paper_claims

    lines = []
    for number, (claim, verdict) in enumerate(paper_claims(load_results(SHIPPED_TABLE)).items(),
                                              1):
        lines.append(claim_line(number, claim, verdict))
        lines += [f"   - {evidence.describe()}" for evidence in verdict.evidence]
    return "\n".join(lines)


def _figure3_cells() -> list:
    """Figure 3's cells at the full budget, seeds 0-2: every comparison method with 1
    and 10 demos, and the constant-reward control (``compare.grid_cells``)."""
    from ifo_kit.compare import grid_cells
    from ifo_kit.domains import PAPER_DOMAINS
    from ifo_kit.methods import COMPARISON_METHODS

    return grid_cells(PAPER_DOMAINS, COMPARISON_METHODS, [1, 10], [0, 1, 2], None, "full",
                      controls=["constant-reward"])


def full_grid_status_block() -> str:
    """Per domain of the paper: its full budget and Figure 3's cells done / of the
    full-budget grid (every comparison method with 1 and 10 demos, the constant-reward
    control; seeds 0-2), counted in ``results.full_grid.full_budget_runs``."""
    from ifo_kit.domains import PAPER_DOMAINS, get_spec
    from ifo_kit.results.records import demos_label

    done = {cell_key(r) for r in figure3_rows().itertuples()}
    cells = _figure3_cells()
    lines = ["| domain | full budget | cells done / of the grid | done |",
             "|---|---:|---:|---|"]
    for env_id in PAPER_DOMAINS:
        mine = [c for c in cells if c.env_id == env_id]
        finished = [c for c in mine if cell_key(c) in done]
        named: dict[str, int] = {}
        for c in finished:
            name = c.control or f"{c.method} ({demos_label(c.n_demos)})"
            named[name] = named.get(name, 0) + 1
        plural = {n: f"{k} seed{'s' if k != 1 else ''}" for n, k in named.items()}
        steps = get_spec(env_id).steps("imitation", "full")
        lines.append(f"| {env_id} | {steps // 1000}k | {len(finished)} / {len(mine)} | "
                     + (", ".join(f"{k}: {v}" for k, v in plural.items()) or "-") + " |")
    return "\n".join(lines)


def full_grid_comparison_block() -> str:
    """Every landed bar of the full-budget grid beside its domain's survival level at the
    same budget: ``results.comparison_markdown`` of
    ``results.full_grid.full_budget_runs``."""
    from ifo_kit.results import comparison_markdown
    from ifo_kit.results.full_grid import full_budget_runs

    return comparison_markdown(full_budget_runs())


def full_grid_extra_seeds_block() -> str:
    """The bars that get seeds beyond 0-2 now (``results.full_grid.seeds_to_add``): each
    with its seeds landed and planned, the seeds to run and the undecidable comparisons
    that ask for them."""
    from ifo_kit.results.full_grid import seeds_to_add
    from ifo_kit.results.records import demos_label

    bars = seeds_to_add()
    if not bars:
        return "No bar needs more seeds than it has."
    lines = ["| domain | bar | seeds landed / planned | seeds to run | undecidable at |",
             "|---|---|---:|---|---|"]
    for bar in bars:
        first, last = bar["seeds"], bar["planned"] - 1
        todo = f"{first}" if first == last else f"{first}-{last}"
        because = "; ".join(label.split(": ", 1)[-1] for label in bar["because"])
        lines.append(f"| {bar['env_id']} | {bar['method']} ({demos_label(bar['n_demos'])}) | "
                     f"{bar['seeds']} / {bar['planned']} | {todo} | {because} |")
    return "\n".join(lines)


def full_grid_cost_block() -> str:
    """What the landed runs of Figures 3 and 4 cost: per domain of the paper, the runs that
    count in Figure 3 (:func:`figure3_rows`, every seed) and their CPU hours
    (``wall_seconds``: each run is one single-threaded process, timed as it ran, beside
    one other run on a 2-core machine, across any resumes), the mean hours of a run per
    comparison method and the control, then Figure 4's runs."""
    from ifo_kit.domains import PAPER_DOMAINS, get_spec
    from ifo_kit.results.full_grid import learning_speed_runs

    counted = figure3_rows()
    lines = ["| domain | full budget | runs landed | CPU hours | hours a run, mean per method |",
             "|---|---:|---:|---:|---|"]
    total_runs = total_hours = 0
    by_run = hours_a_run(counted)
    for env_id in PAPER_DOMAINS:
        hours = {name: v for (env, name), v in by_run.items() if env == env_id}
        n = sum(len(v) for v in hours.values())
        spent = sum(sum(v) for v in hours.values())
        total_runs, total_hours = total_runs + n, total_hours + spent
        means = ", ".join(f"{name} {sum(v) / len(v):.2f} ({len(v)})" for name, v in hours.items())
        steps = get_spec(env_id).steps("imitation", "full")
        lines.append(f"| {env_id} | {steps // 1000}k | {n} | {spent:.1f} | {means or '-'} |")
    speed = learning_speed_runs()
    speed_hours = float(speed["wall_seconds"].astype(float).sum()) / 3600
    lines.append(f"| Figure 3, all domains | | {total_runs} | {total_hours:.1f} | |")
    lines += ["", f"Figure 4 (30k env steps on InvertedPendulum, a point every iteration): "
              f"{len(speed)} runs, {speed_hours:.1f} CPU hours."]
    return "\n".join(lines)


def full_grid_remaining_block() -> str:
    """What the full-budget grid has still to run: per domain of the paper, the cells the
    workers' queue still holds (``grid_queue.queue``: the run order's cells not landed
    and the seeds that ``results.full_grid.seeds_to_add`` asks for), with their CPU hours
    estimated from the landed runs' ``wall_seconds``: a method's mean hours a run on that
    domain where it has landed there; else its pooled ratio to the method's hours on the
    domains where both landed, times the method's hours on this one (an extrapolation,
    counted apart)."""
    from ifo_kit.domains import PAPER_DOMAINS
    from ifo_kit.research.grid_queue import asked_cells, queue
    from ifo_kit.results.full_grid import LOCOMOTION

    counted = figure3_rows()
    mean, ratio = run_rates(counted)
    todo = [(c.env_id, c.control or c.method) for c in
            queue(done={cell_key(r) for r in counted.itertuples()}, asked=asked_cells())]
    lines = ["| domain | runs to go | CPU hours at the domain's own rate (runs) | "
             "extrapolated (runs) | CPU hours |", "|---|---:|---:|---:|---:|"]
    totals = [0, 0.0, 0, 0.0, 0]
    for env_id in PAPER_DOMAINS:
        own, guessed, unknown = [], [], 0
        for env, name in todo:
            if env != env_id:
                continue
            hours, how = estimated_hours(env, name, mean, ratio)
            if how == "own":
                own.append(hours)
            elif how == "extrapolated":
                guessed.append(hours)
            else:
                unknown += 1
        n = len(own) + len(guessed) + unknown
        if not n:
            continue
        row = [n, sum(own), len(own), sum(guessed), len(guessed)]
        totals = [t + x for t, x in zip(totals, row)]
        extra = f" ({unknown} with no rate)" if unknown else ""
        lines.append(f"| {env_id} | {n}{extra} | {row[1]:.1f} ({row[2]}) | {row[3]:.1f} "
                     f"({row[4]}) | {row[1] + row[3]:.1f} |")
    total = totals[1] + totals[3]
    lines.append(f"| all domains | {totals[0]} | {totals[1]:.1f} ({totals[2]}) | "
                 f"{totals[3]:.1f} ({totals[4]}) | {total:.1f} |")
    ratios_text = ", ".join(f"{name} {r:.2f}" for name, r in sorted(ratio.items()))
    maybe = seeds_that_may_be_asked(counted)
    costs = [estimated_hours(env, name, mean, ratio)[0] for env, name in maybe]
    maybe_hours = sum(h for h in costs if h is not None)
    unknown = sum(h is None for h in costs)
    named = sorted({name for _, name in maybe})
    where = {env for env, _ in maybe}
    where = ("the locomotion domains" if where <= set(LOCOMOTION)
             else ", ".join(sorted(where)))
    maybe_text = (f"Not counted: the seeds 3-4 that a pair still short of 3 seeds a side may "
                  f"ask for ({', '.join(named)} on {where}): at most "
                  f"{len(maybe)} more runs, about {maybe_hours:.0f} CPU hours"
                  + (f" ({unknown} with no rate)" if unknown else "") + "." if maybe else
                  "No pair can ask for seeds beyond these.")
    lines += ["", f"Hours a run relative to the method's (its hours a run summed over the "
              f"domains where both landed, over the method's there): {ratios_text}. "
              f"At two runs at a time, {total:.0f} CPU hours are about "
              f"{total / 2 / 24:.1f} days of wall-clock time. {maybe_text}"]
    return "\n".join(lines)


def seeds_that_may_be_asked(counted, asked=None, demos_undecided=None,
                            settled=None) -> list[tuple[str, str]]:
    """(env_id, method), one per run, of the seeds beyond 0-2 that
    ``results.full_grid.planned_seeds`` may still give a bar of the paper's comparison
    whose pairs are short of ``BAR_SEEDS`` a side: every video method's bar that
    ``asked`` (default ``seeds_to_add()``) does not list yet and ``settled`` (default
    ``settled_baseline_bars()``: a baseline's bar whose pair can no longer change) does
    not hold, up to its planned seeds, counted from the landed runs ``counted``;
    ``demos_undecided`` (default: from the full-budget tables) are the domains whose
    "more demos" cell is undecidable."""
    from ifo_kit.domains import PAPER_DOMAINS
    from ifo_kit.methods import VIDEO_METHODS
    from ifo_kit.results.full_grid import (BAR_SEEDS, FIGURE3_DEMOS, demos_undecided_domains,
                                           planned_seeds, seeds_to_add, settled_baseline_bars)

    asked = {(b["env_id"], b["method"], b["n_demos"])
             for b in (seeds_to_add() if asked is None else asked)}
    asked |= set(settled_baseline_bars() if settled is None else settled)
    undecided = demos_undecided_domains() if demos_undecided is None else demos_undecided
    methods = counted[counted["control"].isna() | (counted["control"] == "")]
    runs = []
    for env_id in PAPER_DOMAINS:
        for method in VIDEO_METHODS:
            for n_demos in FIGURE3_DEMOS:
                if (env_id, method, n_demos) in asked:   # counted already, or settled
                    continue
                bar = methods[(methods["env_id"] == env_id) & (methods["method"] == method)
                              & (methods["n_demos"] == n_demos)]
                planned = planned_seeds(env_id, method, undecided)
                runs += [(env_id, method)] * max(0, planned - max(BAR_SEEDS, len(bar)))
    return runs


def learning_speed_block() -> str:
    """Figure 4's runs: per method (and the constant-reward control) and seed, the first
    iteration at or above 0.95 (the claim's measure), the first of five points in a row
    there, and the final score; then the learning-speed claim's effect, and each
    method's against the control (what staying up alone takes on the same measure)."""
    import numpy as np

    from ifo_kit.results import (compare_means, curve_of, first_reached, published_runs,
                                 survival_runs)
    from ifo_kit.results.full_grid import full_budget_claims, learning_speed_runs

    def held_five(row, level=0.95, run=5):
        """The first iteration of ``run`` points in a row at or above ``level``."""
        points = curve_of(row)
        for k in range(len(points) - run + 1):
            if all(score >= level for _, _, score in points[k:k + run]):
                return str(points[k][0])
        return "never"

    table = learning_speed_runs()
    runs = published_runs(table)
    groups = [(method, runs[runs["method"] == method]) for method in ("proprio", "gaifo")]
    groups.append(("constant reward (control)", survival_runs(table)))
    lines = ["| run | seeds | iterations to 0.95, per seed | mean | first of 5 points in a "
             "row at 0.95, per seed | final score, mean |", "|---|---:|---|---:|---|---:|"]
    iterations = {}
    for name, rows in groups:
        rows = rows.sort_values("seed")
        if not len(rows):
            continue
        reached = [first_reached(curve_of(row), 0.95, unit="iteration")
                   for _, row in rows.iterrows()]
        iterations[name] = np.array([i for i, _ in reached], float)
        shown = ", ".join(f"{i}" if ok else f">{i}" for i, ok in reached)
        mean = iterations[name].mean()
        stays = ", ".join(held_five(row) for _, row in rows.iterrows())
        lines.append(f"| {name} | {len(rows)} | {shown} | {mean:.1f} | {stays} | "
                     f"{rows['normalized_score'].astype(float).mean():.3f} |")
    claim = full_budget_claims()["proprio learns faster than GAIfO on InvertedPendulum"]
    lines += [""] + [f"- {effect.describe()} (negative: GAIfO got there in fewer iterations)"
                     for effect in claim.evidence]
    control = iterations.get("constant reward (control)")
    for method in ("proprio", "gaifo"):
        if control is not None and len(control) > 1 and len(iterations.get(method, [])) > 1:
            effect = compare_means(control, iterations[method], f"control - {method}")
            lines.append(f"- InvertedPendulum-v5, 30000 steps: iterations to 0.95, "
                         f"{effect.describe()} (positive: {method} got there in fewer "
                         "iterations than staying up alone)")
    return "\n".join(lines)


def claims_full_block() -> str:
    """The paper's three claims at the full budget (``results.full_grid``), each with
    the lesson budget's verdict beside it, then the evidence."""
    from ifo_kit.results import SHIPPED_TABLE, claims_by_budget, load_results
    from ifo_kit.results.full_grid import full_budget_claims

    lesson = claims_by_budget(load_results(SHIPPED_TABLE))["lesson"]
    lines = []
    for number, (claim, verdict) in enumerate(full_budget_claims().items(), 1):
        standing = f" {verdict.standing}" if verdict.standing else ""
        lines.append(claim_line(number, claim, verdict) + standing
                     + f" At the lesson budget: **{lesson[claim].verdict}**. Rule: {verdict.rule}.")
        lines += [f"   - {evidence.describe()}" for evidence in verdict.evidence]
    return "\n".join(lines)


def aggregate_row(method: str, iqm: float, low: float, high: float) -> str:
    """One row of the aggregate's Markdown table."""
    return f"| {method} | {iqm:.3f} | [{low:.3f}, {high:.3f}] |"


def aggregate_block() -> str:
    """The IQM over the domains every comparison method ran, with what it pooled and left
    out (the survival level's own note is the table's last row, so it is not repeated)."""
    from ifo_kit.methods import COMPARISON_METHODS
    from ifo_kit.results import SHIPPED_TABLE, aggregate, load_results

    agg = aggregate(load_results(SHIPPED_TABLE), COMPARISON_METHODS, verbose=False)
    notes = "; ".join(r for r in agg.excluded if "survival level" not in r)
    lines = [f"Domains: {', '.join(agg.domains)} ({agg.runs_per_stratum} runs each per "
             f"method, {agg.n_demos} demos)." + (f" Notes: {notes}." if notes else ""), "",
             "| method | IQM | 95% CI |", "|---|---:|---|"]
    lines += [aggregate_row(r["method"], r["IQM"], r["CI low"], r["CI high"])
              for _, r in agg.to_frame().iterrows()]
    return "\n".join(lines)


def study_block(env_id: str) -> str:
    """The discriminator study's table of one domain."""
    from ifo_kit.research.study import shipped_study, study_markdown, study_table

    return study_markdown(study_table(*shipped_study(env_id)))


def arms_block(rows, curves, arms: dict[str, str]) -> str:
    """A lever's arms in the study's table form, then each seed's score per arm."""
    from ifo_kit.research.study import per_seed_markdown, study_markdown, study_table

    return (study_markdown(study_table(rows, curves, arms=arms)) + "\n\nEach seed:\n\n"
            + per_seed_markdown(rows, arms))


def substeps_block() -> str:
    """HalfCheetah's render-substeps lever, with and without D's random shift."""
    from ifo_kit.research.study import SUBSTEP_ARMS, substeps_study

    return arms_block(*substeps_study(), SUBSTEP_ARMS)


def walker_1m_block() -> str:
    """The method's levers on Walker2d at 1M env steps (what D sees, how fast it learns),
    and each seed."""
    from ifo_kit.research.study import WALKER_1M_ARMS, full_budget_study

    return arms_block(*full_budget_study(), WALKER_1M_ARMS)


def reward_probe_block() -> str:
    """What the Walker2d 1M runs' final D pays for films of other policies, per arm."""
    import pandas as pd

    from ifo_kit.research.reward_probe import PROBE_TABLE, probe_markdown
    from ifo_kit.research.study import WALKER_1M_ARMS

    return probe_markdown(pd.read_csv(PROBE_TABLE, keep_default_na=False), WALKER_1M_ARMS)


def reward_probe_over_training_block(arm: str) -> str:
    """What the D's kept over the Walker2d 1M runs of ``arm`` (a name of
    ``study.WALKER_1M_ARMS``) paid the expert and the learner of their point, by quarter
    of training, median over seeds."""
    from ifo_kit.research.reward_probe import (load_over_training, over_training_markdown,
                                      over_training_summary, ranking_over_training)
    from ifo_kit.research.study import WALKER_1M_ARMS

    table = load_over_training(variant=WALKER_1M_ARMS[arm])
    return over_training_markdown(over_training_summary(table), ranking_over_training(table))


def reward_probe_final_ranking_block() -> str:
    """How well each Walker2d 1M run's final D ranks the run's kept policies, beside the
    run's score."""
    from ifo_kit.research.reward_probe import (FINAL_RANKING_TABLE, final_ranking,
                                      final_ranking_markdown, load_over_training)
    from ifo_kit.research.study import WALKER_1M_ARMS, full_budget_study

    runs, _ = full_budget_study()
    return final_ranking_markdown(final_ranking(load_over_training(FINAL_RANKING_TABLE), runs),
                                  WALKER_1M_ARMS)


def full_budget_block() -> str:
    """The full-budget runs and the targets' verdicts."""
    from ifo_kit.results import load_results
    from ifo_kit.results.targets import FULL_BUDGET_TABLE, full_budget_markdown

    return full_budget_markdown(load_results(FULL_BUDGET_TABLE))


def proprio_sac_block() -> str:
    """The off-policy route's runs (``--method proprio-sac``) beside its controls."""
    from ifo_kit.results import PROPRIO_SAC_TABLE, load_results
    from ifo_kit.results.targets import full_budget_markdown

    return full_budget_markdown(load_results(PROPRIO_SAC_TABLE))


def sac_levers_block() -> str:
    """D's levers under ``proprio-sac`` on Walker2d at 100k env steps, and each seed."""
    from ifo_kit.research.study import SAC_LEVER_ARMS, sac_levers_study

    return arms_block(*sac_levers_study(), SAC_LEVER_ARMS)


def sac_oracle_block() -> str:
    """D over video against D over the expert's states under SAC on Walker2d at 100k env
    steps, and each seed."""
    from ifo_kit.research.study import sac_oracle_study

    rows, curves, arms = sac_oracle_study()
    return arms_block(rows, curves, arms)


#: block name -> the function that prints it
BLOCKS = {
    "grid-status": grid_status_markdown,
    "comparison": comparison_block,
    "claims": claims_block,
    "full-grid-status": full_grid_status_block,
    "full-grid-cost": full_grid_cost_block,
    "full-grid-extra-seeds": full_grid_extra_seeds_block,
    "full-grid-comparison": full_grid_comparison_block,
    "full-grid-remaining": full_grid_remaining_block,
    "full-grid-run-order": run_order_block,
    "learning-speed": learning_speed_block,
    "claims-full": claims_full_block,
    "aggregate": aggregate_block,
    "study-Hopper-v5": lambda: study_block("Hopper-v5"),
    "study-HalfCheetah-v5": lambda: study_block("HalfCheetah-v5"),
    "full-budget": full_budget_block,
    "walker-1m-levers": walker_1m_block,
    "reward-probe-Walker2d-v5": reward_probe_block,
    "reward-probe-over-training-Walker2d-v5":
        lambda: reward_probe_over_training_block("gradient penalty 10 + replay"),
    "reward-probe-over-training-paper-Walker2d-v5":
        lambda: reward_probe_over_training_block("the paper's D"),
    "reward-probe-final-ranking-Walker2d-v5": reward_probe_final_ranking_block,
    "substeps-HalfCheetah-v5": substeps_block,
    "proprio-sac": proprio_sac_block,
    "sac-levers-Walker2d-v5": sac_levers_block,
    "sac-oracle-Walker2d-v5": sac_oracle_block,
}

#: block name -> the report page that holds it (a file of :data:`DOCS`)
PAGES = {
    "grid-status": "comparison_grid.md",
    "comparison": "comparison_grid.md",
    "aggregate": "comparison_grid.md",
    "claims": "comparison_grid.md",
    "full-grid-status": "comparison_grid.md",
    "full-grid-cost": "comparison_grid.md",
    "full-grid-extra-seeds": "comparison_grid.md",
    "full-grid-comparison": "comparison_grid.md",
    "full-grid-remaining": "comparison_grid.md",
    "full-grid-run-order": "comparison_grid.md",
    "learning-speed": "comparison_grid.md",
    "claims-full": "comparison_grid.md",
    "study-Hopper-v5": "discriminator_study.md",
    "study-HalfCheetah-v5": "discriminator_study.md",
    "substeps-HalfCheetah-v5": "discriminator_study.md",
    "full-budget": "method_full_budget.md",
    "walker-1m-levers": "walker2d.md",
    "reward-probe-Walker2d-v5": "walker2d.md",
    "reward-probe-over-training-Walker2d-v5": "walker2d.md",
    "reward-probe-over-training-paper-Walker2d-v5": "walker2d.md",
    "reward-probe-final-ranking-Walker2d-v5": "walker2d.md",
    "proprio-sac": "off_policy.md",
    "sac-levers-Walker2d-v5": "off_policy.md",
    "sac-oracle-Walker2d-v5": "off_policy.md",
}


def render_block(name: str) -> str:
    """The current text of block ``name`` (without its markers).

    Raises:
        ValueError: no such block.
    """
    if name not in BLOCKS:
        raise ValueError(f"unknown generated block {name!r}; known: {', '.join(BLOCKS)}")
    return BLOCKS[name]().strip("\n")


def block_spans(text: str) -> dict[str, tuple[int, int]]:
    """name -> (start, end) character offsets of each block's content in ``text`` (between
    the end of its begin marker and the start of its end marker).

    Raises:
        ValueError: a marker without its partner, nested or repeated blocks.
    """
    spans, open_name, open_at = {}, None, 0
    for match in _MARKER.finditer(text):
        kind, name = match.groups()
        if kind == "begin":
            if open_name is not None:
                raise ValueError(f"generated block {name!r} begins inside {open_name!r}")
            if name in spans:
                raise ValueError(f"generated block {name!r} appears twice")
            open_name, open_at = name, match.end()
        else:
            if name != open_name:
                raise ValueError(f"'end generated: {name}' without its begin marker")
            spans[name], open_name = (open_at, match.start()), None
    if open_name is not None:
        raise ValueError(f"generated block {open_name!r} has no end marker")
    return spans


def render(text: str, renderers: dict | None = None) -> str:
    """``text`` with every generated block's content replaced by its current text.

    Args:
        renderers: name -> callable returning the block's text; default :data:`BLOCKS`
            (a block the text names but the renderers do not is refused).
    """
    renderers = BLOCKS if renderers is None else renderers
    spans = block_spans(text)
    unknown = sorted(set(spans) - set(renderers))
    if unknown:
        raise ValueError(f"unknown generated block(s) {unknown}; known: {', '.join(renderers)}")
    out, cursor = [], 0
    for name, (start, end) in sorted(spans.items(), key=lambda item: item[1]):
        # blank lines around the content: a Markdown table or list ends before the marker
        out += [text[cursor:start], "\n\n", renderers[name]().strip("\n"), "\n\n"]
        cursor = end
    return "".join(out + [text[cursor:]])


def changed_blocks(old: str, new: str) -> list[str]:
    """Names of the blocks of ``old`` whose content differs in ``new`` (its render)."""
    old_spans, new_spans = block_spans(old), block_spans(new)
    return [name for name in old_spans
            if old[slice(*old_spans[name])] != new[slice(*new_spans[name])]]


def stale_blocks(text: str, renderers: dict | None = None) -> list[str]:
    """Names of the blocks of ``text`` whose content differs from their current text."""
    return changed_blocks(text, render(text, renderers))


def update_page(path: str | Path, check: bool = False) -> list[str]:
    """Rewrite the generated blocks of the Markdown file ``path`` (or, with ``check``, only
    report them).

    Returns:
        the names of the blocks that were (or, with ``check``, would be) changed.
    """
    path = Path(path)
    text = path.read_text()
    fresh = render(text)  # every block printed once: the aggregate bootstraps
    stale = changed_blocks(text, fresh)
    if stale and not check:
        path.write_text(fresh)
    return stale


def report_pages() -> list[Path]:
    """The report's pages that hold generated blocks (each once, in :data:`PAGES` order)."""
    return [DOCS / name for name in dict.fromkeys(PAGES.values())]


def misplaced_blocks(pages: list[Path] | None = None) -> list[str]:
    """What is wrong with where the blocks are: one line per block of :data:`BLOCKS` that
    is not on its page of :data:`PAGES` exactly once (missing, or on another page too),
    and per page of ``pages`` (default :func:`report_pages`) that does not exist.

    Raises:
        ValueError: a page's markers are malformed (see :func:`block_spans`).
    """
    pages = report_pages() if pages is None else [Path(p) for p in pages]
    found: dict[str, list[str]] = {name: [] for name in BLOCKS}
    problems = []
    for page in pages:
        if not page.is_file():
            problems.append(f"{_shown(page)}: no such page")
            continue
        for name in block_spans(page.read_text()):
            found.setdefault(name, []).append(page.name)
    for name, where in found.items():
        if name in PAGES and where != [PAGES[name]]:
            problems.append(f"block {name!r} belongs on docs/{PAGES[name]} once, found on "
                            f"{', '.join(where) or 'no page'}")
    return problems


def _shown(page: Path) -> str:
    """``page`` relative to the repository root where it lies inside it."""
    try:
        return str(page.resolve().relative_to(ROOT))
    except ValueError:
        return str(page)


#: the report's figures drawn from the committed tables (README and comparison page)
FIGURES = DOCS / "figures"


def _figure_sources() -> list[Path]:
    from ifo_kit.results.full_grid import FULL_GRID_TABLE, LEARNING_SPEED_TABLE
    from ifo_kit.results.targets import FULL_BUDGET_TABLE

    return [FULL_BUDGET_TABLE, FULL_GRID_TABLE, LEARNING_SPEED_TABLE]


def tables_fingerprint(paths: list[Path] | None = None) -> str:
    """16 hex digits of SHA-256 over the tables a figure is drawn from; each PNG keeps
    it (its ``Source`` text chunk), so a figure older than its tables is caught."""
    import hashlib

    digest = hashlib.sha256()
    for path in paths or _figure_sources():
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()[:16]


def draw_full_budget_figures() -> dict:
    """{file name: Figure}: the paper's Figure 3 at the full budget (one panel per domain,
    the survival level drawn, oracles hatched) and Figure 4 (a point every iteration)."""
    from ifo_kit.domains import PAPER_DOMAINS, get_spec
    from ifo_kit.plotting import plot_learning_speed, plot_score_by_demos
    from ifo_kit.results.full_grid import (LEARNING_SPEED_ENV, full_budget_runs,
                                           learning_speed_runs)

    budgets = {env_id: get_spec(env_id).steps("imitation", "full") for env_id in PAPER_DOMAINS}
    fig3 = plot_score_by_demos(full_budget_runs(), domains=PAPER_DOMAINS, budgets=budgets)
    fig4 = plot_learning_speed(learning_speed_runs(), LEARNING_SPEED_ENV, ("proprio", "gaifo"))
    fig4.axes[0].set_title(f"{LEARNING_SPEED_ENV}, 10 demos: a point every iteration")
    return {"figure3_full_budget.png": fig3, "figure4_learning_speed.png": fig4}


def stale_figures() -> list[str]:
    """The report's figures that are missing or older than their tables."""
    from PIL import Image

    names = ["figure3_full_budget.png", "figure4_learning_speed.png"]
    fingerprint, stale = tables_fingerprint(), []
    for name in names:
        path = FIGURES / name
        if not path.is_file() or Image.open(path).info.get("Source") != fingerprint:
            stale.append(name)
    return stale


def write_figures() -> list[str]:
    """Draw the report's figures into ``docs/figures``; returns their names."""
    import matplotlib.pyplot as plt

    FIGURES.mkdir(parents=True, exist_ok=True)
    fingerprint = tables_fingerprint()
    figures = draw_full_budget_figures()
    for name, fig in figures.items():
        fig.savefig(FIGURES / name, dpi=90, bbox_inches="tight",
                    metadata={"Source": fingerprint, "Software": None})
        plt.close(fig)
    return list(figures)


NOTEBOOK_05 = ROOT / "notebooks" / "05_baseline_comparison.ipynb"
#: the notebook 05 cell that states the full-budget verdicts; its text up to the first
#: "): " is prose, the rest is written here
VERDICTS_CELL = "full-budget-verdicts"


def stated_verdicts() -> tuple[dict[str, str], str]:
    """The README's claims-table rows and notebook 05's verdict sentence, from the
    committed tables: {claim: ``| claim | **lesson verdict** | **full verdict** |``} per
    claim of ``results.paper_claims``, and ``claim: **verdict**`` joined by "; "."""
    from ifo_kit.results import SHIPPED_TABLE, claims_by_budget, load_results
    from ifo_kit.results.full_grid import full_budget_claims

    full = full_budget_claims()
    lesson = claims_by_budget(load_results(SHIPPED_TABLE))["lesson"]
    rows = {claim: f"| {claim} | **{lesson[claim].verdict}** | **{v.verdict}** |"
            for claim, v in full.items()}
    return rows, "; ".join(f"{claim}: **{v.verdict}**" for claim, v in full.items()) + "."


def update_verdict_statements(readme: Path = README, notebook: Path = NOTEBOOK_05,
                              check: bool = False) -> list[str]:
    """Rewrite (or, with ``check``, only compare) the claims table's rows in ``readme``
    and the verdict sentence of ``notebook``'s :data:`VERDICTS_CELL` cell.

    Returns:
        the files whose statements were (or would be) changed.

    Raises:
        ValueError: the README has no row for a claim, or the notebook no such cell.
    """
    import json

    rows, sentence = stated_verdicts()
    readme, notebook, stale = Path(readme), Path(notebook), []
    text = new = readme.read_text()
    for claim, row in rows.items():
        pattern = re.compile(rf"^\| {re.escape(claim)} \| \*\*[^|]*\*\* \| \*\*[^|]*\*\* \|$",
                             re.M)
        if not pattern.search(new):
            raise ValueError(f"{_shown(readme)} has no claims-table row for {claim!r}")
        new = pattern.sub(lambda _: row, new)
    if new != text:
        stale.append(_shown(readme))
        if not check:
            readme.write_text(new)
    book = json.loads(notebook.read_text())
    cell = next((c for c in book["cells"] if c.get("id") == VERDICTS_CELL), None)
    if cell is None:
        raise ValueError(f"{_shown(notebook)} has no cell {VERDICTS_CELL!r}")
    prose = "".join(cell["source"]).split("): ", 1)[0] + "): "
    lines = (prose + sentence).split("\n")
    source = [line + "\n" for line in lines[:-1]] + [lines[-1]]
    if source != cell["source"]:
        stale.append(_shown(notebook))
        if not check:
            cell["source"] = source
            notebook.write_text(json.dumps(book, indent=1, ensure_ascii=False) + "\n")
    return stale


def run_report(pages: list[Path] | None = None, check: bool = False) -> int:
    """``python -m ifo_kit report``: rewrite (or, with ``check``, only check) the generated
    blocks of ``pages`` (default: every page of the report, which are then also checked to
    hold every block in its place). Prints one line per page; returns the exit code: 1 when
    checking found a stale block, or a block out of place on the default pages, else 0."""
    problems = misplaced_blocks() if pages is None else []
    code = 0
    for line in problems:
        print(f"error: {line}")
        code = 1
    for page in (report_pages() if pages is None else [Path(p) for p in pages]):
        if not page.is_file():
            continue
        stale = update_page(page, check=check)
        if not stale:
            print(f"{_shown(page)}: every generated block matches the committed tables")
            continue
        print(f"{_shown(page)}: {'stale' if check else 'rewrote'} {', '.join(stale)}")
        code = 1 if check else code
    if pages is None:
        stale = update_verdict_statements(check=check)
        if stale:
            print(f"claims' verdicts: {'stale in' if check else 'rewrote'} {', '.join(stale)}")
            code = 1 if check else code
        stale = stale_figures()
        if stale and check:
            print(f"docs/figures: stale {', '.join(stale)} (run python -m ifo_kit report)")
            code = 1
        elif stale:
            print(f"docs/figures: drew {', '.join(write_figures())}")
    return code
