"""proprio-observer: the observer O (stack -> state), the D over its estimates, and the
rule that the expert contributes video only."""

import dataclasses
import importlib

import numpy as np
import pytest
import torch

from ifo_kit import load_expert, make_env
from ifo_kit.demos import DemoSet, PrivilegedData, record_demos
from ifo_kit.envs import frame_stacks
from ifo_kit.methods import METHODS, module_name
from ifo_kit.methods.observer import (Observer, ObserverOptions, ObserverReward, fit,
                                      rollout_pairs, start_stack, video_pairs)
from ifo_kit.research.observer_error import (error_over_run, kept_observers, load_observer,
                                             reward_per_step, run_disc_config)
from ifo_kit.runs import ImitationConfig
from ifo_kit.train import train_imitator

ENV = "InvertedPendulum-v5"
SMALL = dict(warmup_steps=300, warmup_updates=20, updates_per_iteration=10, buffer_size=600,
             batch_size=32)


@pytest.fixture(scope="module")
def expert_demos():
    return record_demos(load_expert(ENV), ENV, 2, seed=100_000, progress=False)


def _config(**options) -> ImitationConfig:
    return ImitationConfig(env_id=ENV, method="proprio-observer", seed=0,
                           method_options={**SMALL, **options})


def _rollout(n: int, seed: int = 1) -> dict:
    """A random policy's rollout as the relabelling callback hands it over (one env, in
    time order): the reward model's info keys, (n, ...) each."""
    env = make_env(ENV, capture=True, transitions=True)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    batch = {key: [] for key in ObserverReward.info_keys}
    for _ in range(n):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        for key in batch:
            batch[key].append(info[key])
        if terminated or truncated:
            env.reset()
    env.close()
    return {key: np.stack(value) for key, value in batch.items()}


def _weights(model: ObserverReward) -> list[torch.Tensor]:
    return [*model.observer.state_dict().values(), *model.d.model.state_dict().values()]


def test_registered_and_its_options_checked(expert_demos):
    assert "proprio-observer" in METHODS
    assert module_name("proprio-observer") == "ifo_kit.methods.observer"
    assert importlib.import_module(module_name("proprio-observer")).run is not None
    with pytest.raises(ValueError, match="unknown ObserverOptions"):
        ObserverOptions.from_dict({"warmup_step": 10})
    config = _config()
    config.disc = dataclasses.replace(config.disc, random_shift=4)
    with pytest.raises(ValueError, match="video discriminator only"):
        ObserverReward(expert_demos.video_only(), config)


def test_stacks_and_labels_line_up_with_the_kits_frame_convention(expert_demos):
    frames = expert_demos.videos[0]
    stacks, pairs = video_pairs(expert_demos.videos)
    total = sum(len(v) for v in expert_demos.videos)
    assert stacks.shape == (total, 4, 64, 64) and stacks.dtype == np.uint8
    assert pairs.shape == (total - expert_demos.n_episodes, 2)
    np.testing.assert_array_equal(stacks[0], np.stack([frames[0]] * 4))     # S_0
    np.testing.assert_array_equal(stacks[1:len(frames)], frame_stacks(frames))  # S_1..S_T
    np.testing.assert_array_equal(pairs[:3], [[0, 1], [1, 2], [2, 3]])
    assert pairs[len(frames) - 1, 0] == len(frames)    # the second episode's S_0 -> S_1
    np.testing.assert_array_equal(start_stack(frame_stacks(frames)[:1])[0], stacks[0])
    # a policy's own pairs: S_k beside the state s_k its newest frame shows
    own, states = rollout_pairs(ENV, None, 50, seed=3)
    env = make_env(ENV)
    obs, _ = env.reset(seed=3)
    assert own.shape[1:] == (4, 64, 64) and states.shape == (len(own), 4)
    assert states.dtype == np.float32 and len(own) >= 51
    np.testing.assert_allclose(states[0], obs, rtol=1e-6)
    np.testing.assert_array_equal(own[0], np.stack([env.render()] * 4))
    env.close()


def test_observer_output_is_standardised_by_its_first_labels():
    states = np.random.default_rng(0).normal(3.0, 2.0, size=(100, 4))
    observer = Observer(states.mean(0), states.std(0))
    z = observer.standardise(states)
    np.testing.assert_allclose(z.mean(0), 0, atol=1e-5)
    np.testing.assert_allclose(z.std(0, unbiased=False), 1, atol=1e-5)
    out = observer.estimate(np.zeros((3, 4, 64, 64), np.uint8))
    assert out.shape == (3, 4) and out.dtype == torch.float32


