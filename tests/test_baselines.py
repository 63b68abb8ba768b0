"""BCO: options, exploration, fitting with validation, and the inverse model's labels."""
import numpy as np
import pytest
import torch

from ifo_kit import frame_stacks, make_env
from ifo_kit.methods.bco import (BCOOptions, MultiScaleExploration, StackRegressor, collect,
                                 exploration_policy, fit, label_demos, label_quality,
                                 policy_inputs, split_tail)
from ifo_kit.nets import batched_inference

ENV = "InvertedPendulum-v5"


def test_policy_inputs_match_pixel_observations():
    env = make_env(ENV, observation="pixels", seed=0)
    obs, info = env.reset(seed=0)
    observations, frames = [obs], [info["frame"]]
    for _ in range(5):
        obs, _, _, _, info = env.step(np.zeros(1))
        observations.append(obs)
        frames.append(info["frame"])
    np.testing.assert_array_equal(policy_inputs(np.stack(frames)), np.stack(observations[:-1]))


def test_options_refuse_unknown_keys_and_fill_bco_alpha_rounds():
    assert BCOOptions.from_dict({}).iterations == 0
    assert BCOOptions.from_dict({"alpha": 0.5}).iterations == 3
    assert BCOOptions.from_dict({"alpha": 0.5, "iterations": 1}).iterations == 1
    with pytest.raises(ValueError, match=r"unknown BCOOptions key\(s\) \['epoch'\].*'epochs'"):
        BCOOptions.from_dict({"epoch": 3})
    with pytest.raises(ValueError, match="exploration"):
        BCOOptions.from_dict({"exploration": "gaussian"})
    with pytest.raises(ValueError, match="validation_fraction"):
        BCOOptions.from_dict({"validation_fraction": 1.0})


def test_multiscale_exploration_covers_small_and_large_actions():
    low, high = np.array([-3.0], np.float32), np.array([3.0], np.float32)
    policy = MultiScaleExploration(low, high, 0.001, 1.0, np.random.default_rng(0))
    actions = []
    for _ in range(400):  # 400 episodes of 20 steps
        policy.new_episode()
        actions += [policy.predict(None)[0] for _ in range(20)]
    actions = np.abs(np.concatenate(actions))
    assert actions.max() <= 3.0
    # the shipped InvertedPendulum expert acts with |a| ~ 0.001-0.05; uniform random
    # actions on [-3, 3] are that small 1% of the time
    assert 0.2 < np.mean(actions < 0.05) < 0.6
    assert np.mean(actions > 1.0) > 0.1
    uniform = exploration_policy(BCOOptions(exploration="uniform"), low, high, seed=0)
    assert np.mean(np.abs([uniform.predict(None)[0] for _ in range(2000)]) < 0.05) < 0.03


class _Linear(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.layer = torch.nn.Linear(3, 1)

    def forward(self, x):
        return self.layer(torch.as_tensor(x, dtype=torch.float32))


def test_split_tail_holds_out_the_last_transitions():
    train, val = split_tail(10, 0.2)
    np.testing.assert_array_equal(train, np.arange(8))
    np.testing.assert_array_equal(val, [8, 9])
    assert len(split_tail(10, 0.0)[1]) == 0 and len(split_tail(3, 0.01)[1]) == 1


@pytest.mark.slow
def test_fit_learns_and_keeps_the_best_validation_epoch():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 3)).astype(np.float32)
    y = x @ np.array([[1.0], [-2.0], [0.5]], np.float32)
    torch.manual_seed(0)
    model = _Linear()
    result = fit(model, x, y, epochs=30, batch_size=32, learning_rate=1e-2, rng=rng,
                 validation_fraction=0.25, patience=3)
    assert result.val_losses[-1] < 0.1 * result.val_losses[0]
    with torch.no_grad():
        held_out = (model(x[300:]) - torch.from_numpy(y[300:])).pow(2).mean().item()
    assert held_out == pytest.approx(min(result.val_losses), rel=1e-5)
    assert result.best_val_loss == min(result.val_losses)


def test_fit_stops_early_when_validation_stops_improving():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 3)).astype(np.float32)
    y = rng.normal(size=(200, 1)).astype(np.float32)  # nothing to learn
    torch.manual_seed(0)
    result = fit(_Linear(), x, y, epochs=50, batch_size=16, learning_rate=1e-2, rng=rng,
                 validation_fraction=0.3, patience=2)
    assert len(result.train_losses) < 50
    assert len(result.train_losses) == result.best_epoch + 3  # stopped 2 epochs after the best


