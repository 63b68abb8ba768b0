"""The oracle references (GAIL, state-only GAIfO under PPO and under SAC): privileged data
plumbing and learning."""

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from ifo_kit import load_expert, make_env
from ifo_kit.demos import record_demos
from ifo_kit.evaluation import RandomPolicy
from ifo_kit.train import ImitationConfig, train_imitator
from ifo_kit.rewards import TransitionReward, expert_batch, expert_features

ENV = "InvertedPendulum-v5"


@pytest.fixture(scope="module")
def expert_demos():
    return record_demos(load_expert(ENV), ENV, 3, seed=100_000, progress=False)


def _random_batch(n: int, seed: int = 0) -> dict:
    env = make_env(ENV, seed=seed, transitions=True)
    policy = RandomPolicy(env.action_space, seed=seed)
    obs, _ = env.reset(seed=seed)
    batch = {"state": [], "action": [], "next_state": []}
    while len(batch["state"]) < n:
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        for key in batch:
            batch[key].append(info[key])
        if terminated or truncated:
            obs, _ = env.reset()
    return {key: np.stack(value) for key, value in batch.items()}


def test_transition_info_survives_the_vecenv_auto_reset():
    venv = DummyVecEnv([lambda: make_env(ENV, transitions=True)])
    venv.seed(0)
    obs = venv.reset()
    for _ in range(500):  # a zero force lets the pole fall within a few dozen steps
        previous = obs[0].copy()
        obs, _, dones, infos = venv.step(np.zeros((1, 1)))
        info = infos[0]
        np.testing.assert_allclose(info["state"], previous)
        assert info["action"].shape == (1,) and info["action"].dtype == np.float32
        if dones[0]:
            # the true last state, not the first state of the next episode
            np.testing.assert_allclose(info["next_state"], info["terminal_observation"])
            assert not np.allclose(info["next_state"], obs[0])
            break
        np.testing.assert_allclose(info["next_state"], obs[0])
    else:
        pytest.fail("the episode never ended")


@pytest.mark.slow
def test_expert_features_pair_each_state_with_its_action_or_successor(expert_demos):
    gail = expert_features(expert_demos, "gail")
    state_only = expert_features(expert_demos, "gaifo-state")
    n = sum(expert_demos.lengths)
    assert gail.shape == (n, 4 + 1) and state_only.shape == (n, 4 + 4)
    states, actions = expert_demos.privileged.states[0], expert_demos.privileged.actions[0]
    np.testing.assert_allclose(gail[0], np.r_[states[0], actions[0]], rtol=1e-6)
    np.testing.assert_allclose(state_only[1], np.r_[states[1], states[2]], rtol=1e-6)
    # the same transitions as a batch keyed as the imitator's info (what a replay hands D)
    batch = expert_batch(expert_demos, "gaifo-state")
    assert sorted(batch) == ["next_state", "state"]
    np.testing.assert_array_equal(np.c_[batch["state"], batch["next_state"]], state_only)
    with pytest.raises(TypeError, match="DemoSet"):
        expert_features(expert_demos.video_only(), "gail")
    with pytest.raises(ValueError, match="unknown oracle"):
        expert_features(expert_demos, "gaifo")


@pytest.mark.parametrize("kind", ["gail", "gaifo-state"])
def test_oracle_discriminator_learns_and_pays_expert_like_transitions_more(expert_demos, kind):
    config = ImitationConfig(env_id=ENV, seed=0)
    reward_model = TransitionReward(expert_demos, config, kind)
    imitator = _random_batch(1024)
    first = reward_model.update(imitator)["loss"]
    for _ in range(15):
        last = reward_model.update(imitator)["loss"]
    assert last < first
    expert = expert_features(expert_demos, kind)
    keys = reward_model.info_keys
    width = expert_demos.privileged.states[0].shape[1]
    expert_batch = {keys[0]: expert[:, :width], keys[1]: expert[:, width:]}
    assert reward_model.reward(expert_batch).mean() > reward_model.reward(imitator).mean()
    assert (reward_model.reward(imitator) > 0).all()  # -log D is positive