def test_observer_regression_loss_falls_on_real_frames():
    stacks, states = rollout_pairs(ENV, None, 600, seed=0)
    held_out, held_states = rollout_pairs(ENV, None, 300, seed=5_000)
    torch.manual_seed(0)
    observer = Observer(states.mean(0), states.std(0))
    optimizer = torch.optim.Adam(observer.parameters(), lr=3e-4)
    rng = np.random.default_rng(0)

    def held_out_mse() -> float:
        return float((observer.estimate(held_out) - observer.standardise(held_states))
                     .pow(2).mean())

    before = held_out_mse()
    losses = fit(observer, optimizer, stacks, states, 150, 32, rng)
    assert np.mean(losses[-15:]) < 0.6 * np.mean(losses[:15])
    assert held_out_mse() < 0.6 * before


def test_the_expert_contributes_video_only(expert_demos, monkeypatch):
    """The expert's states never reach O or D: the same demos with their states replaced
    by NaN, or with none at all (VideoDemos), train bit for bit the same O and D."""
    batch = _rollout(256)
    nan_states = DemoSet(expert_demos.env_id, expert_demos.videos, expert_demos.returns,
                         PrivilegedData([np.full_like(s, np.nan) for s in
                                         expert_demos.privileged.states],
                                        expert_demos.privileged.actions),
                         expert_demos.seed, dict(expert_demos.meta))
    models, rewards = [], []
    for demos in (expert_demos, nan_states, expert_demos.video_only()):
        model = ObserverReward(demos, _config())
        for _ in range(2):
            stats = model.update(batch)
        models.append(model)
        rewards.append(model.reward(batch))
    assert all(np.isfinite(v) for v in stats.values())
    for other, reward in zip(models[1:], rewards[1:]):
        for a, b in zip(_weights(models[0]), _weights(other)):
            torch.testing.assert_close(a, b, rtol=0, atol=0)
        np.testing.assert_array_equal(rewards[0], reward)
    # and the run itself is handed the expert's video only, whatever the caller passes
    seen = {}
    monkeypatch.setattr(importlib.import_module(module_name("proprio-observer")), "run",
                        lambda config, video, out_dir, **kw: seen.setdefault("video", video))
    train_imitator(ENV, expert_demos, method="proprio-observer", steps=512, progress_bar=False)
    assert not hasattr(seen["video"], "privileged")


def test_d_never_reads_the_imitators_true_states(expert_demos):
    """The imitator's states are O's labels only: with them scrambled, D trains the same
    and pays the same (O, which regresses on them, does not)."""
    batch = _rollout(256)
    scrambled = {**batch, "state": batch["state"][::-1] + 5.0,
                 "next_state": batch["next_state"][::-1] - 5.0}
    a, b = (ObserverReward(expert_demos.video_only(), _config()) for _ in range(2))
    a.update(batch)
    b.update(scrambled)
    for x, y in zip(a.d.model.state_dict().values(), b.d.model.state_dict().values()):
        torch.testing.assert_close(x, y, rtol=0, atol=0)
    assert not torch.equal(a.observer.net[0].weight, b.observer.net[0].weight)
    # a fresh batch (no cache): the reward reads the frames alone
    frames_only = {"frame_stack": batch["frame_stack"].copy(),
                   "frame_index": batch["frame_index"],
                   "state": np.full_like(batch["state"], np.nan),
                   "next_state": np.full_like(batch["next_state"], np.nan)}
    np.testing.assert_array_equal(a.reward(frames_only),
                                  a.reward({**batch, "frame_stack": batch["frame_stack"].copy()}))


def test_update_reports_the_observers_error_and_pairs_each_transition(expert_demos):
    batch = _rollout(256)
    model = ObserverReward(expert_demos.video_only(), _config())
    count = model.replay_count
    stats = model.update(batch)
    assert {"loss", "acc_expert", "acc_imitator", "obs_rmse", "obs_loss"} <= set(stats)
    assert stats["obs_rmse"] > 0
    features = model.features(batch, carry=None)
    assert features.shape == (256, 8)
    # row t's second half is O(S_{t+1}), row t+1's first half is the same stack's estimate
    inside = np.flatnonzero(batch["frame_index"][1:] != 1) + 1
    torch.testing.assert_close(features[inside, :4], features[inside - 1, 4:])
    # the buffer holds the rollout's S_{t+1} with s_{t+1}, plus S_0 with s_0 per episode
    starts = int((batch["frame_index"] == 1).sum())
    assert model.replay_count == count + 256 + starts


