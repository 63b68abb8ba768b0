"""Plumbing that keeps the true reward away from the learner and rescales learned rewards.

``HideTrueReward`` is a VecEnvWrapper that moves the env's reward into
``info["true_reward"]`` and hands the learner 0: an imitator is relabelled with the
discriminator's reward at the end of each rollout, and this guarantees that a bug in the
relabelling cannot silently leave the true reward in place. Monitor (inside the VecEnv)
still logs true episode returns for evaluation curves.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper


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
    ``norm_reward``), applied to whole rollouts of learned rewards.

    Args:
        n_envs: parallel envs.
        gamma: the PPO discount.
    """

    def __init__(self, n_envs: int, gamma: float, epsilon: float = 1e-8, clip: float = 10.0):
        self.gamma, self.epsilon, self.clip = gamma, epsilon, clip
        self.returns = np.zeros(n_envs)
        self.count, self.mean, self.var = 1e-4, 0.0, 1.0

    def _update(self, batch: np.ndarray) -> None:
        # Chan et al. parallel variance update, as SB3's RunningMeanStd.
        b_mean, b_var, b_count = batch.mean(), batch.var(), batch.size
        delta, total = b_mean - self.mean, self.count + b_count
        self.mean += delta * b_count / total
        m2 = self.var * self.count + b_var * b_count + delta ** 2 * self.count * b_count / total
        self.var, self.count = m2 / total, total

    def __call__(self, rewards: np.ndarray, episode_starts: np.ndarray) -> np.ndarray:
        """Scale a rollout.

        Args:
            rewards: (n_steps, n_envs) learned rewards.
            episode_starts: (n_steps, n_envs), 1 where step t began a new episode.
        Returns:
            (n_steps, n_envs) rewards / sqrt(var(return) + eps), clipped to +-clip.
        """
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
        self.returns, self.count = state["returns"], state["count"]
        self.mean, self.var = state["mean"], state["var"]
