"""The research wing's commands: ``curve`` (re-evaluate a run's kept policies),
``probe`` (what a video D pays other policies) and ``report`` (the report's generated
tables). The command line imports ``ifo_kit.research`` only here, inside functions.
"""

from __future__ import annotations

import json
from pathlib import Path

from ifo_kit.cli import common


def add_curve(sub) -> None:
    from ifo_kit.research.curve_policies import REEVALUATION_SEED

    p = sub.add_parser("curve", help="evaluate a run's kept learning-curve policies again, "
                       "over many episodes: did it give back what it reached?")
    arg = p.add_argument
    arg("run", help="a run folder (train --out) of a state policy")
    arg("--episodes", type=common.positive_int, default=20,
        help="deterministic episodes per kept policy (default 20)")
    arg("--seed", type=common.non_negative_int, default=REEVALUATION_SEED, help="episode i is "
        f"reset with seed + i, the same for every policy (default {REEVALUATION_SEED})")
    common.shared(p, "--csv")
    arg("--add-to", default=None, metavar="TABLE", help="also add it, under the run's name, "
        "to a table of several runs' re-evaluations (e.g. "
        "ifo_kit/results/curve_reevaluation.csv), replacing the run's earlier rows")
    common.shared(p, "--json", "--no-progress")
    p.set_defaults(func=_cmd_curve)


def _cmd_curve(args) -> int:
    from ifo_kit.research.curve_policies import peak_against_final, reevaluate_curve

    table = reevaluate_curve(args.run, episodes=args.episodes, seed=args.seed,
                             progress=not args.no_progress)
    if args.csv:
        table.to_csv(args.csv, index=False)
    if args.add_to:
        from ifo_kit.research.curve_policies import add_reevaluation

        add_reevaluation(args.run, table, args.add_to)
    if args.json:
        print(json.dumps({"curve": table.to_dict(orient="records"),
                          **peak_against_final(table)}))
        return 0
    print(f"{args.run}: {len(table)} kept policies, {args.episodes} episodes each "
          f"(reset seeds {args.seed}-{args.seed + args.episodes - 1}), deterministic")
    print(f"{'env steps':>10}  {'point':>6}  {'score':>6} {'± SE':>6}  ended early")
    for row in table.itertuples():
        point = "" if row.point != row.point else f"{row.point:.3f}"   # NaN: no point
        print(f"{row.env_steps:>10,}  {point:>6}  {row.score:6.3f} {row.score_stderr:6.3f}"
              f"  {row.terminated_fraction:>10.0%}")
    peak = peak_against_final(table)
    verdict = ("decided: |difference| > 1.96 SE" if peak["decided"]
               else "not decided: |difference| <= 1.96 SE")
    print(f"peak of the recorded points: {peak['peak_point']:.3f} at {peak['peak_at']:,} "
          f"steps, over the new episodes {peak['peak_score']:.3f} ± {peak['peak_stderr']:.3f}")
    print(f"last kept policy ({peak['final_at']:,} steps): {peak['final_score']:.3f} ± "
          f"{peak['final_stderr']:.3f}; given back {peak['given_back']:+.3f} ± "
          f"{peak['given_back_stderr']:.3f} ({verdict})")
    return 0


def add_probe(sub) -> None:
    from ifo_kit.research.reward_probe import FILM_SEED

    p = sub.add_parser("probe", help="what a run's final video D pays for films of other "
                       "policies: does the learned reward rank them above the learner?")
    arg = p.add_argument
    arg("runs", nargs="+", help="finished run folders (train --out) of one domain, of "
        "proprio or proprio-sac (a video D and a state policy)")
    arg("--film", action="append", default=[], metavar="NAME=POLICY", help="also film POLICY "
        "(a policy folder, a run folder or an env id: its shipped expert) under NAME; "
        "repeatable. The expert (new episodes and its demos' resets) and each run's own "
        "policy are always filmed")
    arg("--episodes", type=common.positive_int, default=3,
        help="episodes filmed per policy (default 3)")
    arg("--seed", type=common.non_negative_int, default=FILM_SEED,
        help=f"film episode i is reset with seed + i (default {FILM_SEED})")
    arg("--demo-seed", type=common.non_negative_int, default=100_000,
        help="the demos' reset seed (train's --demo-seed, default 100000)")
    arg("--over-training", action="store_true", help="probe the D kept at each curve point "
        "of one run (its curve_discriminators/, a run in progress too) on the expert and on "
        "the learner of that point, instead of the final D")
    arg("--every-policy", action="store_true", help="with --over-training: show each kept D "
        "every kept policy of the run too, and print how well it ranks them by their score")
    arg("--final-d", action="store_true", help="with --over-training: show only the final D "
        "every kept policy (for a run that kept no D's)")
    common.shared(p, "--csv")
    common.shared(p, "--json", help="print the table as a JSON list, one object per run (or "
                  "point) and film")
    common.shared(p, "--no-progress")
    p.set_defaults(func=_cmd_probe)


