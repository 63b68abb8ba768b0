import numpy as np
import pytest
import torch

from ifo_kit.discriminator import (
    DiscriminatorConfig,
    DiscriminatorTrainer,
    StackDiscriminator,
    discriminator_loss,
    random_shift,
    random_view,
)


def _stacks(rng, n, level):
    """Synthetic 'videos': expert stacks bright on the left, imitator stacks on the right."""
    x = rng.integers(0, 40, size=(n, 4, 64, 64), dtype=np.uint8)
    if level == "expert":
        x[:, :, :, :32] += 150
    else:
        x[:, :, :, 32:] += 150
    return x


def test_logit_shape_and_reward_sign():
    model = StackDiscriminator()
    stacks = np.zeros((5, 4, 64, 64), np.uint8)
    assert model(stacks).shape == (5,)
    reward = model.reward(stacks)
    assert reward.shape == (5,) and reward.dtype == np.float32 and (reward > 0).all()


def test_loss_matches_the_papers_formula():
    logits_e, logits_i = torch.tensor([-1.0, 0.5]), torch.tensor([2.0, -0.3])
    d_e, d_i = torch.sigmoid(logits_e), torch.sigmoid(logits_i)
    paper = -(torch.log(d_i).mean() + torch.log(1 - d_e).mean())
    assert torch.isclose(discriminator_loss(logits_e, logits_i), paper)


def test_loss_and_reward_are_finite_for_extreme_logits():
    from ifo_kit.discriminator import reward_from_logits

    huge = torch.tensor([1e4, -1e4])  # certain imitator, certain expert
    assert torch.isfinite(discriminator_loss(huge, -huge))
    # -log D with D = sigmoid(logit): ~0 for a sure imitator, ~|logit| for a sure expert,
    # where a naive -log(sigmoid(logit)) gives inf (sigmoid(-1e4) underflows to 0)
    assert torch.isinf(-torch.log(torch.sigmoid(huge[1:])))
    torch.testing.assert_close(reward_from_logits(huge), torch.tensor([0.0, 1e4]))
    torch.testing.assert_close(reward_from_logits(huge, "logit"), -huge)


def test_discriminator_is_the_nature_cnn_in_checkpoint_order():
    """Layer names and shapes are what saved checkpoints hold, in creation order."""
    shapes = {name: tuple(p.shape) for name, p in StackDiscriminator().named_parameters()}
    assert shapes == {"net.0.weight": (16, 4, 8, 8), "net.0.bias": (16,),
                      "net.2.weight": (32, 16, 4, 4), "net.2.bias": (32,),
                      "net.4.weight": (32, 32, 3, 3), "net.4.bias": (32,),
                      "net.7.weight": (256, 512), "net.7.bias": (256,),
                      "net.9.weight": (1, 256), "net.9.bias": (1,)}
    assert isinstance(StackDiscriminator().net[1], torch.nn.LeakyReLU)


def test_chunked_reward_equals_one_pass():
    torch.manual_seed(0)
    model = StackDiscriminator()
    stacks = np.random.default_rng(0).integers(0, 255, (37, 4, 64, 64), dtype=np.uint8)
    with torch.no_grad():
        whole = model(stacks)
    torch.testing.assert_close(torch.from_numpy(model.reward(stacks, batch_size=8)),
                               torch.nn.functional.softplus(-whole))
    np.testing.assert_allclose(model.prob_imitator(stacks, batch_size=5),
                               torch.sigmoid(whole).numpy(), rtol=1e-6)


@pytest.mark.parametrize("option", [{}, {"spectral_norm": True}, {"gradient_penalty": 1.0},
                                    {"random_shift": 4}, {"view_augment": True},
                                    {"replay_size": 256}])
@pytest.mark.slow
def test_training_separates_expert_from_imitator(option):
    rng = np.random.default_rng(0)
    expert, imitator = _stacks(rng, 256, "expert"), _stacks(rng, 256, "imitator")
    trainer = DiscriminatorTrainer(expert, DiscriminatorConfig(**option), seed=0)
    first = trainer.update(imitator, steps=1)["loss"]
    for _ in range(15):
        last = trainer.update(imitator, steps=2)["loss"]
    assert last < first, (first, last)
    held_e, held_i = _stacks(rng, 64, "expert"), _stacks(rng, 64, "imitator")
    # Convention: D = P(imitator): near 0 on expert stacks, near 1 on imitator stacks,
    # so the reward -log D is higher for expert-like behaviour.
    prob = trainer.model.prob_imitator
    assert prob(held_e).mean() < 0.5 < prob(held_i).mean()
    assert trainer.model.reward(held_e).mean() > trainer.model.reward(held_i).mean()


