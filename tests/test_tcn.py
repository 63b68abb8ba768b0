"""TCN: its options, its reward's form and sign, and a tiny run where episodes end on failure."""
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from ifo_kit.demos import VideoDemos
from ifo_kit.methods.tcn import (REWARD_RANGES, TCNOptions, TCNReward, fair_reward_form,
                                 reward_from_sq_distance, sample_triplets, triplet_loss)

ENV = "InvertedPendulum-v5"


def _moving_square_video(length=40):
    """A bright square sliding right: frames far apart in time look different."""
    frames = np.full((length, 64, 64), 20, np.uint8)
    for t in range(length):
        frames[t, 24:36, t:t + 12] = 230
    return frames


def _tcn_reward(env_id=ENV, **options):
    video = VideoDemos(env_id, [_moving_square_video()])
    config = SimpleNamespace(env_id=env_id, seed=0,
                             method_options={"tcn_steps": 30, "negative_gap": 8, **options})
    return TCNReward(video, config), video


def _batch(frames, indices):
    stacks = np.repeat(np.asarray(frames)[:, None], 4, axis=1)  # newest frame = frames[i]
    return {"frame_stack": stacks, "frame_index": np.asarray(indices)}


def test_triplets_respect_the_time_windows():
    rng = np.random.default_rng(0)
    lengths = [40, 5, 100]  # the 5-frame episode is too short for a gap of 10
    ep, a, p, n = sample_triplets(lengths, 5000, positive_window=3, negative_gap=10, rng=rng)
    length = np.array(lengths)[ep]
    assert not (ep == 1).any()
    assert ((0 <= a) & (a < length) & (0 <= p) & (p < length) & (0 <= n) & (n < length)).all()
    assert (np.abs(p - a) >= 1).all() and (np.abs(p - a) <= 3).all()
    assert (np.abs(n - a) >= 10).all()
    assert len(np.unique(n)) > 50  # negatives are spread, not a fixed frame


def test_triplet_loss_is_zero_when_negatives_are_far():
    a = torch.tensor([[1.0, 0.0]])
    assert triplet_loss(a, a, -a, margin=0.2) == 0
    assert triplet_loss(a, -a, a, margin=0.2) > 0


def test_options_refuse_unknown_keys_and_bad_values():
    assert TCNOptions.from_dict({}).reward_form == "auto"
    assert TCNOptions.from_dict({"tcn_steps": 7}).tcn_steps == 7
    with pytest.raises(ValueError, match=r"unknown TCNOptions key\(s\) \['tcn_step'\].*"
                                         r"valid keys: \[.*'tcn_steps'"):
        TCNOptions.from_dict({"tcn_step": 50})
    with pytest.raises(ValueError, match="reward_form"):
        TCNOptions.from_dict({"reward_form": "distance"})
    with pytest.raises(ValueError, match="must be >= 1"):
        TCNOptions.from_dict({"tcn_steps": 0})


def test_reward_forms_map_the_distance_range_onto_their_ranges():
    d2 = torch.tensor([0.0, 2.0, 4.0])  # same, orthogonal, opposite unit embeddings
    torch.testing.assert_close(reward_from_sq_distance(d2), torch.tensor([1.0, 0.5, 0.0]))
    torch.testing.assert_close(reward_from_sq_distance(d2, "neg_sq_distance"), -d2)
    assert REWARD_RANGES == {"similarity": (0.0, 1.0), "neg_sq_distance": (-4.0, 0.0)}
    with pytest.raises(ValueError, match="reward form"):
        reward_from_sq_distance(d2, "exp")


def test_reward_never_pays_for_ending_an_episode_early():
    """Every per-step reward is >= 0, so the return of any episode is >= the return of any
    of its prefixes (the same episode ended earlier), discounted or not; the old
    never-positive form pays the shorter prefix more."""
    reward_model, video = _tcn_reward()
    rng = np.random.default_rng(0)
    frames = np.concatenate([rng.integers(0, 256, (30, 64, 64), dtype=np.uint8),
                             np.zeros((5, 64, 64), np.uint8), np.full((5, 64, 64), 255, np.uint8),
                             video.videos[0][::-1]])   # noise, black, white, demo reversed
    batch = _batch(frames, np.arange(1, len(frames) + 1))  # one episode of 80 steps
    rewards = reward_model.reward(batch)
    assert rewards.shape == (80,) and rewards.dtype == np.float32
    low, high = reward_model.reward_range
    assert (rewards >= low).all() and (rewards <= high).all() and low == 0.0
    discounts = 0.99 ** np.arange(len(rewards))
    returns_of_prefixes = np.cumsum(discounts * rewards)  # return if the episode ended at t
    assert (np.diff(returns_of_prefixes) >= 0).all()
    old, _ = _tcn_reward(reward_form="neg_sq_distance")
    old_prefixes = np.cumsum(discounts * old.reward(batch))
    assert old_prefixes[0] > old_prefixes[-1]  # falling at once would have paid more


