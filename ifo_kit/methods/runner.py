"""The steps of the adversarial loop shared by the paper's method, GAIfO, TCN and the
oracles, called in Algorithm 1's order by ``methods.proprio.run_adversarial``. The methods
differ only in what the policy reads and in the reward model (``ifo_kit.rewards``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ifo_kit.domains import get_spec
from ifo_kit.logs import IterationLog
from ifo_kit.rewards import VIDEO_KEYS, ConstantReward, DiscriminatorReward, constant_reward_sign
from ifo_kit.runs import (ImitationConfig, atomic_write_json, check_same_run, config_dict,
                          demo_camera, demo_expert, load_checkpoint, result_record, rng_state,
                          run_identity, save_checkpoint)

CHECKPOINT = "checkpoint.pt"
#: the run folder's subfolders of policies and D weights kept at the curve's points
CURVE_POLICIES = "curve_policies"
CURVE_DISCRIMINATORS = "curve_discriminators"
CHECKPOINT_KEYS = ("identity", "config", "iteration", "num_timesteps", "policy",
                   "policy_optimizer", "obs_rms", "reward_model", "scaler", "curve",
                   "log_rows", "rng", "wall_seconds", "envs", "learner", "relabel",
                   "logger_pending")


def imitation_ppo_kwargs(config: ImitationConfig) -> dict:
    """SB3 PPO keyword arguments: the domain's expert settings, its imitation settings,
    then ``config.ppo_overrides``."""
    from ifo_kit.experts import ppo_kwargs

    spec = get_spec(config.env_id)
    return ppo_kwargs({**spec.ppo, **spec.imitation_ppo, **config.ppo_overrides})


def open_run(config: ImitationConfig, demos, out_dir: Path,
             finish_early: bool = False) -> dict | None:
    """Create ``out_dir``; return its checkpoint if it has one (else None).

    Raises:
        ValueError: the checkpoint belongs to another run, is unreadable, or
            ``finish_early`` has none.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / CHECKPOINT
    if not path.exists():
        if finish_early:
            raise ValueError(f"finish_early needs a checkpoint, and {out_dir} has none")
        return None
    checkpoint = load_checkpoint(path, required=CHECKPOINT_KEYS)
    check_same_run(checkpoint["identity"], run_identity(config, demos), path)
    return checkpoint


def seed_globals(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed)


def reference_video(config: ImitationConfig, demos, random_video=None):
    """Line 3, tau_e: the expert's demos, or under ``control="random-video"`` a random
    policy's video of as many episodes (``random_video(env_id, n, seed, substeps)``)."""
    if config.control == "random-video":
        return random_video(config.env_id, demos.n_episodes, config.seed,
                            config.render_substeps)
    return demos


def make_reward_model(config: ImitationConfig, reference, factory=None):
    """Line 2, D_phi: the video discriminator (``factory=None``), a control's reward, or
    ``factory(reference, config)`` (TCN, the oracles)."""
    from ifo_kit.discriminator import DiscriminatorTrainer
    from ifo_kit.rewards import TaskReward

    if config.control == "constant-reward":
        return ConstantReward(constant_reward_sign(config.env_id))
    if config.control == "task-reward":
        return TaskReward()
    if factory is None:
        return DiscriminatorReward(DiscriminatorTrainer(reference.stacks(config.stack_stride),
                                                        config.disc, seed=config.seed))
    return factory(reference, config)


@dataclass
class Learner:
    """Line 1, pi_theta: SB3's PPO (``model``) over ``venv`` (``build_venv``'s
    VecNormalize), the policy reading ``observation`` ("state" or "pixels")."""

    model: object
    venv: object
    observation: str

    def snapshot(self, meta: dict | None = None):
        """The current policy as an ``experts.Expert`` over raw observations (with
        ``meta``: the full expert, for ``save``)."""
        from ifo_kit.experts import Expert

        venv = self.venv
        rms = venv.obs_rms if venv.norm_obs else None
        if meta is None:  # evaluation only: no need for the saved attributes
            return Expert(self.model.policy, None if rms is None else rms.mean.copy(),
                          None if rms is None else rms.var.copy(), float(venv.clip_obs),
                          float(venv.epsilon), observation=self.observation)
        return Expert.from_algorithm(self.model, rms, venv.clip_obs, venv.epsilon, meta,
                                     self.observation)


