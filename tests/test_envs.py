import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from ifo_kit import frame_stacks, make_env
from ifo_kit.domains import PAPER_DOMAINS
from ifo_kit.envs import stack_offsets


@pytest.mark.parametrize("env_id", PAPER_DOMAINS)
def test_frames_are_64x64_uint8_and_deterministic(env_id):
    env_a, env_b = make_env(env_id, seed=3), make_env(env_id, seed=3)
    for _ in range(5):
        action = env_a.action_space.sample()
        env_a.step(action)
        env_b.step(action)
    frame_a, frame_b = env_a.render(), env_b.render()
    assert frame_a.shape == (64, 64) and frame_a.dtype == np.uint8
    np.testing.assert_array_equal(frame_a, frame_b)
    assert frame_a.std() > 5, "the frame should show something, not a flat image"
    env_a.close()
    env_b.close()


def test_frame_changes_when_the_state_changes():
    env = make_env("InvertedDoublePendulum-v5", seed=0)
    first = env.render()
    for _ in range(15):
        env.step(np.array([1.0]))
    assert np.abs(env.render().astype(int) - first).sum() > 500


def test_double_pendulum_fills_the_frame():
    # The gymnasium default view makes the poles a few pixels tall; the kit's must not.
    env = make_env("InvertedDoublePendulum-v5", seed=0)
    frame = env.render().astype(int)
    background = np.median(frame)
    rows = np.where((np.abs(frame - background) > 20).any(axis=1))[0]
    assert rows.max() - rows.min() > 30, f"pendulum spans only {rows.max() - rows.min()} rows"


def test_floor_pattern_visible_under_tracking_camera():
    env = make_env("HalfCheetah-v5", seed=0)
    bottom = env.render()[48:]
    assert bottom.max() - bottom.min() > 100, "the checker floor should be visible"


def test_make_env_on_an_id_outside_the_six():
    env = make_env("Swimmer-v5", seed=0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    frame = env.render()
    assert frame.shape == (64, 64) and frame.dtype == np.uint8


def test_make_env_rejects_unknown_ids_and_kwargs():
    with pytest.raises(ValueError, match="'NoSuchEnv-v0' is not a registered gymnasium"):
        make_env("NoSuchEnv-v0")
    with pytest.raises(ValueError, match="did you mean 'Hopper-v5'"):
        make_env("Hopper-v9")
    with pytest.raises(ValueError, match="no_such_kwarg"):
        make_env("Hopper-v5", no_such_kwarg=1)
    with pytest.raises(ValueError, match="cannot render it; the kit supports .*"
                                         "MountainCarContinuous-v0"):
        make_env("CartPole-v1")
    with pytest.raises(ValueError, match=r"discrete actions \(Discrete\(3\)\)"):
        make_env("MountainCar-v0")


def test_frame_stacks_padding_and_shape():
    frames = np.arange(6)[:, None, None] * np.ones((6, 2, 2), dtype=np.uint8)  # o_0..o_5
    stacks = frame_stacks(frames)
    assert stacks.shape == (5, 4, 2, 2)
    firsts = stacks[:, :, 0, 0]
    np.testing.assert_array_equal(firsts[0], [0, 0, 0, 1])
    np.testing.assert_array_equal(firsts[1], [0, 0, 1, 2])
    np.testing.assert_array_equal(firsts[2], [0, 1, 2, 3])
    np.testing.assert_array_equal(firsts[4], [2, 3, 4, 5])
    with pytest.raises(ValueError):
        frame_stacks(frames[:1])


def test_a_stack_stride_spaces_the_frames_and_keeps_the_newest_and_the_clamping():
    frames = np.arange(12)[:, None, None] * np.ones((12, 2, 2), dtype=np.uint8)  # o_0..o_11
    np.testing.assert_array_equal(stack_offsets(1), [-2, -1, 0, 1])
    np.testing.assert_array_equal(stack_offsets(3), [-8, -5, -2, 1])
    firsts = frame_stacks(frames, stride=3)[:, :, 0, 0]
    np.testing.assert_array_equal(firsts[0], [0, 0, 0, 1])      # clamped to o_0
    np.testing.assert_array_equal(firsts[4], [0, 0, 2, 5])
    np.testing.assert_array_equal(firsts[10], [2, 5, 8, 11])    # 3 steps between frames
    np.testing.assert_array_equal(frame_stacks(frames, stride=1), frame_stacks(frames))
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="stack_stride"):
            frame_stacks(frames, stride=bad)
    with pytest.raises(ValueError, match="not both"):
        make_env("HalfCheetah-v5", render_substeps=5, stack_stride=2)


