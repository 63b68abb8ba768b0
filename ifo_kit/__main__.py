"""Command line: ``python -m ifo_kit COMMAND ...`` (``--help`` on each command).

Bad input (an unknown env id, ``--demos 0``, a ``--out`` that is a file, a corrupt demo
file, ...) is answered with one line, ``error: <what is wrong>``, and exit code 2; add
``--debug`` (before or after the command) for the full traceback. Anything unexpected
still prints its traceback.

One word per idea: ``--env`` names the domain(s) everywhere, ``--out`` the run folder of
``train``, ``compare`` and ``sweep``; older spellings (``--envs``, ``--domains``,
``--runs``) are kept as aliases.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path

#: exit code of bad input (as argparse's own)
EXIT_USAGE = 2


class UsageError(ValueError):
    """Bad command-line input; printed as ``error: <message>``, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (raised as :class:`UsageError`)
    instead of a usage block and ``SystemExit``."""

    def error(self, message):
        raise UsageError(f"{message} (see {self.prog} --help)")


# ------------------------------------------------------------- argument types

def _positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _non_negative_int(text: str) -> int:
    """An argparse type: an integer >= 0 (seeds)."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def _positive_float(text: str) -> float:
    """An argparse type: a number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def _env_id(text: str) -> str:
    """An argparse type: a gymnasium id the kit can render and imitate on (the closest
    registered id is suggested for a typo)."""
    from ifo_kit.envs import check_supported_env

    try:
        return check_supported_env(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _folder(text: str) -> str:
    """An argparse type: a folder the kit may write into: an existing writable folder,
    or a path whose nearest existing parent is one. Creates nothing."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file, not a folder")
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is inside {str(existing)!r}, a file")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{str(existing)!r} is not writable"
                                         + ("" if existing == path else f" (to create {text!r})"))
    return text


def _table(text: str) -> str:
    """An argparse type: a results table (CSV file) the kit may create or append to."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; name the CSV file inside it")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text!r} is not writable")
    _folder(str(path.parent))
    return text


def _seeds(specs: list[str]) -> list[int]:
    """``--seeds`` of ``compare``, ``sweep`` and ``bench learning``: ranges and lists,
    parsed by one function (``compare.parse_seeds``)."""
    from ifo_kit.compare import parse_seeds

    try:
        return parse_seeds(specs)
    except ValueError as exc:
        raise UsageError(f"argument --seeds: {exc}") from None


def _check_folder(option: str, path: str) -> None:
    """:func:`_folder`'s check for an option only some uses of a command write to."""
    try:
        _folder(path)
    except argparse.ArgumentTypeError as exc:
        raise UsageError(f"argument {option}: {exc}") from None


def _one_env(args, default: str) -> str:
    """The single ``--env`` of a command that runs one domain."""
    if not args.env:
        return default
    if len(args.env) > 1:
        raise UsageError(f"bench {args.what} runs one domain, got --env {' '.join(args.env)}")
    return args.env[0]


# ------------------------------------------------------------------ commands

def _cmd_expert(args) -> int:
    from ifo_kit.experts import install_expert, train_expert

    expert = train_expert(args.env, steps=args.steps, seed=args.seed, out_dir=args.out,
                          profile=args.profile, eval_episodes=args.eval_episodes,
                          progress_bar=not args.no_progress, threads=args.threads)
    expert.meta["command"] = "python -m ifo_kit " + shlex.join(sys.argv[1:])
    expert.save(f"{args.out}/expert")
    if args.install:
        print("installed to", install_expert(f"{args.out}/expert", args.env))
    print(json.dumps({k: expert.meta[k] for k in ("env_id", "steps", "return_mean",
                                                   "return_std") if k in expert.meta}))
    return 0


def _cmd_bench(args) -> int:
    from ifo_kit import bench

    if args.what == "capture":
        rows = bench.bench_capture(args.env or bench.PAPER_DOMAINS, gym_frames=args.gym_frames,
                                   kit_frames=args.kit_frames)
        if args.figure:
            bench.capture_comparison_figure(rows).savefig(args.figure, dpi=120)
            print("frame comparison written to", args.figure)
    elif args.what == "throughput":
        bench.bench_throughput(_one_env(args, "Hopper-v5"), steps=args.steps or 8192,
                               disc_epochs=args.disc_epochs)
    elif args.what == "methods":
        bench.bench_methods(_one_env(args, "Hopper-v5"), methods=args.methods,
                            steps=args.steps or 8192)
    elif args.what == "learning":
        _check_folder("--out", args.out)
        bench.bench_learning(_one_env(args, "InvertedPendulum-v5"), seeds=_seeds(args.seeds),
                             steps=args.steps or 100_000, variants=args.variants,
                             out_dir=args.out)
    return 0


def _cmd_pipeline(args) -> int:
    from ifo_kit.domains import current_profile
    from ifo_kit.pipeline import NOTEBOOKS, run_pipeline

    run_pipeline(args.out, args.profile or current_profile(), args.notebooks or NOTEBOOKS)
    return 0


