"""``train`` (imitate an expert from video) and ``evaluate`` (score a policy again)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ifo_kit.cli import common

#: ``evaluate`` says a recorded evaluation is reproduced within this relative difference
REPRODUCED = 0.01


def add_train(sub) -> None:
    from ifo_kit.methods import METHODS

    tuned = f"the method's D differs from the paper's on {_tuned_domains()}"
    p = sub.add_parser("train", help="imitate an expert from video")
    arg = p.add_argument
    arg("--env", required=True, type=common.env_id, help="the domain (gymnasium id)")
    arg("--method", default="proprio", choices=METHODS,
        help="proprio (the paper's, default), gaifo, bco, tcn; oracles: gail, gaifo-state; "
        "off-policy (SAC): proprio-sac and its oracle gaifo-state-sac")
    arg("--demos", type=common.positive_int, default=5,
        help="number of demonstration videos (default 5)")
    arg("--demo-file", default=None,
        help="a saved demo file (default: record from the shipped expert)")
    arg("--demo-seed", type=common.non_negative_int, default=100_000,
        help="recorded demo i is reset with demo-seed + i (default 100000)")
    arg("--steps", type=common.positive_int, default=None,
        help="env steps of imitation (default: the profile's budget)")
    arg("--seed", type=common.non_negative_int, default=0,
        help="one seed for PPO, D, envs, torch, numpy (default 0)")
    arg("--profile", default="quick", choices=common.profiles(),
        help="budget table: quick (default), full or paper")
    arg("--out", required=True, type=common.folder,
        help="run folder: result.json, logs, checkpoint (rerun to resume)")
    arg("--control", default=None, choices=["random-video", "constant-reward", "task-reward"],
        help="a control instead of the method: D against a random policy's video, or reward "
        "1 per step (survival controls), or the env's own reward (proprio and proprio-sac: "
        "the learner's ceiling, not imitation)")
    arg("--fixed-horizon", action="store_true",
        help="remove early termination, so survival is not rewarded by itself")
    arg("--reward-form", default=None, choices=["neg_log_d", "logit"],
        help="neg_log_d: r = -log D (the paper's); logit: r = -logit(D), for envs that end "
        f"at a goal or never early (default: the domain's; {tuned})")
    arg("--disc-epochs", type=common.positive_float, default=None,
        help="discriminator epochs per iteration (default 0.25)")
    arg("--method-option", action="append", default=[], metavar="KEY=VALUE",
        help="an option of the method (repeatable): tcn (e.g. tcn_steps=300), bco (e.g. "
        "iterations=2), proprio-sac and gaifo-state-sac (e.g. learning_starts=5000, "
        "disc_every=1000, disc_epochs=1.0, absorbing=false)")
    arg("--disc-option", action="append", default=[], metavar="KEY=VALUE",
        help="a DiscriminatorConfig field over the domain's D, e.g. random_shift=4, "
        f"gradient_penalty=10, spectral_norm=true (repeatable; {tuned})")
    arg("--render-substeps", type=common.positive_int, default=1,
        help="frames rendered per control step (must divide the env's frame_skip; "
        "HalfCheetah: 1 or 5)")
    arg("--stack-stride", type=common.positive_int, default=1,
        help="control steps between the four frames of D's stack (default 1, the paper's "
        "consecutive frames; 4: a stack spans 12 steps); proprio only")
    arg("--eval-episodes", type=common.positive_int, default=None,
        help="evaluation episodes at the end (default: the profile's)")
    common.shared(p, "--threads")
    arg("--results", default=None, type=common.table,
        help="also append the record to this results table (CSV)")
    common.shared(p, "--no-progress", help="hide the progress bars (demo recording and training)")
    arg("--finish-early", action="store_true",
        help="evaluate the run's last checkpoint and write result.json, without training on")
    p.set_defaults(func=_cmd_train)


def _tuned_domains() -> str:
    """The domains whose D for the method is not the paper's, with their options (read
    from the domain table, so a new domain default shows up in the help)."""
    from ifo_kit.domains import DOMAINS

    return "; ".join(f"{env_id}: " + ", ".join(f"{k}={v}" for k, v in spec.method_disc.items())
                     for env_id, spec in DOMAINS.items() if spec.method_disc) or "no domain"


def _cmd_train(args) -> int:
    import torch

    from ifo_kit.runs import hold_run_folder
    from ifo_kit.train import train_imitator

    torch.set_num_threads(args.threads)
    overrides = _train_overrides(args)  # option errors before the demos are recorded
    # a folder in use is refused before the demos are recorded; a new one is made by the run
    with hold_run_folder(args.out, create=False):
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


def _train_demos(args):
    """The ``--demo-file``'s first ``--demos`` episodes, or ``--demos`` episodes recorded
    from the shipped expert (resets from ``--demo-seed``, apart from evaluation's)."""
    from ifo_kit.demos import load_demos, record_demos
    from ifo_kit.experts import load_expert

    if args.demo_file:
        return load_demos(args.demo_file, env_id=args.env).subset(args.demos)
    return record_demos(load_expert(args.env), args.env, args.demos, seed=args.demo_seed,
                        render_substeps=args.render_substeps, progress=not args.no_progress)


def _train_overrides(args) -> dict:
    """``ImitationConfig`` fields set by ``train``'s options."""
    from ifo_kit.discriminator import default_disc_config

    overrides = {"render_substeps": args.render_substeps, "stack_stride": args.stack_stride,
                 **({"control": args.control} if args.control else {}),
                 **({"fixed_horizon": True} if args.fixed_horizon else {}),
                 **({"eval_episodes": args.eval_episodes} if args.eval_episodes else {})}
    disc = _disc_options(args.disc_option)
    if args.reward_form is not None:
        disc["reward_form"] = args.reward_form
    if args.disc_epochs is not None:
        disc["epochs_per_iteration"] = args.disc_epochs
    if disc:   # over the domain's D for this method, not the paper's
        overrides["disc"] = default_disc_config(args.env, args.method, **disc)
    method_options = _method_options(args.method, args.method_option)
    if method_options:
        overrides["method_options"] = method_options
    return overrides


def _disc_options(pairs: list[str]) -> dict:
    """["random_shift=4", "spectral_norm=true"] -> DiscriminatorConfig keyword arguments,
    each cast to its field's type. Raises ``UsageError`` for bad input."""
    from ifo_kit.discriminator import DiscriminatorConfig

    return _key_values("--disc-option", DiscriminatorConfig, pairs)


def _method_options(method: str, pairs: list[str]) -> dict:
    """["learning_starts=1000"] -> the method's options (``methods.options_class``), each
    cast to its field's type and checked by the class. Raises ``UsageError``."""
    from ifo_kit.methods import OPTIONS_CLASSES, options_class

    if not pairs:
        return {}
    cls = options_class(method)
    if cls is None:
        raise common.UsageError(f"--method-option: {method} has no options (methods with "
                                f"options: {', '.join(OPTIONS_CLASSES)})")
    options = _key_values("--method-option", cls, pairs)
    try:
        cls.from_dict(options)  # the class's own checks, before anything runs
    except ValueError as error:
        raise common.UsageError(f"--method-option: {error}") from None
    return options


def _key_values(flag: str, cls, pairs: list[str]) -> dict:
    """KEY=VALUE strings -> {field: value} of dataclass ``cls``, cast like the defaults
    (bool, tuple of ints, int, float, str); ``UsageError`` naming ``flag`` otherwise."""
    fields = {f.name: f.default for f in dataclasses.fields(cls)}
    options = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or key not in fields:
            raise common.UsageError(f"{flag} expects KEY=VALUE with KEY one of "
                                    f"{sorted(fields)}, got {pair!r}")
        default = fields[key]
        try:
            if isinstance(default, bool):
                if value.lower() not in ("1", "true", "yes", "0", "false", "no"):
                    raise ValueError(value)
                options[key] = value.lower() in ("1", "true", "yes")
            elif isinstance(default, tuple):
                options[key] = tuple(int(v) for v in value.split(","))
            else:
                options[key] = int(value) if default is None else type(default)(value)
        except ValueError:
            raise common.UsageError(f"{flag} {pair!r}: {value!r} is not a valid "
                                    f"{type(default).__name__} for {key}") from None
    return options


def add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="evaluate a policy: score, episode lengths, falls")
    arg = p.add_argument
    arg("policy", help="a run folder (train --out, any method), a policy folder, or an env "
        "id: its shipped expert (with --imitator: its shipped imitator)")
    arg("--imitator", action="store_true",
        help="POLICY is an env id: evaluate the kit's shipped imitator of it")
    arg("--env", default=None, type=common.env_id,
        help="the domain, where the policy's folder does not say it")
    arg("--episodes", type=common.positive_int, default=None,
        help="episodes (default: as many as the recorded evaluation, else 100)")
    arg("--seed", type=common.non_negative_int, default=None,
        help="episode i is reset with seed + i (default: the recorded evaluation's, so the "
        "command reproduces it; another seed, fresh resets)")
    arg("--sampled", action="store_true",
        help="draw each action from the policy's distribution, as in training, instead of "
        "taking its mean (every score of the kit is of the mean); torch is seeded with "
        "--seed, so the command repeats")
    common.shared(p, "--json")
    p.set_defaults(func=_cmd_evaluate)


