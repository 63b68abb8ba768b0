"""``train_imitator``: one entry point for every imitation method, one result schema.

A run folder holds::

    result.json        the record (schema below), written at the end
    checkpoint.pt      the latest iteration: policy, optimiser, D, normalisation, RNGs,
                       learning curve, log rows, and what defines the run
                       (``runs.run_identity``); read with ``weights_only=True``
    logs/progress.csv  SB3 + discriminator + learned/true reward, one row per iteration
                       (``imitation/iteration``), rewritten from the checkpoint's rows
    logs/events.*      the same for TensorBoard
    policy/            the final imitator (``ifo_kit.load_expert`` reads it)
    curve_policies/    step_N/: the policy at each learning-curve point, N its env steps
                       (state policies only; ``ifo_kit.research.curve_policies``
                       evaluates them again)
    curve_discriminators/  step_N.pt: D's weights at the same points (with the kept
                       policies; ``ifo_kit.research.reward_probe.probe_over_training``
                       reads them)
    reward_model.pt    the final reward model's state (e.g. D's weights; D's replay is
                       left out, checkpoint.pt keeps it)

A folder with a checkpoint is resumed, but only by the same run: the same config (only
``steps`` may grow, and ``eval_episodes`` may differ), the same number of demos and the
same demo video; anything else is refused with the differing keys. A resumed session
seeds its envs with ``seed + 1000 * iteration`` so it does not replay the first
session's episodes.

``result.json`` keys: env_id, method, n_demos, seed, profile, control, fixed_horizon,
normalized_score, normalized_score_stderr, return_mean, return_stderr, eval_episodes,
eval_terminated_fraction (the share of the final evaluation's episodes the env ended
before the time limit), env_steps, iterations, wall_seconds, learning_curve (list of
{iteration, env_steps, true_return, normalized_return, learned_return, loop_seconds,
disc_*}), config,
timings (seconds: learn, curve_eval, disc_update, disc_reward), expert (the fingerprint
of the expert that made the demos, ``Expert.fingerprint``).
"""

from __future__ import annotations

import os
from pathlib import Path

from ifo_kit.domains import get_spec

# Configs, records and RNG helpers live in ``ifo_kit.runs`` (which the methods import);
# they are re-exported here so that ``from ifo_kit.train import ...`` keeps working.
from ifo_kit.runs import (CONTROLS, CONTROLS_WITHOUT_D, STACK_STRIDE_METHODS,  # noqa: F401
                          TASK_REWARD_METHODS, ImitationConfig, atomic_write_json,
                          config_dict, hold_run_folder, result_record, rng_state, safe_score,
                          set_rng_state, torch_threads)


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
                   threads: int = 1, **config_overrides) -> dict:
    """Imitate ``demos`` on ``env_id`` with ``method``; returns the result record.

    Args:
        env_id: the domain.
        demos: a DemoSet (video-only methods use only its video), VideoDemos, or a demo
            file path. The oracle methods need a DemoSet or a path.
        method: "proprio": MLP policy over proprioception + CNN video discriminator (the
            paper); "gaifo": the same discriminator, CNN policy over the frame stack;
            "bco", "tcn": the paper's other baselines; "gail", "gaifo-state": oracle
            references that read the expert's proprioceptive data (privileged);
            "proprio-sac": the paper's policy and D trained with SAC, and
            "gaifo-state-sac" its oracle (D over the expert's states).
        steps: env steps; ``None`` = the domain table's imitation budget for ``profile``.
        seed: one seed for everything.
        out_dir: run folder; an existing checkpoint there is resumed. ``None`` = a
            temporary folder.
        profile: budgets for ``steps`` and the evaluation episode count.
        config: a full :class:`ImitationConfig`; ``config_overrides`` replace its fields.
        finish_early: evaluate the checkpoint in ``out_dir`` as the final policy instead of
            training on (for a run that cannot get the rest of its budget).
        threads: torch CPU threads for the run; the caller's count is restored after. A
            seed repeats only at the same count, and 1 is the CLI's default, with which
            the shipped results tables were made.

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
    if config.method in ORACLE_METHODS:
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
        raise ValueError("bco has no per-iteration checkpoint to finish from")
    module = importlib.import_module(module_name(config.method))
    extra = {"finish_early": True} if finish_early else {}
    with hold_run_folder(out_dir), torch_threads(threads):   # one process a run folder
        return module.run(config, video, Path(out_dir), profile=profile,
                          progress_bar=progress_bar, random_video=_random_policy_video,
                          **extra)