def _cmd_site(args) -> int:
    from ifo_kit.pipeline import APPENDICES, LESSONS, NOTEBOOK_DIR
    from ifo_kit.site import build_site

    out = Path(args.out)
    print("site written to", build_site(out / "notebooks", NOTEBOOK_DIR.parent / "docs",
                                        out / "site", LESSONS, APPENDICES))
    return 0


def _cmd_report(args) -> int:
    from ifo_kit.research.report import run_report

    return run_report(args.page, check=args.check)


def _cmd_references(args) -> int:
    from ifo_kit import evaluation
    from ifo_kit.experts import load_expert

    if args.check:
        return _check_references(args)
    for env_id in args.env:
        ref = evaluation.measure_reference(env_id, load_expert(env_id), args.episodes,
                                           seed=args.seed)
        evaluation.save_reference(ref, evaluation.REFERENCE_FILE)
        print(f"{env_id:28s} expert {ref.expert_return:9.1f} ± {ref.expert_stderr:6.1f}   "
              f"random {ref.random_return:9.1f} ± {ref.random_stderr:6.1f}   "
              f"({ref.n_episodes} episodes each)")
    return 0


def _check_references(args) -> int:
    """Measure the stored constants again on their episodes and resets, write nothing;
    1 if any differs. Deterministic policies on the same resets repeat to the last digit
    on one software stack, so any difference means the stack (or the policy) changed."""
    import math

    from ifo_kit import evaluation
    from ifo_kit.experts import load_expert

    stored = evaluation.load_references(evaluation.REFERENCE_FILE)
    differ = 0
    for env_id in args.env:
        if env_id not in stored:
            print(f"{env_id:28s} no stored reference to check")
            differ += 1
            continue
        old = stored[env_id]
        new = evaluation.measure_reference(env_id, load_expert(env_id), old.n_episodes,
                                           seed=args.seed)
        parts = []
        for who in ("expert", "random"):
            was, now = getattr(old, f"{who}_return"), getattr(new, f"{who}_return")
            same = math.isclose(was, now, rel_tol=1e-9, abs_tol=1e-9)
            differ += not same
            parts.append(f"{who} {was:9.1f} stored, {now:9.1f} now: " + (
                "repeats" if same else f"differs by {now - was:+.4g} "
                f"({100 * (now - was) / max(abs(was), 1e-12):+.2g}%)"))
        print(f"{env_id:28s} " + "   ".join(parts) + f"   ({old.n_episodes} episodes each)")
    return 1 if differ else 0


#: ``evaluate`` says a recorded evaluation is reproduced within this relative difference
REPRODUCED = 0.01


def _evaluation_target(args):
    """(policy, env id, what the policy's own record says of its evaluation or None) for
    ``evaluate``: a run folder (its ``result.json`` and ``policy/``, or BCO's
    ``policy.pt``), a policy folder, a shipped imitator (``--imitator``) or a shipped
    expert (an env id)."""
    from ifo_kit.evaluation import FINAL_EVAL_SEED
    from ifo_kit.experts import load_expert
    from ifo_kit.imitators import IMITATOR_DIR

    path = Path(args.policy)
    if args.imitator:
        path = IMITATOR_DIR / args.policy
        if not (path / "policy.zip").exists():
            from ifo_kit.imitators import load_imitator
            load_imitator(args.policy)  # raises, naming the shipped imitators
    record = None
    if (path / "result.json").exists():
        record = {**json.loads((path / "result.json").read_text()),
                  "eval_seed": FINAL_EVAL_SEED}
        if (path / "policy.pt").exists() and not (path / "policy").exists():
            from ifo_kit.methods.bco import load_bco_policy   # BCO's pixel policy

            return load_bco_policy(path), args.env or record["env_id"], record
        if not (path / "policy" / "policy.zip").exists():
            raise FileNotFoundError(f"{args.policy!r} holds a result.json but no policy/ "
                                    "folder: is the run finished?")
        path = path / "policy"
    if path.is_dir() and not (path / "policy.zip").exists():
        raise FileNotFoundError(f"{args.policy!r} is a folder with neither a policy.zip (a "
                                "policy folder) nor a result.json (a run folder)")
    policy = load_expert(path)  # a policy folder, or an env id's shipped expert
    meta = policy.meta or {}
    if record is None and "return_mean" in meta and "eval_episodes" in meta:
        # an imitator's meta comes from its run (final evaluation); an expert's names its seed
        record = {**meta, "eval_seed": meta.get("eval_seed", FINAL_EVAL_SEED)}
    env_id = args.env or meta.get("env_id") or (record or {}).get("env_id")
    if not env_id:
        raise UsageError(f"{args.policy!r} does not say its domain: pass --env")
    return policy, env_id, record


