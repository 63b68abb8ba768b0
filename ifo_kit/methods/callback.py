"""Algorithm 1's loop as a Stable-Baselines3 callback: record video, update D, relabel.

Each PPO iteration:

1. ``_on_step`` (every env step) collects what the reward model reads from ``info``
   into rollout-sized arrays: by default the transition's frame stack
   ``info["frame_stack"]`` = (o_{t-2}, o_{t-1}, o_t, o_{t+1}) and its ``frame_index``.
2. ``_on_rollout_end`` (after the rollout, *before* PPO's update) trains D on these
   imitator transitions against the expert's, computes ``r_t = -log D(x_t)`` for every
   transition with the *updated* D, rescales it, writes it into the rollout buffer and
   recomputes returns and advantages.
3. PPO updates the policy on the relabelled buffer.

The env hands the learner reward 0 (``rewards.HideTrueReward``), so the buffer holds only
SB3's time-limit bootstrap ``gamma * V(s_T)`` for truncated episodes; the relabelling adds
the learned reward to it, which keeps that bootstrap intact.
"""

from __future__ import annotations

from collections.abc import Callable

import time

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from ifo_kit.rewards import ReturnScaler

#: what the video reward models read: the frame stack and its frame index t+1
VIDEO_KEYS = ("frame_stack", "frame_index")


class AdversarialRewardCallback(BaseCallback):
    """Relabels every rollout with a learned reward over frame stacks.

    Args:
        update_reward: called once per rollout with the imitator's batch, a dict
            ``{key: (n_steps * n_envs, ...) array}`` over ``info_keys`` (by default the
            stacks, (N, 4, 64, 64) uint8, and each stack's frame index t+1 in its
            episode, (N,) int); trains the reward model and returns a dict of statistics
            to log.
        reward_fn: batch -> (N,) float32 learned reward (after the update).
        scale_rewards: divide by a running std of the discounted learned return.
        on_iteration_end: called after each PPO update with (iteration, callback); the
            trainer uses it for checkpoints and the learning curve.
        info_keys: the ``info`` entries to collect every step.
    """

    def __init__(self, update_reward: Callable[[dict], dict],
                 reward_fn: Callable[[dict], np.ndarray],
                 scale_rewards: bool = True,
                 on_iteration_end: Callable[[int, "AdversarialRewardCallback"], None] | None = None,
                 info_keys: tuple[str, ...] = VIDEO_KEYS,
                 verbose: int = 0):
        super().__init__(verbose)
        self.update_reward, self.reward_fn = update_reward, reward_fn
        self.info_keys = tuple(info_keys)
        self.scale_rewards = scale_rewards
        self.on_iteration_end = on_iteration_end
        self.iteration = 0
        self.scaler: ReturnScaler | None = None
        self._rollout: dict[str, np.ndarray] | None = None
        self._step = 0
        self.last_stats: dict = {}
        self.true_returns: list[float] = []  # true returns of episodes ended this iteration
        self._learned_return: np.ndarray | None = None
        self.learned_returns: list[float] = []
        #: seconds spent training D and computing its reward, summed over the run
        self.timings = {"disc_update": 0.0, "disc_reward": 0.0}
        #: set by the trainer to end training at the next env step (early stopping)
        self.stop = False
        self._hooked_iteration = -1

    def _on_training_start(self) -> None:
        buffer = self.model.rollout_buffer
        if self.scaler is None:
            self.scaler = ReturnScaler(buffer.n_envs, self.model.gamma)
        self._learned_return = np.zeros(buffer.n_envs)

    def _iteration_done(self) -> None:
        if self.on_iteration_end is not None and self._hooked_iteration != self.iteration:
            self._hooked_iteration = self.iteration
            self.on_iteration_end(self.iteration, self)

    def _on_rollout_start(self) -> None:
        if self._step:
            # Called at the start of every rollout after the first: PPO has just updated.
            self._iteration_done()
        self._step = 0
        self.true_returns, self.learned_returns = [], []

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        if self._rollout is None:
            buffer = self.model.rollout_buffer
            self._rollout = {}
            for key in self.info_keys:
                first = np.asarray(infos[0][key])
                self._rollout[key] = np.empty((buffer.buffer_size, buffer.n_envs,
                                               *first.shape), first.dtype)
        for env_index, info in enumerate(infos):
            for key, array in self._rollout.items():
                array[self._step, env_index] = info[key]
            if "episode" in info:  # Monitor's true return of an episode that just ended
                self.true_returns.append(float(info["episode"]["r"]))
        self._step += 1
        return not self.stop

    def _on_rollout_end(self) -> None:
        buffer = self.model.rollout_buffer
        batch = {key: array[:self._step].reshape(-1, *array.shape[2:])
                 for key, array in self._rollout.items()}
        start = time.perf_counter()
        self.last_stats = self.update_reward(batch)
        middle = time.perf_counter()
        learned = self.reward_fn(batch).reshape(self._step, buffer.n_envs)
        self.timings["disc_update"] += middle - start
        self.timings["disc_reward"] += time.perf_counter() - middle
        if not np.all(np.isfinite(learned)):
            raise FloatingPointError("the learned reward contains NaN or inf")
        for t in range(self._step):  # learned return of each finished episode, for logs
            starts = buffer.episode_starts[t].astype(bool)
            if t > 0 or self.iteration > 0:
                self.learned_returns.extend(self._learned_return[starts].tolist())
            self._learned_return[starts] = 0.0
            self._learned_return += learned[t]
        scaled = self.scaler(learned, buffer.episode_starts) if self.scale_rewards else learned
        # buffer.rewards holds only gamma * V(terminal) of truncated episodes (the env
        # reward is hidden, i.e. 0): add the learned reward on top of that bootstrap.
        buffer.rewards += scaled.astype(np.float32)
        buffer.compute_returns_and_advantage(last_values=self.locals["values"],
                                             dones=self.locals["dones"])
        for key, value in self.last_stats.items():
            self.logger.record(f"disc/{key}", value)
        self.logger.record("imitation/learned_reward_mean", float(learned.mean()))
        if self.learned_returns:
            self.logger.record("imitation/learned_return_mean", float(np.mean(self.learned_returns)))
        if self.true_returns:
            self.logger.record("imitation/true_return_mean", float(np.mean(self.true_returns)))
        self.iteration += 1

    def _on_training_end(self) -> None:
        if self.iteration:
            self._iteration_done()
        self._step = 0
