"""ifo_kit.rewards: every reward model follows the RewardModel protocol."""

import numpy as np
import pytest

from ifo_kit.discriminator import DiscriminatorTrainer
from ifo_kit.logs import IterationLog
from ifo_kit.rewards import (ConstantReward, DiscriminatorReward, RewardModel,
                             TransitionReward, constant_reward_sign)
from ifo_kit.runs import ImitationConfig


def _stacks(n: int, value: int) -> np.ndarray:
    return np.full((n, 4, 64, 64), value, np.uint8)


def test_the_video_discriminator_reward_follows_the_protocol():
    model = DiscriminatorReward(DiscriminatorTrainer(_stacks(64, 0), seed=0))
    assert isinstance(model, RewardModel) and model.info_keys == ("frame_stack", "frame_index")
    batch = {"frame_stack": _stacks(32, 255), "frame_index": np.arange(32)}
    stats = model.update(batch)
    assert {"loss", "acc_expert", "acc_imitator"} <= set(stats)
    reward = model.reward(batch)
    assert reward.shape == (32,) and reward.dtype == np.float32 and (reward > 0).all()


@pytest.mark.parametrize("env_id, sign", [("MountainCarContinuous-v0", -1.0),
                                          ("Hopper-v5", 1.0), ("Walker2d-v5", 1.0),
                                          ("InvertedDoublePendulum-v5", 1.0),
                                          ("HalfCheetah-v5", 1.0)])
def test_constant_reward_has_the_sign_of_the_domain(env_id, sign):
    model = ConstantReward(constant_reward_sign(env_id))
    assert isinstance(model, RewardModel) and model.update({}) == {}
    reward = model.reward({"frame_index": np.arange(5)})
    assert reward.dtype == np.float32 and reward.tolist() == [sign] * 5
    restored = ConstantReward()
    restored.load_state_dict(model.state_dict())
    assert restored.value == sign


def test_the_oracle_reward_follows_the_protocol():
    from ifo_kit.demos import DemoSet, PrivilegedData

    rng = np.random.default_rng(0)
    states, actions = rng.normal(size=(51, 4)), rng.uniform(-1, 1, size=(50, 1))
    demos = DemoSet("InvertedPendulum-v5", [np.zeros((51, 64, 64), np.uint8)], np.zeros(1),
                    PrivilegedData([states], [actions]))
    model = TransitionReward(demos, ImitationConfig(env_id="InvertedPendulum-v5"), "gail")
    assert isinstance(model, RewardModel) and model.info_keys == ("state", "action")
    batch = {"state": rng.normal(size=(40, 4)) + 3, "action": rng.uniform(-1, 1, (40, 1))}
    assert "loss" in model.update(batch)
    reward = model.reward(batch)
    assert reward.shape == (40,) and reward.dtype == np.float32 and (reward > 0).all()


def test_iteration_log_writes_one_row_per_dump_with_all_columns(tmp_path):
    log = IterationLog([{"a": 1}])
    log.write({"a": np.float32(2.5), "b": "x,y"}, {"b": None})
    log.write({"a": 3, "hidden": 1}, {"hidden": ("csv",)})
    log.save_csv(tmp_path / "progress.csv")
    assert (tmp_path / "progress.csv").read_text() == 'a,b\n1,\n2.5,"x,y"\n3,\n'
    assert type(log.rows[1]["a"]) is float  # plain data, for the checkpoint