def _cmd_evaluate(args) -> int:
    from ifo_kit.evaluation import episode_summary, evaluate

    policy, env_id, record = _evaluation_target(args)
    episodes = args.episodes or (record or {}).get("eval_episodes") or 100
    seed = args.seed if args.seed is not None else (record or {}).get("eval_seed", 0)
    if args.sampled:
        import torch

        torch.manual_seed(int(seed))   # SB3 samples actions with torch's global generator
    result = evaluate(policy, env_id, int(episodes), seed=int(seed),
                      deterministic=not args.sampled)
    summary = episode_summary(result, env_id)
    actions = "sampled" if args.sampled else "deterministic"
    if args.json:
        print(json.dumps({"env_id": env_id, "seed": seed, "actions": actions, **summary}))
        return 0
    print(f"{env_id}: {summary['n_episodes']} episodes (reset seeds {seed}-"
          f"{seed + summary['n_episodes'] - 1}), {actions} actions")
    print(f"  normalised score {summary['normalized_score']:.3f} ± "
          f"{summary['normalized_score_stderr']:.3f}   return {summary['return_mean']:,.1f} "
          f"± {summary['return_stderr']:,.1f}")
    print(f"  episode length: min {summary['length_min']}, median "
          f"{summary['length_median']:g}, max {summary['length_max']} (time limit "
          f"{summary['time_limit']})")
    print(f"  ended by the env before the time limit: {summary['terminated']} of "
          f"{summary['n_episodes']}; ran to the time limit: {summary['at_time_limit']}")
    if record and not args.sampled and int(episodes) == int(record["eval_episodes"]) \
            and int(seed) == int(record["eval_seed"]):
        # The same resets and a deterministic policy: only float rounding moves the mean
        # (another kit version or thread count; chaotic domains carry a last-bit change to
        # a slightly different episode), by well under 1%. More is another policy or domain.
        recorded = float(record["return_mean"])
        difference = result.mean - recorded
        if abs(difference) <= REPRODUCED * max(1.0, abs(recorded)):
            print(f"  reproduces the recorded evaluation to within {REPRODUCED:.0%}: return "
                  f"{recorded:,.3f} recorded, {difference:+.3f} here")
        else:
            print(f"  DIFFERS FROM the recorded evaluation by more than {REPRODUCED:.0%}: "
                  f"return {recorded:,.3f} recorded, {difference:+.3f} here; is this the "
                  "policy and domain that made the record?")
    return 0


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


def _disc_options(pairs: list[str]) -> dict:
    """["random_shift=4", "spectral_norm=true"] -> DiscriminatorConfig keyword arguments,
    each value cast to the type of the field's default.

    Raises:
        UsageError: not KEY=VALUE, an unknown KEY, or a VALUE of the wrong type.
    """
    from ifo_kit.discriminator import DiscriminatorConfig

    return _key_values("--disc-option", DiscriminatorConfig, pairs)


def _key_values(flag: str, cls, pairs: list[str]) -> dict:
    """KEY=VALUE strings -> {field: value} of dataclass ``cls``, cast like the defaults.

    Raises:
        UsageError: naming ``flag``: not KEY=VALUE, an unknown KEY, or a bad VALUE.
    """
    import dataclasses

    fields = {f.name: f.default for f in dataclasses.fields(cls)}
    options = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or key not in fields:
            raise UsageError(f"{flag} expects KEY=VALUE with KEY one of "
                             f"{sorted(fields)}, got {pair!r}")
        try:
            options[key] = _cast_like(fields[key], value)
        except ValueError:
            raise UsageError(f"{flag} {pair!r}: {value!r} is not a valid "
                             f"{type(fields[key]).__name__} for {key}") from None
    return options


def _method_options(method: str, pairs: list[str]) -> dict:
    """["learning_starts=1000"] -> the method's options (``tcn.TCNOptions``,
    ``bco.BCOOptions``, ``proprio_sac.SACOptions``), each value cast to the field's type.

    Raises:
        UsageError: a method without options, not KEY=VALUE, an unknown KEY, a bad VALUE.
    """
    from ifo_kit.methods import OPTIONS_CLASSES, options_class

    if not pairs:
        return {}
    cls = options_class(method)
    if cls is None:
        raise UsageError(f"--method-option: {method} has no options (methods with options: "
                         f"{', '.join(OPTIONS_CLASSES)})")
    options = _key_values("--method-option", cls, pairs)
    try:
        cls.from_dict(options)  # the class's own checks, before anything runs
    except ValueError as error:
        raise UsageError(f"--method-option: {error}") from None
    return options


def _cast_like(default, value: str):
    """``value`` as the type of ``default`` (bool, tuple of ints, int, float, str)."""
    if isinstance(default, bool):
        if value.lower() not in ("1", "true", "yes", "0", "false", "no"):
            raise ValueError(value)
        return value.lower() in ("1", "true", "yes")
    if isinstance(default, tuple):
        return tuple(int(v) for v in value.split(","))
    if default is None or isinstance(default, int):
        return int(value)
    return type(default)(value)


def _train_demos(args):
    """The demos of ``train``: the ``--demo-file``'s first ``--demos`` episodes, or
    ``--demos`` episodes recorded from the shipped expert (seeds from ``--demo-seed``,
    which never overlap evaluation seeds)."""
    from ifo_kit.demos import load_demos, record_demos
    from ifo_kit.experts import load_expert

    if args.demo_file:
        return load_demos(args.demo_file, env_id=args.env).subset(args.demos)
    return record_demos(load_expert(args.env), args.env, args.demos, seed=args.demo_seed,
                        render_substeps=args.render_substeps, progress=not args.no_progress)


