"""``train`` (imitate an expert from video) and ``evaluate`` (score a policy again)."""

from __future__ import annotations

import json
from pathlib import Path

from ifo_kit.cli import common


def add_train(sub) -> None:
    from ifo_kit.methods import METHODS

    p = sub.add_parser("train", help="imitate an expert from video")
    p.add_argument("--env", required=True, type=common.env_id, help="the domain (gymnasium id)")
    p.add_argument("--method", default="proprio", choices=METHODS,
                   help="proprio (the paper's, default), gaifo, bco, tcn; oracles: gail, "
                   "gaifo-state; off-policy (SAC): proprio-sac and its oracle gaifo-state-sac")
    p.add_argument("--demos", type=common.positive_int, default=5,
                   help="number of demonstration videos (default 5)")
    p.add_argument("--demo-file", default=None, help="a saved demo file (default: record "
                   "from the shipped expert)")
    p.add_argument("--demo-seed", type=common.non_negative_int, default=100_000,
                   help="recorded demo i is reset with demo-seed + i (default 100000)")
    p.add_argument("--steps", type=common.positive_int, default=None,
                   help="env steps of imitation (default: the profile's budget)")
    p.add_argument("--seed", type=common.non_negative_int, default=0,
                   help="one seed for PPO, D, envs, torch, numpy (default 0)")
    p.add_argument("--profile", default="quick", choices=common.profiles(),
                   help="budget table: quick (default), full or paper")
    p.add_argument("--out", required=True, type=common.folder,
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
    p.add_argument("--disc-epochs", type=common.positive_float, default=None,
                   help="discriminator epochs per iteration (default 0.25)")
    p.add_argument("--method-option", action="append", default=[], metavar="KEY=VALUE",
                   help="an option of the method (repeatable): tcn (e.g. tcn_steps=300), "
                   "bco (e.g. iterations=2), proprio-sac and gaifo-state-sac (e.g. "
                   "learning_starts=5000, disc_every=1000, disc_epochs=1.0, absorbing=false)")
    p.add_argument("--disc-option", action="append", default=[], metavar="KEY=VALUE",
                   help="a DiscriminatorConfig field over the domain's D, e.g. "
                   "random_shift=4, gradient_penalty=10, spectral_norm=true (repeatable; "
                   f"the method's D differs from the paper's on {_tuned_domains()})")
    p.add_argument("--render-substeps", type=common.positive_int, default=1,
                   help="frames rendered per control step (must divide the env's "
                   "frame_skip; HalfCheetah: 1 or 5)")
    p.add_argument("--stack-stride", type=common.positive_int, default=1,
                   help="control steps between the four frames of D's stack (default 1, "
                   "the paper's consecutive frames; 4: a stack spans 12 steps); proprio "
                   "only")
    p.add_argument("--eval-episodes", type=common.positive_int, default=None,
                   help="evaluation episodes at the end (default: the profile's)")
    p.add_argument("--threads", type=common.positive_int, default=1,
                   help="torch CPU threads (default 1)")
    p.add_argument("--results", default=None, type=common.table,
                   help="also append the record to this results table (CSV)")
    p.add_argument("--no-progress", action="store_true",
                   help="hide the progress bars (demo recording and training)")
    p.add_argument("--finish-early", action="store_true",
                   help="evaluate the run's last checkpoint and write result.json, "
                   "without training on")
    p.set_defaults(func=_cmd_train)


def _tuned_domains() -> str:
    """The domains whose D for the method is not the paper's, with their options, for
    help texts: read from the domain table, so a new domain default shows up here."""
    from ifo_kit.domains import DOMAINS

    tuned = [f"{env_id}: " + ", ".join(f"{k}={v}" for k, v in spec.method_disc.items())
             for env_id, spec in DOMAINS.items() if spec.method_disc]
    return "; ".join(tuned) or "no domain"


def _cmd_train(args) -> int:
    import torch

    from ifo_kit.train import train_imitator
    from ifo_kit.runs import hold_run_folder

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


def _disc_options(pairs: list[str]) -> dict:
    """["random_shift=4", "spectral_norm=true"] -> DiscriminatorConfig keyword arguments,
    each value cast to the type of the field's default.

    Raises:
        common.UsageError: not KEY=VALUE, an unknown KEY, or a VALUE of the wrong type.
    """
    from ifo_kit.discriminator import DiscriminatorConfig

    return _key_values("--disc-option", DiscriminatorConfig, pairs)


def _method_options(method: str, pairs: list[str]) -> dict:
    """["learning_starts=1000"] -> the method's options (``tcn.TCNOptions``,
    ``bco.BCOOptions``, ``proprio_sac.SACOptions``), each value cast to the field's type.

    Raises:
        common.UsageError: a method without options, not KEY=VALUE, an unknown KEY, a bad VALUE.
    """
    from ifo_kit.methods import OPTIONS_CLASSES, options_class

    if not pairs:
        return {}
    cls = options_class(method)
    if cls is None:
        raise common.UsageError(f"--method-option: {method} has no options (methods with options: "
                         f"{', '.join(OPTIONS_CLASSES)})")
    options = _key_values("--method-option", cls, pairs)
    try:
        cls.from_dict(options)  # the class's own checks, before anything runs
    except ValueError as error:
        raise common.UsageError(f"--method-option: {error}") from None
    return options


def _key_values(flag: str, cls, pairs: list[str]) -> dict:
    """KEY=VALUE strings -> {field: value} of dataclass ``cls``, cast like the defaults.

    Raises:
        common.UsageError: naming ``flag``: not KEY=VALUE, an unknown KEY, or a bad VALUE.
    """
    import dataclasses

    fields = {f.name: f.default for f in dataclasses.fields(cls)}
    options = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or key not in fields:
            raise common.UsageError(f"{flag} expects KEY=VALUE with KEY one of "
                             f"{sorted(fields)}, got {pair!r}")
        try:
            options[key] = _cast_like(fields[key], value)
        except ValueError:
            raise common.UsageError(f"{flag} {pair!r}: {value!r} is not a valid "
                             f"{type(fields[key]).__name__} for {key}") from None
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


def add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="evaluate a policy: score, episode lengths, falls")
    p.add_argument("policy", help="a run folder (train --out, any method), a policy folder, "
                   "or an env id: its shipped expert (with --imitator: its shipped imitator)")
    p.add_argument("--imitator", action="store_true",
                   help="POLICY is an env id: evaluate the kit's shipped imitator of it")
    p.add_argument("--env", default=None, type=common.env_id,
                   help="the domain, where the policy's folder does not say it")
    p.add_argument("--episodes", type=common.positive_int, default=None,
                   help="episodes (default: as many as the recorded evaluation, else 100)")
    p.add_argument("--seed", type=common.non_negative_int, default=None,
                   help="episode i is reset with seed + i (default: the recorded "
                   "evaluation's, so the command reproduces it; another seed, fresh resets)")
    p.add_argument("--sampled", action="store_true",
                   help="draw each action from the policy's distribution, as in training, "
                   "instead of taking its mean (every score of the kit is of the mean); "
                   "torch is seeded with --seed, so the command repeats")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_evaluate)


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
        raise common.UsageError(f"{args.policy!r} does not say its domain: pass --env")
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