def _cmd_probe(args) -> int:
    from ifo_kit.research.reward_probe import probe_runs

    films = {}
    for spec in args.film:
        name, sep, source = spec.partition("=")
        if not sep or not name or not source:
            raise common.UsageError(f"--film takes NAME=POLICY, got {spec!r}")
        films[name] = source
    if (args.every_policy or args.final_d) and not args.over_training:
        raise common.UsageError("--every-policy and --final-d need --over-training")
    if args.over_training:
        return _probe_over_training(args, films)
    table = probe_runs(args.runs, films, episodes=args.episodes, seed=args.seed,
                       demo_seed=args.demo_seed, progress=not args.no_progress)
    if _written(args, table):
        return 0
    import pandas as pd

    with pd.option_context("display.width", 200, "display.max_columns", 20):
        for run, rows in table.groupby("run", sort=False):
            print(f"{run}: what its final D pays, {args.episodes} episodes per film "
                  "(reward before the kit's scaling)")
            print(rows.drop(columns=["run", "env_id", "variant", "seed"]).set_index("film")
                  .round(3).to_string(), "\n")
    return 0


def _written(args, table) -> bool:
    """``--csv`` and ``--json`` of ``probe``; True when the JSON is all that is printed."""
    if args.csv:
        table.to_csv(args.csv, index=False)
    if args.json:
        print(json.dumps(table.to_dict(orient="records")))
    return args.json


def _probe_over_training(args, films: dict) -> int:
    from ifo_kit.research.reward_probe import (over_training_summary, probe_over_training,
                                               ranking_over_training)

    if len(args.runs) != 1:
        raise common.UsageError(f"--over-training probes one run folder, got {len(args.runs)}")
    table = probe_over_training(args.runs[0], films, episodes=args.episodes, seed=args.seed,
                                progress=not args.no_progress,
                                every_policy=args.every_policy, final_d=args.final_d)
    if _written(args, table):
        return 0
    print(f"{Path(args.runs[0]).name}: what the D kept at each curve point pays the expert "
          f"and the learner of that point, {args.episodes} episodes per film (reward per "
          "step, before the kit's scaling)")
    summary = over_training_summary(table).drop(columns=["run", "seed"])
    print(summary.set_index("env_steps").round(3).to_string())
    if args.every_policy or args.final_d:
        print("\nhow each D ranks the run's own kept policies (Spearman rho of its reward "
              "per step with their score; better: policies that score above the learner "
              "of D's point)")
        ranking = ranking_over_training(table).drop(columns=["run", "seed"])
        print(ranking.set_index("env_steps").round(3).to_string())
    return 0


def add_grid_worker(sub) -> None:
    p = sub.add_parser("grid-worker", help="run the full-budget grid's next cells, one at a "
                       "time, into its committed table (start one worker per core)")
    arg = p.add_argument
    arg("--runs", required=True, type=common.folder, metavar="FOLDER",
        help="the run folders (keep it outside the checkout); a lost folder loses only the "
        "run in progress, since what is done is read from the table")
    arg("--table", default=None, type=common.table, help="the table finished rows are "
        "appended to, which says what is done (default ifo_kit/results/full_grid.csv)")
    arg("--max-runs", type=common.positive_int, default=None,
        help="stop after this many runs (default: when no cell is left to take)")
    arg("--hours", type=common.positive_float, default=None,
        help="a time budget in hours from now: take the cells in the queue's order (a run "
        "longer than the budget resumes in a later sitting), and in its last hour first "
        "those the grid page's cost table expects to finish within what is left; when it "
        "ends, stop the run in progress at its last checkpoint (default: no budget)")
    arg("--dry-run", action="store_true",
        help="list the cells still to run, in the order the workers take them, with the "
        "hours each has left (and, with --hours, those that would not finish); run nothing")
    common.shared(p, "--no-progress", help="hide the training progress bar")
    p.set_defaults(func=_cmd_grid_worker)