def _train_overrides(args) -> dict:
    """``ImitationConfig`` fields set by ``train``'s options."""
    overrides = {"render_substeps": args.render_substeps, "stack_stride": args.stack_stride}
    if args.control:
        overrides["control"] = args.control
    if args.fixed_horizon:
        overrides["fixed_horizon"] = True
    if args.eval_episodes:
        overrides["eval_episodes"] = args.eval_episodes
    disc_options = _disc_options(args.disc_option)
    if args.reward_form is not None:
        disc_options["reward_form"] = args.reward_form
    if args.disc_epochs is not None:
        disc_options["epochs_per_iteration"] = args.disc_epochs
    if disc_options:
        from ifo_kit.discriminator import default_disc_config

        # over the domain's D for this method, not the paper's: on HalfCheetah
        # `--disc-option gradient_penalty=10` keeps random shift and -logit D
        overrides["disc"] = default_disc_config(args.env, args.method, **disc_options)
    method_options = _method_options(args.method, args.method_option)
    if method_options:
        overrides["method_options"] = method_options
    return overrides


def _cmd_probe(args) -> int:
    from ifo_kit.research.reward_probe import probe_runs

    films = {}
    for spec in args.film:
        name, sep, source = spec.partition("=")
        if not sep or not name or not source:
            raise UsageError(f"--film takes NAME=POLICY, got {spec!r}")
        films[name] = source
    if (args.every_policy or args.final_d) and not args.over_training:
        raise UsageError("--every-policy and --final-d need --over-training")
    if args.over_training:
        return _probe_over_training(args, films)
    table = probe_runs(args.runs, films, episodes=args.episodes, seed=args.seed,
                       demo_seed=args.demo_seed, progress=not args.no_progress)
    if args.csv:
        table.to_csv(args.csv, index=False)
    if args.json:
        print(json.dumps(table.to_dict(orient="records")))
        return 0
    import pandas as pd

    with pd.option_context("display.width", 200, "display.max_columns", 20):
        for run, rows in table.groupby("run", sort=False):
            print(f"{run}: what its final D pays, {args.episodes} episodes per film "
                  "(reward before the kit's scaling)")
            print(rows.drop(columns=["run", "env_id", "variant", "seed"]).set_index("film")
                  .round(3).to_string(), "\n")
    return 0


def _probe_over_training(args, films: dict) -> int:
    from ifo_kit.research.reward_probe import (over_training_summary, probe_over_training,
                                               ranking_over_training)

    if len(args.runs) != 1:
        raise UsageError(f"--over-training probes one run folder, got {len(args.runs)}")
    table = probe_over_training(args.runs[0], films, episodes=args.episodes, seed=args.seed,
                                progress=not args.no_progress,
                                every_policy=args.every_policy, final_d=args.final_d)
    if args.csv:
        table.to_csv(args.csv, index=False)
    if args.json:
        print(json.dumps(table.to_dict(orient="records")))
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


def _cmd_train(args) -> int:
    import torch

    from ifo_kit.imitation import train_imitator

    torch.set_num_threads(args.threads)
    overrides = _train_overrides(args)  # option errors before the demos are recorded
    record = train_imitator(args.env, _train_demos(args), method=args.method,
                            steps=args.steps, seed=args.seed, out_dir=args.out,
                            profile=args.profile, progress_bar=not args.no_progress,
                            finish_early=args.finish_early, threads=args.threads,
                            **overrides)
    print(json.dumps({k: record[k] for k in ("env_id", "method", "n_demos", "seed",
                                             "normalized_score", "normalized_score_stderr",
                                             "eval_episodes", "env_steps", "wall_seconds")}))
    print(f"result written to {Path(args.out) / 'result.json'}")
    if args.results:
        from ifo_kit.results import append_record

        append_record(record, args.results, steps_budget=record["config"]["steps"])
        print(f"row appended to {args.results}")
    return 0


def _results_table(args) -> str:
    """``--results``, else the table inside the run folder: ``--out``/results.csv."""
    return args.results or str(Path(args.out) / "results.csv")


def _print_plan(args) -> int:
    """``--dry-run``: print what the grid would run, per domain and method; run nothing."""
    import pandas as pd

    from ifo_kit.compare import grid_cells, grid_plan

    table = _results_table(args)
    cells = grid_cells(args.env, args.methods, args.demos, _seeds(args.seeds), args.steps,
                       args.profile, args.controls, args.budget)
    plan = grid_plan(cells, table)
    with pd.option_context("display.max_rows", None, "display.width", 200,
                           "display.max_colwidth", 60):
        print(plan.to_string(index=False))
    print(f"{plan['cells'].sum()} cells: {plan['done'].sum()} done in {table}, "
          f"{plan['todo'].sum()} to run")
    return 0