def make_learner(config: ImitationConfig, observation: str, info_keys: tuple[str, ...],
                 env_seed: int) -> Learner:
    """PPO with an MLP over the normalised state (``"state"``) or SB3's Nature-CNN over
    the frame stack (``"pixels"``), on envs seeded with ``env_seed``."""
    from stable_baselines3 import PPO

    from ifo_kit.experts import policy_kwargs_for

    venv = build_venv(config, env_seed, observation, info_keys)
    if observation == "state":
        policy, policy_kwargs = "MlpPolicy", policy_kwargs_for(get_spec(config.env_id))
    else:  # SB3's Nature-DQN encoder, shared by actor and critic
        policy, policy_kwargs = "CnnPolicy", {}
    model = PPO(policy, venv, seed=config.seed, device="cpu", policy_kwargs=policy_kwargs,
                **imitation_ppo_kwargs(config))
    venv.seed(env_seed)  # PPO(seed=...) has just reseeded the envs with config.seed
    return Learner(model, venv, observation)


def curve_policy_saver(config: ImitationConfig, learner: Learner, out_dir: Path,
                       reward_model=None):
    """() -> None that saves the current policy to ``out_dir/curve_policies/step_N`` (N:
    env steps, 8 digits) and, given ``reward_model``, D's weights
    (:func:`save_curve_discriminator`); ``None`` for a pixel policy (too large to keep)."""
    if learner.observation != "state":
        return None
    out_dir = Path(out_dir)

    def keep() -> None:
        steps = int(learner.model.num_timesteps)
        policy = learner.snapshot({"env_id": config.env_id, "method": config.method,
                                   "seed": config.seed, "steps": steps})
        policy.save(out_dir / CURVE_POLICIES / f"step_{steps:08d}")
        if reward_model is not None:
            save_curve_discriminator(reward_model, out_dir, steps)

    return keep


def final_reward_state(reward_model) -> dict:
    """``reward_model.state_dict()`` without D's replay (training state, kept only in
    ``checkpoint.pt``); loaded back, D starts with an empty replay."""
    state = dict(reward_model.state_dict())
    if state.get("replay") is not None:
        state.update(replay=None, replay_count=0)
    return state


def save_curve_discriminator(reward_model, out_dir: Path, steps: int) -> Path | None:
    """Save ``reward_model``'s network weights (no optimiser, no replay) to
    ``out_dir/curve_discriminators/step_N.pt`` as ``{"model": weights}``.

    Returns:
        the file written, or ``None`` for a reward model with no network.
    """
    state = reward_model.state_dict()
    if "model" not in state:
        return None
    folder = Path(out_dir) / CURVE_DISCRIMINATORS
    folder.mkdir(parents=True, exist_ok=True)
    return save_checkpoint(folder / f"step_{steps:08d}.pt", {"model": state["model"]})


def build_venv(config: ImitationConfig, seed: int, observation: str = "state",
               info_keys: tuple[str, ...] = VIDEO_KEYS):
    """DummyVecEnv(Monitor(env)) -> HideTrueReward -> VecNormalize (observations
    normalised for ``"state"``, never the rewards). The env renders only if
    ``info_keys`` (what the reward model reads) holds ``frame_stack`` or the policy reads
    pixels, and records the proprioceptive transition only if it reads one."""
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
        render_substeps=config.render_substeps, stack_stride=config.stack_stride,
        **env_kwargs))])
    venv.seed(seed)
    return VecNormalize(HideTrueReward(venv), norm_obs=observation == "state",
                        norm_reward=False, gamma=imitation_ppo_kwargs(config)["gamma"])


class WallClock:
    """Wall seconds of a run over all its sessions (``prior`` plus this session's)."""

    def __init__(self):
        self.start, self.prior = time.time(), 0.0

    def __call__(self) -> float:
        return self.prior + time.time() - self.start


