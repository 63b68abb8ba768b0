"""Algorithm 1's per-iteration work as Stable-Baselines3 callbacks (``PPO.learn`` runs
the loop, line 4).

- line 5: SB3 collects the rollout; :class:`RewardRelabelCallback` keeps, every env
  step, what the reward model reads from ``info`` (by default the frame stack and its
  ``frame_index``);
- line 6: ``_on_rollout_end`` (before PPO's update) calls ``reward_model.update(batch)``;
- line 7: it writes the updated model's reward into the rollout buffer and recomputes
  returns and advantages; ``PPO.train`` then does the update.

After each update :class:`LearningCurveCallback` evaluates the policy every few
iterations, then :class:`CheckpointCallback` saves the run. The env hands the learner
reward 0, so the buffer holds only SB3's time-limit bootstrap ``gamma * V(s_T)``, to
which the learned reward is added.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from ifo_kit.rewards import ReturnScaler, RewardModel, info_keys_of
from ifo_kit.runs import save_checkpoint


class RewardRelabelCallback(BaseCallback):
    """Relabels every rollout with a reward model's reward (Algorithm 1, lines 5-7).

    Args:
        reward_model: a :class:`ifo_kit.rewards.RewardModel`; its ``info_keys`` are
            collected every env step into a batch ``{key: (n_steps * n_envs, ...)}``.
        scale_rewards: divide the reward by a running std of its discounted return.

    Attributes:
        iteration: rollouts relabelled so far (over all sessions of a resumed run).
        last_stats: the reward model's latest ``update`` statistics.
        true_returns, learned_returns: returns of the episodes that ended in the latest
            rollout, under the env's (hidden) reward and under the learned one.
        timings: seconds spent in ``update`` and ``reward`` in this session.
    """

    def __init__(self, reward_model: RewardModel, scale_rewards: bool = True,
                 verbose: int = 0):
        super().__init__(verbose)
        self.reward_model = reward_model
        self.info_keys = info_keys_of(reward_model)
        self.scale_rewards = scale_rewards
        self.iteration = 0
        self.scaler: ReturnScaler | None = None
        self.last_stats: dict = {}
        self.true_returns: list[float] = []
        self.learned_returns: list[float] = []
        self.timings = {"disc_update": 0.0, "disc_reward": 0.0}
        self._rollout: dict[str, np.ndarray] | None = None
        self._step = 0
        #: (n_envs,) learned return of each env's episode so far
        self.episode_learned_return: np.ndarray | None = None

    def _on_training_start(self) -> None:
        buffer = self.model.rollout_buffer
        if self.scaler is None:
            self.scaler = ReturnScaler(buffer.n_envs, self.model.gamma)
        if self.episode_learned_return is None:
            self.episode_learned_return = np.zeros(buffer.n_envs)

    def _on_rollout_start(self) -> None:
        self._step = 0
        self.true_returns, self.learned_returns = [], []

    def _on_step(self) -> bool:
        """Line 5: keep this step's ``info`` entries (and Monitor's true returns)."""
        infos = self.locals["infos"]
        if self._rollout is None:
            self._rollout = self._empty_rollout(infos[0])
        for env_index, info in enumerate(infos):
            for key, array in self._rollout.items():
                array[self._step, env_index] = info[key]
            if "episode" in info:  # Monitor's true return of an episode that just ended
                self.true_returns.append(float(info["episode"]["r"]))
        self._step += 1
        return True

    def _on_rollout_end(self) -> None:
        batch = self._batch()
        start = time.perf_counter()
        self.last_stats = self.reward_model.update(batch)                  # line 6
        middle = time.perf_counter()
        learned = self.reward_model.reward(batch)                          # line 7: r_t
        self.timings["disc_update"] += middle - start
        self.timings["disc_reward"] += time.perf_counter() - middle
        learned = learned.reshape(self._step, self.model.rollout_buffer.n_envs)
        if not np.all(np.isfinite(learned)):
            raise FloatingPointError("the learned reward contains NaN or inf")
        self._track_learned_returns(learned)
        self._relabel(learned)                                  # line 7: PPO's targets
        self._log(learned)
        self.iteration += 1

    def _on_training_end(self) -> None:
        self._step = 0

    def _empty_rollout(self, info: dict) -> dict[str, np.ndarray]:
        buffer = self.model.rollout_buffer
        rollout = {}
        for key in self.info_keys:
            first = np.asarray(info[key])
            rollout[key] = np.empty((buffer.buffer_size, buffer.n_envs, *first.shape),
                                    first.dtype)
        return rollout

    def _batch(self) -> dict[str, np.ndarray]:
        """The rollout's entries as ``{key: (n_steps * n_envs, ...)}``."""
        return {key: array[:self._step].reshape(-1, *array.shape[2:])
                for key, array in self._rollout.items()}

    def _relabel(self, learned: np.ndarray) -> None:
        """Add the (scaled) learned reward to the buffer and recompute GAE."""
        buffer = self.model.rollout_buffer
        scaled = self.scaler(learned, buffer.episode_starts) if self.scale_rewards else learned
        # buffer.rewards holds only the bootstrap of truncated episodes: add to it
        buffer.rewards += scaled.astype(np.float32)
        buffer.compute_returns_and_advantage(last_values=self.locals["values"],
                                             dones=self.locals["dones"])

    def _track_learned_returns(self, learned: np.ndarray) -> None:
        """Learned return of each episode that ended in this rollout, for the logs."""
        starts = self.model.rollout_buffer.episode_starts.astype(bool)
        for t in range(self._step):
            if t > 0 or self.iteration > 0:
                self.learned_returns.extend(self.episode_learned_return[starts[t]].tolist())
            self.episode_learned_return[starts[t]] = 0.0
            self.episode_learned_return += learned[t]

    def _log(self, learned: np.ndarray) -> None:
        for key, value in self.last_stats.items():
            self.logger.record(f"disc/{key}", value)
        self.logger.record("imitation/iteration", self.iteration + 1)
        self.logger.record("imitation/learned_reward_mean", float(learned.mean()))
        self.logger.record("imitation/learned_reward_std", float(learned.std()))
        if self.learned_returns:
            self.logger.record("imitation/learned_return_mean",
                               float(np.mean(self.learned_returns)))
        if self.true_returns:
            self.logger.record("imitation/true_return_mean", float(np.mean(self.true_returns)))