def _cmd_compare(args) -> int:
    from ifo_kit.compare import run_grid

    if args.dry_run:
        return _print_plan(args)
    table = _results_table(args)
    rows = run_grid(args.env, args.methods, args.demos, _seeds(args.seeds), args.steps,
                    table, args.out, args.profile, progress=not args.no_progress,
                    controls=args.controls, budget=args.budget,
                    eval_episodes=args.eval_episodes)
    failed = [r for r in rows if r["status"] == "failed"]
    print(f"{len(rows)} rows appended to {table}; {len(failed)} failed")
    for r in failed:
        print(f"  failed: {r['env_id']} {r['method']} demos={r['n_demos']} seed={r['seed']}: "
              f"{r['error']}")
    return 0


def _cmd_sweep(args) -> int:
    from ifo_kit.sweep import sweep

    if args.dry_run:
        return _print_plan(args)
    table = _results_table(args)
    summary = sweep(args.env, args.methods, args.demos, _seeds(args.seeds), args.steps,
                    table, args.out, args.profile, args.address, args.cpus_per_run,
                    args.max_retries, progress=not args.no_progress,
                    controls=args.controls, budget=args.budget,
                    eval_episodes=args.eval_episodes)
    print(f"sweep: {summary['total']} cells, {summary['skipped']} already done, "
          f"{summary['ok']} ok, {summary['failed']} failed, {summary['seconds']} s; "
          f"table: {table}")
    return 0 if summary["failed"] == 0 else 1


# -------------------------------------------------------------------- parser

def _add_common(parser: argparse.ArgumentParser, default=False) -> None:
    """``--debug``, accepted before and after the command."""
    parser.add_argument("--debug", action="store_true", default=default,
                        help="show the full traceback of an error instead of one line")


def _add_expert(sub) -> None:
    p = sub.add_parser("expert", help="train a PPO expert on the true reward")
    p.add_argument("--env", required=True, type=_env_id,
                   help="gymnasium id (MuJoCo, continuous actions; or MountainCarContinuous-v0)")
    p.add_argument("--steps", type=_positive_int, default=None,
                   help="env steps of PPO (default: the profile's budget)")
    p.add_argument("--seed", type=_non_negative_int, default=None,
                   help="seed of PPO, env and torch (default: the shipped expert's)")
    p.add_argument("--profile", default="full", choices=_profiles(),
                   help="budget table: quick, full (default; the shipped experts) or paper")
    p.add_argument("--out", required=True, type=_folder,
                   help="run folder: checkpoints, logs and the expert (rerun to resume)")
    p.add_argument("--eval-episodes", type=_positive_int, default=50,
                   help="deterministic episodes for the return stored in meta.json (default 50)")
    p.add_argument("--threads", type=_positive_int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--install", action="store_true",
                   help="also copy the expert into ifo_kit/pretrained/ENV")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=_cmd_expert)


def _add_bench(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks: the kit beside its baseline")
    p.add_argument("what", choices=["capture", "throughput", "learning", "methods"],
                   help="capture: frames/s beside gymnasium's render(); throughput: the "
                   "imitation loop beside plain PPO; learning: steps to an expert's score; "
                   "methods: each method's env steps/s beside the paper's method, and the "
                   "hours of one 1M-step run (the grid's cost plan)")
    p.add_argument("--methods", nargs="+", default=["proprio", "gaifo", "tcn", "bco"],
                   help="methods: the methods to time (default proprio gaifo tcn bco)")
    p.add_argument("--env", "--domains", nargs="+", type=_env_id, default=None,
                   help="capture: the domains (default: the paper's six); throughput and "
                   "learning: one domain (default Hopper-v5 / InvertedPendulum-v5). "
                   "--domains is the old spelling")
    p.add_argument("--steps", type=_positive_int, default=None,
                   help="env steps per run (default 8192 / 100000)")
    p.add_argument("--seeds", nargs="+", default=["0-4"],
                   help="learning: seeds, as ranges or lists, e.g. 0-4 or 0 3 7 (default 0-4)")
    p.add_argument("--variants", nargs="+", default=["proprio", "random-video",
                                                      "constant-reward"],
                   help="learning: the method and the controls to run")
    p.add_argument("--out", default="runs/bench_learning",
                   help="learning: folder of the run folders (default runs/bench_learning)")
    p.add_argument("--disc-epochs", type=_positive_float, nargs="+", default=[0.25],
                   help="throughput: discriminator epochs per iteration to compare")
    p.add_argument("--gym-frames", type=_positive_int, default=60,
                   help="capture: frames rendered with gymnasium's render() (default 60)")
    p.add_argument("--kit-frames", type=_positive_int, default=3000,
                   help="capture: frames rendered with the kit's renderer (default 3000)")
    p.add_argument("--figure", default=None, help="capture: write a PNG of gymnasium's "
                   "frames beside the kit's to this path")
    p.set_defaults(func=_cmd_bench)


def _add_references(sub) -> None:
    from ifo_kit.domains import PAPER_DOMAINS

    p = sub.add_parser("references", help="measure expert and random returns (100 episodes)")
    p.add_argument("--env", "--envs", nargs="+", type=_env_id, default=list(PAPER_DOMAINS),
                   help="domains (default: the paper's six); --envs is the old spelling")
    p.add_argument("--episodes", type=_positive_int, default=100,
                   help="episodes per policy (default 100)")
    p.add_argument("--seed", type=_non_negative_int, default=0,
                   help="episode i is reset with seed + i (default 0, as the stored ones)")
    p.add_argument("--check", action="store_true",
                   help="measure the stored constants again (their episodes, --seed) and "
                        "print both; write nothing; exit 1 if any differs")
    p.set_defaults(func=_cmd_references)


def _add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="evaluate a policy: score, episode lengths, falls")
    p.add_argument("policy", help="a run folder (train --out, any method), a policy folder, "
                   "or an env id: its shipped expert (with --imitator: its shipped imitator)")
    p.add_argument("--imitator", action="store_true",
                   help="POLICY is an env id: evaluate the kit's shipped imitator of it")
    p.add_argument("--env", default=None, type=_env_id,
                   help="the domain, where the policy's folder does not say it")
    p.add_argument("--episodes", type=_positive_int, default=None,
                   help="episodes (default: as many as the recorded evaluation, else 100)")
    p.add_argument("--seed", type=_non_negative_int, default=None,
                   help="episode i is reset with seed + i (default: the recorded "
                   "evaluation's, so the command reproduces it; another seed, fresh resets)")
    p.add_argument("--sampled", action="store_true",
                   help="draw each action from the policy's distribution, as in training, "
                   "instead of taking its mean (every score of the kit is of the mean); "
                   "torch is seeded with --seed, so the command repeats")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_evaluate)