@dataclass
class RunState:
    """What a checkpoint saves and a resumed run restores; ``pending_resume`` (after
    :meth:`restore`) is what the first resumed rollout applies at its start (the RNGs,
    gSDE's noise, the log values of the next row)."""

    identity: dict
    config: ImitationConfig
    learner: Learner
    reward_model: object
    relabel: object
    curve: list = field(default_factory=list)
    log: IterationLog = field(default_factory=IterationLog)
    clock: WallClock = field(default_factory=WallClock)
    pending_resume: dict | None = None

    def checkpoint(self, iteration: int) -> dict:
        """Everything the next iteration depends on, as tensors and plain data
        (``CHECKPOINT_KEYS``), taken between a PPO update and the next rollout."""
        from ifo_kit.env_state import vec_env_state

        model, venv = self.learner.model, self.learner.venv
        rms = venv.obs_rms if venv.norm_obs else None
        return {
            "identity": self.identity, "config": config_dict(self.config),
            "iteration": iteration, "num_timesteps": int(model.num_timesteps),
            "policy": model.policy.state_dict(),
            "policy_optimizer": model.policy.optimizer.state_dict(),
            "obs_rms": None if rms is None else {"mean": rms.mean, "var": rms.var,
                                                 "count": float(rms.count)},
            "reward_model": self.reward_model.state_dict(),
            "scaler": self.relabel.scaler.state_dict(), "curve": self.curve,
            "log_rows": self.log.rows, "rng": rng_state(), "wall_seconds": self.clock(),
            "envs": vec_env_state(venv), "learner": learner_state(model),
            "relabel": {"learned_return": self.relabel.episode_learned_return},
            "logger_pending": logger_pending(model.logger),
        }

    def restore(self, checkpoint: dict) -> None:
        """Put the run back in the state :meth:`checkpoint` saved; the envs continue their
        episodes and the RNGs are set at the first rollout's start
        (:class:`~ifo_kit.methods.callback.ResumeCallback`)."""
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        from ifo_kit.env_state import from_plain, set_vec_env_state
        from ifo_kit.rewards import ReturnScaler

        model, venv = self.learner.model, self.learner.venv
        model.policy.load_state_dict(checkpoint["policy"])
        model.policy.optimizer.load_state_dict(checkpoint["policy_optimizer"])
        if checkpoint["obs_rms"] is not None:
            rms = RunningMeanStd(shape=venv.obs_rms.mean.shape)
            rms.mean = np.asarray(checkpoint["obs_rms"]["mean"], dtype=np.float64)
            rms.var = np.asarray(checkpoint["obs_rms"]["var"], dtype=np.float64)
            rms.count = checkpoint["obs_rms"]["count"]
            venv.obs_rms = rms
        self.reward_model.load_state_dict(checkpoint["reward_model"])
        self.relabel.scaler = ReturnScaler(venv.num_envs, model.gamma)
        self.relabel.scaler.load_state_dict(checkpoint["scaler"])
        self.relabel.iteration = checkpoint["iteration"]
        self.relabel.episode_learned_return = from_plain(checkpoint["relabel"]["learned_return"])
        self.curve.extend(checkpoint["curve"])
        self.log.rows.extend(checkpoint["log_rows"])
        self.log.iterations_before = checkpoint["iteration"]
        model.num_timesteps = checkpoint["num_timesteps"]
        self.clock.prior = checkpoint["wall_seconds"]
        set_vec_env_state(venv, checkpoint["envs"])
        set_learner_state(model, checkpoint["learner"])
        self.pending_resume = {"rng": checkpoint["rng"], "sde": checkpoint["learner"]["sde"],
                               "logger": checkpoint["logger_pending"]}



def learner_state(model) -> dict:
    """What SB3's PPO carries from one rollout to the next besides its weights (last
    observation, episode starts, update count, log buffers, gSDE's noise)."""
    dist = getattr(model.policy, "action_dist", None)
    sde = None
    if getattr(model, "use_sde", False) and hasattr(dist, "exploration_mat"):
        sde = {"exploration_mat": dist.exploration_mat,
               "exploration_matrices": dist.exploration_matrices}
    return {"last_obs": model._last_obs, "last_episode_starts": model._last_episode_starts,
            "n_updates": int(model._n_updates), "episode_num": int(model._episode_num),
            "ep_info_buffer": [dict(info) for info in model.ep_info_buffer or []],
            "ep_success_buffer": list(model.ep_success_buffer or []), "sde": sde}


