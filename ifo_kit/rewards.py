"""Every reward model of the kit's adversarial loop (Algorithm 1's D_phi: updated on each
rollout, line 6, then paying each of its transitions, line 7), all :class:`RewardModel`:

- :class:`DiscriminatorReward` (frame_stack): -log D(o_{t-2}:o_{t+1}), the paper's;
- :class:`ConstantReward`: +1 or -1 per step (the survival control);
- :class:`TaskReward`: the env's own reward (the ceiling control);
- :class:`TransitionReward` (state, action / next_state): -log D(s_t, a_t) or
  -log D(s_t, s_{t+1}) (the oracles); ``methods.tcn.TCNReward`` is TCN's.

:class:`HideTrueReward` moves the env's reward into ``info["true_reward"]`` and hands the
learner 0; :class:`ReturnScaler` rescales learned rewards as VecNormalize's
``norm_reward`` would.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import torch
import torch.nn as nn
from stable_baselines3.common.vec_env import VecEnvWrapper

from ifo_kit.discriminator import DiscriminatorTrainer, discriminator_step, reward_from_logits
from ifo_kit.domains import get_spec

#: what the video reward models read: the (4, 64, 64) uint8 stack and its frame index
VIDEO_KEYS = ("frame_stack", "frame_index")


@runtime_checkable
class RewardModel(Protocol):
    """What the relabelling callback needs of a reward model. A ``batch`` maps each of
    ``info_keys`` to an (N, ...) array, one row per transition of the latest rollout."""

    #: the ``info`` entries the env must provide (only ``frame_stack`` makes it render)
    info_keys: tuple[str, ...]

    def update(self, batch: dict[str, np.ndarray]) -> dict[str, float]:
        """Train on the latest rollout; returns statistics to log (as ``disc/<key>``)."""

    def reward(self, batch: dict[str, np.ndarray]) -> np.ndarray:
        """(N,) float32 reward of every transition of ``batch`` (after the update)."""

    def state_dict(self) -> dict:
        """Tensors and plain data to checkpoint."""

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned (arrays may come back as tensors)."""


def info_keys_of(reward_model) -> tuple[str, ...]:
    """``reward_model.info_keys``; :data:`VIDEO_KEYS` for a model that does not say."""
    return tuple(getattr(reward_model, "info_keys", VIDEO_KEYS))


class DiscriminatorReward:
    """The paper's reward model: retrain the video D (``trainer``) on every rollout,
    reward -log D."""

    info_keys = VIDEO_KEYS

    def __init__(self, trainer: DiscriminatorTrainer):
        self.trainer = trainer
        #: changes each time D's weights do (what a cache of rewards keys on)
        self.version = 0

    def update(self, batch) -> dict:
        """Algorithm 1, line 6: gradient steps on the imitator's stacks vs the expert's."""
        self.version += 1
        return self.trainer.update(batch["frame_stack"])

    def reward(self, batch) -> np.ndarray:
        """(N,) float32 ``-log D(x_t)`` (or ``-logit`` under ``reward_form="logit"``)."""
        return self.trainer.model.reward(batch["frame_stack"])

    def state_dict(self) -> dict:
        return self.trainer.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.version += 1
        replay = state.get("replay")
        self.trainer.load_state_dict(
            {**state, "replay": None if replay is None else np.asarray(replay)})


#: the constant-reward control's sign per ``DomainSpec.episode_end``: +1 pays for
#: surviving where episodes end on failure, -1 for arriving soon where they end at a goal
CONSTANT_REWARD_SIGN = {"failure": +1.0, "time_limit": +1.0, "goal": -1.0}


def constant_reward_sign(env_id: str) -> float:
    """+1.0 or -1.0: the constant-reward control's reward per step on ``env_id``."""
    return CONSTANT_REWARD_SIGN[get_spec(env_id).episode_end]


class ConstantReward:
    """Survival-bias control: ``value`` for every transition, nothing learned (under PPO
    in the method's env, renders included, so its rollouts cost what the method's do)."""

    info_keys = VIDEO_KEYS

    def __init__(self, value: float = 1.0):
        self.value = float(value)

    def update(self, batch) -> dict:
        return {}

    def reward(self, batch) -> np.ndarray:
        """(N,) float32 ``value`` per row of ``batch``."""
        return np.full(len(next(iter(batch.values()))), self.value, np.float32)

    def state_dict(self) -> dict:
        return {"value": self.value}

    def load_state_dict(self, state: dict) -> None:
        self.value = float(state.get("value", self.value))