def _add_curve(sub) -> None:
    from ifo_kit.research.curve_policies import REEVALUATION_SEED

    p = sub.add_parser("curve", help="evaluate a run's kept learning-curve policies again, "
                       "over many episodes: did it give back what it reached?")
    p.add_argument("run", help="a run folder (train --out) of a state policy")
    p.add_argument("--episodes", type=_positive_int, default=20,
                   help="deterministic episodes per kept policy (default 20)")
    p.add_argument("--seed", type=_non_negative_int, default=REEVALUATION_SEED,
                   help="episode i is reset with seed + i, the same for every policy "
                   f"(default {REEVALUATION_SEED})")
    p.add_argument("--csv", default=None, help="also write the table to this CSV file")
    p.add_argument("--add-to", default=None, metavar="TABLE",
                   help="also add it, under the run's name, to a table of several runs' "
                   "re-evaluations (e.g. ifo_kit/results/curve_reevaluation.csv), "
                   "replacing the run's earlier rows")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=_cmd_curve)


def _add_probe(sub) -> None:
    from ifo_kit.research.reward_probe import FILM_SEED

    p = sub.add_parser("probe", help="what a run's final video D pays for films of other "
                       "policies: does the learned reward rank them above the learner?")
    p.add_argument("runs", nargs="+", help="finished run folders (train --out) of one "
                   "domain, of proprio or proprio-sac (a video D and a state policy)")
    p.add_argument("--film", action="append", default=[], metavar="NAME=POLICY",
                   help="also film POLICY (a policy folder, a run folder or an env id: its "
                   "shipped expert) under NAME; repeatable. The expert (new episodes and "
                   "its demos' resets) and each run's own policy are always filmed")
    p.add_argument("--episodes", type=_positive_int, default=3,
                   help="episodes filmed per policy (default 3)")
    p.add_argument("--seed", type=_non_negative_int, default=FILM_SEED,
                   help=f"film episode i is reset with seed + i (default {FILM_SEED})")
    p.add_argument("--demo-seed", type=_non_negative_int, default=100_000,
                   help="the demos' reset seed (train's --demo-seed, default 100000)")
    p.add_argument("--over-training", action="store_true",
                   help="probe the D kept at each curve point of one run (its "
                   "curve_discriminators/, a run in progress too) on the expert and on "
                   "the learner of that point, instead of the final D")
    p.add_argument("--every-policy", action="store_true",
                   help="with --over-training: show each kept D every kept policy of the "
                   "run too, and print how well it ranks them by their score")
    p.add_argument("--final-d", action="store_true",
                   help="with --over-training: show only the final D every kept policy "
                   "(for a run that kept no D's)")
    p.add_argument("--csv", default=None, help="also write the table to this CSV file")
    p.add_argument("--json", action="store_true",
                   help="print the table as a JSON list, one object per run (or point) "
                   "and film")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=_cmd_probe)


