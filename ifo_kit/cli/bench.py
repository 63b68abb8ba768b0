"""``bench``: the kit's benchmarks beside their baselines."""

from __future__ import annotations

from ifo_kit.cli import common


def add_bench(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks: the kit beside its baseline")
    arg = p.add_argument
    arg("what", choices=["capture", "throughput", "learning", "methods"], help="capture: "
        "frames/s beside gymnasium's render(); throughput: the imitation loop beside plain "
        "PPO; learning: steps to an expert's score; methods: each method's env steps/s "
        "beside the paper's method, and the hours of one 1M-step run (the grid's cost plan)")
    arg("--methods", nargs="+", default=["proprio", "gaifo", "tcn", "bco"],
        help="methods: the methods to time (default proprio gaifo tcn bco)")
    arg("--env", "--domains", nargs="+", type=common.env_id, default=None, help="capture: the "
        "domains (default: the paper's six); throughput and learning: one domain (default "
        "Hopper-v5 / InvertedPendulum-v5). --domains is the old spelling")
    arg("--steps", type=common.positive_int, default=None,
        help="env steps per run (default 8192 / 100000)")
    arg("--seeds", nargs="+", default=["0-4"],
        help="learning: seeds, as ranges or lists, e.g. 0-4 or 0 3 7 (default 0-4)")
    arg("--variants", nargs="+", default=["proprio", "random-video", "constant-reward"],
        help="learning: the method and the controls to run")
    arg("--out", default="runs/bench_learning",
        help="learning: folder of the run folders (default runs/bench_learning)")
    arg("--disc-epochs", type=common.positive_float, nargs="+", default=[0.25],
        help="throughput: discriminator epochs per iteration to compare")
    arg("--gym-frames", type=common.positive_int, default=60,
        help="capture: frames rendered with gymnasium's render() (default 60)")
    arg("--kit-frames", type=common.positive_int, default=3000,
        help="capture: frames rendered with the kit's renderer (default 3000)")
    arg("--figure", default=None,
        help="capture: write a PNG of gymnasium's frames beside the kit's to this path")
    p.set_defaults(func=_cmd_bench)


def _one_env(args, default: str) -> str:
    """The single ``--env`` of a command that runs one domain."""
    if not args.env:
        return default
    if len(args.env) > 1:
        raise common.UsageError(f"bench {args.what} runs one domain, got --env "
                                f"{' '.join(args.env)}")
    return args.env[0]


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
        common.check_folder("--out", args.out)
        bench.bench_learning(_one_env(args, "InvertedPendulum-v5"), seeds=common.seeds(args.seeds),
                             steps=args.steps or 100_000, variants=args.variants,
                             out_dir=args.out)
    return 0