@pytest.mark.parametrize("options, floor", [
    (BCOOptions(), 0.08),
    (BCOOptions(inputs="frames+differences", learning_rate=1e-4), 0.18),
], ids=["defaults", "frame-differences"])
@pytest.mark.slow
def test_inverse_dynamics_labels_held_out_expert_transitions(options, floor):
    """BCO's inverse model, trained only on the kit's multi-scale exploration of
    InvertedPendulum (6,000 steps, 12 epochs), labels the shipped expert's transitions
    (its privileged actions are read here, for the check only). With the defaults (frames,
    Adam 1e-3) the correlation was 0.169 (seed 0) and 0.216 (seed 1) on 3 expert episodes,
    with labels of the expert's spread (std 0.025 and 0.020 against the true 0.020); with
    frame differences as inputs and Adam 1e-4, 0.402 and 0.366 on the 2 episodes used here
    (std 0.027 and 0.026 against 0.024). Uniform exploration with 10,000 steps and 10
    epochs gave 0.136 and labels 5x too spread. Floors: about half the lower correlation,
    3x the expert's spread."""
    from ifo_kit import load_expert
    from ifo_kit.demos import record_demos

    low, high = np.array([-3.0], np.float32), np.array([3.0], np.float32)
    stacks, actions = collect(ENV, exploration_policy(options, low, high, seed=0), 6000, seed=0)
    torch.manual_seed(0)
    model = StackRegressor(low, high, options.inputs)
    result = fit(model, stacks, actions, epochs=12, batch_size=options.batch_size,
                 learning_rate=options.learning_rate, rng=np.random.default_rng(0),
                 validation_fraction=0.1, patience=12)
    assert result.best_val_loss < 0.7 * result.val_losses[0]
    demos = record_demos(load_expert(ENV), ENV, 2, seed=123, progress=False)
    inputs, labels = label_demos(model, demos.videos)
    assert inputs.shape == (2000, 4, 64, 64) and labels.shape == (2000, 1)
    np.testing.assert_allclose(
        labels, batched_inference(model, np.concatenate([frame_stacks(v) for v in demos.videos])))
    true = np.concatenate(demos.privileged.actions).reshape(-1)
    correlation = np.corrcoef(labels[:, 0], true)[0, 1]
    assert correlation > floor, correlation
    assert labels.std() < 3 * true.std(), (labels.std(), true.std())
    quality = label_quality(model, demos)  # the same measurement, as the kit reports it
    assert quality["transitions"] == 2000
    assert quality["correlation"][0] == pytest.approx(correlation)
    assert quality["label_std"][0] == pytest.approx(labels.std(), rel=1e-5)
    assert quality["true_std"][0] == pytest.approx(true.std(), rel=1e-5)


def test_frame_differences_are_inputs_only_when_asked():
    from ifo_kit.methods.bco import with_differences

    frames = torch.zeros(2, 4, 64, 64)
    frames[:, 2:, 10, 10] = 1.0  # a pixel lights up between the 2nd and 3rd frame
    x = with_differences(frames)
    assert x.shape == (2, 7, 64, 64)
    torch.testing.assert_close(x[:, :4], frames)
    assert x[:, 5, 10, 10].tolist() == [1.0, 1.0]  # o_2 - o_1
    assert x[:, [4, 6]].abs().sum() == 0 and x[:, 4:].abs().sum() == 2
    low, high = np.array([-1.0, -1.0], np.float32), np.array([1.0, 1.0], np.float32)
    plain, diff = StackRegressor(low, high), StackRegressor(low, high, "frames+differences")
    assert plain.net[0].in_channels == 4 and diff.net[0].in_channels == 7
    stacks = np.random.default_rng(0).integers(0, 256, (3, 4, 64, 64), dtype=np.uint8)
    assert diff(stacks).shape == (3, 2) and diff(stacks).abs().max() <= 1.0
    with pytest.raises(ValueError, match="inputs"):
        BCOOptions.from_dict({"inputs": "differences"})
    with pytest.raises(ValueError, match="inputs"):
        StackRegressor(low, high, "pixels")


def test_a_saved_regressor_loads_with_its_inputs(tmp_path):
    from ifo_kit.methods.bco import _load_model

    low, high = np.array([-2.0], np.float32), np.array([2.0], np.float32)
    torch.manual_seed(0)
    model = StackRegressor(low, high, "frames+differences").eval()
    options = BCOOptions(inputs="frames+differences").to_dict()
    torch.save({"policy": model.state_dict(), "inverse_dynamics": model.state_dict(),
                "low": low.tolist(), "high": high.tolist(), "options": options},
               tmp_path / "policy.pt")
    loaded = _load_model(tmp_path, "policy")
    assert loaded.inputs == "frames+differences"
    stacks = np.random.default_rng(1).integers(0, 256, (2, 4, 64, 64), dtype=np.uint8)
    with torch.no_grad():
        torch.testing.assert_close(loaded(stacks), model(stacks))