def _add_train(sub) -> None:
    from ifo_kit.methods import METHODS

    p = sub.add_parser("train", help="imitate an expert from video")
    p.add_argument("--env", required=True, type=_env_id, help="the domain (gymnasium id)")
    p.add_argument("--method", default="proprio", choices=METHODS,
                   help="proprio (the paper's, default), gaifo, bco, tcn; oracles: gail, "
                   "gaifo-state; off-policy (SAC): proprio-sac and its oracle gaifo-state-sac")
    p.add_argument("--demos", type=_positive_int, default=5,
                   help="number of demonstration videos (default 5)")
    p.add_argument("--demo-file", default=None, help="a saved demo file (default: record "
                   "from the shipped expert)")
    p.add_argument("--demo-seed", type=_non_negative_int, default=100_000,
                   help="recorded demo i is reset with demo-seed + i (default 100000)")
    p.add_argument("--steps", type=_positive_int, default=None,
                   help="env steps of imitation (default: the profile's budget)")
    p.add_argument("--seed", type=_non_negative_int, default=0,
                   help="one seed for PPO, D, envs, torch, numpy (default 0)")
    p.add_argument("--profile", default="quick", choices=_profiles(),
                   help="budget table: quick (default), full or paper")
    p.add_argument("--out", required=True, type=_folder,
                   help="run folder: result.json, logs, checkpoint (rerun to resume)")
    p.add_argument("--control", default=None,
                   choices=["random-video", "constant-reward", "task-reward"],
                   help="a control instead of the method: D against a random policy's "
                   "video, or reward 1 per step (survival controls), or the env's own "
                   "reward (proprio and proprio-sac: the learner's ceiling, not imitation)")
    p.add_argument("--fixed-horizon", action="store_true",
                   help="remove early termination, so survival is not rewarded by itself")
    p.add_argument("--reward-form", default=None, choices=["neg_log_d", "logit"],
                   help="neg_log_d: r = -log D (the paper's); logit: r = -logit(D), for "
                   "envs that end at a goal or never early (default: the domain's; "
                   f"the method's D differs from the paper's on {_tuned_domains()})")
    p.add_argument("--disc-epochs", type=_positive_float, default=None,
                   help="discriminator epochs per iteration (default 0.25)")
    p.add_argument("--method-option", action="append", default=[], metavar="KEY=VALUE",
                   help="an option of the method (repeatable): tcn (e.g. tcn_steps=300), "
                   "bco (e.g. iterations=2), proprio-sac and gaifo-state-sac (e.g. "
                   "learning_starts=5000, disc_every=1000, disc_epochs=1.0, absorbing=false)")
    p.add_argument("--disc-option", action="append", default=[], metavar="KEY=VALUE",
                   help="a DiscriminatorConfig field over the domain's D, e.g. "
                   "random_shift=4, gradient_penalty=10, spectral_norm=true (repeatable; "
                   f"the method's D differs from the paper's on {_tuned_domains()})")
    p.add_argument("--render-substeps", type=_positive_int, default=1,
                   help="frames rendered per control step (must divide the env's "
                   "frame_skip; HalfCheetah: 1 or 5)")
    p.add_argument("--stack-stride", type=_positive_int, default=1,
                   help="control steps between the four frames of D's stack (default 1, "
                   "the paper's consecutive frames; 4: a stack spans 12 steps); proprio "
                   "only")
    p.add_argument("--eval-episodes", type=_positive_int, default=None,
                   help="evaluation episodes at the end (default: the profile's)")
    p.add_argument("--threads", type=_positive_int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--results", default=None, type=_table,
                   help="also append the record to this results table (CSV)")
    p.add_argument("--no-progress", action="store_true",
                   help="hide the progress bars (demo recording and training)")
    p.add_argument("--finish-early", action="store_true",
                   help="evaluate the run's last checkpoint and write result.json, "
                   "without training on")
    p.set_defaults(func=_cmd_train)


def _add_grid_options(p, default_env: list[str], default_demos: list[int],
                      default_seeds: list[str], default_profile: str, default_out: str) -> None:
    """The options ``compare`` and ``sweep`` share: the grid, the budget, the folders."""
    from ifo_kit.compare import BUDGETS
    from ifo_kit.domains import DOMAINS
    from ifo_kit.methods import COMPARISON_METHODS, METHODS
    from ifo_kit.runs import CONTROLS

    CONTROL_NAMES = [c for c in CONTROLS if c]
    lessons = ", ".join(f"{spec.lesson_steps // 1000}k {env_id}"
                        for env_id, spec in DOMAINS.items())

    p.add_argument("--env", "--envs", "--domains", nargs="+", type=_env_id, default=default_env,
                   help=f"domains (default: {' '.join(default_env)}); --envs and --domains "
                   "are old spellings")
    p.add_argument("--methods", nargs="*", default=list(COMPARISON_METHODS), choices=METHODS,
                   metavar="METHOD", help="methods (default: the paper's comparison: "
                   f"{' '.join(COMPARISON_METHODS)}; also: "
                   f"{' '.join(m for m in METHODS if m not in COMPARISON_METHODS)}); "
                   "none at all (a bare --methods) runs only the --controls")
    p.add_argument("--demos", type=_positive_int, nargs="+", default=default_demos,
                   help=f"numbers of demo videos (default: {' '.join(map(str, default_demos))})")
    p.add_argument("--seeds", nargs="+", default=default_seeds,
                   help=f"seeds, as ranges or lists, e.g. 0-9 or 0 3 7 or 0,3,7 "
                   f"(default: {' '.join(default_seeds)})")
    p.add_argument("--steps", type=_positive_int, default=None,
                   help="env steps per run (default: the domain's --budget)")
    p.add_argument("--budget", default="profile", choices=BUDGETS,
                   help="the budget per domain when --steps is not given: 'profile' (the "
                   "profile's imitation budget, default) or 'lesson' (the comparison's "
                   f"lesson budget: {lessons})")
    p.add_argument("--controls", nargs="+", default=[], choices=CONTROL_NAMES,
                   metavar="CONTROL", help="controls to run beside the methods, one run per "
                   f"domain and seed ({' '.join(CONTROL_NAMES)}; default: none)")
    p.add_argument("--profile", default=default_profile, choices=_profiles(),
                   help=f"budget table and evaluation episodes (default {default_profile})")
    p.add_argument("--eval-episodes", type=_positive_int, default=None,
                   help="evaluation episodes per run (default: the profile's)")
    p.add_argument("--out", "--runs", default=default_out, type=_folder,
                   help=f"the grid's folder: one run folder per cell, and results.csv "
                   f"(default {default_out}); --runs is the old spelling")
    p.add_argument("--results", default=None, type=_table,
                   help="the results table (CSV) to append to (default: OUT/results.csv)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    p.add_argument("--dry-run", action="store_true",
                   help="print the cells per domain and method, done and to run; run nothing")


