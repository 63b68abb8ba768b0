"""``train_imitator``: one entry point for every imitation method, one result schema.

A run folder holds ``result.json`` (the record, written at the end), ``checkpoint.pt``
(the latest iteration and what defines the run), ``logs/progress.csv`` (one row per
iteration) and ``logs/events.*``, ``policy/`` (the final imitator; ``load_expert`` reads
it), ``curve_policies/step_N/`` and ``curve_discriminators/step_N.pt`` (the policy and D
at each learning-curve point, N its env steps; state policies only) and
``reward_model.pt`` (the final reward model, without D's replay). A BCO folder holds
``policy.pt`` (its clone and inverse model) and, until it ends, ``exploration_K.npz``
(round K's exploration).

A folder with a checkpoint is resumed, but only by the same run (the same config, only
``steps`` may grow and ``eval_episodes`` differ, the same demos). ``result.json`` keys:
env_id, method, n_demos, seed, profile, control, fixed_horizon, normalized_score,
normalized_score_stderr, return_mean, return_stderr, eval_episodes,
eval_terminated_fraction, env_steps, iterations, wall_seconds, learning_curve (list of
{iteration, env_steps, true_return, normalized_return, learned_return, loop_seconds,
disc_*}), config, timings (seconds: learn, curve_eval, disc_update, disc_reward), expert
(``Expert.fingerprint``).
"""

from __future__ import annotations

import os
from pathlib import Path

from ifo_kit.domains import get_spec

from ifo_kit.runs import (CONTROLS, CONTROLS_WITHOUT_D, STACK_STRIDE_METHODS,
                          TASK_REWARD_METHODS, ImitationConfig, hold_run_folder, torch_threads)


def _run_demos(demos, env_id: str, method: str, oracle: bool):
    """``demos`` (DemoSet, VideoDemos or path) -> the DemoSet an oracle reads, or the
    VideoDemos a video-only method sees."""
    from ifo_kit.demos import DemoSet, VideoDemos, load_demos

    if isinstance(demos, (str, os.PathLike)):
        demos = load_demos(demos, env_id=env_id)
    if oracle and not isinstance(demos, DemoSet):
        raise TypeError(f"method {method!r} is an oracle that reads the expert's states"
                        f"{' and actions' if method == 'gail' else ''}: pass a DemoSet or a "
                        f"demo file path, not {type(demos).__name__}")
    if not oracle and isinstance(demos, DemoSet):
        demos = demos.video_only()
    if not isinstance(demos, DemoSet if oracle else VideoDemos):
        raise TypeError(f"demos must be a DemoSet, VideoDemos or a demo file path, "
                        f"got {type(demos).__name__}")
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
                   threads: int = 1, **config_overrides) -> dict:
    """Imitate ``demos`` on ``env_id`` with ``method``; returns the result record.

    Args:
        demos: a DemoSet, VideoDemos, or a demo file path (the oracles need a DemoSet or
            a path).
        method: one of ``ifo_kit.methods.METHODS``: "proprio" (the paper: MLP policy over
            proprioception, CNN video D), "gaifo", "bco", "tcn" (the paper's baselines),
            "gail", "gaifo-state" (oracles over privileged states), "proprio-sac",
            "gaifo-state-sac" (SAC routes).
        steps: env steps; ``None`` = the domain table's imitation budget for ``profile``.
        seed: one seed for everything.
        out_dir: run folder (an existing checkpoint is resumed); ``None`` = a temporary one.
        config: a full :class:`ImitationConfig`; ``config_overrides`` replace its fields.
        finish_early: evaluate the checkpoint in ``out_dir`` as the final policy.
        threads: torch CPU threads for the run (a seed repeats only at the same count).

    Returns:
        the ``result.json`` record (also written to ``out_dir``).
    """
    import importlib
    import tempfile

    from ifo_kit.methods import METHODS, ORACLE_METHODS, module_name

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
    if config.control == "task-reward" and config.method not in TASK_REWARD_METHODS:
        raise ValueError(f"the task-reward control (the learner's ceiling) runs the policy "
                         f"and learner of {TASK_REWARD_METHODS}, not of {config.method!r}")
    if config.method in ORACLE_METHODS and config.control == "random-video":
        raise ValueError(f"the random-video control compares video; {config.method!r} "
                         "reads states: use control='constant-reward' or None")
    video = _run_demos(demos, env_id, config.method, config.method in ORACLE_METHODS)
    if video.frames_per_step != config.render_substeps:
        raise ValueError(f"the demos have {video.frames_per_step} frame(s) per control step, "
                         f"the run renders {config.render_substeps}: record the demos with "
                         f"render_substeps={config.render_substeps}")
    if config.stack_stride != 1 and config.method not in STACK_STRIDE_METHODS:
        raise ValueError(f"stack_stride is an option of {', '.join(STACK_STRIDE_METHODS)} "
                         f"(its D alone reads the rollout's stacks); {config.method!r} "
                         f"supports stack_stride=1 only")
    if config.stack_stride != 1 and config.render_substeps != 1:
        raise ValueError("choose stack_stride or render_substeps, not both")
    if config.stack_stride != 1 and config.control in CONTROLS_WITHOUT_D:
        raise ValueError(f"the {config.control} control trains no D, and stack_stride "
                         "changes only D's stacks: leave it at 1")
    if config.render_substeps != 1 and config.method == "bco":
        raise ValueError("bco infers actions from consecutive control-step frames; it "
                         "supports render_substeps=1 only")
    if out_dir is None:
        out_dir = tempfile.mkdtemp(prefix="ifo-run-")
    if finish_early and config.method == "bco":
        raise ValueError("bco clones its policy once a round, so there is no policy of an "
                         "iteration to finish from: rerun the command to resume the run")
    module = importlib.import_module(module_name(config.method))
    extra = {"finish_early": True} if finish_early else {}
    with hold_run_folder(out_dir), torch_threads(threads):
        return module.run(config, video, Path(out_dir), profile=profile,
                          progress_bar=progress_bar, random_video=_random_policy_video,
                          **extra)
