"""The adversarial imitation loop shared by the paper's method, GAIfO, TCN and the oracles.

``run_adversarial`` builds the env pipeline, PPO, the discriminator and
:class:`AdversarialRewardCallback`; checkpoints every iteration; resumes; evaluates; and
writes ``result.json``. The methods differ only in what the *policy* reads
(proprioception through an MLP, or the frame stack through a CNN) and in the reward model
(the video discriminator, TCN's embedding distance, or the oracles' state discriminator).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from ifo_kit.discriminator import DiscriminatorTrainer
from ifo_kit.domains import get_spec
from ifo_kit.methods.callback import VIDEO_KEYS
from ifo_kit.imitation import (ImitationConfig, _atomic_json, _atomic_torch_save,
                               _config_dict_of, _rng_state, _set_rng_state, result_record,
                               safe_score)

CHECKPOINT = "checkpoint.pt"


def imitation_ppo_kwargs(config: ImitationConfig) -> dict:
    from ifo_kit.experts import ppo_kwargs

    spec = get_spec(config.env_id)
    return ppo_kwargs({**spec.ppo, **spec.imitation_ppo, **config.ppo_overrides})


class DiscriminatorReward:
    """The paper's reward model: retrain D on every rollout, reward -log D.

    Every reward model has this shape: ``info_keys`` (what the callback collects from
    ``info`` each step), ``update(batch) -> stats``, ``reward(batch) -> (N,) float32``,
    ``state_dict()`` and ``load_state_dict()``; ``batch`` maps each key to an (N, ...)
    array of the latest rollout.
    """

    info_keys = VIDEO_KEYS

    def __init__(self, trainer: DiscriminatorTrainer):
        self.trainer = trainer

    def update(self, batch) -> dict:
        return self.trainer.update(batch["frame_stack"])

    def reward(self, batch):
        return self.trainer.model.reward(batch["frame_stack"])

    def state_dict(self) -> dict:
        return self.trainer.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.trainer.load_state_dict(state)


class ConstantReward:
    """Survival-bias control: reward 1 for every transition, nothing learned."""

    info_keys = VIDEO_KEYS  # the same env as the method's, renders included

    def update(self, batch) -> dict:
        return {}

    def reward(self, batch):
        return np.ones(len(batch["frame_index"]), np.float32)

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


def build_venv(config: ImitationConfig, seed: int, observation: str = "state",
               info_keys: tuple[str, ...] = VIDEO_KEYS):
    """DummyVecEnv(Monitor(FrameCapture(env))) -> HideTrueReward -> VecNormalize.

    ``observation="state"``: the policy reads proprioception, normalised as for the
    experts. ``"pixels"``: it reads the (4, 64, 64) uint8 frame stack, left as it is
    (SB3's CNN policies scale images to [0, 1] themselves). Rewards are never normalised
    here; the callback scales the learned reward. ``info_keys``: what the reward model
    reads; the env renders only if it reads frames, and records the proprioceptive
    transition only if it reads ``state`` / ``action`` / ``next_state``.
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from ifo_kit.envs import make_env
    from ifo_kit.rewards import HideTrueReward

    spec = get_spec(config.env_id)
    env_kwargs = spec.fixed_horizon_kwargs if config.fixed_horizon else {}
    capture = "frame_stack" in info_keys or observation == "pixels"
    transitions = bool({"state", "action", "next_state"} & set(info_keys))
    venv = DummyVecEnv([lambda: Monitor(make_env(
        config.env_id, capture=capture, observation=observation, transitions=transitions,
        render_substeps=config.render_substeps, **env_kwargs))])
    venv.seed(seed)
    return VecNormalize(HideTrueReward(venv), norm_obs=observation == "state",
                        norm_reward=False, gamma=imitation_ppo_kwargs(config)["gamma"])


def run_adversarial(config: ImitationConfig, video, out_dir: Path, profile: str = "quick",
                    progress_bar: bool = True, random_video=None,
                    observation: str = "state", reward_model=None,
                    finish_early: bool = False) -> dict:
    """Train, checkpointing every iteration; resume if ``out_dir`` has a checkpoint.

    Args:
        config: the run's settings.
        video: VideoDemos of the expert (the only expert data used), or for the oracle
            baselines a DemoSet whose privileged states and actions their reward reads.
        out_dir: run folder.
        random_video: (env_id, n_episodes, seed, render_substeps) -> VideoDemos of a
            random policy, for ``config.control == "random-video"``.
        observation: what the policy reads: "state" (MLP) or "pixels" (CNN).
        reward_model: ``None`` = the video discriminator; else a factory
            (reference demos, config) -> a reward model (see :class:`DiscriminatorReward`
            for the interface).
        finish_early: do not train on: evaluate the checkpoint's policy as the final one
            and write ``result.json`` (``env_steps`` then says how far the run got, and the
            record has ``finished_early: true``). For a run that cannot be given the rest
            of its budget.
    """
    from stable_baselines3 import PPO
    from ifo_kit.logs import resumable_csv_logger

    from ifo_kit.evaluation import evaluate
    from ifo_kit.experts import Expert, _policy_kwargs
    from ifo_kit.methods.callback import AdversarialRewardCallback

    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.time()
    checkpoint_path = out_dir / CHECKPOINT
    resume = torch.load(checkpoint_path, weights_only=False) if checkpoint_path.exists() else None
    if finish_early and resume is None:
        raise ValueError(f"finish_early needs a checkpoint, and {out_dir} has none")
    if resume is not None:
        saved, current = resume["config"], _config_dict_of(config)
        for key in ("env_id", "method", "seed", "control", "fixed_horizon", "render_substeps"):
            # a checkpoint older than a field holds that field's default
            default = ImitationConfig.__dataclass_fields__[key].default
            if saved.get(key, default) != current[key]:
                raise ValueError(f"{checkpoint_path} belongs to a run with {key}="
                                 f"{saved.get(key, default)!r}, not {current[key]!r}: use "
                                 "another out_dir")
    if resume is not None and resume["config"]["steps"] > config.steps:
        raise ValueError(f"{checkpoint_path} is of a run of {resume['config']['steps']} steps; "
                         f"asked for {config.steps}")
    torch.manual_seed(config.seed)
    np.random.seed(config.seed)
    spec = get_spec(config.env_id)

    reference = video
    if config.control == "random-video":
        reference = random_video(config.env_id, video.n_episodes, config.seed,
                                 config.render_substeps)
    if config.control == "constant-reward":
        reward_model = ConstantReward()
    elif reward_model is None:  # the paper's discriminator
        reward_model = DiscriminatorReward(DiscriminatorTrainer(
            reference.stacks(), config.disc, seed=config.seed))
    else:
        reward_model = reward_model(reference, config)

    iteration_offset = resume["iteration"] if resume else 0
    info_keys = tuple(getattr(reward_model, "info_keys", VIDEO_KEYS))
    venv = build_venv(config, config.seed + 1000 * iteration_offset, observation, info_keys)
    ppo_kwargs = imitation_ppo_kwargs(config)
    if observation == "state":
        policy, policy_kwargs = "MlpPolicy", _policy_kwargs(spec)
    else:  # SB3's Nature-DQN encoder, shared by actor and critic
        policy, policy_kwargs = "CnnPolicy", {}
    model = PPO(policy, venv, seed=config.seed, device="cpu", policy_kwargs=policy_kwargs,
                **ppo_kwargs)
    curve: list[dict] = []
    callback = None

    def policy_snapshot(meta=None) -> Expert:
        rms = venv.obs_rms if venv.norm_obs else None
        if meta is None:  # evaluation only: no need for the saved attributes
            return Expert(model.policy, None if rms is None else rms.mean.copy(),
                          None if rms is None else rms.var.copy(), float(venv.clip_obs),
                          float(venv.epsilon), observation=observation)
        return Expert.from_algorithm(model, rms, venv.clip_obs, venv.epsilon, meta,
                                     observation)

    timings = {"curve_eval": 0.0, "learn": 0.0}
    n_iterations = max(1, config.steps // (ppo_kwargs["n_steps"]))
    curve_every = max(1, n_iterations // max(config.curve_points, 1))

    def on_iteration_end(iteration: int, cb: AdversarialRewardCallback) -> None:
        params = torch.nn.utils.parameters_to_vector(model.policy.parameters())
        if not torch.isfinite(params).all():
            raise FloatingPointError(
                f"policy parameters became NaN/inf at iteration {iteration}; the last good "
                f"checkpoint is kept at {checkpoint_path}")
        if iteration % curve_every == 0 or model.num_timesteps >= config.steps:
            eval_start = time.perf_counter()
            result = evaluate(policy_snapshot(), config.env_id, config.curve_episodes,
                              seed=500_000 + iteration)
            curve.append({"iteration": iteration, "env_steps": int(model.num_timesteps),
                          "true_return": result.mean,
                          "normalized_return": safe_score(config.env_id, result.mean),
                          "train_true_return": float(np.mean(cb.true_returns))
                          if cb.true_returns else None,
                          "learned_return": float(np.mean(cb.learned_returns))
                          if cb.learned_returns else None,
                          "loop_seconds": round(prior_seconds + time.time() - start
                                                - timings["curve_eval"], 2),
                          **{f"disc_{k}": v for k, v in cb.last_stats.items()}})
            model.logger.record("eval/true_return", result.mean)
            timings["curve_eval"] += time.perf_counter() - eval_start
            threshold = config.stop_at_normalized_return
            if threshold is not None and curve[-1]["normalized_return"] >= threshold:
                cb.stop = True
        _atomic_torch_save({
            "config": _config_dict_of(config), "iteration": iteration,
            "num_timesteps": int(model.num_timesteps),
            "policy": model.policy.state_dict(),
            "policy_optimizer": model.policy.optimizer.state_dict(),
            "obs_rms": getattr(venv, "obs_rms", None), "reward_model": reward_model.state_dict(),
            "scaler": cb.scaler.state_dict(), "curve": curve, "rng": _rng_state(),
            "wall_seconds": prior_seconds + time.time() - start,
        }, checkpoint_path)

    callback = AdversarialRewardCallback(reward_model.update, reward_model.reward,
                                         config.scale_rewards,
                                         on_iteration_end, info_keys=info_keys)
    prior_seconds = 0.0
    if resume is not None:
        model.policy.load_state_dict(resume["policy"])
        model.policy.optimizer.load_state_dict(resume["policy_optimizer"])
        if resume["obs_rms"] is not None:
            venv.obs_rms = resume["obs_rms"]
        reward_model.load_state_dict(resume["reward_model"])
        from ifo_kit.rewards import ReturnScaler

        callback.scaler = ReturnScaler(venv.num_envs, model.gamma)
        callback.scaler.load_state_dict(resume["scaler"])
        callback.iteration = resume["iteration"]
        curve.extend(resume["curve"])
        model.num_timesteps = resume["num_timesteps"]
        prior_seconds = resume["wall_seconds"]
        _set_rng_state(resume["rng"])
        print(f"resuming from {checkpoint_path} at iteration {resume['iteration']} "
              f"({resume['num_timesteps']} env steps)")
    remaining = config.steps - model.num_timesteps
    if remaining > 0 and not finish_early:
        learn_start = time.perf_counter()
        with resumable_csv_logger(model, out_dir / "logs", ("csv", "tensorboard")):
            model.learn(remaining, callback=callback, progress_bar=progress_bar,
                        reset_num_timesteps=resume is None)
        timings["learn"] = time.perf_counter() - learn_start
    venv.training = False
    final = policy_snapshot({"env_id": config.env_id, "method": config.method,
                             "seed": config.seed, "steps": int(model.num_timesteps)})
    final.save(out_dir / "policy")
    torch.save(reward_model.state_dict(), out_dir / "reward_model.pt")
    evaluation = evaluate(final, config.env_id, config.eval_episodes, seed=900_000)
    record = result_record(
        config, video.n_episodes, profile, evaluation, model.num_timesteps,
        callback.iteration, prior_seconds + time.time() - start, curve,
        # Seconds of this session's model.learn, split: the loop itself (capture, D,
        # PPO, checkpoints) is learn - curve_eval.
        timings={**timings, **callback.timings},
        **({"finished_early": True} if finish_early else {}))
    _atomic_json(record, out_dir / "result.json")
    venv.close()
    return record