def _add_compare(sub) -> None:
    p = sub.add_parser("compare", help="run a (domain, method, demos, seed) grid into a table")
    _add_grid_options(p, ["InvertedPendulum-v5"], [1, 5], ["0"], "quick", "runs/compare")
    p.set_defaults(func=_cmd_compare)


def _add_sweep(sub) -> None:
    from ifo_kit.domains import PAPER_DOMAINS

    p = sub.add_parser("sweep", help="the grid as Ray tasks, locally or on a cluster")
    _add_grid_options(p, list(PAPER_DOMAINS), [1, 5, 10], ["0-9"], "full", "runs/sweep")
    p.add_argument("--address", default=None, help="Ray cluster (default: $RAY_ADDRESS, "
                   "else an embedded local Ray)")
    p.add_argument("--cpus-per-run", type=_positive_float, default=1,
                   help="CPUs each run declares to Ray (default 1)")
    p.add_argument("--max-retries", type=_non_negative_int, default=2,
                   help="Ray retries of a failing run before it is recorded as failed (default 2)")
    p.set_defaults(func=_cmd_sweep)


def _add_pipeline(sub) -> None:
    p = sub.add_parser("pipeline", help="execute the lesson notebooks headlessly, in order")
    p.add_argument("--profile", default=None, choices=_profiles(),
                   help="quick (default, or $IFO_PROFILE), full, paper")
    p.add_argument("--out", default="output", type=_folder,
                   help="folder for executed notebooks and artifacts (default output)")
    p.add_argument("--notebooks", nargs="*", default=None, help="a subset, by file name")
    p.set_defaults(func=_cmd_pipeline)


def _add_report(sub) -> None:
    p = sub.add_parser("report", help="rewrite the report's generated result tables (docs/)")
    p.add_argument("--page", "--readme", dest="page", action="append", default=None, type=Path,
                   help="a Markdown file to update, repeatable (default: every page of docs/ "
                   "that holds a generated table, each checked to hold its tables)")
    p.add_argument("--check", action="store_true",
                   help="change nothing; exit 1 if a block differs from the committed tables "
                   "or is not on its page")
    p.set_defaults(func=_cmd_report)


def _add_site(sub) -> None:
    p = sub.add_parser("site", help="the executed notebooks and the report (docs/) as HTML "
                       "pages, with an index: OUT/site/index.html")
    p.add_argument("--out", "--output", default="output", type=_folder,
                   help="the pipeline's folder: reads OUT/notebooks, writes OUT/site "
                   "(default output); --output is another spelling")
    p.set_defaults(func=_cmd_site)


def _tuned_domains() -> str:
    """The domains whose D for the method is not the paper's, with their options, for
    help texts: read from the domain table, so a new domain default shows up here."""
    from ifo_kit.domains import DOMAINS

    tuned = [f"{env_id}: " + ", ".join(f"{k}={v}" for k, v in spec.method_disc.items())
             for env_id, spec in DOMAINS.items() if spec.method_disc]
    return "; ".join(tuned) or "no domain"


def _profiles() -> tuple[str, ...]:
    from ifo_kit.domains import PROFILES

    return PROFILES


SUBCOMMANDS = (_add_expert, _add_bench, _add_references, _add_train, _add_evaluate,
               _add_curve, _add_probe, _add_compare, _add_sweep, _add_pipeline, _add_report,
               _add_site)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m ifo_kit", description=__doc__.replace("``", ""),
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_common(parser)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(sub)
    for command in sub.choices.values():  # --debug after the command too
        _add_common(command, default=argparse.SUPPRESS)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    """Errors the kit raises for bad input: printed as one line, exit code 2."""
    from ifo_kit._gl import RenderBackendError
    from ifo_kit.demos import DemoFormatError

    return (UsageError, DemoFormatError, ValueError, FileNotFoundError, IsADirectoryError,
            NotADirectoryError, PermissionError, RenderBackendError)


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit code (0 ok, 1 a sweep with failed runs, 2 bad
    input, 130 interrupted)."""
    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        return args.func(args)
    except _user_errors() as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("interrupted (rerun the same command to resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
