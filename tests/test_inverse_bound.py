"""inverse_bound.state_inverse_bound: BCO's exploration, with the state instead of frames."""

import numpy as np
import pytest

from ifo_kit.experts import load_expert
from ifo_kit.research.inverse_bound import _transitions, state_inverse_bound


def test_with_the_state_the_inverse_model_labels_the_pendulum_expert():
    # InvertedPendulum: the expert's states are inside the exploration's, and the state
    # shows the action, so the labels match (measured: correlation 1.00 at 6,000 steps)
    bound = state_inverse_bound(load_expert("InvertedPendulum-v5"), "InvertedPendulum-v5",
                                steps=3000, n_expert_episodes=1, epochs=20)
    assert bound.correlation.shape == (1,)
    assert bound.correlation[0] > 0.95
    assert bound.far_share < 0.05
    assert bound.validation_mse < 0.1 * bound.action_variance
    assert bound.exploration_steps == 3000 and bound.expert_transitions == 1000


@pytest.mark.slow
def test_hoppers_expert_states_lie_outside_random_exploration():
    bound = state_inverse_bound(load_expert("Hopper-v5"), "Hopper-v5", exploration="uniform",
                                steps=2000, n_expert_episodes=1, epochs=5)
    assert bound.correlation.shape == (3,)
    assert bound.far_share > 0.9  # measured 1.00 at 20,000 and 100,000 steps
    assert bound.action_variance == pytest.approx(1 / 3, rel=0.1)  # uniform on [-1, 1]


def test_transitions_keep_the_true_last_state_of_each_episode():
    class Push:  # topples the pendulum within a few steps
        def predict(self, obs, deterministic=True):
            return np.array([3.0], np.float32), None

    states, actions, next_states = _transitions("InvertedPendulum-v5", Push(), 60, seed=0)
    assert len(states) == len(actions) == len(next_states) == 60 and (actions == 3.0).all()
    # within an episode s_{t+1} is the next row's s_t; at an episode's end it is the fallen
    # state (pole angle beyond 0.2 rad), and the next row starts from a fresh reset
    ends = np.flatnonzero(np.any(next_states[:-1] != states[1:], axis=1))
    assert len(ends) >= 2
    assert (np.abs(next_states[ends, 1]) > 0.2).all()
    assert (np.abs(states[ends + 1]) <= 0.01 + 1e-6).all()  # reset noise is +-0.01