def test_frame_stacks_give_back_the_stacked_array_from_its_distinct_frames():
    from ifo_kit.methods.frame_stacks import FrameStacks, FrameStacksBuilder

    rng = np.random.default_rng(0)
    episodes = [rng.integers(0, 256, (n + 1, 8, 8), dtype=np.uint8) for n in (5, 1, 7)]
    episodes[2][0] = episodes[0][0]  # the same first frame in two episodes
    builder, stacked = FrameStacksBuilder(block=4), []   # blocks smaller than the data
    for frames in episodes:
        for stack in frame_stacks(frames):
            builder.add(stack)
            stacked.append(stack)
        builder.new_episode()
    stacked, stacks = np.stack(stacked), builder.build()
    assert stacks.shape == stacked.shape == (13, 4, 8, 8) and len(stacks) == 13
    np.testing.assert_array_equal(np.asarray(stacks), stacked)
    for key in (0, -1, slice(2, 9), np.array([12, 0, 5, 5])):
        np.testing.assert_array_equal(stacks[key], stacked[key])
    assert len(stacks.frames) == 6 + 2 + 8   # each episode's frames once, its own
    both = stacks.concatenate(stacks)
    np.testing.assert_array_equal(np.asarray(both), np.concatenate([stacked, stacked]))
    with pytest.raises(ValueError, match="outside"):
        FrameStacks(stacks.frames[:3], stacks.index)
    with pytest.raises(ValueError, match="no stack"):
        FrameStacksBuilder().build()
    with pytest.raises(ValueError, match="4 frames"):
        builder.add(stacked[0])
        builder.add(stacked[0, :3])


def test_collect_keeps_exactly_the_stacks_the_env_recorded_in_a_quarter_of_the_memory():
    """The same exploration recorded as the stacked array (how ``collect`` kept it before)
    and by ``collect``: identical stacks and actions, across resets."""
    low, high = np.array([-3.0], np.float32), np.array([3.0], np.float32)
    options = BCOOptions(exploration="uniform")
    stacks, actions = collect(ENV, exploration_policy(options, low, high, seed=3), 400, seed=3)
    env, policy = make_env(ENV, observation="pixels"), exploration_policy(options, low, high, 3)
    env.action_space.seed(3)
    obs, _ = env.reset(seed=3)
    recorded, episode = [], 0
    for _ in range(400):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        recorded.append(info["frame_stack"])
        if terminated or truncated:
            episode += 1
            obs, _ = env.reset(seed=3 + episode)
    assert episode >= 5   # uniform actions drop the pole within tens of steps
    recorded = np.stack(recorded)
    np.testing.assert_array_equal(np.asarray(stacks), recorded)
    assert actions.shape == (400, 1)
    assert stacks.nbytes < 0.35 * recorded.nbytes


def test_fit_on_frame_stacks_is_fit_on_their_array():
    """Same seeds, same data: the per-epoch losses of a fit on ``FrameStacks`` and on the
    stacked array agree to every digit (validation included)."""
    from ifo_kit.methods.frame_stacks import FrameStacksBuilder

    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, (121, 64, 64), dtype=np.uint8)
    builder = FrameStacksBuilder()
    for stack in frame_stacks(frames):
        builder.add(stack)
    stacks = builder.build()
    targets = rng.uniform(-1, 1, (120, 1)).astype(np.float32)
    low, high = np.array([-1.0], np.float32), np.array([1.0], np.float32)
    losses = []
    for inputs in (stacks, np.asarray(stacks)):
        torch.manual_seed(0)
        result = fit(StackRegressor(low, high), inputs, targets, epochs=2, batch_size=32,
                     learning_rate=1e-3, rng=np.random.default_rng(0),
                     validation_fraction=0.25, patience=2)
        losses.append((result.train_losses, result.val_losses))
    assert losses[0] == losses[1]
    assert len(losses[0][1]) == 2


def test_label_quality_reads_a_collapsed_inverse_model_as_nan_correlation_without_warnings():
    """A collapsed M (one output for every stack, as the locomotion runs' models) has
    label spread 0 and no defined correlation; a model whose labels vary gets a number."""
    import warnings
    from types import SimpleNamespace

    rng = np.random.default_rng(0)
    video = rng.integers(0, 256, (41, 64, 64), dtype=np.uint8)
    low, high = np.array([-1.0, -1.0], np.float32), np.array([1.0, 1.0], np.float32)
    torch.manual_seed(0)
    model = StackRegressor(low, high)
    n = len(label_demos(model, [video])[1])
    true = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    demos = SimpleNamespace(videos=[video], privileged=SimpleNamespace(actions=[true]))
    varied = label_quality(model, demos)
    assert np.isfinite(varied["correlation"]).all() and (varied["label_std"] > 0).all()
    with torch.no_grad():                          # collapse: the last layer's output is 0
        model.net[-1].weight.zero_()
        model.net[-1].bias.zero_()
    with warnings.catch_warnings():
        warnings.simplefilter("error")             # numpy's divide warning would raise
        collapsed = label_quality(model, demos)
    assert np.isnan(collapsed["correlation"]).all()
    np.testing.assert_array_equal(collapsed["label_std"], [0.0, 0.0])
    np.testing.assert_allclose(collapsed["mean_abs_error"], np.abs(true).mean(axis=0), rtol=1e-6)
    assert collapsed["transitions"] == n