def _evaluation_target(args):
    """(policy, env id, the policy's own record of its evaluation or None) for
    ``evaluate``: a run folder (``result.json`` and ``policy/``, or BCO's ``policy.pt``),
    a policy folder, a shipped imitator (``--imitator``) or a shipped expert (an env id)."""
    from ifo_kit.evaluation import FINAL_EVAL_SEED
    from ifo_kit.experts import load_expert
    from ifo_kit.imitators import IMITATOR_DIR, load_imitator

    path = Path(args.policy)
    if args.imitator:
        path = IMITATOR_DIR / args.policy
        if not (path / "policy.zip").exists():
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
        raise common.UsageError(f"{args.policy!r} does not say its domain: pass --env")
    return policy, env_id, record


def _cmd_evaluate(args) -> int:
    from ifo_kit.evaluation import episode_summary, evaluate

    policy, env_id, record = _evaluation_target(args)
    record = record or {}
    episodes = int(args.episodes or record.get("eval_episodes") or 100)
    seed = int(args.seed if args.seed is not None else record.get("eval_seed", 0))
    if args.sampled:
        import torch

        torch.manual_seed(seed)   # SB3 samples actions with torch's global generator
    result = evaluate(policy, env_id, episodes, seed=seed, deterministic=not args.sampled)
    s = episode_summary(result, env_id)
    actions = "sampled" if args.sampled else "deterministic"
    if args.json:
        print(json.dumps({"env_id": env_id, "seed": seed, "actions": actions, **s}))
        return 0
    print(f"{env_id}: {s['n_episodes']} episodes (reset seeds {seed}-"
          f"{seed + s['n_episodes'] - 1}), {actions} actions\n"
          f"  normalised score {s['normalized_score']:.3f} ± "
          f"{s['normalized_score_stderr']:.3f}   return {s['return_mean']:,.1f} "
          f"± {s['return_stderr']:,.1f}\n"
          f"  episode length: min {s['length_min']}, median {s['length_median']:g}, max "
          f"{s['length_max']} (time limit {s['time_limit']})\n"
          f"  ended by the env before the time limit: {s['terminated']} of "
          f"{s['n_episodes']}; ran to the time limit: {s['at_time_limit']}")
    if record and not args.sampled and (episodes, seed) == (int(record["eval_episodes"]),
                                                             int(record["eval_seed"])):
        # The same resets and a deterministic policy: only float rounding moves the mean
        # (another kit version or thread count), by well under 1%. More is another policy.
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
