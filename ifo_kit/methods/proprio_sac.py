"""proprio-sac: the paper's policy and discriminator, trained off-policy with SAC.

The paper's method (``proprio``) pays an MLP policy over proprioception with a video
discriminator's reward and trains it with PPO, which uses each transition for one
update and discards it. Soft Actor-Critic (Haarnoja et al. 2018, Stable-Baselines3's
``SAC``) keeps every transition in a replay buffer and learns from it many times: the
field's way to imitate locomotion in fewer env steps (Discriminator-Actor-Critic, DAC,
Kostrikov et al. 2019). The policy still never sees a pixel; D never sees a state.

Three details make a video reward work off-policy:

1. **Frames, not stacks, in the replay**: each transition keeps its newest 64x64 frame,
   and its stack is rebuilt from the frames before it in the same episode (4 KB a
   transition instead of 16 KB; :mod:`ifo_kit.methods.frame_replay`).
2. **Rewards from the current D, at sample time**: every minibatch is paid by today's D,
   r_t = -log D(x_t) (``disc.reward_form``), not by the D that saw it collected
   (:class:`~ifo_kit.methods.frame_replay.FrameReplayBuffer`).
3. **Absorbing states for terminal transitions (DAC)**: a fall leads to an absorbing
   state whose reward is D's, so what ending is worth is D's judgement, not a fixed zero
   (:mod:`ifo_kit.methods.absorbing`, with its pitfalls)::

       y_t = r_t + gamma V_abs                                  (terminal; not a time limit)
       V_abs <- (1 - tau) V_abs + tau (r_abs + gamma V_abs)     (per SAC gradient step)

This module puts them together: the options, D's update schedule, checkpoints and the
run.

Pseudocode::

    D_phi <- random; replay <- {}; tau_e <- expert stacks; p_e <- demos ended early / stacks
    for env step n = 1 .. N:
        a ~ pi(s) (uniform for the first learning_starts steps); step; replay.add(frame)
        if n % disc_every == 0 and n >= learning_starts:
            update D on the last disc_every transitions' stacks
            r_abs <- D's reward at logit log(p_i / p_e), clipped to D's real pay
        if n >= learning_starts and n % train_freq == 0:
            draw a minibatch; rebuild its stacks; r <- -log D(x) (+ absorbing value)
            SAC update of the critics, the actor and the entropy temperature

Options: :class:`SACOptions` (``config.method_options``); D's architecture is
``config.disc``, its schedule ``disc_every`` and ``disc_epochs`` of the options.
``gaifo-state-sac`` (:mod:`ifo_kit.methods.gaifo_state_sac`) is this run with D over the
expert's proprioceptive transitions (s_t, s_{t+1}) instead of its video: the oracle
that tells what the video costs under SAC. The
run checkpoints every ``checkpoint_every`` env steps, replay buffer included, and resumes
from the last checkpoint. ``control="constant-reward"`` pays a constant instead of D;
``control="task-reward"`` pays the env's own reward (the same SAC's ceiling on the
budget, not imitation). Neither control trains a D or renders a frame (the replay keeps
states only); ``control="random-video"`` is not supported.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from ifo_kit.methods.absorbing import (ABSORBING_EXPERT_SAMPLE, AbsorbingReward, entropy_cost,
                                       expert_termination_rate)
from ifo_kit.methods.frame_replay import (FrameReplayBuffer, StateReplayBuffer,
                                          TaskRewardReplayBuffer)
from ifo_kit.methods.options import MethodOptions

CHECKPOINT = "checkpoint.pt"


@dataclass
class SACOptions(MethodOptions):
    """Settings of ``proprio-sac`` (``ImitationConfig.method_options``)."""

    BOOKKEEPING = ("checkpoint_every", "reward_cache")

    #: transitions the replay buffer keeps (frames are allocated lazily)
    buffer_size: int = 1_000_000
    #: env steps of a uniform random policy before the first update (of D and of SAC)
    learning_starts: int = 5_000
    #: transitions per SAC minibatch
    batch_size: int = 256
    #: Adam step size of the actor, the critics and the temperature
    learning_rate: float = 3e-4
    #: discount factor
    gamma: float = 0.99
    #: Polyak rate of the target critics
    tau: float = 0.005
    #: env steps between SAC updates
    train_freq: int = 1
    #: SAC gradient steps per update
    gradient_steps: int = 1
    #: hidden widths of the actor's and the critics' MLPs
    net_arch: tuple = (256, 256)
    #: env steps between D updates; each trains on the latest disc_every transitions
    disc_every: int = 1_000
    #: passes over each window's imitator stacks per D update; replaces
    #: ``disc.epochs_per_iteration`` (PPO's 0.25): SAC changes the policy every env step,
    #: so D trains 4x as much to keep up with it (DAC updates D as often as the policy)
    disc_epochs: float = 1.0
    #: DAC's absorbing state for terminal transitions (False: SAC's plain target y = r)
    absorbing: bool = True
    #: charge the absorbing state SAC's entropy cost alpha E[log pi] per step, as every
    #: other state's soft value is (False: V_abs = r_abs / (1 - gamma); measured on
    #: Hopper, the term did not help, README)
    absorbing_entropy: bool = False
    #: env steps between checkpoints (the replay buffer included: about 4 KB a step)
    checkpoint_every: int = 25_000
    #: pay each replay slot once per D (``FrameReplayBuffer.reward_version``) instead of
    #: at every draw: the same rewards, fewer forward passes of D
    reward_cache: bool = True

    def __post_init__(self):
        self.net_arch = tuple(int(width) for width in self.net_arch)
        self._require(min(self.buffer_size, self.batch_size, self.train_freq,
                          self.gradient_steps, self.disc_every, self.checkpoint_every) >= 1,
                      "buffer_size, batch_size, train_freq, gradient_steps, disc_every and "
                      "checkpoint_every must be >= 1")
        self._require(self.learning_starts >= 0, "learning_starts must be >= 0")
        self._require(self.disc_epochs > 0, f"disc_epochs must be > 0, got {self.disc_epochs}")
        self._require(0.0 < self.gamma < 1.0, f"gamma must be in (0, 1), got {self.gamma}")


class DiscriminatorSchedule(BaseCallback):
    """Every ``every`` env steps from ``learning_starts`` on: D's update on the stacks of
    the latest ``every`` transitions, and the logs.

    Attributes:
        updates: D updates so far (a run's "iterations").
        last_stats: D's latest update statistics.
        seconds: time spent updating D in this session.
    """

    def __init__(self, reward_model, every: int, learning_starts: int, absorbing: bool,
                 absorbing_entropy: bool = False):
        super().__init__()
        self.reward_model, self.every = reward_model, every
        self.learning_starts, self.absorbing = learning_starts, absorbing
        self.absorbing_entropy = absorbing_entropy
        self.updates, self.last_stats, self.seconds = 0, {}, 0.0

    def _on_step(self) -> bool:
        steps = self.model.num_timesteps
        if steps % self.every or steps < max(self.learning_starts, 1):
            return True
        start = time.perf_counter()
        buffer = self.model.replay_buffer
        indices = buffer.latest(self.every)
        batch = buffer.batch(indices)       # D's inputs: frame stacks, or (s_t, s_{t+1})
        n_terminal = int(buffer.terminal(indices).sum())
        self.last_stats = self.reward_model.update(batch)
        buffer.reward_changed()
        rewards = buffer.reward_fn(batch)   # the updated D's pay, for the logs
        self.updates += 1
        self.seconds += time.perf_counter() - start
        for key, value in self.last_stats.items():
            self.logger.record(f"disc/{key}", value)
        self.logger.record("imitation/iteration", self.updates)
        self.logger.record("imitation/learned_reward_mean", float(np.mean(rewards)))
        self.logger.record("imitation/learned_reward_std", float(np.std(rewards)))
        self.logger.record("imitation/terminal_transitions", n_terminal)
        if self.absorbing and self.absorbing_entropy:
            buffer.entropy_cost = entropy_cost(self.model, buffer.observations[indices, 0])
            self.logger.record("imitation/entropy_cost", buffer.entropy_cost)
        if self.absorbing:  # what ending an episode is worth, to the current D
            self.last_stats = {**self.last_stats, "absorbing_reward": buffer.absorbing_reward(),
                               "absorbing_value": buffer.absorbing_value}
            self.logger.record("imitation/absorbing_reward", self.last_stats["absorbing_reward"])
            self.logger.record("imitation/absorbing_value", buffer.absorbing_value)
        return True


class Progress(BaseCallback):
    """Learning-curve points every ``curve_every`` env steps and checkpoints every
    ``checkpoint_every``, both short of the end of the budget.

    SB3 calls ``_on_step`` after an env step and before that step's SAC update, so the
    end's point and checkpoint are left to :func:`run`, after the last update: the last
    kept curve policy is then the final policy, not the one an update before it, and a
    budget grown later resumes from it.

    Args:
        point: (env steps) -> one learning-curve point (appended to ``curve``).
        save: () -> None, writes the checkpoint.
    """

    def __init__(self, point, save, curve_every: int, checkpoint_every: int, steps: int):
        super().__init__()
        self.point, self.save = point, save
        self.curve_every, self.checkpoint_every, self.steps = curve_every, checkpoint_every, steps
        self.seconds = 0.0

    def _on_step(self) -> bool:
        steps = self.model.num_timesteps
        if steps % self.curve_every == 0 and steps != self.steps:
            start = time.perf_counter()
            self.point(steps)
            self.seconds += time.perf_counter() - start
        if steps % self.checkpoint_every == 0 and steps != self.steps:
            self.save()
        return True


def make_sac(config, options: SACOptions, venv, buffer_kwargs: dict,
             buffer_class=FrameReplayBuffer):
    """SB3 SAC over the proprioceptive state, with ``buffer_class`` as its replay
    (:class:`FrameReplayBuffer`: D reads video)."""
    from stable_baselines3 import SAC

    return SAC("MlpPolicy", venv, learning_rate=options.learning_rate,
               buffer_size=options.buffer_size, learning_starts=options.learning_starts,
               batch_size=options.batch_size, tau=options.tau, gamma=options.gamma,
               train_freq=options.train_freq, gradient_steps=options.gradient_steps,
               replay_buffer_class=buffer_class, replay_buffer_kwargs=buffer_kwargs,
               policy_kwargs={"net_arch": list(options.net_arch)}, seed=config.seed,
               device="cpu", verbose=0)


def sac_state(model) -> dict:
    """The SAC learner's weights, optimisers and temperature, as plain data."""
    state = {"policy": model.policy.state_dict(),
             "actor_optimizer": model.actor.optimizer.state_dict(),
             "critic_optimizer": model.critic.optimizer.state_dict(),
             "n_updates": int(model._n_updates), "num_timesteps": int(model.num_timesteps)}
    if model.ent_coef_optimizer is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
        state["ent_coef_optimizer"] = model.ent_coef_optimizer.state_dict()
    return state


def load_sac_state(model, state: dict) -> None:
    model.policy.load_state_dict(state["policy"])
    model.actor.optimizer.load_state_dict(state["actor_optimizer"])
    model.critic.optimizer.load_state_dict(state["critic_optimizer"])
    model._n_updates, model.num_timesteps = int(state["n_updates"]), int(state["num_timesteps"])
    if "log_ent_coef" in state:
        with torch.no_grad():
            model.log_ent_coef.copy_(torch.as_tensor(state["log_ent_coef"]))
        model.ent_coef_optimizer.load_state_dict(state["ent_coef_optimizer"])


def run(config, video, out_dir: Path, profile: str = "quick", progress_bar: bool = True,
        finish_early: bool = False, oracle: str | None = None, **kwargs) -> dict:
    """Train ``proprio-sac`` (or, with ``oracle``, ``gaifo-state-sac``); checkpoints every
    ``checkpoint_every`` steps and resumes.

    Args:
        config: the run's ImitationConfig (``method_options`` -> :class:`SACOptions`;
            ``ppo_overrides`` and ``scale_rewards`` do not apply).
        video: VideoDemos of the expert (the only expert data used); with ``oracle``, a
            DemoSet, whose states D reads.
        oracle: ``None`` (D over video, the paper's) or ``"gaifo-state"``: D over the
            expert's (s_t, s_{t+1}) (``rewards.TransitionReward``), the env renders
            nothing and the replay keeps no frames (:class:`StateReplayBuffer`).
        out_dir: run folder: ``checkpoint.pt``, ``logs/progress.csv``, ``policy/``,
            ``reward_model.pt``, ``result.json``, ``curve_policies/step_N/`` (the policy
            of each learning-curve point, N its env steps).
        finish_early: evaluate the checkpoint's policy instead of training on.

    Returns:
        the ``result.json`` record (the schema of every method; ``iterations`` counts D
        updates).
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ifo_kit.discriminator import DiscriminatorConfig, DiscriminatorTrainer
    from ifo_kit.envs import make_env
    from ifo_kit.evaluation import FINAL_EVAL_SEED, evaluate
    from ifo_kit.experts import Expert
    from ifo_kit.logs import PROGRESS_CSV, IterationLog, iteration_logger
    from ifo_kit.methods.runner import (CURVE_POLICIES, final_reward_state,
                                        save_curve_discriminator)
    from ifo_kit.rewards import (ConstantReward, DiscriminatorReward, HideTrueReward,
                                 TaskReward, TransitionReward, constant_reward_sign,
                                 expert_batch)
    from ifo_kit.runs import (CONTROLS_WITHOUT_D, atomic_write_json, check_same_run,
                              config_dict, demo_camera, demo_expert, load_checkpoint,
                              result_record, rng_state, run_identity, safe_score,
                              save_checkpoint, set_rng_state)

    if config.control == "random-video":
        raise ValueError("proprio-sac supports control=None, 'constant-reward' or "
                         "'task-reward'")
    if oracle not in (None, "gaifo-state"):
        raise ValueError(f"oracle must be None or 'gaifo-state', got {oracle!r}")
    if oracle and config.control is not None:
        raise ValueError(f"{config.method} has no control of its own: a constant reward "
                         "pays the same whatever D reads (run proprio-sac's)")
    if config.render_substeps != 1:
        raise ValueError("proprio-sac rebuilds stacks from one frame per control step: "
                         "render_substeps=1 only")
    options = SACOptions.from_dict(config.method_options)
    if config.disc.epochs_per_iteration != DiscriminatorConfig.epochs_per_iteration:
        raise ValueError("proprio-sac sets D's passes per update with its own option "
                         "disc_epochs (method_options), not disc.epochs_per_iteration")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    identity = run_identity(config, video)
    checkpoint = None
    if (out_dir / CHECKPOINT).exists():
        checkpoint = load_checkpoint(out_dir / CHECKPOINT)
        check_same_run(checkpoint["identity"], identity, out_dir / CHECKPOINT)
    elif finish_early:
        raise ValueError(f"finish_early needs a checkpoint, and {out_dir} has none")
    start_wall = time.time() - (checkpoint["wall_seconds"] if checkpoint else 0.0)
    torch.manual_seed(config.seed)
    np.random.seed(config.seed)

    disc = dataclasses.replace(config.disc, epochs_per_iteration=options.disc_epochs)
    if config.control == "constant-reward":
        reward_model = ConstantReward(constant_reward_sign(config.env_id))
    elif config.control == "task-reward":
        reward_model = TaskReward()     # the env's reward, kept aside by HideTrueReward
    elif oracle:
        reward_model = TransitionReward(video, dataclasses.replace(config, disc=disc), oracle)
        expert = expert_batch(video, oracle)
    else:
        expert = {"frame_stack": video.stacks()}
        reward_model = DiscriminatorReward(DiscriminatorTrainer(expert["frame_stack"], disc,
                                                                seed=config.seed))
    env_kwargs = {}
    if config.fixed_horizon:
        from ifo_kit.domains import get_spec
        env_kwargs = get_spec(config.env_id).fixed_horizon_kwargs
    buffer_class = (TaskRewardReplayBuffer if config.control == "task-reward" else
                    StateReplayBuffer if oracle or config.control == "constant-reward"
                    else FrameReplayBuffer)
    # only the frame replay (a D over video) needs the env to render
    renders = buffer_class is FrameReplayBuffer
    venv = HideTrueReward(DummyVecEnv([lambda: Monitor(make_env(
        config.env_id, capture=renders, observation="state", **env_kwargs))]))
    env_seed = config.seed + (1000 * (checkpoint["num_timesteps"] // options.checkpoint_every)
                              if checkpoint else 0)
    model = make_sac(config, options, venv,
                     {"gamma": options.gamma, "absorbing": options.absorbing,
                      "tau": options.tau}, buffer_class=buffer_class)
    venv.seed(env_seed)
    buffer = model.replay_buffer
    buffer.reward_fn = reward_model.reward   # reads the buffer's batch of D's inputs
    if config.control in CONTROLS_WITHOUT_D:
        # the pay stops when the episode ends: V_abs stays 0, SAC's plain target y = r
        buffer.absorbing_reward_fn = lambda: 0.0
    else:
        n_expert = len(next(iter(expert.values())))
        sample = np.sort(np.random.default_rng(config.seed).choice(
            n_expert, size=min(n_expert, ABSORBING_EXPERT_SAMPLE), replace=False))
        buffer.absorbing_reward_fn = AbsorbingReward(
            buffer, {key: value[sample] for key, value in expert.items()},
            expert_termination_rate(video), config.disc.reward_form, options.disc_every)
    if options.reward_cache:  # D changes only in its updates (and when loaded)
        buffer.reward_version = lambda: getattr(reward_model, "version", 0)
    schedule = DiscriminatorSchedule(reward_model, options.disc_every,
                                     options.learning_starts, options.absorbing,
                                     options.absorbing_entropy)
    curve, log = [], IterationLog()
    if checkpoint is not None:
        load_sac_state(model, checkpoint["sac"])
        buffer.load_state_dict(checkpoint["replay"])
        reward_model.load_state_dict(checkpoint["reward_model"])
        buffer.reward_changed()
        schedule.updates = int(checkpoint["iteration"])
        curve.extend(checkpoint["curve"])
        log.rows.extend(checkpoint["log_rows"])
        set_rng_state(checkpoint["rng"])
        print(f"resuming from {out_dir / CHECKPOINT} at {checkpoint['num_timesteps']} env steps")

    def snapshot(steps: int):
        # SAC sees raw observations (no VecNormalize), so there are no statistics to
        # freeze; clip_obs and epsilon are then unused
        return Expert.from_algorithm(
            model, obs_rms=None, clip_obs=10.0, epsilon=1e-8, observation="state",
            meta={"env_id": config.env_id, "method": config.method, "seed": config.seed,
                  "steps": int(steps)})

    def point(steps: int) -> None:
        policy = snapshot(steps)
        result = evaluate(policy, config.env_id, config.curve_episodes, seed=500_000 + steps)
        episodes = [info["r"] for info in model.ep_info_buffer] if model.ep_info_buffer else []
        curve.append({"iteration": schedule.updates, "env_steps": int(steps),
                      "true_return": result.mean,
                      "normalized_return": safe_score(config.env_id, result.mean),
                      "train_true_return": float(np.mean(episodes)) if episodes else None,
                      "learned_return": None,
                      "loop_seconds": round(time.time() - start_wall, 2),
                      **{f"disc_{key}": value for key, value in schedule.last_stats.items()}})
        model.logger.record("eval/true_return", result.mean)
        # kept, so that the point can be evaluated again over many episodes
        # (ifo_kit.research.curve_policies): a 3-episode point cannot tell a worse policy from an
        # unlucky evaluation
        policy.save(out_dir / CURVE_POLICIES / f"step_{steps:08d}")
        save_curve_discriminator(reward_model, out_dir, steps)   # what D paid then

    def save() -> None:
        save_checkpoint(out_dir / CHECKPOINT, {
            "identity": identity, "config": config_dict(config),
            "iteration": schedule.updates, "num_timesteps": int(model.num_timesteps),
            "sac": sac_state(model), "replay": buffer.state_dict(),
            "reward_model": reward_model.state_dict(), "curve": curve,
            "log_rows": log.rows, "rng": rng_state(), "wall_seconds": time.time() - start_wall})
        log.save_csv(out_dir / "logs" / PROGRESS_CSV)

    curve_every = max(1, config.steps // max(config.curve_points, 1))
    progress = Progress(point, save, curve_every, options.checkpoint_every, config.steps)
    remaining = config.steps - model.num_timesteps
    learn_start = time.perf_counter()
    if remaining > 0 and not finish_early:
        from stable_baselines3.common.callbacks import CallbackList

        model.set_logger(iteration_logger(out_dir / "logs", log))
        model.learn(remaining, callback=CallbackList([schedule, progress]),
                    progress_bar=progress_bar, reset_num_timesteps=checkpoint is None,
                    log_interval=1)
        model.logger.close()
    learn_seconds = time.perf_counter() - learn_start
    if not curve or curve[-1]["env_steps"] != model.num_timesteps:
        start = time.perf_counter()
        point(model.num_timesteps)      # the final policy's point, after its last update
        progress.seconds += time.perf_counter() - start
        save()

    final = snapshot(model.num_timesteps)
    final.save(out_dir / "policy")
    save_checkpoint(out_dir / "reward_model.pt", final_reward_state(reward_model))
    evaluation = evaluate(final, config.env_id, config.eval_episodes, seed=FINAL_EVAL_SEED)
    record = result_record(
        config, video.n_episodes, profile, evaluation, model.num_timesteps,
        schedule.updates, time.time() - start_wall, curve,
        timings={"learn": learn_seconds, "curve_eval": progress.seconds,
                 "disc_update": schedule.seconds},
        expert=demo_expert(video), expert_camera=demo_camera(video),
        **({"finished_early": True} if finish_early else {}))
    atomic_write_json(out_dir / "result.json", record)
    venv.close()
    return record