class TaskReward:
    """The task-reward control: each transition paid the env's own reward
    (``batch["true_reward"]``, (B,) float32), nothing learned; not imitation but the
    learner's ceiling on a budget."""

    info_keys = ("true_reward",)

    def update(self, batch) -> dict:
        return {}

    def reward(self, batch) -> np.ndarray:
        return np.asarray(batch["true_reward"], np.float32)

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


#: what D reads for each oracle method (``info`` keys of ``envs.ProprioTransition``)
FEATURES = {"gail": ("state", "action"), "gaifo-state": ("state", "next_state")}

#: floor of a feature's standard deviation
MIN_STD = 1e-3


def expert_batch(demos, kind: str) -> dict[str, np.ndarray]:
    """The expert's transitions keyed as the imitator's ``info``, float32 (sum T_i, dim):
    ``{"state", "action"}`` for "gail", ``{"state", "next_state"}`` for "gaifo-state",
    from a DemoSet's ``privileged`` states (T + 1, obs_dim) and actions (T, act_dim)."""
    if kind not in FEATURES:
        raise ValueError(f"unknown oracle {kind!r}; choose one of {tuple(FEATURES)}")
    privileged = getattr(demos, "privileged", None)
    if privileged is None:
        raise TypeError(f"{kind} reads the expert's proprioceptive data: pass a DemoSet "
                        "(e.g. from record_demos or load_demos), not video only")
    parts = {"state": [s[:-1] for s in privileged.states],
             "next_state": [s[1:] for s in privileged.states],
             "action": list(privileged.actions)}
    return {key: np.concatenate(parts[key]).astype(np.float32) for key in FEATURES[kind]}


def expert_features(demos, kind: str) -> np.ndarray:
    """The expert's D inputs, (sum T_i, feature_dim) float32."""
    return imitator_features(expert_batch(demos, kind), kind)


def imitator_features(batch: dict, kind: str) -> np.ndarray:
    """The imitator's D inputs from a rollout batch, (N, feature_dim) float32."""
    return np.concatenate([np.asarray(batch[key]).reshape(len(batch[key]), -1)
                           for key in FEATURES[kind]], axis=1).astype(np.float32)


class FeatureDiscriminator(nn.Module):
    """MLP: (B, feature_dim) float -> (B,) logits, high = imitator; inputs standardised
    with the expert's feature mean and std (fixed buffers)."""

    def __init__(self, mean: np.ndarray, std: np.ndarray, hidden: int = 256):
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(np.maximum(std, MIN_STD),
                                                    dtype=torch.float32))
        self.net = nn.Sequential(nn.Linear(len(mean), hidden), nn.Tanh(),
                                 nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, 1))

    def standardise(self, features) -> torch.Tensor:
        """(B, feature_dim) raw features -> the same, in units of the expert's std."""
        return (torch.as_tensor(features, dtype=torch.float32) - self.mean) / self.std

    def forward(self, features) -> torch.Tensor:
        return self.net(self.standardise(features)).squeeze(-1)


