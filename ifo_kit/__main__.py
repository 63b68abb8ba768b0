"""Command line: ``python -m ifo_kit COMMAND ...`` (``--help`` on each command)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys


def _cmd_expert(args) -> int:
    import torch

    from ifo_kit.experts import install_expert, train_expert

    torch.set_num_threads(args.threads)
    expert = train_expert(args.env, steps=args.steps, seed=args.seed, out_dir=args.out,
                          profile=args.profile, eval_episodes=args.eval_episodes,
                          progress_bar=not args.no_progress)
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
        rows = bench.bench_capture(args.domains, gym_frames=args.gym_frames,
                                   kit_frames=args.kit_frames)
        if args.figure:
            bench.capture_comparison_figure(rows).savefig(args.figure, dpi=120)
            print("frame comparison written to", args.figure)
    elif args.what == "throughput":
        bench.bench_throughput(args.env or "Hopper-v5", steps=args.steps or 8192,
                               disc_epochs=args.disc_epochs)
    elif args.what == "learning":
        bench.bench_learning(args.env or "InvertedPendulum-v5", seeds=args.seeds,
                             steps=args.steps or 100_000,
                             variants=args.variants, out_dir=args.out)
    return 0


def _cmd_pipeline(args) -> int:
    from ifo_kit.pipeline import NOTEBOOKS, run_pipeline

    from ifo_kit.domains import current_profile

    run_pipeline(args.out, args.profile or current_profile(), args.notebooks or NOTEBOOKS)
    return 0


def _cmd_references(args) -> int:
    from ifo_kit.evaluation import measure_reference, save_reference
    from ifo_kit.experts import load_expert

    for env_id in args.envs:
        ref = measure_reference(env_id, load_expert(env_id), args.episodes, seed=args.seed)
        save_reference(ref)
        print(f"{env_id:28s} expert {ref.expert_return:9.1f} ± {ref.expert_stderr:6.1f}   "
              f"random {ref.random_return:9.1f} ± {ref.random_stderr:6.1f}   "
              f"({ref.n_episodes} episodes each)")
    return 0


def _disc_options(pairs: list[str]) -> dict:
    """["random_shift=4", "spectral_norm=true"] -> DiscriminatorConfig keyword arguments,
    each value cast to the type of the field's default."""
    import dataclasses

    from ifo_kit.discriminator import DiscriminatorConfig

    fields = {f.name: f.default for f in dataclasses.fields(DiscriminatorConfig)}
    options = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or key not in fields:
            raise SystemExit(f"--disc-option expects KEY=VALUE with KEY one of "
                             f"{sorted(fields)}, got {pair!r}")
        default = fields[key]
        if isinstance(default, bool):
            options[key] = value.lower() in ("1", "true", "yes")
        elif isinstance(default, tuple):
            options[key] = tuple(int(v) for v in value.split(","))
        elif default is None or isinstance(default, int):
            options[key] = int(value)
        else:
            options[key] = type(default)(value)
    return options


def _cmd_train(args) -> int:
    import torch

    from ifo_kit.demos import load_demos, record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.imitation import train_imitator

    torch.set_num_threads(args.threads)
    if args.demo_file:
        demos = load_demos(args.demo_file, env_id=args.env).subset(args.demos)
    else:  # record from the shipped expert; demo seeds never overlap evaluation seeds
        demos = record_demos(load_expert(args.env), args.env, args.demos, seed=args.demo_seed,
                             render_substeps=args.render_substeps)
    overrides = {"render_substeps": args.render_substeps}
    if args.control:
        overrides["control"] = args.control
    if args.fixed_horizon:
        overrides["fixed_horizon"] = True
    if args.eval_episodes:
        overrides["eval_episodes"] = args.eval_episodes
    disc_options = _disc_options(args.disc_option)
    if args.reward_form != "neg_log_d":
        disc_options["reward_form"] = args.reward_form
    if args.disc_epochs is not None:
        disc_options["epochs_per_iteration"] = args.disc_epochs
    if disc_options:
        from ifo_kit.discriminator import DiscriminatorConfig

        overrides["disc"] = DiscriminatorConfig(**disc_options)
    record = train_imitator(args.env, demos, method=args.method, steps=args.steps,
                            seed=args.seed, out_dir=args.out, profile=args.profile,
                            progress_bar=not args.no_progress,
                            finish_early=args.finish_early, **overrides)
    print(json.dumps({k: record[k] for k in ("env_id", "method", "n_demos", "seed",
                                             "normalized_score", "normalized_score_stderr",
                                             "eval_episodes", "env_steps", "wall_seconds")}))
    print(f"result written to {args.out}/result.json")
    if args.results:
        from ifo_kit.results import append_record

        append_record(record, args.results, steps_budget=record["config"]["steps"])
        print(f"row appended to {args.results}")
    return 0


def _cmd_compare(args) -> int:
    from ifo_kit.compare import run_grid

    rows = run_grid(args.domains, args.methods, args.demos, args.seeds, args.steps,
                    args.results, args.runs, args.profile)
    failed = [r for r in rows if r["status"] == "failed"]
    print(f"{len(rows)} rows appended to {args.results}; {len(failed)} failed")
    for r in failed:
        print(f"  failed: {r['env_id']} {r['method']} demos={r['n_demos']} seed={r['seed']}: "
              f"{r['error']}")
    return 0


