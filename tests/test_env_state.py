"""An env restored from a snapshot continues its episode bit for bit."""

import numpy as np
import pytest

from ifo_kit.env_state import env_state, set_env_state, set_vec_env_state, vec_env_state
from ifo_kit.envs import make_env


def _roll(env, actions):
    """Observations, rewards, ends and frame stacks of ``actions``, resetting at an end."""
    out = []
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs.copy(), reward, terminated, truncated, info.get("frame_stack")))
        if terminated or truncated:
            env.reset()
    return out


@pytest.mark.parametrize("env_id", ["InvertedPendulum-v5", "Hopper-v5",
                                    "MountainCarContinuous-v0"])
def test_restored_env_continues_the_episode_exactly(env_id):
    rng = np.random.default_rng(0)
    env = make_env(env_id, seed=3, capture=True)
    actions = rng.uniform(-1, 1, size=(60, *env.action_space.shape)).astype(np.float32)
    _roll(env, actions[:20])
    snapshot = env_state(env)
    expected = _roll(env, actions[20:])
    env.close()

    fresh = make_env(env_id, seed=99, capture=True)   # another seed: the snapshot decides
    fresh.reset()
    set_env_state(fresh, snapshot)
    got = _roll(fresh, actions[20:])
    fresh.close()
    for (obs, r, term, trunc, stack), (obs2, r2, term2, trunc2, stack2) in zip(expected, got):
        np.testing.assert_array_equal(obs, obs2)
        assert (r, term, trunc) == (r2, term2, trunc2)
        np.testing.assert_array_equal(stack, stack2)


def test_unknown_wrapper_is_refused():
    import gymnasium as gym

    class Stateful(gym.Wrapper):
        pass

    env = Stateful(make_env("InvertedPendulum-v5", seed=0))
    with pytest.raises(TypeError, match="Stateful"):
        env_state(env)


def test_vec_env_snapshot_round_trips_through_a_checkpoint(tmp_path):
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ifo_kit.runs import load_checkpoint, save_checkpoint

    def build():
        venv = DummyVecEnv([lambda: Monitor(make_env("Hopper-v5", capture=True))])
        venv.seed(5)
        venv.reset()
        return venv

    venv = build()
    actions = np.random.default_rng(1).uniform(-1, 1, (40, 1, 3)).astype(np.float32)
    for action in actions[:15]:
        venv.step(action)
    save_checkpoint(tmp_path / "c.pt", {"envs": vec_env_state(venv)})
    expected = [venv.step(a) for a in actions[15:]]
    other = build()
    set_vec_env_state(other, load_checkpoint(tmp_path / "c.pt")["envs"])
    got = [other.step(a) for a in actions[15:]]
    for (obs, rew, done, infos), (obs2, rew2, done2, infos2) in zip(expected, got):
        np.testing.assert_array_equal(obs, obs2)
        np.testing.assert_array_equal(rew, rew2)
        np.testing.assert_array_equal(done, done2)
        assert ("episode" in infos[0]) == ("episode" in infos2[0])
        if "episode" in infos[0]:   # Monitor's return of an episode begun before the snapshot
            assert infos[0]["episode"]["r"] == infos2[0]["episode"]["r"]


def test_a_classic_control_state_keeps_its_dtype():
    # MountainCar steps in float32: restored as float64, every later step would differ in
    # the last bits, and PPO amplifies such differences into another run
    env = make_env("MountainCarContinuous-v0", seed=0)
    env.step(np.array([0.5], dtype=np.float32))
    fresh = make_env("MountainCarContinuous-v0", seed=1)
    set_env_state(fresh, env_state(env))
    assert fresh.unwrapped.state.dtype == env.unwrapped.state.dtype == np.float32
    np.testing.assert_array_equal(fresh.unwrapped.state, env.unwrapped.state)