def _run_until_terminal(env_id, seed, actions):
    """Plain env: the frames o_0..o_T of the first episode under ``actions``."""
    env = make_env(env_id)
    env.reset(seed=seed)
    frames = [env.render()]
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        frames.append(env.render())
        if terminated or truncated:
            return np.stack(frames)
    raise AssertionError("episode did not end")


@pytest.mark.parametrize("stride", [1, 3])
def test_no_frame_recorded_after_auto_reset(stride):
    env_id, seed = "InvertedPendulum-v5", 7
    actions = [np.array([2.0])] * 200  # pushes the pole over within a few dozen steps
    reference = _run_until_terminal(env_id, seed, actions)
    venv = DummyVecEnv([lambda: make_env(env_id, capture=True, stack_stride=stride)])
    venv.seed(seed)
    venv.reset()
    reset_frame = venv.reset_infos[0]["frame"]
    np.testing.assert_array_equal(reset_frame, reference[0])
    stacks = []
    for action in actions:
        _, _, dones, infos = venv.step(np.array([action]))
        stacks.append(infos[0]["frame_stack"])
        if dones[0]:
            break
    assert dones[0], "the vectorised episode should end like the plain one"
    # Every stack, the terminal one included, is built from this episode's own frames.
    np.testing.assert_array_equal(np.stack(stacks), frame_stacks(reference, stride))
    # The auto-reset frame is a new episode's o_0, not the terminal frame.
    new_reset = venv.reset_infos[0]["frame"]
    assert not np.array_equal(new_reset, reference[-1])
    _, _, _, infos = venv.step(np.array([actions[0]]))
    first = infos[0]["frame_stack"]
    np.testing.assert_array_equal(first[:3], np.stack([new_reset] * 3))


def test_render_substeps_keep_the_dynamics_and_render_between_control_steps():
    plain = make_env("HalfCheetah-v5", seed=0)
    fine = make_env("HalfCheetah-v5", seed=0, render_substeps=5)
    obs_plain, _ = plain.reset(seed=0)
    obs_fine, info = fine.reset(seed=0)
    rng = np.random.default_rng(0)
    frames = [info["frame"]]
    for _ in range(20):
        action = rng.uniform(-1, 1, 6)
        obs_plain, r_plain, *_ = plain.step(action)
        obs_fine, r_fine, _, _, info = fine.step(action)
        np.testing.assert_allclose(obs_fine, obs_plain, atol=1e-9)
        assert r_fine == pytest.approx(r_plain)  # the mean of rate rewards is the rate
        assert info["frames"].shape == (5, 64, 64)
        frames.extend(info["frames"])
        np.testing.assert_array_equal(info["frame_stack"], np.stack(frames[-4:]))
    assert info["frame_index"] == 100
    # consecutive inner frames move less than consecutive control-step frames
    inner = np.abs(np.diff(np.stack(frames[-6:]).astype(int), axis=0)).mean()
    outer = np.abs(np.diff(np.stack(frames[-11::5]).astype(int), axis=0)).mean()
    assert inner < outer


def test_render_substeps_must_divide_the_frame_skip():
    with pytest.raises(ValueError, match=r"possible values: \[1, 5\]"):
        make_env("HalfCheetah-v5", render_substeps=3)
    with pytest.raises(ValueError, match="frame_skip"):
        make_env("MountainCarContinuous-v0", render_substeps=2)


def test_substep_demos_give_the_imitators_stacks_even_when_an_episode_ends_mid_step(tmp_path):
    from ifo_kit.demos import load_demos, record_demos
    from ifo_kit.evaluation import RandomPolicy

    env_id, k = "Hopper-v5", 2  # random Hopper falls within tens of steps
    env = make_env(env_id, render_substeps=k)
    demos = record_demos(RandomPolicy(env.action_space, seed=3), env_id, 2, seed=7,
                         progress=False, render_substeps=k)
    assert demos.frames_per_step == k
    assert [len(v) for v in demos.videos] == [k * n + 1 for n in demos.lengths]
    loaded = load_demos(demos.save(tmp_path / "d.npz"))
    assert loaded.frames_per_step == k and loaded.lengths == demos.lengths
    # the same actions online: the env's stacks equal the saved video's stacks
    policy, online = RandomPolicy(env.action_space, seed=3), []
    for episode in range(2):
        obs, _ = env.reset(seed=7 + episode)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            online.append(info["frame_stack"])
            done = terminated or truncated
    np.testing.assert_array_equal(np.stack(online), loaded.video_only().stacks())


