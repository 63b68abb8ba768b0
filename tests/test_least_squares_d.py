"""AMP's least-squares D (``DiscriminatorConfig(loss="least_squares")``): d = -output,
regressed to +1 on the expert and -1 on the imitator, reward max(0, 1 - (d - 1)^2 / 4)."""

import numpy as np
import pytest
import torch

from ifo_kit.discriminator import (
    DiscriminatorConfig,
    DiscriminatorTrainer,
    StackDiscriminator,
    discriminator_loss,
    discriminator_step,
    evaluate_discriminator,
    reward_from_logits,
)

LEAST_SQUARES = DiscriminatorConfig(loss="least_squares")


def _stacks(rng, n, level):
    """Expert stacks bright on the left, imitator stacks on the right."""
    x = rng.integers(0, 40, size=(n, 4, 64, 64), dtype=np.uint8)
    x[:, :, :, :32] += 150 if level == "expert" else 0
    x[:, :, :, 32:] += 150 if level == "imitator" else 0
    return x


def test_the_loss_on_known_outputs_is_amps_formula():
    out_e, out_i = torch.tensor([-1.0, 0.5, 2.0]), torch.tensor([2.0, -0.3])
    d_e, d_i = -out_e, -out_i   # AMP's score: +1 = expert
    amp = ((d_e - 1) ** 2).mean() + ((d_i + 1) ** 2).mean()
    torch.testing.assert_close(discriminator_loss(out_e, out_i, "least_squares"), amp)
    # at AMP's targets the loss is 0, at the swapped targets 4 + 4
    one = torch.ones(4)
    assert discriminator_loss(-one, one, "least_squares") == 0
    assert discriminator_loss(one, -one, "least_squares") == 8
    # the default stays the paper's cross-entropy
    assert not torch.isclose(discriminator_loss(out_e, out_i), amp)


def test_the_reward_is_in_zero_one_one_at_the_expert_target_zero_past_the_imitators():
    d = torch.linspace(-5, 5, 1001)
    reward = reward_from_logits(-d, "amp")
    assert reward.min() == 0 and reward.max() <= 1
    torch.testing.assert_close(reward, (1 - (d - 1) ** 2 / 4).clamp(min=0))
    assert reward_from_logits(torch.tensor([-1.0]), "amp").item() == 1.0   # d = 1
    assert (reward[d <= -1] == 0).all() and (reward[(d > -1) & (d < 3)] > 0).all()
    model = StackDiscriminator(LEAST_SQUARES)
    stacks = np.random.default_rng(0).integers(0, 255, (6, 4, 64, 64), dtype=np.uint8)
    with torch.no_grad():
        expected = reward_from_logits(model(stacks), "amp").numpy()
    np.testing.assert_allclose(model.reward(stacks), expected, rtol=1e-6)


def test_the_config_pairs_the_least_squares_loss_with_amps_reward_only():
    assert LEAST_SQUARES.reward_form == "amp"   # the default reward form follows
    assert DiscriminatorConfig(loss="least_squares", reward_form="amp").reward_form == "amp"
    assert DiscriminatorConfig().loss == "logistic"
    with pytest.raises(ValueError, match="least-squares D pays"):
        DiscriminatorConfig(loss="least_squares", reward_form="logit")
    with pytest.raises(ValueError, match="least-squares D pays"):
        DiscriminatorConfig(reward_form="amp")
    with pytest.raises(ValueError, match="unknown loss"):
        DiscriminatorConfig(loss="hinge")


class _Quadratic(torch.nn.Module):
    """output = a * sum(x^2) / 2: grad_x output = a x, so ||grad||^2 = a^2 ||x||^2 tells
    which inputs the penalty was taken on."""

    def __init__(self):
        super().__init__()
        self.a = torch.nn.Parameter(torch.ones(()))

    def forward(self, x):
        return self.a * x.pow(2).sum(1) / 2


