"""proprio-sac: the frame replay rebuilds the rollout's stacks (the state replay of its
oracle hands D the stored transitions), rewards come from the current D at sample time,
terminal transitions get the absorbing value, and a tiny InvertedPendulum run learns
above random and resumes from its checkpoint; the task-reward control pays the env's
reward the learner never sees, and neither control renders a frame."""

import numpy as np
import pytest

from ifo_kit.methods.absorbing import (AbsorbingReward, absorbing_reward_at_optimum,
                                       expert_termination_rate)
from ifo_kit.methods.frame_replay import (FrameReplayBuffer, StateReplayBuffer,
                                          TaskRewardReplayBuffer)
from ifo_kit.methods.proprio_sac import SACOptions

ENV = "InvertedPendulum-v5"


def fill(buffer_size: int, steps: int, seed: int = 0):
    """A FrameReplayBuffer fed ``steps`` random-policy transitions through a VecEnv (auto
    resets, episodes of 5-25 steps), and the stacks the env handed out, per step."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ifo_kit.envs import make_env

    venv = DummyVecEnv([lambda: make_env(ENV, capture=True)])
    venv.seed(seed)
    venv.action_space.seed(seed)
    buffer = FrameReplayBuffer(buffer_size, venv.observation_space, venv.action_space)
    obs, seen, episode_ends = venv.reset(), [], 0
    for _ in range(steps):
        action = np.array([venv.action_space.sample()])
        next_obs, reward, done, infos = venv.step(action)
        stored_next = infos[0]["terminal_observation"][None] if done[0] else next_obs
        buffer.add(obs, stored_next, action, reward, done, infos)
        seen.append(infos[0]["frame_stack"].copy())
        episode_ends += int(done[0])
        obs = next_obs
    venv.close()
    return buffer, seen, episode_ends


def test_the_replay_rebuilds_every_stack_the_rollout_saw_across_episode_ends():
    buffer, seen, episode_ends = fill(buffer_size=1000, steps=120)
    assert episode_ends >= 3  # random InvertedPendulum episodes end within a few dozen steps
    slots = np.arange(120)
    assert buffer.valid(slots).all()
    np.testing.assert_array_equal(buffer.stacks(slots), np.stack(seen))
    # the first stack of an episode is clamped to its first frame, as frame_stacks does
    starts = np.nonzero(buffer.frame_index[:120] == 1)[0]
    assert len(starts) == buffer.n_episodes >= 4
    first = buffer.stacks(starts)
    assert (first[:, 0] == first[:, 2]).all()


def test_a_wrapped_replay_rebuilds_what_it_still_holds_and_forgets_old_first_frames():
    buffer, seen, _ = fill(buffer_size=50, steps=130)
    slots = np.arange(50)
    order = (buffer.pos + slots) % 50           # oldest to newest
    valid = buffer.valid(order)
    assert valid[3:].all() and valid.sum() >= 47  # at most the 3 oldest have lost frames
    newest_first = np.stack(seen[-50:])
    np.testing.assert_array_equal(buffer.stacks(order[valid]), newest_first[valid])
    held = set(buffer.episode[buffer.episode >= 0].tolist())
    assert set(buffer.first_frames) <= held   # no first frame of a forgotten episode
    assert buffer.latest(20).tolist() == order[-20:].tolist()


def test_the_state_replay_hands_d_each_transition_with_its_true_last_state_and_survives_a_save():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ifo_kit.envs import make_env

    venv = DummyVecEnv([lambda: make_env(ENV)])      # renders nothing: no frame to keep
    venv.seed(0)
    venv.action_space.seed(0)
    buffer = StateReplayBuffer(500, venv.observation_space, venv.action_space)
    obs, states, next_states, ends = venv.reset(), [], [], 0
    for _ in range(200):
        action = np.array([venv.action_space.sample()])
        next_obs, reward, done, infos = venv.step(action)
        # as SB3's SAC stores it: the episode's last state, not the auto-reset's first
        stored_next = infos[0]["terminal_observation"][None] if done[0] else next_obs
        buffer.add(obs, stored_next, action, reward, done, infos)
        states.append(obs[0].copy())
        next_states.append(stored_next[0].copy())
        ends += int(done[0])
        obs = next_obs
    assert ends >= 3
    batch = buffer.batch(np.arange(200))
    assert sorted(batch) == ["next_state", "state"] and batch["state"].dtype == np.float32
    np.testing.assert_allclose(batch["state"], np.stack(states), rtol=1e-6)
    np.testing.assert_allclose(batch["next_state"], np.stack(next_states), rtol=1e-6)
    ended = np.flatnonzero(buffer.dones[:200, 0])
    # a last state is far from the next episode's first (the pole had fallen)
    assert np.abs(batch["next_state"][ended] - batch["state"][ended + 1]).max() > 0.1
    assert buffer.valid(np.arange(200)).all()

    def pole_angle(b):
        return np.abs(b["next_state"][:, 1]).astype(np.float32)

    buffer.reward_fn, buffer.absorbing = pole_angle, False
    np.testing.assert_allclose(buffer.transition_rewards(np.arange(200)), pole_angle(batch))
    restored = StateReplayBuffer(500, venv.observation_space, venv.action_space)
    restored.load_state_dict(buffer.state_dict())
    assert (restored.pos, restored.full) == (buffer.pos, buffer.full)
    for key, value in restored.batch(np.arange(200)).items():
        np.testing.assert_array_equal(value, batch[key])
    slots = np.arange(200)
    np.testing.assert_array_equal(restored.terminal(slots), buffer.terminal(slots))


def test_the_task_reward_replay_pays_back_the_reward_the_learner_was_not_shown():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ifo_kit.envs import make_env
    from ifo_kit.rewards import HideTrueReward, TaskReward

    env_id = "Hopper-v5"   # its reward varies from step to step (InvertedPendulum's is 1)
    venv = HideTrueReward(DummyVecEnv([lambda: make_env(env_id)]))
    venv.seed(0)
    venv.action_space.seed(0)
    buffer = TaskRewardReplayBuffer(300, venv.observation_space, venv.action_space)
    obs, paid, ends = venv.reset(), [], 0
    for _ in range(150):
        action = np.array([venv.action_space.sample()])
        next_obs, reward, done, infos = venv.step(action)
        assert reward[0] == 0.0                   # the learner's env shows nothing
        stored_next = infos[0]["terminal_observation"][None] if done[0] else next_obs
        buffer.add(obs, stored_next, action, reward, done, infos)
        paid.append(infos[0]["true_reward"])
        ends += int(done[0])
        obs = next_obs
    venv.close()
    assert ends >= 1 and np.std(paid) > 0.1
    slots = np.arange(150)
    assert buffer.rewards[slots, 0].max() == 0.0  # SB3's own copy: the hidden reward
    batch = buffer.batch(slots)
    assert sorted(batch) == ["next_state", "state", "true_reward"]
    np.testing.assert_allclose(batch["true_reward"], paid, rtol=1e-6)
    buffer.reward_fn, buffer.absorbing = TaskReward().reward, False
    np.testing.assert_allclose(buffer.transition_rewards(slots), paid, rtol=1e-6)
    restored = TaskRewardReplayBuffer(300, venv.observation_space, venv.action_space)
    restored.load_state_dict(buffer.state_dict())
    np.testing.assert_array_equal(restored.batch(slots)["true_reward"], batch["true_reward"])
    with pytest.raises(ValueError, match="HideTrueReward"):
        buffer.add(obs, obs, action, reward, np.array([False]), [{}])


@pytest.mark.parametrize("cached", [False, True])
def test_rewards_come_from_the_current_discriminator_when_sampled(cached):
    from ifo_kit.discriminator import DiscriminatorConfig, DiscriminatorTrainer
    from ifo_kit.rewards import DiscriminatorReward

    buffer, seen, _ = fill(buffer_size=1000, steps=200)
    expert = np.stack(seen[:100])[:, ::-1].copy()  # any other stacks will do as "expert"
    reward_model = DiscriminatorReward(DiscriminatorTrainer(expert, DiscriminatorConfig(
        steps_per_iteration=20), seed=0))

    buffer.reward_fn, buffer.absorbing = reward_model.reward, False   # as proprio-sac wires it
    if cached:  # as proprio-sac's run wires it: the cache follows D's own update count
        buffer.reward_version = lambda: reward_model.version
    indices = np.arange(0, 200, 7)
    before = buffer._get_samples(indices).rewards.numpy().ravel()
    np.testing.assert_allclose(before, reward_model.reward({"frame_stack": buffer.stacks(indices)}),
                               rtol=1e-6)
    reward_model.update({"frame_stack": np.stack(seen[100:])})   # D learns ...
    after = buffer._get_samples(indices).rewards.numpy().ravel()
    np.testing.assert_allclose(after, reward_model.reward({"frame_stack": buffer.stacks(indices)}),
                               rtol=1e-6)
    assert np.abs(after - before).max() > 1e-3                  # ... and the pay changes
    # what SB3 stored (here the env's reward, 1 a step) is never what the learner gets
    assert not np.allclose(after, buffer.rewards[indices, 0])


def test_with_a_reward_version_each_slot_is_paid_once_per_discriminator():
    buffer, _, _ = fill(buffer_size=50, steps=50)   # full: the next add overwrites slot 0
    asked, scale, version = [], [1.0], [0]

    def reward_fn(batch):
        stacks = batch["frame_stack"]
        asked.append(len(stacks))
        return scale[0] * stacks.reshape(len(stacks), -1).mean(1).astype(np.float32)

    buffer.reward_fn, buffer.absorbing = reward_fn, False
    buffer.reward_version = lambda: version[0]
    indices = np.array([0, 5, 0, 7, 5])
    first = buffer.transition_rewards(indices)
    np.testing.assert_allclose(first, scale[0] * buffer.stacks(indices).reshape(5, -1).mean(1),
                               rtol=1e-6)
    assert asked == [3]                               # three distinct slots, one D call
    np.testing.assert_array_equal(buffer.transition_rewards(indices[:2]), first[:2])
    assert asked == [3]                               # the same D: all of them cached
    scale[0], version[0] = 2.0, 1                     # D is updated ...
    np.testing.assert_allclose(buffer.transition_rewards(indices), 2 * first, rtol=1e-6)
    assert asked == [3, 3]                            # ... and every slot is paid afresh
    # a new transition in slot 0 (a white frame) is paid for what it shows, not the old one
    last = buffer.buffer_size - 1
    index = 1 if buffer.dones[last, 0] else int(buffer.frame_index[last]) + 1
    white = np.full((4, *buffer.frame_shape), 255, np.uint8)
    obs = buffer.next_observations[last]
    buffer.add(obs, obs, buffer.actions[last], np.zeros(1), np.zeros(1),
               [{"frame_stack": white, "frame_index": index}])
    assert buffer.valid([0]).all()
    new = buffer.transition_rewards(np.array([0, 5]))
    assert asked == [3, 3, 1]
    assert new[0] == pytest.approx(2 * buffer.stacks([0]).mean()) and new[0] > 2 * first[0]
    assert new[1] == 2 * first[1]


def test_terminal_transitions_get_the_absorbing_value_and_time_limits_do_not():
    buffer, _, _ = fill(buffer_size=1000, steps=60)
    buffer.reward_fn = lambda batch: np.ones(len(batch["frame_stack"]), np.float32)
    buffer.absorbing_reward_fn = lambda: 0.5
    assert buffer.absorbing_reward() == 0.5
    for _ in range(3000):
        buffer.update_absorbing_value()
    value = buffer.absorbing_value
    assert 0 < value < 0.5 / (1 - buffer.gamma)       # learned from 0, towards r_abs/(1-g)
    terminal = np.nonzero(buffer.terminal(np.arange(60)))[0]
    other = np.nonzero(~buffer.terminal(np.arange(60)))[0]
    assert len(terminal) >= 2
    rewards = buffer.transition_rewards(np.arange(60))
    np.testing.assert_allclose(rewards[terminal], 1.0 + buffer.gamma * value, rtol=1e-6)
    np.testing.assert_allclose(rewards[other], 1.0)
    buffer.timeouts[terminal[0], 0] = 1.0    # the same end, now a time limit: no absorbing
    assert not buffer.terminal([terminal[0]])[0]
    assert buffer.transition_rewards([terminal[0]])[0] == pytest.approx(1.0)


def test_the_fixed_point_of_the_absorbing_value_is_r_abs_over_one_minus_gamma():
    buffer, _, _ = fill(buffer_size=100, steps=10)
    buffer.reward_fn = lambda batch: np.full(len(batch["frame_stack"]), 0.2, np.float32)
    buffer.absorbing_reward_fn = lambda: 0.2
    buffer.tau = 0.5
    for _ in range(5000):
        buffer.update_absorbing_value()
    assert buffer.absorbing_value == pytest.approx(0.2 / (1 - buffer.gamma), rel=1e-3)
    buffer.entropy_cost = 0.3   # each step of the soft value costs alpha E[log pi] = 0.3
    for _ in range(5000):
        buffer.update_absorbing_value()
    assert buffer.absorbing_value == pytest.approx((0.2 - 0.3) / (1 - buffer.gamma), rel=1e-3)


def test_the_entropy_cost_is_positive_for_a_narrow_policy_and_negative_for_a_wide_one():
    import torch
    from stable_baselines3 import SAC

    from ifo_kit.envs import make_env
    from ifo_kit.methods.absorbing import entropy_cost

    env = make_env(ENV)
    model = SAC("MlpPolicy", env, seed=0, device="cpu")
    env.observation_space.seed(0)
    observations = np.stack([env.observation_space.sample() for _ in range(256)])
    costs = {}
    for log_std in (-3.0, -0.2):
        with torch.no_grad():
            model.actor.log_std.weight.zero_()
            model.actor.log_std.bias.fill_(log_std)
        costs[log_std] = entropy_cost(model, observations)
    # alpha starts at 1. A std of e^-3 gives log pi of about +1.6; the widest a tanh-squashed
    # Gaussian gets is uniform on the box, log pi = -log 2, nearly reached at std e^-0.2
    assert costs[-3.0] > 1.0 and costs[-0.2] < -0.6, costs


def test_r_abs_is_computed_once_per_discriminator_and_again_after_it_changes():
    buffer, _, _ = fill(buffer_size=100, steps=30)
    calls, pay = [], {"abs": 0.2}

    def absorbing_reward_fn():
        calls.append(1)
        return pay["abs"]

    buffer.reward_fn = lambda batch: np.ones(len(batch["frame_stack"]), np.float32)
    buffer.absorbing_reward_fn = absorbing_reward_fn
    for _ in range(5):
        buffer.sample(8)
    assert len(calls) == 1                # asked once for five gradient steps
    pay["abs"] = 0.7                      # D learns ...
    assert buffer.absorbing_reward() == pytest.approx(0.2)  # ... unseen until told
    buffer.reward_changed()
    assert buffer.absorbing_reward() == pytest.approx(0.7) and len(calls) == 2
    buffer.absorbing_reward_fn = None
    buffer.reward_changed()
    with pytest.raises(RuntimeError, match="absorbing_reward_fn is not set"):
        buffer.absorbing_reward()


@pytest.mark.parametrize("form", ["neg_log_d", "logit"])
def test_ending_pays_the_worst_real_stack_when_only_the_imitator_ends(form):
    real = np.array([-2.0, 0.1, 0.4, 3.0]) if form == "logit" else np.array([0.01, 0.1, 0.4, 3.0])
    # an expert that never fails (Hopper's): D is sure x_abs is the imitator's
    assert absorbing_reward_at_optimum(0.01, 0.0, real, form) == real.min()
    # demos that end at a goal and an imitator that never arrives: ending is the expert's
    assert absorbing_reward_at_optimum(0.0, 0.001, real, form) == real.max()


def test_with_both_ending_r_abs_is_the_reward_at_the_optimal_logit_held_in_range():
    import math

    real = np.array([-5.0, 5.0])
    # p_i = 2 p_e: D*(x_abs) = 2/3, logit log 2
    assert absorbing_reward_at_optimum(0.02, 0.01, real, "logit") == pytest.approx(-math.log(2))
    assert absorbing_reward_at_optimum(0.02, 0.01, np.array([0.0, 5.0]), "neg_log_d") == (
        pytest.approx(math.log(1.5)))     # softplus(-log 2)
    assert absorbing_reward_at_optimum(0.02, 0.01, np.array([0.0, 0.1]), "neg_log_d") == 0.1
    assert absorbing_reward_at_optimum(0.0, 0.0, real, "logit") == 0.0  # D cannot tell
    # least squares (AMP): d* = (p_e - p_i) / (p_e + p_i) = -1/3, r = 1 - (4/3)^2 / 4 = 5/9
    assert absorbing_reward_at_optimum(0.02, 0.01, np.array([0.0, 1.0]), "amp") == (
        pytest.approx(5 / 9))


def test_absorbing_reward_reads_terminations_from_the_buffer_and_pays_its_worst_stack():
    buffer, _, episode_ends = fill(buffer_size=1000, steps=120)
    def brightness(batch):
        stacks = batch["frame_stack"]
        return stacks.reshape(len(stacks), -1).mean(1).astype(np.float32)

    buffer.reward_fn = brightness
    # pays 255, more than any rendered stack
    expert = {"frame_stack": np.full((5, 4, 64, 64), 255, np.uint8)}
    absorbing = AbsorbingReward(buffer, expert, 0.0, "neg_log_d", window=50)
    assert absorbing.p_imitator() == pytest.approx(episode_ends / 120)
    window = buffer.batch(buffer.latest(50))
    assert absorbing() == pytest.approx(brightness(window).min())


def test_the_expert_termination_rate_counts_demos_that_ended_early():
    from ifo_kit.demos import VideoDemos

    short = np.random.default_rng(0).integers(0, 255, (31, 64, 64), dtype=np.uint8)
    full = np.random.default_rng(1).integers(0, 255, (1001, 64, 64), dtype=np.uint8)
    assert expert_termination_rate(VideoDemos(ENV, [short, full])) == pytest.approx(1 / 1030)
    assert expert_termination_rate(VideoDemos(ENV, [full])) == 0.0


def test_options_are_checked():
    with pytest.raises(ValueError, match="unknown SACOptions key"):
        SACOptions.from_dict({"batchsize": 64})
    with pytest.raises(ValueError, match="gamma"):
        SACOptions(gamma=1.0)
    with pytest.raises(ValueError, match="n_envs=2"):
        fill_space = __import__("gymnasium").spaces.Box(-1, 1, (3,))
        FrameReplayBuffer(10, fill_space, fill_space, n_envs=2)


@pytest.mark.slow
def test_a_tiny_run_learns_above_random_and_resumes_from_its_checkpoint(tmp_path):
    from ifo_kit.demos import record_demos
    from ifo_kit.envs import make_env
    from ifo_kit.evaluation import RandomPolicy, evaluate
    from ifo_kit.experts import load_expert
    from ifo_kit.train import train_imitator

    demos = record_demos(load_expert(ENV), ENV, 2, seed=100_000, progress=False)
    options = {"learning_starts": 1000, "disc_every": 500, "checkpoint_every": 1000,
               "absorbing_entropy": True}
    common = dict(method="proprio-sac", seed=0, out_dir=tmp_path, progress_bar=False,
                  eval_episodes=10, curve_points=4, method_options=options)
    first = train_imitator(ENV, demos, steps=2000, **common)
    assert (tmp_path / "checkpoint.pt").exists() and first["env_steps"] == 2000
    record = train_imitator(ENV, demos, steps=4000, **common)       # resumes at 2000
    assert record["env_steps"] == 4000 and record["method"] == "proprio-sac"
    assert [p["env_steps"] for p in record["learning_curve"]][:4] == [500, 1000, 1500, 2000]
    random = evaluate(RandomPolicy(make_env(ENV).action_space, seed=0), ENV, 10, seed=900_000)
    assert record["return_mean"] > 2 * random.mean, (record["return_mean"], random.mean)
    assert record["iterations"] == 7  # D updates at 1000, 1500, ..., 4000
    # each curve point's policy is kept (both sessions), and it is the one evaluated:
    # its curve episodes repeat exactly
    from ifo_kit.research.curve_policies import kept_policies
    kept = kept_policies(tmp_path)
    assert [steps for steps, _ in kept] == [p["env_steps"] for p in record["learning_curve"]]
    steps, folder = kept[2]
    again = evaluate(load_expert(folder), ENV, 3, seed=500_000 + steps)
    assert again.mean == pytest.approx(record["learning_curve"][2]["true_return"], abs=1e-9)
    assert load_expert(folder).meta["steps"] == steps
    # the last point's policy is the final one (taken after the last SAC update)
    obs = demos.privileged.states[0][:20]
    final, last = load_expert(tmp_path / "policy"), load_expert(kept[-1][1])
    assert kept[-1][0] == 4000
    np.testing.assert_array_equal(final.predict(obs)[0], last.predict(obs)[0])
    # D's weights are kept at the same points, and the last are the final D's
    from ifo_kit.research.reward_probe import (episode_logits, kept_discriminators,
                                               load_run_discriminator)
    assert [s for s, _ in kept_discriminators(tmp_path)] == [s for s, _ in kept]
    final_d, last_d = load_run_discriminator(tmp_path), load_run_discriminator(tmp_path, 4000)
    frames = np.asarray(demos.videos[0][:8])
    np.testing.assert_array_equal(episode_logits(final_d, frames),
                                  episode_logits(last_d, frames))
    # the expert never falls, so ending an episode pays no more than D's worst real stack
    log = __import__("pandas").read_csv(tmp_path / "logs" / "progress.csv")
    updates = log.dropna(subset=["imitation/absorbing_reward"])
    assert len(updates) >= 3  # logged at episode ends: updates between two share a row
    assert (updates["imitation/absorbing_reward"]
            <= updates["imitation/learned_reward_mean"]).all()
    # charged to x_abs too: estimated at every D update (0 would mean never computed)
    assert np.isfinite(updates["imitation/entropy_cost"]).all()
    assert (updates["imitation/entropy_cost"] != 0).all()
    with pytest.raises(ValueError, match="belongs to a run"):
        train_imitator(ENV, demos, steps=5000, **{**common, "seed": 1})


@pytest.fixture
def captures(monkeypatch):
    """The ``capture`` argument of every ``ifo_kit.envs.make_env`` call, in order."""
    import ifo_kit.envs

    make_env, seen = ifo_kit.envs.make_env, []

    def recording_make_env(*args, **kwargs):
        seen.append(kwargs.get("capture", False))
        return make_env(*args, **kwargs)

    monkeypatch.setattr(ifo_kit.envs, "make_env", recording_make_env)
    return seen


@pytest.mark.slow
def test_the_constant_reward_control_pays_its_constant_and_renders_nothing(tmp_path, captures):
    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.train import train_imitator
    from ifo_kit.rewards import constant_reward_sign

    demos = record_demos(load_expert(ENV), ENV, 2, seed=100_000, progress=False)
    captures.clear()    # recording the demos rendered: the run must not
    record = train_imitator(ENV, demos, method="proprio-sac", steps=2000,
                            out_dir=tmp_path / "sac", seed=0, progress_bar=False,
                            eval_episodes=3, curve_points=1, control="constant-reward",
                            method_options={"learning_starts": 1000, "disc_every": 500})
    assert record["control"] == "constant-reward" and record["env_steps"] == 2000
    assert captures and not any(captures)      # no D reads a frame: nothing rendered
    log = __import__("pandas").read_csv(tmp_path / "sac" / "logs" / "progress.csv")
    paid = log["imitation/learned_reward_mean"].dropna()
    assert len(paid) >= 2 and constant_reward_sign(ENV) == 1.0
    np.testing.assert_array_equal(paid, 1.0)   # +1 a step, whatever happened
    assert np.allclose(log["imitation/absorbing_value"].dropna(), 0.0)   # ending pays 0 after


@pytest.mark.slow
def test_the_task_reward_control_learns_from_the_envs_reward(tmp_path, captures):
    from ifo_kit.demos import record_demos
    from ifo_kit.envs import make_env
    from ifo_kit.evaluation import RandomPolicy, evaluate
    from ifo_kit.experts import load_expert
    from ifo_kit.train import train_imitator

    demos = record_demos(load_expert(ENV), ENV, 2, seed=100_000, progress=False)
    captures.clear()
    common = dict(seed=0, progress_bar=False, eval_episodes=10, curve_points=2,
                  control="task-reward")
    record = train_imitator(ENV, demos, method="proprio-sac", steps=3000,
                            out_dir=tmp_path / "sac", **common,
                            method_options={"learning_starts": 1000, "disc_every": 500})
    assert record["control"] == "task-reward" and record["env_steps"] == 3000
    assert captures and not any(captures)      # no D: the training env never renders
    random = evaluate(RandomPolicy(make_env(ENV).action_space, seed=0), ENV, 10, seed=900_000)
    assert record["return_mean"] > 2 * random.mean, (record["return_mean"], random.mean)
    # what the learner was paid is the env's reward: on InvertedPendulum 1 a step, 0 for
    # the step on which the pole falls (v5), so each window's mean is 1 - its falls / 500
    log = __import__("pandas").read_csv(tmp_path / "sac" / "logs" / "progress.csv")
    updates = log.dropna(subset=["imitation/learned_reward_mean"])
    assert len(updates) >= 2 and (updates["imitation/terminal_transitions"] > 0).any()
    np.testing.assert_allclose(updates["imitation/learned_reward_mean"],
                               1 - updates["imitation/terminal_transitions"] / 500, atol=1e-6)
    # ending pays nothing after it: SAC's plain target, V_abs stays 0
    assert np.allclose(log["imitation/absorbing_value"].dropna(), 0.0)
