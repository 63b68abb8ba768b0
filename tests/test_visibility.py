"""visibility.action_visibility: is an action visible in the next 64x64 frame?"""

import numpy as np
import pytest

from ifo_kit.experts import load_expert
from ifo_kit.research.visibility import action_visibility


class ConstantPolicy:
    """The same action at every step."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, obs, deterministic=True):
        return self.action.copy(), None


@pytest.mark.parametrize("env_id, action", [
    ("InvertedPendulum-v5", [0.5]),
    ("Hopper-v5", [0.8, -0.8, 0.8]),
    ("MountainCarContinuous-v0", [1.0]),
])
def test_the_reference_branch_restores_the_state(env_id, action):
    # with the policy's own action as the reference, both next frames come from the same
    # state and action: any difference would mean the state was not restored
    result = action_visibility(ConstantPolicy(action), env_id, n_episodes=1,
                               reference_action=np.asarray(action), max_steps=40)
    assert result.transitions > 0
    assert result.invisible_share == 1.0
    assert result.action_gray_change == 0.0
    assert result.step_gray_change > 0  # the frames do move


def test_a_full_push_shows_where_the_expert_does_not():
    # InvertedPendulum: a push of 3 (the box's edge) changes the next frame on every
    # transition; the shipped expert's tiny actions (mean |a| ~0.001) mostly do not
    # (measured over this episode: 0.84 of transitions identical to a zero action's)
    push = action_visibility(ConstantPolicy([3.0]), "InvertedPendulum-v5", n_episodes=2)
    assert push.invisible_share == 0.0
    assert push.changed_pixels_median > 50
    expert = action_visibility(load_expert("InvertedPendulum-v5"), "InvertedPendulum-v5",
                               n_episodes=1, seed=123)
    assert expert.transitions == 1000
    assert expert.mean_abs_action < 0.01
    assert expert.invisible_share > 0.5
    assert expert.changed_pixels_median == 0


def test_relative_change_is_the_actions_share_of_a_steps_change():
    result = action_visibility(ConstantPolicy([0.8, -0.8, 0.8]), "Hopper-v5", n_episodes=1,
                               max_steps=20)
    assert 0 < result.relative_change < 1
    assert result.relative_change == pytest.approx(
        result.action_gray_change / result.step_gray_change)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="shape"):
        action_visibility(ConstantPolicy([0.0]), "InvertedPendulum-v5",
                          reference_action=np.zeros(2), max_steps=2)
    with pytest.raises(ValueError, match="n_episodes"):
        action_visibility(ConstantPolicy([0.0]), "InvertedPendulum-v5", n_episodes=0)
