import numpy as np
import torch

from ifo_kit import frame_stacks, make_env
from ifo_kit.methods.bco import StackRegressor, collect, fit, label_demos, policy_inputs
from ifo_kit.methods.tcn import sample_triplets, triplet_loss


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


def test_policy_inputs_match_pixel_observations():
    env = make_env("InvertedPendulum-v5", observation="pixels", seed=0)
    obs, info = env.reset(seed=0)
    observations, frames = [obs], [info["frame"]]
    for _ in range(5):
        obs, _, _, _, info = env.step(np.zeros(1))
        observations.append(obs)
        frames.append(info["frame"])
    np.testing.assert_array_equal(policy_inputs(np.stack(frames)), np.stack(observations[:-1]))


def test_inverse_dynamics_labels_recover_known_actions():
    """On the cart-pole the cart's motion reveals the force: an inverse dynamics model
    trained on random exploration must label held-out transitions better than chance."""
    stacks, actions = collect("InvertedPendulum-v5", None, 1500, seed=0)
    model = StackRegressor(np.array([-3.0], np.float32), np.array([3.0], np.float32))
    rng = np.random.default_rng(0)
    losses = fit(model, stacks[:1200], actions[:1200], epochs=8, batch_size=64,
                 learning_rate=1e-3, rng=rng)
    assert losses[-1] < losses[0]
    with torch.no_grad():
        predicted = model(stacks[1200:]).numpy()
    correlation = np.corrcoef(predicted[:, 0], actions[1200:, 0])[0, 1]
    assert correlation > 0.3, correlation
    inputs, labels = label_demos(model, [np.stack([stacks[0, -1]] * 6)])
    assert inputs.shape == (5, 4, 64, 64) and labels.shape == (5, 1)
    assert len(frame_stacks(np.stack([stacks[0, -1]] * 6))) == 5