def test_a_gradient_penalty_holds_the_state_discriminator_near_unit_slope(expert_demos):
    """The penalty is (||grad_z logit(z_hat)|| - 1)^2 on interpolates z_hat between the
    classes: trained with it, D's slope there is nearer 1 than without it, and the penalty
    itself falls as D trains; D still tells the classes apart better than chance."""
    from ifo_kit.discriminator import DiscriminatorConfig

    imitator = _random_batch(1024)
    z_pairs = (expert_features(expert_demos, "gaifo-state")[:512],
               np.c_[imitator["state"], imitator["next_state"]][:512])
    slopes, penalties, last = {}, {}, {}
    for weight in (0.0, 10.0):
        config = ImitationConfig(env_id=ENV, seed=0,
                                 disc=DiscriminatorConfig(gradient_penalty=weight))
        model = TransitionReward(expert_demos, config, "gaifo-state")
        penalties[weight] = [model.update(imitator)["grad_penalty"] for _ in range(20)]
        last[weight] = model.update(imitator)
        z_e, z_i = (model.model.standardise(x) for x in z_pairs)
        alpha = torch.rand(len(z_e), 1, generator=torch.Generator().manual_seed(1))
        mix = (alpha * z_e + (1 - alpha) * z_i).requires_grad_(True)
        grad, = torch.autograd.grad(model.model.net(mix).sum(), mix)
        slopes[weight] = float(grad.norm(dim=1).mean())
    assert abs(slopes[10.0] - 1) < abs(slopes[0.0] - 1), slopes
    assert set(penalties[0.0]) == {0.0} and penalties[10.0][-1] < penalties[10.0][0] / 1.5
    assert last[10.0]["acc_imitator"] > 0.5 and last[10.0]["acc_expert"] > 0.5   # above chance


def test_a_saved_state_discriminator_with_a_penalty_updates_on_as_if_never_stopped(
        expert_demos, tmp_path):
    """A checkpoint holds the penalty's random interpolation weights too: the restored D's
    next update is the uninterrupted one's, to the bit."""
    from ifo_kit.discriminator import DiscriminatorConfig
    from ifo_kit.runs import load_checkpoint, save_checkpoint

    imitator = _random_batch(256)
    config = ImitationConfig(env_id=ENV, seed=3, disc=DiscriminatorConfig(gradient_penalty=10.0))
    original = TransitionReward(expert_demos, config, "gaifo-state")
    original.update(imitator)
    save_checkpoint(tmp_path / "d.pt", {"reward_model": original.state_dict()})
    saved = load_checkpoint(tmp_path / "d.pt")["reward_model"]
    restored = TransitionReward(expert_demos, ImitationConfig(env_id=ENV, seed=99,
                                                              disc=config.disc), "gaifo-state")
    restored.load_state_dict(saved)
    assert restored.update(imitator) == original.update(imitator)
    np.testing.assert_array_equal(restored.reward(imitator), original.reward(imitator))


def test_oracles_refuse_video_only_demos_and_the_video_control(expert_demos):
    with pytest.raises(TypeError, match="states and actions"):
        train_imitator(ENV, expert_demos.video_only(), method="gail", steps=256)
    with pytest.raises(ValueError, match="random-video"):
        train_imitator(ENV, expert_demos, method="gaifo-state", steps=256,
                       control="random-video")
    config = ImitationConfig(env_id=ENV)
    config.disc.random_shift = 4
    with pytest.raises(ValueError, match="video discriminator only"):
        TransitionReward(expert_demos, config, "gail")