def _cmd_sweep(args) -> int:
    from ifo_kit.sweep import parse_seeds, sweep

    summary = sweep(args.domains, args.methods, args.demos, parse_seeds(args.seeds),
                    args.steps, args.results, args.runs, args.profile, args.address,
                    args.cpus_per_run, args.max_retries)
    print(f"sweep: {summary['total']} cells, {summary['skipped']} already done, "
          f"{summary['ok']} ok, {summary['failed']} failed, {summary['seconds']} s; "
          f"table: {args.results}")
    return 0 if summary["failed"] == 0 else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ifo_kit", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("expert", help="train a PPO expert on the true reward")
    p.add_argument("--env", required=True)
    p.add_argument("--steps", type=int, default=None, help="default: the profile's budget")
    p.add_argument("--seed", type=int, default=None, help="default: the shipped expert's")
    p.add_argument("--profile", default="full")
    p.add_argument("--out", required=True, help="run folder (checkpoints, logs, expert)")
    p.add_argument("--eval-episodes", type=int, default=50)
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--install", action="store_true", help="copy into ifo_kit/pretrained")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_cmd_expert)

    from ifo_kit.domains import PAPER_DOMAINS

    p = sub.add_parser("bench", help="benchmarks: the kit beside its baseline")
    p.add_argument("what", choices=["capture", "throughput", "learning"])
    p.add_argument("--env", default=None, help="throughput/learning: the domain "
                   "(default Hopper-v5 / InvertedPendulum-v5)")
    p.add_argument("--steps", type=int, default=None,
                   help="env steps per run (default 8192 / 100000)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--variants", nargs="+", default=["proprio", "random-video",
                                                      "constant-reward"])
    p.add_argument("--out", default="runs/bench_learning", help="learning: run folders")
    p.add_argument("--disc-epochs", type=float, nargs="+", default=[0.25],
                   help="throughput: discriminator epochs per iteration to compare")
    p.add_argument("--domains", nargs="+", default=list(PAPER_DOMAINS))
    p.add_argument("--gym-frames", type=int, default=60)
    p.add_argument("--kit-frames", type=int, default=3000)
    p.add_argument("--figure", default=None, help="PNG of gymnasium's frames beside the kit's")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("references", help="measure expert and random returns (100 episodes)")
    p.add_argument("--envs", nargs="+", default=list(PAPER_DOMAINS))
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_cmd_references)

    from ifo_kit.methods import METHODS

    p = sub.add_parser("train", help="imitate an expert from video")
    p.add_argument("--env", required=True)
    p.add_argument("--method", default="proprio", choices=METHODS)
    p.add_argument("--demos", type=int, default=5, help="number of demonstration videos")
    p.add_argument("--demo-file", default=None, help="a saved demo file (default: record "
                   "from the shipped expert)")
    p.add_argument("--demo-seed", type=int, default=100_000)
    p.add_argument("--steps", type=int, default=None, help="default: the profile's budget")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--profile", default="quick")
    p.add_argument("--out", required=True, help="run folder: result.json, logs, checkpoint")
    p.add_argument("--control", default=None, choices=["random-video", "constant-reward"])
    p.add_argument("--fixed-horizon", action="store_true")
    p.add_argument("--reward-form", default="neg_log_d", choices=["neg_log_d", "logit"],
                   help="neg_log_d: r = -log D (the paper's); logit: r = -logit(D), for "
                   "envs that end at a goal")
    p.add_argument("--disc-epochs", type=float, default=None,
                   help="discriminator epochs per iteration (default 0.25)")
    p.add_argument("--disc-option", action="append", default=[], metavar="KEY=VALUE",
                   help="a DiscriminatorConfig field, e.g. random_shift=4, "
                   "gradient_penalty=10, spectral_norm=true (repeatable)")
    p.add_argument("--render-substeps", type=int, default=1,
                   help="frames rendered per control step (must divide the env's "
                   "frame_skip; HalfCheetah: 1 or 5)")
    p.add_argument("--eval-episodes", type=int, default=None)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--results", default=None, help="append the record to this results table")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--finish-early", action="store_true",
                   help="evaluate the run's last checkpoint and write result.json, "
                   "without training on")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("compare", help="run a (domain, method, demos, seed) grid into a table")
    p.add_argument("--domains", nargs="+", default=["InvertedPendulum-v5"])
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    p.add_argument("--demos", type=int, nargs="+", default=[1, 5])
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--steps", type=int, default=None, help="default: the profile's budget")
    p.add_argument("--profile", default="quick")
    p.add_argument("--results", required=True, help="the results table (CSV) to append to")
    p.add_argument("--runs", default="runs/compare", help="folder of the run folders")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("sweep", help="the grid as Ray tasks, locally or on a cluster")
    p.add_argument("--domains", nargs="+", default=list(PAPER_DOMAINS))
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    p.add_argument("--demos", type=int, nargs="+", default=[1, 5, 10])
    p.add_argument("--seeds", nargs="+", default=["0-9"], help="e.g. 0-9 or 0 3 7")
    p.add_argument("--steps", type=int, default=None, help="default: the profile's budget")
    p.add_argument("--profile", default="full")
    p.add_argument("--results", default="runs/sweep/results.csv")
    p.add_argument("--runs", default="runs/sweep")
    p.add_argument("--address", default=None, help="Ray cluster (default: $RAY_ADDRESS, "
                   "else an embedded local Ray)")
    p.add_argument("--cpus-per-run", type=float, default=1)
    p.add_argument("--max-retries", type=int, default=2)
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("pipeline", help="execute the lesson notebooks headlessly, in order")
    p.add_argument("--profile", default=None, help="quick (default, or $IFO_PROFILE), full, paper")
    p.add_argument("--out", default="output", help="folder for executed notebooks and artifacts")
    p.add_argument("--notebooks", nargs="*", default=None, help="a subset, by file name")
    p.set_defaults(func=_cmd_pipeline)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