class TransitionReward:
    """Reward model of the oracle baselines, D over privileged features.

    Args:
        demos: DemoSet of the expert (its privileged states and actions are read).
        config: the run's ImitationConfig; ``config.disc`` gives the schedule, the loss,
            the reward form and ``gradient_penalty`` (on standardised interpolates, as
            DAC's; on the expert's, as AMP's, under least squares); the video D's other
            options are refused.
        kind: "gail" or "gaifo-state".
    """

    def __init__(self, demos, config, kind: str):
        disc = config.disc
        unsupported = [name for name in ("spectral_norm", "random_shift", "replay_size")
                       if getattr(disc, name)]
        if unsupported:
            raise ValueError(f"{kind}: discriminator options {unsupported} apply to the "
                             "video discriminator only")
        self.kind, self.disc = kind, disc
        self.info_keys = FEATURES[kind]
        self.expert = torch.from_numpy(expert_features(demos, kind))
        torch.manual_seed(config.seed)
        self.model = FeatureDiscriminator(self.expert.mean(0).numpy(),
                                          self.expert.std(0).numpy(), disc.hidden)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=disc.learning_rate)
        self.rng = np.random.default_rng(config.seed)
        self.generator = torch.Generator().manual_seed(config.seed)
        #: changes each time D's weights do (as :attr:`DiscriminatorReward.version`)
        self.version = 0

    def update(self, batch: dict) -> dict:
        """Gradient steps on the latest rollout against the expert; returns mean
        ``loss``, ``acc_expert``, ``acc_imitator`` and ``grad_penalty`` (before its weight)."""
        self.version += 1
        imitator = torch.from_numpy(imitator_features(batch, self.kind))
        b = self.disc.batch_size
        steps = self.disc.gradient_steps(len(imitator))
        totals = np.zeros(4)
        net = lambda z: self.model.net(z).squeeze(-1)  # noqa: E731
        self.model.train()
        for _ in range(steps):
            z_e = self.model.standardise(self.expert[self.rng.integers(len(self.expert), size=b)])
            z_i = self.model.standardise(imitator[self.rng.integers(len(imitator), size=b)])
            totals += discriminator_step(net, self.optimizer, z_e, z_i,
                                         self.disc.gradient_penalty, self.generator,
                                         f"{self.kind} discriminator", self.disc.loss)
        self.model.eval()
        loss, acc_expert, acc_imitator, penalty = totals / steps
        return {"loss": loss, "acc_expert": acc_expert, "acc_imitator": acc_imitator,
                "grad_penalty": penalty}

    @torch.no_grad()
    def reward(self, batch: dict) -> np.ndarray:
        """(N,) float32 -log D(x) = softplus(-logit) (or ``disc.reward_form``'s)."""
        logits = self.model(imitator_features(batch, self.kind))
        return reward_from_logits(logits, self.disc.reward_form).numpy()

    def state_dict(self) -> dict:
        return {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                "rng": self.rng.bit_generator.state, "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.version += 1
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["rng"]
        if "generator" in state:   # absent in checkpoints made before the penalty existed
            self.generator.set_state(torch.as_tensor(state["generator"], dtype=torch.uint8))


class HideTrueReward(VecEnvWrapper):
    """Reward seen by the learner = 0; the true reward is in ``info["true_reward"]``."""

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        for info, reward in zip(infos, rewards):
            info["true_reward"] = float(reward)
        return obs, np.zeros_like(rewards), dones, infos


class ReturnScaler:
    """Divides rewards by a running std of the discounted return (as VecNormalize's
    ``norm_reward``), applied to whole rollouts of learned rewards."""

    def __init__(self, n_envs: int, gamma: float, epsilon: float = 1e-8, clip: float = 10.0):
        self.gamma, self.epsilon, self.clip = gamma, epsilon, clip
        self.returns = np.zeros(n_envs)
        self.count, self.mean, self.var = 1e-4, 0.0, 1.0

    def _update(self, batch: np.ndarray) -> None:
        # Chan et al. parallel variance update, as SB3's RunningMeanStd
        b_mean, b_var, b_count = batch.mean(), batch.var(), batch.size
        delta, total = b_mean - self.mean, self.count + b_count
        self.mean += delta * b_count / total
        m2 = self.var * self.count + b_var * b_count + delta ** 2 * self.count * b_count / total
        self.var, self.count = m2 / total, total

    def __call__(self, rewards: np.ndarray, episode_starts: np.ndarray) -> np.ndarray:
        """(n_steps, n_envs) rewards, ``episode_starts`` 1 where step t began an episode
        -> rewards / sqrt(var(return) + eps), clipped to +-clip."""
        seen = np.empty_like(rewards, dtype=np.float64)
        for t in range(len(rewards)):
            self.returns = self.returns * self.gamma * (1.0 - episode_starts[t]) + rewards[t]
            seen[t] = self.returns
        self._update(seen.ravel())
        return np.clip(rewards / np.sqrt(self.var + self.epsilon), -self.clip, self.clip)

    def state_dict(self) -> dict:
        return {"returns": self.returns.copy(), "count": self.count, "mean": self.mean,
                "var": self.var}

    def load_state_dict(self, state: dict) -> None:
        self.returns = np.array(state["returns"], dtype=np.float64)
        self.count, self.mean, self.var = state["count"], state["mean"], state["var"]