def test_auto_picks_the_sign_that_fits_how_episodes_end():
    # >= 0 where ending early is failing (or never happens), <= 0 where it is arriving
    assert {env: fair_reward_form(env) for env in
            ("InvertedPendulum-v5", "Hopper-v5", "HalfCheetah-v5", "MountainCarContinuous-v0")} \
        == {"InvertedPendulum-v5": "similarity", "Hopper-v5": "similarity",
            "HalfCheetah-v5": "similarity", "MountainCarContinuous-v0": "neg_sq_distance"}
    assert _tcn_reward()[0].reward_form == "similarity"
    # an explicit form is kept on any domain
    assert _tcn_reward(reward_form="neg_sq_distance")[0].reward_form == "neg_sq_distance"


def test_where_episodes_end_at_a_goal_the_reward_pays_for_arriving_sooner():
    """MountainCar: every reward is <= 0, so ending the episode (reaching the flag) at any
    step returns at least what going on from there returns; a reward >= 0 would pay the
    car to never arrive."""
    reward_model, video = _tcn_reward("MountainCarContinuous-v0")
    assert reward_model.reward_form == "neg_sq_distance"
    rng = np.random.default_rng(0)
    frames = np.concatenate([rng.integers(0, 256, (30, 64, 64), dtype=np.uint8),
                             video.videos[0]])
    rewards = reward_model.reward(_batch(frames, np.arange(1, len(frames) + 1)))
    assert (rewards <= 0).all() and reward_model.reward_range == (-4.0, 0.0)
    returns_of_prefixes = np.cumsum(0.99 ** np.arange(len(rewards)) * rewards)
    assert (np.diff(returns_of_prefixes) <= 0).all()


def test_reward_is_highest_on_the_time_aligned_demo_frame():
    reward_model, video = _tcn_reward()
    demo = video.videos[0]
    aligned = reward_model.reward(_batch(demo[1:], np.arange(1, len(demo))))
    np.testing.assert_allclose(aligned, 1.0, atol=1e-5)  # d^2 = 0 on the demo's own frames
    shifted = reward_model.reward(_batch(demo[1:-10], np.arange(11, len(demo))))  # 10 late
    assert shifted.mean() < aligned.mean() - 0.05
    # indices past the demo's end compare with its last frame
    late = reward_model.reward(_batch(demo[-1:], [10_000]))
    np.testing.assert_allclose(late, 1.0, atol=1e-5)


@pytest.mark.slow
def test_embedding_training_lowers_the_triplet_loss_and_is_seeded():
    a, _ = _tcn_reward(tcn_steps=60)
    b, _ = _tcn_reward(tcn_steps=60)
    assert np.mean(a.losses[-10:]) < np.mean(a.losses[:10])
    assert a.losses == b.losses
    torch.testing.assert_close(a.demo_embeddings, b.demo_embeddings)
    assert a.update({}) == {"tcn_loss": pytest.approx(np.mean(a.losses[-20:]))}


def test_state_dict_round_trip():
    a, video = _tcn_reward()
    b, _ = _tcn_reward(tcn_steps=1)
    b.load_state_dict(a.state_dict())
    batch = _batch(video.videos[0][5:9], [1, 2, 3, 4])
    np.testing.assert_array_equal(a.reward(batch), b.reward(batch))


@pytest.mark.slow
def test_tiny_tcn_run_on_inverted_pendulum_is_not_below_random(tmp_path):
    """A few thousand steps with the expert's video: a TCN whose reward paid for falling
    returned less than the random policy here (2.0-2.35 against 5.23)."""
    from ifo_kit import load_expert
    from ifo_kit.demos import record_demos
    from ifo_kit.train import train_imitator

    random_return = json.loads((Path(__file__).parents[1] / "ifo_kit" / "pretrained" /
                                "reference_returns.json").read_text())[ENV]["random_return"]
    video = record_demos(load_expert(ENV), ENV, 2, seed=0, progress=False).video_only()
    record = train_imitator(ENV, video, method="tcn", steps=2048, seed=0, out_dir=tmp_path,
                            method_options={"tcn_steps": 50},
                            ppo_overrides={"n_steps": 256, "batch_size": 64}, eval_episodes=5,
                            curve_episodes=1, progress_bar=False)
    assert record["env_steps"] == 2048
    assert all(p["learned_return"] is None or p["learned_return"] >= 0
               for p in record["learning_curve"])
    assert record["return_mean"] >= random_return, record["return_mean"]
