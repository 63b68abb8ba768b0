"""``train_imitator``: one entry point for every imitation method, one result schema.

A run folder holds::

    result.json        the record (schema below), written at the end
    checkpoint.pt      the latest iteration: policy, optimiser, D, normalisation, RNGs
    logs/progress.csv  SB3 + discriminator + learned/true reward per iteration
    logs/events.*      the same for TensorBoard
    policy/            the final imitator (``ifo_kit.load_expert`` reads it)

``result.json`` keys: env_id, method, n_demos, seed, profile, control, fixed_horizon,
normalized_score, normalized_score_stderr, return_mean, return_stderr, eval_episodes,
env_steps, iterations, wall_seconds, learning_curve (list of {iteration, env_steps,
true_return, normalized_return, learned_return, loop_seconds, disc_*}), config,
timings (seconds: learn, curve_eval, disc_update, disc_reward).
"""

from __future__ import annotations

import json
import os
import random
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ifo_kit.discriminator import DiscriminatorConfig
from ifo_kit.domains import get_spec

CONTROLS = (None, "random-video", "constant-reward")


@dataclass
class ImitationConfig:
    """Everything that defines an imitation run besides the demos.

    Attributes:
        env_id: domain.
        method: one of ``ifo_kit.methods.METHODS``; "proprio" is the paper's method.
        steps: env steps of imitation.
        seed: seeds PPO, D, the envs, torch, numpy and Python's ``random``.
        disc: the discriminator's architecture and schedule.
        ppo_overrides: keyword arguments over the domain table's imitation PPO settings.
        scale_rewards: divide learned rewards by a running std of their discounted return.
        fixed_horizon: remove early termination (e.g. ``terminate_when_unhealthy=False``),
            so survival cannot be rewarded by itself.
        control: None (the method), "random-video" (D compares against a random policy's
            video instead of the expert's) or "constant-reward" (reward 1 per step, no D).
            Both controls measure how much a domain rewards mere survival.
        eval_episodes: deterministic evaluation episodes at the end.
        curve_episodes: deterministic episodes per learning-curve point.
        curve_points: about how many learning-curve points per run.
        method_options: settings of one method only (e.g. TCN's embedding steps, BCO's
            alpha); each method documents its own keys.
        stop_at_normalized_return: end training at the first learning-curve point at or
            above this normalised return (``None`` = run all ``steps``); for measuring
            steps-to-threshold cheaply.
        render_substeps: frames rendered per control step, so D's four-frame stack spans
            less motion (``envs.RenderSubsteps``; the paper's proposed lever for
            HalfCheetah). The demos must be recorded with the same value. 1 = the paper.
    """

    env_id: str
    method: str = "proprio"
    steps: int = 60_000
    seed: int = 0
    disc: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    ppo_overrides: dict = field(default_factory=dict)
    scale_rewards: bool = True
    fixed_horizon: bool = False
    control: str | None = None
    eval_episodes: int = 20
    curve_episodes: int = 3
    curve_points: int = 20
    stop_at_normalized_return: float | None = None
    method_options: dict = field(default_factory=dict)
    render_substeps: int = 1


def _rng_state() -> dict:
    import torch

    return {"python": random.getstate(), "numpy": np.random.get_state(),
            "torch": torch.get_rng_state()}


def _set_rng_state(state: dict) -> None:
    import torch

    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])