def test_oracle_envs_record_transitions_and_render_nothing():
    from ifo_kit.envs import FrameCapture, ProprioTransition
    from ifo_kit.rewards import FEATURES
    from ifo_kit.methods.runner import build_venv

    def wrappers(keys):
        env = build_venv(ImitationConfig(env_id=ENV), 0, "state", keys).venv.venv.envs[0]
        found = set()
        while hasattr(env, "env"):
            found.add(type(env))
            env = env.env
        return found

    assert ProprioTransition in wrappers(FEATURES["gail"])
    assert FrameCapture not in wrappers(FEATURES["gail"])
    assert FrameCapture in wrappers(("frame_stack", "frame_index"))


def test_gail_writes_the_common_record(expert_demos, tmp_path):
    record = train_imitator(ENV, expert_demos, method="gail", steps=512, seed=0,
                            out_dir=tmp_path, ppo_overrides={"n_steps": 256},
                            eval_episodes=3, curve_episodes=1, progress_bar=False)
    assert record["method"] == "gail" and record["env_steps"] == 512
    assert record["n_demos"] == 3 and record["eval_episodes"] == 3
    learned = [p["learned_return"] for p in record["learning_curve"]]
    assert learned[-1] is not None  # early pendulum episodes end within 256 steps
    assert all(value is None or value > 0 for value in learned)
    assert (tmp_path / "result.json").exists() and (tmp_path / "policy").exists()


@pytest.mark.slow
def test_state_only_gaifo_learns_the_pendulum_from_expert_states(expert_demos, tmp_path):
    record = train_imitator(ENV, expert_demos, method="gaifo-state", steps=20_000, seed=0,
                            out_dir=tmp_path, eval_episodes=10,
                            stop_at_normalized_return=0.95, progress_bar=False)
    curve = [p["normalized_return"] for p in record["learning_curve"]]
    assert curve[0] < 0.5  # it starts far from the expert ...
    assert record["normalized_score"] >= 0.9, curve  # ... and gets there


@pytest.mark.slow
def test_state_only_gaifo_under_sac_learns_the_pendulum_and_renders_nothing(
        expert_demos, tmp_path, monkeypatch):
    import ifo_kit.envs
    from ifo_kit.evaluation import evaluate

    def no_rendering(*args, **kwargs):
        raise AssertionError("gaifo-state-sac rendered a frame")

    monkeypatch.setattr(ifo_kit.envs, "FrameCapture", no_rendering)
    options = {"learning_starts": 1000, "disc_every": 500, "checkpoint_every": 1000}
    common = dict(method="gaifo-state-sac", seed=0, out_dir=tmp_path, progress_bar=False,
                  eval_episodes=10, curve_points=4, method_options=options)
    first = train_imitator(ENV, expert_demos, steps=2000, **common)
    assert (tmp_path / "checkpoint.pt").exists() and first["env_steps"] == 2000
    record = train_imitator(ENV, expert_demos, steps=4000, **common)   # resumes at 2000
    assert record["method"] == "gaifo-state-sac" and record["env_steps"] == 4000
    assert record["iterations"] == 7  # D updates at 1000, 1500, ..., 4000
    random = evaluate(RandomPolicy(make_env(ENV).action_space, seed=0), ENV, 10, seed=900_000)
    assert record["return_mean"] > 2 * random.mean, (record["return_mean"], random.mean)
    # D read states: its accuracy on the imitator is logged per update, as the video D's
    assert record["learning_curve"][-1]["disc_acc_imitator"] is not None


def test_state_only_gaifo_under_sac_refuses_video_only_demos_video_options_and_controls(
        expert_demos, tmp_path):
    from ifo_kit.discriminator import DiscriminatorConfig

    common = dict(method="gaifo-state-sac", steps=1000, out_dir=tmp_path,
                  progress_bar=False)
    with pytest.raises(TypeError, match="oracle that reads the expert's states"):
        train_imitator(ENV, expert_demos.video_only(), **common)
    with pytest.raises(ValueError, match="no control of its own"):
        train_imitator(ENV, expert_demos, control="constant-reward", **common)
    with pytest.raises(ValueError, match="random_shift"):
        train_imitator(ENV, expert_demos, disc=DiscriminatorConfig(random_shift=4), **common)
