"""``compare`` (a grid of runs into one table) and ``sweep`` (the same grid as Ray
tasks); both take the options of :func:`add_grid_options`.
"""

from __future__ import annotations

from pathlib import Path

from ifo_kit.cli import common


def add_grid_options(p, default_env: list[str], default_demos: list[int],
                     default_seeds: list[str], default_profile: str, default_out: str) -> None:
    """The options ``compare`` and ``sweep`` share: the grid, the budget, the folders."""
    from ifo_kit.compare import BUDGETS
    from ifo_kit.domains import DOMAINS
    from ifo_kit.methods import COMPARISON_METHODS, METHODS
    from ifo_kit.runs import CONTROLS

    controls = [c for c in CONTROLS if c]
    lessons = ", ".join(f"{spec.lesson_steps // 1000}k {env}" for env, spec in DOMAINS.items())
    others = " ".join(m for m in METHODS if m not in COMPARISON_METHODS)
    arg = p.add_argument
    arg("--env", "--envs", "--domains", nargs="+", type=common.env_id, default=default_env,
        help=f"domains (default: {' '.join(default_env)}); --envs and --domains are old spellings")
    arg("--methods", nargs="*", default=list(COMPARISON_METHODS), choices=METHODS,
        metavar="METHOD", help=f"methods (default: the paper's comparison: "
        f"{' '.join(COMPARISON_METHODS)}; also: {others}); none at all (a bare --methods) "
        "runs only the --controls")
    arg("--demos", type=common.positive_int, nargs="+", default=default_demos,
        help=f"numbers of demo videos (default: {' '.join(map(str, default_demos))})")
    arg("--seeds", nargs="+", default=default_seeds, help="seeds, as ranges or lists, e.g. "
        f"0-9 or 0 3 7 or 0,3,7 (default: {' '.join(default_seeds)})")
    arg("--steps", type=common.positive_int, default=None,
        help="env steps per run (default: the domain's --budget)")
    arg("--budget", default="profile", choices=BUDGETS, help="the budget per domain when "
        "--steps is not given: 'profile' (the profile's imitation budget, default) or "
        f"'lesson' (the comparison's lesson budget: {lessons})")
    arg("--controls", nargs="+", default=[], choices=controls, metavar="CONTROL",
        help="controls to run beside the methods, one run per domain and seed "
        f"({' '.join(controls)}; default: none)")
    arg("--profile", default=default_profile, choices=common.profiles(),
        help=f"budget table and evaluation episodes (default {default_profile})")
    arg("--eval-episodes", type=common.positive_int, default=None,
        help="evaluation episodes per run (default: the profile's)")
    arg("--out", "--runs", default=default_out, type=common.folder, help="the grid's folder: "
        f"one run folder per cell, and results.csv (default {default_out}); --runs is the "
        "old spelling")
    arg("--results", default=None, type=common.table,
        help="the results table (CSV) to append to (default: OUT/results.csv)")
    common.shared(p, "--no-progress", help="hide the progress bars")
    arg("--dry-run", action="store_true",
        help="print the cells per domain and method, done and to run; run nothing")


def add_compare(sub) -> None:
    p = sub.add_parser("compare", help="run a (domain, method, demos, seed) grid into a table")
    add_grid_options(p, ["InvertedPendulum-v5"], [1, 5], ["0"], "quick", "runs/compare")
    p.add_argument("--curve-points", type=common.positive_int, default=None,
                   help="about how many learning-curve points per run (default 20); a "
                   "finer curve gets its own run folders: give it its own --results table")
    p.set_defaults(func=_cmd_compare)


def _grid(args) -> dict:
    """The keywords of ``run_grid`` and ``sweep`` that the shared options set."""
    return {"domains": args.env, "methods": args.methods, "demo_counts": args.demos,
            "seeds": common.seeds(args.seeds), "steps": args.steps,
            "table": _results_table(args), "runs_dir": args.out, "profile": args.profile,
            "progress": not args.no_progress, "controls": args.controls,
            "budget": args.budget, "eval_episodes": args.eval_episodes}


def _cmd_compare(args) -> int:
    from ifo_kit.compare import run_grid

    if args.dry_run:
        return _print_plan(args)
    table = _results_table(args)
    rows = run_grid(**_grid(args), curve_points=args.curve_points)
    failed = [r for r in rows if r["status"] == "failed"]
    print(f"{len(rows)} rows appended to {table}; {len(failed)} failed")
    for r in failed:
        print(f"  failed: {r['env_id']} {r['method']} demos={r['n_demos']} seed={r['seed']}: "
              f"{r['error']}")
    return 0


def add_sweep(sub) -> None:
    from ifo_kit.domains import PAPER_DOMAINS

    p = sub.add_parser("sweep", help="the grid as Ray tasks, locally or on a cluster")
    add_grid_options(p, list(PAPER_DOMAINS), [1, 5, 10], ["0-9"], "full", "runs/sweep")
    arg = p.add_argument
    arg("--address", default=None,
        help="Ray cluster (default: $RAY_ADDRESS, else an embedded local Ray)")
    arg("--cpus-per-run", type=common.positive_float, default=1,
        help="CPUs each run declares to Ray (default 1)")
    arg("--max-retries", type=common.non_negative_int, default=2,
        help="Ray retries of a failing run before it is recorded as failed (default 2)")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args) -> int:
    from ifo_kit.sweep import sweep

    if args.dry_run:
        return _print_plan(args)
    summary = sweep(**_grid(args), address=args.address, cpus_per_run=args.cpus_per_run,
                    max_retries=args.max_retries)
    print(f"sweep: {summary['total']} cells, {summary['skipped']} already done, "
          f"{summary['ok']} ok, {summary['failed']} failed, {summary['seconds']} s; "
          f"table: {_results_table(args)}")
    return 0 if summary["failed"] == 0 else 1


def _results_table(args) -> str:
    """``--results``, else the table inside the run folder: ``--out``/results.csv."""
    return args.results or str(Path(args.out) / "results.csv")


def _print_plan(args) -> int:
    """``--dry-run``: print what the grid would run, per domain and method; run nothing."""
    import pandas as pd

    from ifo_kit.compare import grid_cells, grid_plan

    table = _results_table(args)
    cells = grid_cells(args.env, args.methods, args.demos, common.seeds(args.seeds), args.steps,
                       args.profile, args.controls, args.budget)
    plan = grid_plan(cells, table)
    with pd.option_context("display.max_rows", None, "display.width", 200,
                           "display.max_colwidth", 60):
        print(plan.to_string(index=False))
    print(f"{plan['cells'].sum()} cells: {plan['done'].sum()} done in {table}, "
          f"{plan['todo'].sum()} to run")
    return 0
