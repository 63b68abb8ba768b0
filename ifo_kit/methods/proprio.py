"""The paper's method: PPO on an MLP over proprioception, rewarded by a video CNN.

Torabi, Warnell, Stone (IJCAI 2019), Algorithm 1, and where each line happens::

    1  initialise policy pi_theta                     runner.make_learner (SB3 PPO)
    2  initialise discriminator D_phi                 runner.make_reward_model
    3  obtain visual demonstrations tau_e = {o}       runner.reference_video
    4  for i = 0 .. N:                                PPO.learn, one PPO iteration each
    5      execute pi_theta, record video tau_i       RewardRelabelCallback._on_step
    6      update D_phi:  min -( E_tau_i[log D(x)]    RewardRelabelCallback._on_rollout_end
                             + E_tau_e[log(1 - D(x))] )   -> reward_model.update(batch)
    7      PPO update of pi_theta with reward         reward_model.reward(batch), relabel,
           r_t = -log D(x_t), entropy bonus               then SB3's PPO.train

where x_t = (o_{t-2}, o_{t-1}, o_t, o_{t+1}) is transition t's stack of 64x64 frames.
The policy never sees a pixel; D never sees a state. GAIfO (a CNN policy), TCN (another
reward model) and the oracles (D over proprioceptive transitions) run the same loop with
other arguments. Survival bias: r_t = -log D > 0, so where episodes end early a longer
episode earns more whatever the behaviour; the controls measure how much that explains.
"""

from __future__ import annotations

from pathlib import Path

from ifo_kit.logs import PROGRESS_CSV
from ifo_kit.methods.callback import (CheckpointCallback, LearningCurveCallback,
                                      ResumeCallback, RewardRelabelCallback)
from ifo_kit.methods.runner import (CHECKPOINT, RunState, WallClock, curve_policy_saver,
                                    finish, make_learner, make_reward_model, open_run,
                                    reference_video, seed_globals, train)
from ifo_kit.rewards import info_keys_of
from ifo_kit.runs import ImitationConfig, run_identity


def run_adversarial(config: ImitationConfig, video, out_dir: Path, profile: str = "quick",
                    progress_bar: bool = True, random_video=None, observation: str = "state",
                    reward_model=None, finish_early: bool = False) -> dict:
    """Algorithm 1; checkpoints every iteration and resumes from ``out_dir``'s checkpoint.

    Args:
        video: VideoDemos of the expert (the only expert data used), or for the oracle
            baselines a DemoSet whose privileged states and actions their reward reads.
        out_dir: run folder (``ifo_kit.train`` lists what it holds).
        random_video: (env_id, n_episodes, seed, render_substeps) -> VideoDemos of a
            random policy, for ``config.control == "random-video"``.
        observation: what the policy reads: "state" (MLP) or "pixels" (CNN).
        reward_model: ``None`` = the video discriminator; else a factory
            ``(reference demos, config) -> rewards.RewardModel``.
        finish_early: evaluate the checkpoint's policy as the final one, no training.

    Returns:
        the ``result.json`` record.
    """
    clock, out_dir = WallClock(), Path(out_dir)
    checkpoint = open_run(config, video, out_dir, finish_early)
    seed_globals(config.seed)
    # lines 3, 2, 1 in this order: D's initial weights are drawn before PPO reseeds torch
    tau_e = reference_video(config, video, random_video)                        # line 3
    reward = make_reward_model(config, tau_e, reward_model)                     # line 2
    learner = make_learner(config, observation, info_keys_of(reward),           # line 1
                           env_seed=config.seed)
    relabel = RewardRelabelCallback(reward, config.scale_rewards)             # lines 5-7
    run = RunState(run_identity(config, video), config, learner, reward, relabel, clock=clock)
    if checkpoint is not None:
        run.restore(checkpoint)
        print(f"resuming from {out_dir / CHECKPOINT} at iteration {checkpoint['iteration']} "
              f"({checkpoint['num_timesteps']} env steps)")
    curve_points = LearningCurveCallback(
        relabel, learner.snapshot, config.env_id, config.curve_episodes,
        every=curve_every(config, learner), steps=config.steps, curve=run.curve,
        elapsed=run.clock, stop_at_normalized_return=config.stop_at_normalized_return,
        keep_policy=curve_policy_saver(config, learner, out_dir, reward))
    checkpoints = CheckpointCallback(relabel, out_dir / CHECKPOINT, run.checkpoint, run.log,
                                     out_dir / "logs" / PROGRESS_CSV)
    # line 4: SB3's PPO.learn; the callbacks' order matters (the curve reads an
    # iteration's returns before ``relabel`` resets them; a resumed session's first
    # rollout sets the RNGs before anything draws from them)
    timings = {"curve_eval": 0.0, "learn": 0.0} if finish_early else train(
        run, [ResumeCallback(run.pending_resume), curve_points, checkpoints, relabel],
        out_dir, progress_bar, resumed=checkpoint is not None)
    return finish(run, video, out_dir, profile, timings, finish_early)


def curve_every(config: ImitationConfig, learner) -> int:
    """Iterations between learning-curve points: about ``config.curve_points`` per run."""
    n_iterations = max(1, config.steps // learner.model.n_steps)
    return max(1, n_iterations // max(config.curve_points, 1))


def run(config: ImitationConfig, video, out_dir: Path, **kwargs) -> dict:
    """The paper's method: :func:`run_adversarial` with an MLP policy over the state."""
    return run_adversarial(config, video, out_dir, observation="state", **kwargs)