def test_kit_env_passes_gymnasium_env_checker_and_reports_rgb_array():
    import warnings

    from gymnasium.utils.env_checker import check_env

    env = make_env("InvertedPendulum-v5", capture=True, transitions=True)
    assert env.render_mode == "rgb_array"
    assert env.metadata["render_modes"] == ["rgb_array"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)  # re-makes the env from env.spec for every render mode
    # What check_env still remarks on is by design: the kit's wrappers, IP's [-3, 3]
    # action range and unbounded velocities, and grayscale frames without a colour axis.
    expected = ("different from the unwrapped", "symmetric and normalized",
                "infinity", "three axes")
    unexpected = [str(w.message) for w in caught
                  if not any(text in str(w.message) for text in expected)]
    assert not unexpected, unexpected


@pytest.mark.parametrize("kwargs", [dict(capture=True, transitions=True),
                                    dict(observation="pixels"),
                                    dict(render_substeps=5), dict(stack_stride=3)])
def test_gymnasium_make_of_the_spec_rebuilds_the_same_kit_env(kwargs):
    env_id = "HalfCheetah-v5" if "render_substeps" in kwargs else "InvertedPendulum-v5"
    env = make_env(env_id, **kwargs)
    copy = gym.make(env.spec)
    assert [w.name for w in copy.spec.additional_wrappers] == \
        [w.name for w in env.spec.additional_wrappers]
    obs_a, _ = env.reset(seed=4)
    obs_b, _ = copy.reset(seed=4)
    np.testing.assert_array_equal(obs_a, obs_b)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    info_a, info_b = env.step(action)[-1], copy.step(action)[-1]
    np.testing.assert_array_equal(info_a["frame_stack"], info_b["frame_stack"])
    assert copy.render().shape == (64, 64)


def test_camera_override_changes_the_frame_and_the_default_is_the_domains():
    from ifo_kit.domains import get_spec

    env_id = "InvertedDoublePendulum-v5"
    default = make_env(env_id, seed=0).render()
    same = make_env(env_id, seed=0, camera=get_spec(env_id).camera).render()
    np.testing.assert_array_equal(default, same)
    side = make_env(env_id, seed=0, camera={"azimuth": 150.0, "elevation": -25.0})
    assert side.get_wrapper_attr("camera") == dataclasses.replace(
        get_spec(env_id).camera, azimuth=150.0, elevation=-25.0)
    moved = side.render()
    assert moved.shape == (64, 64) and moved.std() > 5
    assert np.abs(moved.astype(int) - default).mean() > 2, "another viewpoint, another frame"
    rebuilt = gym.make(gym.envs.registration.EnvSpec.from_json(side.spec.to_json()))
    rebuilt.reset(seed=0)
    np.testing.assert_array_equal(rebuilt.render(), moved)  # the viewpoint is in the spec
    far = make_env(env_id, seed=0, camera={"distance": 6.0}).render()
    # from farther away the poles cover fewer pixels
    background = np.median(default)
    assert (np.abs(far.astype(int) - background) > 20).sum() < \
        (np.abs(default.astype(int) - background) > 20).sum()


def test_robot_colour_changes_the_robot_not_the_floor_nor_the_physics():
    env_id = "Hopper-v5"
    default_env = make_env(env_id, seed=0)
    white_env = make_env(env_id, seed=0, camera={"robot_rgb": (1.0, 1.0, 1.0)})
    black_env = make_env(env_id, seed=0, camera={"robot_rgb": [0.0, 0.0, 0.0]})  # JSON lists too
    default, white, black = (e.render().astype(int) for e in (default_env, white_env, black_env))
    changed = np.abs(white - black) > 5
    assert changed.sum() > 20, "the robot's pixels change with its colour"
    assert changed[-8:].sum() == 0, "the floor in the bottom rows does not"
    assert white[changed].mean() > default[changed].mean() > black[changed].mean()
    action = np.full(default_env.action_space.shape, 0.3, dtype=np.float32)
    np.testing.assert_array_equal(default_env.step(action)[0], white_env.step(action)[0])
    rebuilt = gym.make(gym.envs.registration.EnvSpec.from_json(white_env.spec.to_json()))
    rebuilt.reset(seed=0)
    assert rebuilt.get_wrapper_attr("camera").robot_rgb == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="robot_rgb must be 3 numbers"):
        make_env(env_id, camera={"robot_rgb": (2.0, 0.0, 0.0)}).render()


def test_camera_override_is_checked():
    with pytest.raises(ValueError, match="unknown camera field"):
        make_env("Hopper-v5", camera={"zoom": 2})
    with pytest.raises(ValueError, match="2-D renderer"):
        make_env("MountainCarContinuous-v0", camera={"azimuth": 0.0})
    with pytest.raises(TypeError, match="CameraSpec"):
        make_env("Hopper-v5", camera=45)
