"""Evaluation episodes, standard errors and the normalised score.

Normalised score (the paper's metric): ``(R - R_random) / (R_expert - R_random)``, so the
shipped expert scores 1.0 and a uniformly random policy 0.0; the constants are measured
by ``python -m ifo_kit references`` (``pretrained/reference_returns.json``).
:class:`EvalResult` also records whether each episode *terminated* (a fall, the goal) or
ran to the time limit.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ifo_kit.files import atomic_write_json

REFERENCE_FILE = Path(__file__).parent / "pretrained" / "reference_returns.json"

#: the reset seed of a run's final evaluation (episode i: ``FINAL_EVAL_SEED + i``), far
#: from the seeds training and the learning curve use
FINAL_EVAL_SEED = 900_000


@dataclass
class EvalResult:
    """Returns of ``n_episodes`` evaluation episodes.

    Attributes:
        returns: (n_episodes,) undiscounted true return of each episode.
        lengths: (n_episodes,) steps of each episode.
        terminated: (n_episodes,) bool, True where the env ended the episode before the
            time limit; ``None`` when not recorded.
    """

    returns: np.ndarray
    lengths: np.ndarray
    terminated: np.ndarray | None = None

    @property
    def n_episodes(self) -> int:
        return int(len(self.returns))

    @property
    def mean(self) -> float:
        return float(np.mean(self.returns))

    @property
    def std(self) -> float:
        return float(np.std(self.returns, ddof=1)) if len(self.returns) > 1 else 0.0

    @property
    def stderr(self) -> float:
        """std / sqrt(n)."""
        return self.std / math.sqrt(len(self.returns)) if len(self.returns) > 1 else 0.0

    @property
    def terminated_fraction(self) -> float:
        """Fraction of episodes the env ended before the time limit (nan if not recorded)."""
        if self.terminated is None or len(self.terminated) == 0:
            return float("nan")
        return float(np.mean(self.terminated))


class RandomPolicy:
    """Uniform random actions from the action space: the 0.0 of the normalised score."""

    def __init__(self, action_space, seed: int | None = None):
        self.action_space = action_space
        self.action_space.seed(seed)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """(a uniformly random action, None)."""
        return self.action_space.sample(), None


class ZeroActionPolicy:
    """The all-zeros action at every step ("doing nothing", BCO's floor)."""

    def __init__(self, action_space):
        self.action = np.zeros(action_space.shape, action_space.dtype)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """(zeros of the action's shape, None)."""
        return self.action.copy(), None


def zero_action_level(env_id: str, n_episodes: int = 50, seed: int = 0) -> tuple[float, float]:
    """(mean, standard error) of :class:`ZeroActionPolicy`'s normalised score over
    ``n_episodes``."""
    from ifo_kit.envs import make_env

    env = make_env(env_id)
    action_space = env.action_space
    env.close()
    result = evaluate(ZeroActionPolicy(action_space), env_id, n_episodes, seed)
    scores = EvalResult(normalized_score(env_id, result.returns), result.lengths,
                        result.terminated)
    return scores.mean, scores.stderr


def evaluate(policy, env_id: str, n_episodes: int = 100, seed: int = 0,
             deterministic: bool = True, env_kwargs: dict | None = None) -> EvalResult:
    """Run ``n_episodes`` full episodes of ``policy`` (``predict(obs, deterministic)``
    over raw observations; its ``observation`` attribute picks the env's) on the true
    reward; episode i is reset with ``seed + i``."""
    from ifo_kit.envs import make_env

    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    observation = getattr(policy, "observation", "state")  # what the policy reads
    env = make_env(env_id, observation=observation, **(env_kwargs or {}))
    returns, lengths, ended = [], [], []
    for episode in range(n_episodes):
        obs, _ = env.reset(seed=seed + episode)
        total, steps, terminated, truncated = 0.0, 0, False, False
        while not (terminated or truncated):
            action, _ = policy.predict(obs, deterministic=deterministic)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            steps += 1
        returns.append(total)
        lengths.append(steps)
        # a fall on the last allowed step counts as terminated
        ended.append(bool(terminated))
    env.close()
    return EvalResult(np.array(returns), np.array(lengths), np.array(ended, dtype=bool))


def episode_summary(result: EvalResult, env_id: str) -> dict:
    """What ``python -m ifo_kit evaluate`` prints, as plain numbers: ``n_episodes``,
    ``normalized_score`` and its ``_stderr`` (nan without reference returns),
    ``return_mean``, ``return_stderr``, ``length_min``/``_median``/``_max`` (steps),
    ``time_limit`` (None if none), ``terminated`` and ``at_time_limit`` (episode counts)."""
    import gymnasium as gym

    if result.terminated is None:
        raise ValueError("this EvalResult does not record how its episodes ended; "
                         "make it with evaluate()")
    try:
        scores = EvalResult(normalized_score(env_id, result.returns), result.lengths)
        score, score_se = scores.mean, scores.stderr
    except KeyError:
        score = score_se = float("nan")
    time_limit = gym.spec(env_id).max_episode_steps
    lengths = np.asarray(result.lengths)
    terminated = np.asarray(result.terminated, dtype=bool)
    return {"n_episodes": result.n_episodes, "normalized_score": score,
            "normalized_score_stderr": score_se, "return_mean": result.mean,
            "return_stderr": result.stderr, "length_min": int(lengths.min()),
            "length_median": float(np.median(lengths)), "length_max": int(lengths.max()),
            "time_limit": time_limit, "terminated": int(terminated.sum()),
            "at_time_limit": int(((lengths == time_limit) & ~terminated).sum())
            if time_limit else 0}


@dataclass
class Reference:
    """Expert and random returns of one domain (means over ``n_episodes`` each)."""

    env_id: str
    expert_return: float
    random_return: float
    expert_stderr: float = 0.0
    random_stderr: float = 0.0
    n_episodes: int = 0


def load_references(path: Path = REFERENCE_FILE) -> dict[str, Reference]:
    if not path.exists():
        return {}
    return {k: Reference(**v) for k, v in json.loads(path.read_text()).items()}


def save_reference(reference: Reference, path: Path = REFERENCE_FILE) -> None:
    table = {k: asdict(v) for k, v in load_references(path).items()}
    table[reference.env_id] = asdict(reference)
    atomic_write_json(path, dict(sorted(table.items())))


def normalized_score(env_id: str, returns, expert_return: float | None = None,
                     random_return: float | None = None):
    """``(R - R_random) / (R_expert - R_random)`` of a float or array ``returns`` (same
    shape back); the constants are ``env_id``'s stored ones unless both are given."""
    if expert_return is None or random_return is None:
        refs = load_references()
        if env_id not in refs:
            raise KeyError(f"no reference returns for {env_id!r} (known: {sorted(refs)}); "
                           "pass expert_return and random_return explicitly")
        ref = refs[env_id]
        expert_return = ref.expert_return if expert_return is None else expert_return
        random_return = ref.random_return if random_return is None else random_return
    span = expert_return - random_return
    if span <= 0:
        raise ValueError(f"expert return {expert_return} must exceed random return "
                         f"{random_return} for a normalised score")
    score = (np.asarray(returns, dtype=float) - random_return) / span
    return float(score) if score.ndim == 0 else score


def measure_reference(env_id: str, expert, n_episodes: int = 100, seed: int = 0) -> Reference:
    """Measure expert and random returns over ``n_episodes`` each."""
    from ifo_kit.envs import make_env

    expert_result = evaluate(expert, env_id, n_episodes, seed=seed)
    env = make_env(env_id)
    random_result = evaluate(RandomPolicy(env.action_space, seed=seed), env_id, n_episodes,
                             seed=seed)
    env.close()
    return Reference(env_id, expert_result.mean, random_result.mean, expert_result.stderr,
                     random_result.stderr, n_episodes)