def _cmd_grid_worker(args) -> int:
    from ifo_kit.research import grid_queue
    from ifo_kit.results.full_grid import FULL_BUDGET_TABLE, FULL_GRID_TABLE

    table = args.table or FULL_GRID_TABLE
    if args.dry_run:
        return _print_queue([FULL_BUDGET_TABLE, table], args.runs, args.hours)
    rows = grid_queue.work(args.runs, table, max_runs=args.max_runs, hours=args.hours,
                           progress=not args.no_progress, log=_log_with_time)
    failed = sum(r["status"] != "ok" for r in rows)
    print(f"{len(rows)} runs, {failed} failed; rows in {table}")
    return 0 if failed == 0 else 1


def _print_queue(tables, runs_dir, hours: float | None = None) -> int:
    """``grid-worker --dry-run``: the cells still to run, in order, each with the CPU hours
    it has left as a worker prices them (``grid_queue.hours_left``: the cost table's hours
    a run, * = extrapolated from the method's hours on that domain, less what its
    checkpoint in ``runs_dir`` holds), and "running now" where a live worker holds its
    folder; with ``hours``, the cells that would not finish within it are marked (in
    the last hour of its budget a worker passes over them for one that would)."""
    from ifo_kit.compare import cell_dir
    from ifo_kit.research import grid_queue
    from ifo_kit.runs import run_folder_holder

    price = grid_queue.cell_pricer(tables)
    cells = grid_queue.queue(done=grid_queue.counted_cells(tables),
                             asked=grid_queue.asked_cells(tables))
    total, too_long = 0.0, 0
    for k, cell in enumerate(cells, 1):
        whole, how = price(cell)
        part = grid_queue.resumed_part(cell, runs_dir, whole)
        left = grid_queue.part_left(whole, part.fraction)   # hours_left, part in hand
        total += left or 0.0
        mark = "*" if how == "extrapolated" else ""
        cost = "no rate" if left is None else f"{left:5.2f} h{mark}"
        notes = [grid_queue.resume_note(part)] if part.fraction else []
        if run_folder_holder(cell_dir(runs_dir, *cell)):
            notes.append("running now")
        if hours is not None and (left is None or left > hours):
            too_long += 1
            notes.append("longer than --hours")
        print(f"{k:4d}  {grid_queue.describe(cell):<52} {cost:<8} {total:7.1f} h so far"
              + (f"  ({'; '.join(notes)})" if notes else ""))
    budget = ("" if hours is None else
              f"; {too_long} longer than --hours {hours:g}, which a worker passes over "
              "in the last hour of its budget for one that fits")
    print(f"{len(cells)} cells still to run, about {total:.0f} CPU hours (* extrapolated)"
          + budget)
    return 0


def _log_with_time(message: str) -> None:
    from datetime import datetime

    print(f"{datetime.now():%Y-%m-%d %H:%M:%S}  {message}", flush=True)


def add_report(sub) -> None:
    p = sub.add_parser("report", help="rewrite the report's generated result tables (docs/)")
    p.add_argument("--page", "--readme", dest="page", action="append", default=None, type=Path,
                   help="a Markdown file to update, repeatable (default: every page of docs/ "
                   "that holds a generated table, each checked to hold its tables)")
    p.add_argument("--check", action="store_true", help="change nothing; exit 1 if a block "
                   "differs from the committed tables or is not on its page")
    p.set_defaults(func=_cmd_report)


def _cmd_report(args) -> int:
    from ifo_kit.research.report import run_report

    return run_report(args.page, check=args.check)
