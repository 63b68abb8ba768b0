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


def test_doing_nothing_has_its_own_level_on_each_kind_of_domain():
    from ifo_kit.evaluation import ZeroActionPolicy, load_references, zero_action_level

    env = make_env("Hopper-v5")
    action, _ = ZeroActionPolicy(env.action_space).predict(np.zeros(11))
    assert action.shape == (3,) and not action.any()
    # MountainCar: no action costs nothing and never reaches the flag, return exactly 0,
    # which normalises above 0 because the random policy pays for its actions
    ref = load_references()["MountainCarContinuous-v0"]
    mean, stderr = zero_action_level("MountainCarContinuous-v0", n_episodes=2)
    assert mean == pytest.approx(-ref.random_return / (ref.expert_return - ref.random_return))
    assert stderr == 0.0
    # InvertedPendulum: an unpushed pole falls, a little later than under random pushes
    mean, stderr = zero_action_level("InvertedPendulum-v5", n_episodes=20)
    assert 0.005 < mean < 0.05 and stderr > 0


def test_evaluate_tells_a_fall_from_the_time_limit():
    from ifo_kit.evaluation import ZeroActionPolicy, episode_summary

    # an unpushed pole falls: every episode is ended by the env, well before 1000 steps
    env = make_env("InvertedPendulum-v5")
    fallen = evaluate(ZeroActionPolicy(env.action_space), "InvertedPendulum-v5", 3, seed=0)
    assert fallen.terminated.dtype == bool and fallen.terminated.all()
    assert fallen.terminated_fraction == 1.0 and fallen.lengths.max() < 1000
    # MountainCar's car never reaches the flag doing nothing: every episode is truncated
    env = make_env("MountainCarContinuous-v0")
    stuck = evaluate(ZeroActionPolicy(env.action_space), "MountainCarContinuous-v0", 2)
    assert not stuck.terminated.any() and stuck.terminated_fraction == 0.0
    summary = episode_summary(stuck, "MountainCarContinuous-v0")
    assert summary["time_limit"] == 999 and summary["at_time_limit"] == 2
    assert summary["terminated"] == 0 and summary["length_min"] == 999
    summary = episode_summary(fallen, "InvertedPendulum-v5")
    assert summary["terminated"] == 3 and summary["at_time_limit"] == 0
    assert summary["normalized_score"] == pytest.approx(
        float(np.mean(normalized_score("InvertedPendulum-v5", fallen.returns))))
    # a result made by hand does not say how its episodes ended
    assert np.isnan(EvalResult(np.ones(2), np.ones(2)).terminated_fraction)
    with pytest.raises(ValueError, match="how its episodes ended"):
        episode_summary(EvalResult(np.ones(2), np.ones(2)), "InvertedPendulum-v5")


def test_a_run_record_carries_the_share_of_episodes_that_ended_early():
    from ifo_kit.results import record_to_row
    from ifo_kit.runs import ImitationConfig, result_record

    evaluation = EvalResult(np.array([1000.0, 80.0, 1000.0, 60.0]),
                            np.array([1000, 80, 1000, 60]), np.array([False, True, False, True]))
    record = result_record(ImitationConfig(env_id="InvertedPendulum-v5"), 10, "quick",
                           evaluation, 512, 1, 1.0, [])
    assert record["eval_terminated_fraction"] == 0.5
    assert record_to_row(record)["eval_terminated_fraction"] == 0.5
