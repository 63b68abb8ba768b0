"""``expert`` (train a PPO expert on the true reward) and ``references`` (the expert
and random returns that normalise every score).
"""

from __future__ import annotations

import json
import shlex
import sys

from ifo_kit.cli import common


def add_expert(sub) -> None:
    p = sub.add_parser("expert", help="train a PPO expert on the true reward")
    arg = p.add_argument
    arg("--env", required=True, type=common.env_id,
        help="gymnasium id (MuJoCo, continuous actions; or MountainCarContinuous-v0)")
    arg("--steps", type=common.positive_int, default=None,
        help="env steps of PPO (default: the profile's budget)")
    arg("--seed", type=common.non_negative_int, default=None,
        help="seed of PPO, env and torch (default: the shipped expert's)")
    arg("--profile", default="full", choices=common.profiles(),
        help="budget table: quick, full (default; the shipped experts) or paper")
    arg("--out", required=True, type=common.folder,
        help="run folder: checkpoints, logs and the expert (rerun to resume)")
    arg("--eval-episodes", type=common.positive_int, default=50,
        help="deterministic episodes for the return stored in meta.json (default 50)")
    common.shared(p, "--threads")
    arg("--install", action="store_true", help="also copy the expert into ifo_kit/pretrained/ENV")
    common.shared(p, "--no-progress")
    p.set_defaults(func=_cmd_expert)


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


def add_references(sub) -> None:
    from ifo_kit.domains import PAPER_DOMAINS

    p = sub.add_parser("references", help="measure expert and random returns (100 episodes)")
    arg = p.add_argument
    arg("--env", "--envs", nargs="+", type=common.env_id, default=list(PAPER_DOMAINS),
        help="domains (default: the paper's six); --envs is the old spelling")
    arg("--episodes", type=common.positive_int, default=100,
        help="episodes per policy (default 100)")
    arg("--seed", type=common.non_negative_int, default=0,
        help="episode i is reset with seed + i (default 0, as the stored ones)")
    arg("--check", action="store_true", help="measure the stored constants again (their "
        "episodes, --seed) and print both; write nothing; exit 1 if any differs")
    p.set_defaults(func=_cmd_references)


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
    """Measure the stored constants again on their episodes and resets; 1 if any differs
    (deterministic policies on the same resets repeat to the last digit on one software
    stack, so a difference means the stack or the policy changed)."""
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