def test_the_penalty_is_amps_on_the_expert_samples_only():
    net = _Quadratic()
    expert, imitator = torch.ones(8, 4), torch.full((8, 4), 3.0)   # ||x||^2 = 4 and 36
    w = 10.0
    loss, acc_e, acc_i, penalty = discriminator_step(
        net, torch.optim.SGD(net.parameters(), lr=0.0), expert, imitator, w,
        torch.Generator().manual_seed(0), loss_form="least_squares")
    # on imitator samples it would be 36, on interpolates between 4 and 36
    assert penalty == pytest.approx(4.0)
    out_e, out_i = 2.0, 18.0          # a ||x||^2 / 2 at a = 1
    assert loss == pytest.approx((out_e + 1) ** 2 + (out_i - 1) ** 2 + w / 2 * 4.0)
    assert (acc_e, acc_i) == (0.0, 1.0)   # output > 0 everywhere: all called imitator
    # the penalty is differentiated too: d/da of (2a+1)^2 + (18a-1)^2 + w/2 4a^2 at a = 1
    assert net.a.grad.item() == pytest.approx(2 * 3 * 2 + 2 * 17 * 18 + 4 * w)


def test_without_a_penalty_the_least_squares_step_leaves_the_inputs_alone():
    net = _Quadratic()
    expert = torch.ones(4, 4)
    *_, penalty = discriminator_step(net, torch.optim.SGD(net.parameters(), lr=0.0),
                                     expert, -expert, 0.0, torch.Generator(),
                                     loss_form="least_squares")
    assert penalty == 0 and not expert.requires_grad


@pytest.mark.parametrize("option", [{}, {"gradient_penalty": 10.0, "replay_size": 256}])
def test_the_least_squares_d_separates_two_stack_sets_and_pays_the_expert_more(option):
    rng = np.random.default_rng(0)
    expert, imitator = _stacks(rng, 128, "expert"), _stacks(rng, 128, "imitator")
    config = DiscriminatorConfig(loss="least_squares", batch_size=32, **option)
    trainer = DiscriminatorTrainer(expert, config, seed=0)
    first = trainer.update(imitator, steps=1)["loss"]
    for _ in range(10):
        last = trainer.update(imitator, steps=2)
    assert last["loss"] < first / 4, (first, last)
    assert last["acc_expert"] > 0.9 and last["acc_imitator"] > 0.9
    held_e, held_i = _stacks(rng, 64, "expert"), _stacks(rng, 64, "imitator")
    reward_e, reward_i = trainer.model.reward(held_e), trainer.model.reward(held_i)
    assert reward_e.mean() > reward_i.mean() + 0.5
    assert 0 <= reward_i.min() and reward_e.max() <= 1
    # held out: the least-squares loss, and the verdicts from the output's sign (d > 0)
    held = evaluate_discriminator(trainer.model, held_e, held_i)
    with torch.no_grad():
        out_e, out_i = trainer.model(held_e), trainer.model(held_i)
    assert held["loss"] == pytest.approx(discriminator_loss(out_e, out_i, "least_squares")
                                         .item(), rel=1e-5)
    assert held["acc_expert"] == (out_e < 0).float().mean().item() > 0.9


@pytest.mark.parametrize("method", ["proprio", "gaifo-state"])
def test_a_short_run_with_the_least_squares_d_pays_amps_reward(method, tmp_path):
    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.results import variant_of
    from ifo_kit.train import train_imitator

    env = "InvertedPendulum-v5"
    demos = record_demos(load_expert(env), env, 2, seed=0, progress=False)
    record = train_imitator(env, demos if method == "gaifo-state" else demos.video_only(),
                            method=method, steps=1024, seed=0, out_dir=tmp_path,
                            disc=DiscriminatorConfig(loss="least_squares",
                                                     gradient_penalty=10.0),
                            ppo_overrides={"n_steps": 256, "batch_size": 64},
                            eval_episodes=2, curve_episodes=1, progress_bar=False)
    assert record["config"]["disc"]["loss"] == "least_squares"
    assert "reward_form=amp" in variant_of(record)
    import pandas as pd

    log = pd.read_csv(tmp_path / "logs" / "progress.csv")
    assert len(log) == 4 and np.isfinite(log["disc/loss"]).all()
    assert (log["disc/grad_penalty"] > 0).all()
    assert log["imitation/learned_reward_mean"].between(0, 1).all()
    assert np.isfinite(record["normalized_score"])