class ResumeCallback(BaseCallback):
    """At the first rollout's start of a resumed session (where the checkpoint was
    taken), set the RNGs and gSDE's noise to what it saved; put it first in the list.
    ``pending``: ``runner.RunState.pending_resume``, or ``None`` for a fresh run."""

    def __init__(self, pending: dict | None, verbose: int = 0):
        super().__init__(verbose)
        self.pending = pending

    def _on_rollout_start(self) -> None:
        if self.pending is None:
            return
        from ifo_kit.methods.runner import set_sde_noise
        from ifo_kit.runs import set_rng_state

        set_sde_noise(self.model, self.pending["sde"])
        set_rng_state(self.pending["rng"])
        self.pending = None

    def _on_step(self) -> bool:
        return True


class IterationEndCallback(BaseCallback):
    """Calls :meth:`on_iteration_end` once after each PPO update (when the next rollout
    starts, or training ends: SB3 has no after-update hook)."""

    def __init__(self, relabel: RewardRelabelCallback, verbose: int = 0):
        super().__init__(verbose)
        self.relabel = relabel
        self.done_iteration: int | None = None

    def _on_training_start(self) -> None:
        if self.done_iteration is None:  # a resumed run has done its first iterations
            self.done_iteration = self.relabel.iteration

    def _iteration_done(self) -> None:
        iteration = self.relabel.iteration
        if iteration > self.done_iteration:
            self.done_iteration = iteration
            check_policy_finite(self.model, iteration)
            self.on_iteration_end(iteration)

    def _on_rollout_start(self) -> None:
        self._iteration_done()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self._iteration_done()

    def on_iteration_end(self, iteration: int) -> None:
        raise NotImplementedError


