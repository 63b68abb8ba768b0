import numpy as np
import pytest

from ifo_kit import evaluate, make_env, normalized_score
from ifo_kit.evaluation import EvalResult, RandomPolicy


def test_normalized_score_arithmetic():
    assert normalized_score("X", 100.0, expert_return=100.0, random_return=-20.0) == 1.0
    assert normalized_score("X", -20.0, expert_return=100.0, random_return=-20.0) == 0.0
    np.testing.assert_allclose(
        normalized_score("X", np.array([40.0, 160.0]), expert_return=100.0,
                         random_return=-20.0), [0.5, 1.5])
    with pytest.raises(ValueError):
        normalized_score("X", 1.0, expert_return=0.0, random_return=0.0)
    with pytest.raises(KeyError, match="NoSuchEnv"):
        normalized_score("NoSuchEnv-v0", 1.0)


def test_stderr():
    result = EvalResult(np.array([1.0, 2.0, 3.0, 4.0]), np.ones(4))
    assert result.mean == 2.5
    assert result.stderr == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)


def test_evaluate_is_seeded_and_counts_episodes():
    env = make_env("InvertedPendulum-v5")
    a = evaluate(RandomPolicy(env.action_space, seed=1), "InvertedPendulum-v5", 5, seed=3)
    b = evaluate(RandomPolicy(env.action_space, seed=1), "InvertedPendulum-v5", 5, seed=3)
    assert a.n_episodes == 5
    np.testing.assert_array_equal(a.returns, b.returns)
    with pytest.raises(ValueError):
        evaluate(RandomPolicy(env.action_space), "InvertedPendulum-v5", 0)