def test_training_is_seeded():
    rng = np.random.default_rng(1)
    expert, imitator = _stacks(rng, 64, "expert"), _stacks(rng, 64, "imitator")
    a = DiscriminatorTrainer(expert, seed=3)
    b = DiscriminatorTrainer(expert, seed=3)
    a.update(imitator, 3)
    b.update(imitator, 3)
    np.testing.assert_array_equal(a.model.reward(imitator), b.model.reward(imitator))


def test_nan_in_discriminator_raises():
    rng = np.random.default_rng(0)
    trainer = DiscriminatorTrainer(_stacks(rng, 32, "expert"))
    with torch.no_grad():
        trainer.model.net[0].weight.fill_(float("nan"))
    with pytest.raises(FloatingPointError, match="discriminator loss"):
        trainer.update(_stacks(rng, 32, "imitator"), steps=1)


def test_random_shift_moves_content_and_keeps_shape():
    image = torch.zeros(1, 4, 64, 64)
    image[:, :, 30:34, 30:34] = 1.0
    shifted = random_shift(image.repeat(16, 1, 1, 1), 4, torch.Generator().manual_seed(0))
    assert shifted.shape == (16, 4, 64, 64)
    assert torch.allclose(shifted.sum(dim=(1, 2, 3)), image.sum())  # the square stays whole
    assert len({tuple(torch.nonzero(s[0])[0].tolist()) for s in shifted}) > 1


def test_random_view_changes_each_stack_as_one_and_keeps_the_range():
    rng = np.random.default_rng(0)
    stacks = torch.from_numpy(rng.random((32, 4, 64, 64), dtype=np.float32))
    stacks[:, 1:] = stacks[:, :1]  # four equal frames: they must stay equal
    viewed = random_view(stacks, torch.Generator().manual_seed(0))
    assert viewed.shape == stacks.shape and viewed.min() >= 0 and viewed.max() <= 1
    torch.testing.assert_close(viewed[:, 1:], viewed[:, :1].expand(-1, 3, -1, -1))
    assert (viewed - stacks).abs().mean() > 0.05  # it moved the pixels
    # with every range 0 it is the identity (up to interpolation at pixel centres)
    still = random_view(stacks, torch.Generator().manual_seed(0), zoom=0, shift=0,
                        brightness=0, contrast=0)
    torch.testing.assert_close(still, stacks, atol=1e-5, rtol=0)


def test_rejects_bad_expert_stacks():
    with pytest.raises(ValueError, match="uint8"):
        DiscriminatorTrainer(np.zeros((4, 4, 64, 64), np.float32))


def test_reward_forms_follow_their_formulas():
    from ifo_kit.discriminator import reward_from_logits

    logits = torch.tensor([-3.0, 0.0, 3.0])  # expert-like, undecided, imitator-like
    d = torch.sigmoid(logits)
    torch.testing.assert_close(reward_from_logits(logits), -torch.log(d))
    sign_neutral = reward_from_logits(logits, "logit")
    torch.testing.assert_close(sign_neutral, torch.log(1 - d) - torch.log(d))
    assert sign_neutral[0] > 0 > sign_neutral[2]  # either sign, unlike -log D
    with pytest.raises(ValueError, match="reward form"):
        DiscriminatorConfig(reward_form="log D")
    model = StackDiscriminator(DiscriminatorConfig(reward_form="logit"))
    stacks = np.zeros((3, 4, 64, 64), np.uint8)
    np.testing.assert_allclose(model.reward(stacks), -model(stacks).detach().numpy(), rtol=1e-6)


def test_a_saved_config_loads_back_as_it_was_trained():
    import json
    from dataclasses import asdict

    trained = DiscriminatorConfig(channels=(8, 16, 16), hidden=64, gradient_penalty=10.0,
                                  loss="least_squares")
    saved = json.loads(json.dumps(asdict(trained)))      # as a run folder holds it
    assert isinstance(saved["channels"], list)
    assert DiscriminatorConfig.from_saved(saved) == trained
    # a run folder written by an older version may hold a field this one dropped
    assert DiscriminatorConfig.from_saved({**saved, "retired_option": 1}) == trained
    with pytest.raises(ValueError, match="reward form"):
        DiscriminatorConfig.from_saved({**saved, "loss": "logistic", "reward_form": "bogus"})