def set_learner_state(model, state: dict) -> None:
    """Restore :func:`learner_state` into ``model`` before ``learn``."""
    from collections import deque

    from ifo_kit.env_state import from_plain

    model._last_obs = from_plain(state["last_obs"])
    model._last_episode_starts = from_plain(state["last_episode_starts"])

    model._n_updates, model._episode_num = state["n_updates"], state["episode_num"]
    window = model._stats_window_size
    model.ep_info_buffer = deque(state["ep_info_buffer"], maxlen=window)
    model.ep_success_buffer = deque(state["ep_success_buffer"], maxlen=window)


def set_sde_noise(model, sde: dict | None) -> None:
    """gSDE's exploration matrices as the checkpoint saved them (``None``: no gSDE)."""
    if sde is None:
        return
    dist = model.policy.action_dist
    dist.exploration_mat = sde["exploration_mat"].clone()
    dist.exploration_matrices = sde["exploration_matrices"].clone()


def logger_pending(logger) -> dict:
    """Values SB3 has recorded since its last dump: they belong to the next CSV row."""
    def plain(value):
        return value.item() if hasattr(value, "item") else value

    return {"values": {k: plain(v) for k, v in logger.name_to_value.items()},
            "counts": {k: int(v) for k, v in logger.name_to_count.items()},
            "excluded": {k: tuple(v) for k, v in logger.name_to_excluded.items()}}


def restore_logger_pending(logger, pending: dict) -> None:
    logger.name_to_value.update(pending["values"])
    logger.name_to_count.update(pending["counts"])
    logger.name_to_excluded.update(pending["excluded"])


def train(run: RunState, callbacks: list, out_dir: Path, progress_bar: bool,
          resumed: bool) -> dict:
    """Algorithm 1, line 4: ``PPO.learn`` for the rest of the budget, logging to
    ``out_dir/logs``; returns timings (seconds: learn, curve_eval)."""
    from stable_baselines3.common.callbacks import CallbackList

    from ifo_kit.logs import PROGRESS_CSV, iteration_logger

    model = run.learner.model
    remaining = run.config.steps - model.num_timesteps
    if remaining <= 0:
        return {"curve_eval": 0.0, "learn": 0.0}
    start = time.perf_counter()
    model.set_logger(iteration_logger(out_dir / "logs", run.log))
    if run.pending_resume is not None:
        restore_logger_pending(model.logger, run.pending_resume["logger"])
    run.log.save_csv(out_dir / "logs" / PROGRESS_CSV)  # drops rows no checkpoint has
    model.learn(remaining, callback=CallbackList(callbacks), progress_bar=progress_bar,
                reset_num_timesteps=not resumed)
    model.logger.close()
    curve_seconds = sum(getattr(callback, "seconds", 0.0) for callback in callbacks)
    return {"curve_eval": curve_seconds, "learn": time.perf_counter() - start}


def finish(run: RunState, demos, out_dir: Path, profile: str, timings: dict,
           finish_early: bool = False) -> dict:
    """Save the final policy and reward model, evaluate, write ``result.json``."""
    from ifo_kit.evaluation import FINAL_EVAL_SEED, evaluate

    config, learner, model = run.config, run.learner, run.learner.model
    learner.venv.training = False
    final = learner.snapshot({"env_id": config.env_id, "method": config.method,
                              "seed": config.seed, "steps": int(model.num_timesteps)})
    final.save(out_dir / "policy")
    save_checkpoint(out_dir / "reward_model.pt", final_reward_state(run.reward_model))
    evaluation = evaluate(final, config.env_id, config.eval_episodes, seed=FINAL_EVAL_SEED)
    record = result_record(
        config, demos.n_episodes, profile, evaluation, model.num_timesteps,
        run.relabel.iteration, run.clock(), run.curve,
        timings={**timings, **run.relabel.timings}, expert=demo_expert(demos),
        expert_camera=demo_camera(demos),
        **({"finished_early": True} if finish_early else {}))
    atomic_write_json(out_dir / "result.json", record)
    learner.venv.close()
    return record
