"""Evaluation episodes, standard errors and the normalised score.

Normalised score (the paper's metric): ``(R - R_random) / (R_expert - R_random)``, so the
shipped expert scores 1.0 and a uniformly random policy 0.0. The constants are measured
by ``python -m ifo_kit references`` and stored in ``pretrained/reference_returns.json``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ifo_kit.runs import atomic_write_json

REFERENCE_FILE = Path(__file__).parent / "pretrained" / "reference_returns.json"


@dataclass
class EvalResult:
    """Returns of ``n_episodes`` evaluation episodes.

    Attributes:
        returns: (n_episodes,) undiscounted true return of each episode.
        lengths: (n_episodes,) steps of each episode.
    """

    returns: np.ndarray
    lengths: np.ndarray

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
        """Standard error of the mean: std / sqrt(n)."""
        return self.std / math.sqrt(len(self.returns)) if len(self.returns) > 1 else 0.0


class RandomPolicy:
    """Uniform random actions from the action space: the 0.0 of the normalised score."""

    def __init__(self, action_space, seed: int | None = None):
        self.action_space = action_space
        self.action_space.seed(seed)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """SB3's ``predict`` contract: (a uniformly random action, None)."""
        return self.action_space.sample(), None


class ZeroActionPolicy:
    """The all-zeros action at every step: "doing nothing", the level a clone of
    uninformative labels sits at (BCO's floor), beside the random policy's 0.0."""

    def __init__(self, action_space):
        self.action = np.zeros(action_space.shape, action_space.dtype)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """SB3's ``predict`` contract: (zeros of the action's shape, None)."""
        return self.action.copy(), None


def zero_action_level(env_id: str, n_episodes: int = 50, seed: int = 0) -> tuple[float, float]:
    """(mean, standard error) of the normalised score of :class:`ZeroActionPolicy`
    over ``n_episodes`` (deterministic: the spread comes from the reset states)."""
    from ifo_kit.envs import make_env

    env = make_env(env_id)
    action_space = env.action_space
    env.close()
    result = evaluate(ZeroActionPolicy(action_space), env_id, n_episodes, seed)
    scores = EvalResult(normalized_score(env_id, result.returns), result.lengths)
    return scores.mean, scores.stderr


def evaluate(policy, env_id: str, n_episodes: int = 100, seed: int = 0,
             deterministic: bool = True, env_kwargs: dict | None = None) -> EvalResult:
    """Run ``n_episodes`` full episodes of ``policy`` on the true reward.

    Args:
        policy: anything with ``predict(obs, deterministic) -> (action, _)`` over raw obs.
        env_id: gymnasium id (the default time limit applies: truncation ends an episode).
        seed: episode i is reset with seed ``seed + i``, so results repeat exactly.
    """
    from ifo_kit.envs import make_env

    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    observation = getattr(policy, "observation", "state")  # what the policy reads
    env = make_env(env_id, observation=observation, **(env_kwargs or {}))
    returns, lengths = [], []
    for episode in range(n_episodes):
        obs, _ = env.reset(seed=seed + episode)
        total, steps, done = 0.0, 0, False
        while not done:
            action, _ = policy.predict(obs, deterministic=deterministic)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated
        returns.append(total)
        lengths.append(steps)
    env.close()
    return EvalResult(np.array(returns), np.array(lengths))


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
    """``(R - R_random) / (R_expert - R_random)``: expert 1.0, random 0.0.

    Args:
        env_id: selects the stored constants unless both are given explicitly.
        returns: a float or array of returns.

    Returns:
        float or np.ndarray, same shape as ``returns``.
    """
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