def test_runs_end_to_end(tmp_path):
    demos = record_demos(load_expert(ENV), ENV, 1, seed=100_000, progress=False)
    record = train_imitator(ENV, demos, method="proprio-observer", steps=512, seed=0,
                            out_dir=tmp_path, progress_bar=False, eval_episodes=2,
                            method_options=SMALL)
    assert record["method"] == "proprio-observer" and record["env_steps"] == 512
    point = record["learning_curve"][-1]
    assert np.isfinite(point["disc_obs_rmse"]) and np.isfinite(point["disc_loss"])
    assert (tmp_path / "reward_model.pt").exists()
    # the O and D of every kept curve point, shown the expert's frames and the learner's own
    errors, rewards = error_over_run(tmp_path, ENV, expert_episodes=1, learner_episodes=1)
    kept = kept_observers(tmp_path)
    assert {r["env_steps"] for r in errors} == {steps for steps, _, _ in kept}
    assert len(errors) == len(kept) * 2 * 4       # (expert, learner) x 4 state dimensions
    assert all(r["r2"] <= 1.0 and r["rmse_std"] >= 0.0 for r in errors)
    assert len(rewards) == len(kept) and all(r["expert_reward"] > 0 and r["learner_reward"] > 0
                                             for r in rewards)      # -log D > 0
    assert all(r["expert_over_learner"] == pytest.approx(
        r["expert_reward"] / r["learner_reward"], rel=1e-3) for r in rewards)
    final = torch.load(tmp_path / "reward_model.pt", weights_only=False)["model"]
    observer, d = load_observer(kept[-1][1], run_disc_config(tmp_path))
    assert kept[-1][0] == 512
    for net, key in ((observer, "observer"), (d, "discriminator")):
        assert all(torch.equal(net.state_dict()[k], final[key][k]) for k in final[key])


def test_the_reward_per_step_pairs_each_transitions_estimates_and_pays_minus_log_d():
    class Reader:         # an "observer" whose estimate of a stack is its first pixel
        def estimate(self, stacks):
            return torch.as_tensor(stacks[:, :1, 0, 0], dtype=torch.float32)

    def d(features):      # logit = O(S_t) - O(S_{t+1}): high (imitator-like) when falling
        return features[:, 0] - features[:, 1]

    stacks = np.zeros((3, 4, 64, 64), dtype=np.uint8)
    stacks[:, 0, 0, 0] = [0, 2, 5]
    pairs = np.array([[0, 1], [1, 2], [0, 2]])
    logits = np.array([0 - 2, 2 - 5, 0 - 5], dtype=np.float64)
    expected = np.mean(-np.log(1 / (1 + np.exp(-logits))))        # -log D, D = sigmoid
    assert reward_per_step(Reader(), d, stacks, pairs, "neg_log_d") == pytest.approx(expected)
    assert reward_per_step(Reader(), d, stacks, pairs, "logit") == pytest.approx(-logits.mean())
    # the same transitions read the other way round are paid differently: order matters
    assert reward_per_step(Reader(), d, stacks, pairs[:, ::-1].copy(), "neg_log_d") != \
        pytest.approx(expected)


def test_the_observer_over_a_run_refuses_another_methods_run(tmp_path):
    demos = record_demos(load_expert(ENV), ENV, 1, seed=100_000, progress=False)
    train_imitator(ENV, demos, method="proprio", steps=512, seed=0, out_dir=tmp_path,
                   progress_bar=False, eval_episodes=1)
    with pytest.raises((ValueError, FileNotFoundError), match="observer"):
        error_over_run(tmp_path, ENV, expert_episodes=1, learner_episodes=1)


@pytest.mark.slow
def test_a_resumed_run_is_the_uninterrupted_run(tmp_path):
    demos = record_demos(load_expert(ENV), ENV, 1, seed=100_000, progress=False)
    common = dict(method="proprio-observer", seed=0, progress_bar=False, eval_episodes=2,
                  method_options=SMALL)
    record = train_imitator(ENV, demos, steps=1536, out_dir=tmp_path / "straight", **common)
    train_imitator(ENV, demos, steps=512, out_dir=tmp_path / "resumed", **common)
    resumed = train_imitator(ENV, demos, steps=1536, out_dir=tmp_path / "resumed", **common)
    assert resumed["return_mean"] == record["return_mean"]
    assert [p["disc_obs_rmse"] for p in resumed["learning_curve"]] == \
        [p["disc_obs_rmse"] for p in record["learning_curve"]]


@pytest.mark.slow
def test_runs_on_walker2d(tmp_path):
    env = "Walker2d-v5"
    demos = record_demos(load_expert(env), env, 1, seed=100_000, progress=False)
    record = train_imitator(env, demos, method="proprio-observer", steps=2048, seed=0,
                            out_dir=tmp_path, progress_bar=False, eval_episodes=1,
                            method_options=SMALL)
    assert record["env_steps"] == 2048 and np.isfinite(record["normalized_score"])