def _atomic_torch_save(obj, path: Path) -> None:
    import torch

    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _atomic_json(obj, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def _config_dict_of(config: ImitationConfig) -> dict:
    """The config as plain JSON data."""
    return json.loads(json.dumps(asdict(config), default=str))


def safe_score(env_id: str, returns):
    """Normalised score, or NaN for a domain without reference returns (the raw return is
    still in the record)."""
    from ifo_kit.evaluation import normalized_score

    try:
        return normalized_score(env_id, returns)
    except KeyError:
        return np.full(np.shape(returns), np.nan) if np.ndim(returns) else float("nan")


def result_record(config: ImitationConfig, n_demos: int, profile: str, evaluation,
                  env_steps: int, iterations: int, wall_seconds: float,
                  learning_curve: list, **extra) -> dict:
    """The ``result.json`` record every method writes (schema in this module's docstring)."""
    scores = np.asarray(safe_score(config.env_id, evaluation.returns))
    return {
        "env_id": config.env_id, "method": config.method, "n_demos": n_demos,
        "seed": config.seed, "profile": profile, "control": config.control,
        "fixed_horizon": config.fixed_horizon,
        "normalized_score": float(scores.mean()),
        "normalized_score_stderr": float(scores.std(ddof=1) / np.sqrt(len(scores)))
        if len(scores) > 1 else 0.0,
        "return_mean": evaluation.mean, "return_stderr": evaluation.stderr,
        "eval_episodes": evaluation.n_episodes, "env_steps": int(env_steps),
        "iterations": iterations, "wall_seconds": round(wall_seconds, 1),
        "learning_curve": learning_curve, "config": _config_dict_of(config), **extra,
    }


def _video_demos(demos, env_id: str):
    """Whatever the caller passed -> the VideoDemos a video-only method may see."""
    from ifo_kit.demos import DemoSet, VideoDemos, load_demos

    if isinstance(demos, (str, os.PathLike)):
        demos = load_demos(demos, env_id=env_id)
    if isinstance(demos, DemoSet):
        demos = demos.video_only()
    if not isinstance(demos, VideoDemos):
        raise TypeError(f"demos must be a DemoSet, VideoDemos or a demo file path, "
                        f"got {type(demos).__name__}")
    if demos.env_id != env_id:
        raise ValueError(f"demos are of {demos.env_id!r}, the run is on {env_id!r}")
    return demos


def _privileged_demos(demos, env_id: str, method: str):
    """Whatever the caller passed -> the DemoSet an oracle method reads (states, actions)."""
    from ifo_kit.demos import DemoSet, load_demos

    if isinstance(demos, (str, os.PathLike)):
        demos = load_demos(demos, env_id=env_id)
    if not isinstance(demos, DemoSet):
        raise TypeError(f"method {method!r} is an oracle that reads the expert's states"
                        f"{' and actions' if method == 'gail' else ''}: pass a DemoSet or a "
                        f"demo file path, not {type(demos).__name__}")
    if demos.env_id != env_id:
        raise ValueError(f"demos are of {demos.env_id!r}, the run is on {env_id!r}")
    return demos


def _random_policy_video(env_id: str, n_episodes: int, seed: int, render_substeps: int = 1):
    from ifo_kit.demos import record_demos
    from ifo_kit.envs import make_env
    from ifo_kit.evaluation import RandomPolicy

    env = make_env(env_id)
    demos = record_demos(RandomPolicy(env.action_space, seed=seed), env_id, n_episodes,
                         seed=seed + 50_000, progress=False, render_substeps=render_substeps)
    env.close()
    return demos.video_only()


def train_imitator(env_id: str, demos, method: str = "proprio", steps: int | None = None,
                   seed: int = 0, out_dir: str | os.PathLike | None = None,
                   profile: str = "quick", progress_bar: bool = True,
                   config: ImitationConfig | None = None, finish_early: bool = False,
                   **config_overrides) -> dict:
    """Imitate ``demos`` on ``env_id`` with ``method``; returns the result record.

    Args:
        env_id: the domain.
        demos: a DemoSet (video-only methods use only its video), VideoDemos, or a demo
            file path. The oracle methods need a DemoSet or a path.
        method: "proprio": MLP policy over proprioception + CNN video discriminator (the
            paper); "gaifo": the same discriminator, CNN policy over the frame stack;
            "bco", "tcn": the paper's other baselines; "gail", "gaifo-state": oracle
            references that read the expert's proprioceptive data (privileged).
        steps: env steps; ``None`` = the domain table's imitation budget for ``profile``.
        seed: one seed for everything.
        out_dir: run folder; an existing checkpoint there is resumed. ``None`` = a
            temporary folder.
        profile: budgets for ``steps`` and the evaluation episode count.
        config: a full :class:`ImitationConfig`; ``config_overrides`` replace its fields.
        finish_early: evaluate the checkpoint in ``out_dir`` as the final policy instead of
            training on (for a run that cannot get the rest of its budget).

    Returns:
        the ``result.json`` record (also written to ``out_dir``).
    """
    import importlib
    import tempfile

    from ifo_kit.methods import METHODS, PRIVILEGED_METHODS, module_name

    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {METHODS}")
    spec = get_spec(env_id)
    if config is None:
        config = ImitationConfig(
            env_id=env_id, method=method, seed=seed,
            steps=int(steps if steps is not None else spec.steps("imitation", profile)),
            eval_episodes=spec.eval_episodes[profile])
    for key, value in config_overrides.items():
        if not hasattr(config, key):
            raise TypeError(f"unknown imitation option {key!r}")
        setattr(config, key, value)
    if config.control not in CONTROLS:
        raise ValueError(f"control must be one of {CONTROLS}, got {config.control!r}")
    if config.steps <= 0:
        raise ValueError(f"steps must be positive, got {config.steps}")
    if config.method not in METHODS:
        raise ValueError(f"unknown method {config.method!r}; choose one of {METHODS}")
    if config.method in PRIVILEGED_METHODS:
        if config.control == "random-video":
            raise ValueError(f"the random-video control compares video; {config.method!r} "
                             "reads states: use control='constant-reward' or None")
        video = _privileged_demos(demos, env_id, config.method)
    else:
        video = _video_demos(demos, env_id)
    if video.frames_per_step != config.render_substeps:
        raise ValueError(f"the demos have {video.frames_per_step} frame(s) per control step, "
                         f"the run renders {config.render_substeps}: record the demos with "
                         f"render_substeps={config.render_substeps}")
    if config.render_substeps != 1 and config.method == "bco":
        raise ValueError("bco infers actions from consecutive control-step frames; it "
                         "supports render_substeps=1 only")
    if out_dir is None:
        out_dir = tempfile.mkdtemp(prefix="ifo-run-")
    if finish_early and config.method == "bco":
        raise ValueError("bco has no per-iteration checkpoint to finish from")
    module = importlib.import_module(module_name(config.method))
    extra = {"finish_early": True} if finish_early else {}
    return module.run(config, video, Path(out_dir), profile=profile,
                      progress_bar=progress_bar, random_video=_random_policy_video, **extra)