def check_policy_finite(model, iteration: int) -> None:
    """Raise FloatingPointError if the policy's parameters are NaN or inf."""
    params = torch.nn.utils.parameters_to_vector(model.policy.parameters())
    if not torch.isfinite(params).all():
        raise FloatingPointError(
            f"policy parameters became NaN/inf at iteration {iteration}; the checkpoint of "
            f"iteration {iteration - 1} is kept")


class LearningCurveCallback(IterationEndCallback):
    """Every ``every`` iterations (and at the one that reaches ``steps``): the policy's
    deterministic true return over ``episodes`` episodes (seeded 500_000 + iteration),
    appended to ``curve`` in place.

    Args:
        policy_snapshot: () -> the current policy over raw observations.
        elapsed: () -> wall seconds of the run so far (earlier sessions included).
        stop_at_normalized_return: end training at the first point at or above this.
        keep_policy: () -> None, saves the policy just evaluated; ``None`` keeps none.
    """

    def __init__(self, relabel: RewardRelabelCallback, policy_snapshot: Callable[[], object],
                 env_id: str, episodes: int, every: int, steps: int, curve: list[dict],
                 elapsed: Callable[[], float], stop_at_normalized_return: float | None = None,
                 keep_policy: Callable[[], None] | None = None):
        super().__init__(relabel)
        self.policy_snapshot, self.env_id, self.episodes = policy_snapshot, env_id, episodes
        self.every, self.steps, self.curve, self.elapsed = every, steps, curve, elapsed
        self.threshold = stop_at_normalized_return
        self.keep_policy = keep_policy
        self.stop = False
        #: seconds spent evaluating in this session
        self.seconds = 0.0

    def on_iteration_end(self, iteration: int) -> None:
        if iteration % self.every and self.model.num_timesteps < self.steps:
            return
        from ifo_kit.evaluation import evaluate

        start = time.perf_counter()
        result = evaluate(self.policy_snapshot(), self.env_id, self.episodes,
                          seed=500_000 + iteration)
        self.curve.append(self.point(iteration, result))
        self.logger.record("eval/true_return", result.mean)
        if self.keep_policy is not None:
            self.keep_policy()
        self.seconds += time.perf_counter() - start
        if self.threshold is not None and self.curve[-1]["normalized_return"] >= self.threshold:
            self.stop = True

    def point(self, iteration: int, result) -> dict:
        """One learning-curve point (``result.json``'s ``learning_curve``)."""
        from ifo_kit.runs import safe_score

        relabel = self.relabel
        return {"iteration": iteration, "env_steps": int(self.model.num_timesteps),
                "true_return": result.mean,
                "normalized_return": safe_score(self.env_id, result.mean),
                "train_true_return": float(np.mean(relabel.true_returns))
                if relabel.true_returns else None,
                "learned_return": float(np.mean(relabel.learned_returns))
                if relabel.learned_returns else None,
                "loop_seconds": round(self.elapsed() - self.seconds, 2),
                **{f"disc_{key}": value for key, value in relabel.last_stats.items()}}

    def _on_step(self) -> bool:
        return not self.stop


class CheckpointCallback(IterationEndCallback):
    """After every PPO update: save ``run_state(iteration)`` to ``path``, then rewrite
    ``csv_path`` from ``log``, so it never holds a row the checkpoint does not."""

    def __init__(self, relabel: RewardRelabelCallback, path: Path,
                 run_state: Callable[[int], dict], log, csv_path: Path):
        super().__init__(relabel)
        self.path, self.run_state = Path(path), run_state
        self.log, self.csv_path = log, Path(csv_path)

    def on_iteration_end(self, iteration: int) -> None:
        save_checkpoint(self.path, self.run_state(iteration))
        self.log.save_csv(self.csv_path)
