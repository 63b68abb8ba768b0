import json
import re

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from ifo_kit import make_env
from ifo_kit.demos import VideoDemos, record_demos
from ifo_kit.discriminator import StackDiscriminator
from ifo_kit.evaluation import RandomPolicy
from ifo_kit.train import ImitationConfig, train_imitator
from ifo_kit.methods import VIDEO_METHODS
from ifo_kit.rewards import HideTrueReward, ReturnScaler

ENV = "InvertedPendulum-v5"
TINY = dict(ppo_overrides={"n_steps": 256, "batch_size": 64}, eval_episodes=3,
            curve_episodes=1, progress_bar=False)


@pytest.fixture(scope="module")
def demo_set():
    env = make_env(ENV)
    return record_demos(RandomPolicy(env.action_space, seed=0), ENV, 4, seed=0,
                        progress=False)


@pytest.fixture(scope="module")
def video(demo_set):
    return demo_set.video_only()


def test_hide_true_reward_moves_it_into_info():
    venv = HideTrueReward(DummyVecEnv([lambda: make_env(ENV)]))
    venv.seed(0)
    venv.reset()
    _, rewards, _, infos = venv.step(np.zeros((1, 1)))
    assert rewards[0] == 0.0 and infos[0]["true_reward"] == 1.0


def test_return_scaler_brings_returns_to_unit_scale():
    scaler = ReturnScaler(n_envs=1, gamma=0.9)
    rewards = np.full((2000, 1), 5.0)
    starts = np.zeros((2000, 1))
    starts[::100] = 1
    scaled = scaler(rewards, starts)
    assert 0.05 < scaled[0, 0] < 1.0  # 5 / std(discounted returns in 5..50)


@pytest.mark.slow
def test_train_writes_a_complete_record(video, tmp_path):
    record = train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path, **TINY)
    on_disk = json.loads((tmp_path / "result.json").read_text())
    assert on_disk == json.loads(json.dumps(record))
    for key in ("normalized_score", "normalized_score_stderr", "eval_episodes", "env_steps",
                "wall_seconds", "learning_curve"):
        assert key in record
    assert record["env_steps"] == 512 and record["iterations"] == 2
    assert record["eval_episodes"] == 3 and record["n_demos"] == 4
    assert [p["iteration"] for p in record["learning_curve"]] == [1, 2]
    assert (tmp_path / "logs" / "progress.csv").exists()
    assert list((tmp_path / "logs").glob("events.out.tfevents*"))
    header = (tmp_path / "logs" / "progress.csv").read_text().splitlines()[0]
    assert "imitation/learned_reward_mean" in header and "disc/loss" in header


@pytest.mark.slow
def test_a_stack_stride_reaches_both_of_ds_classes_and_names_the_variant(video, tmp_path,
                                                                          monkeypatch):
    import ifo_kit.discriminator as discriminator
    import ifo_kit.envs as envs
    from ifo_kit.results import variant_of

    expert_stacks, strides = [], []
    trainer_init, make = discriminator.DiscriminatorTrainer.__init__, envs.make_env

    def recording_init(self, expert, *args, **kwargs):
        expert_stacks.append(np.asarray(expert))
        trainer_init(self, expert, *args, **kwargs)

    def recording_make_env(*args, **kwargs):
        strides.append(kwargs.get("stack_stride", 1))
        return make(*args, **kwargs)

    monkeypatch.setattr(discriminator.DiscriminatorTrainer, "__init__", recording_init)
    monkeypatch.setattr(envs, "make_env", recording_make_env)
    record = train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path,
                            stack_stride=3, **TINY)
    # D's expert class: the demos' stacks with frames 3 steps apart, not the paper's
    np.testing.assert_array_equal(expert_stacks[0], video.stacks(3))
    assert not np.array_equal(expert_stacks[0], video.stacks(1))
    # the imitator's class: the training env films its stacks with the same stride
    assert strides[0] == 3
    assert record["config"]["stack_stride"] == 3
    assert variant_of(record).endswith(";stack_stride=3")   # after the tiny PPO settings
    assert np.isfinite(record["normalized_score"])


def test_a_stack_stride_is_refused_where_a_method_reads_frames_its_own_way(video):
    for method in ("gaifo", "bco", "tcn", "proprio-sac"):
        with pytest.raises(ValueError, match="stack_stride=1 only"):
            train_imitator(ENV, video, method=method, steps=256, stack_stride=2)
    for control in ("constant-reward", "task-reward"):   # no D: nothing to stride
        with pytest.raises(ValueError, match="trains no D"):
            train_imitator(ENV, video, steps=256, control=control, stack_stride=2)
    with pytest.raises(ValueError, match="a stack stride needs one frame per control step"):
        VideoDemos(ENV, video.videos, frames_per_step=2).stacks(2)


@pytest.mark.slow
def test_a_seeded_run_repeats_whatever_thread_count_the_caller_set(video, tmp_path):
    # After 512 steps D's learned return already differs in its last bits between one
    # thread and two, so train_imitator must not inherit the caller's count.
    def learned_returns(caller_threads):
        torch.set_num_threads(caller_threads)
        record = train_imitator(ENV, video, steps=512, seed=0,
                                out_dir=tmp_path / f"caller{caller_threads}", **TINY)
        assert torch.get_num_threads() == caller_threads  # restored for the caller
        return [point["learned_return"] for point in record["learning_curve"]]

    before = torch.get_num_threads()
    try:
        assert learned_returns(2) == learned_returns(1)
    finally:
        torch.set_num_threads(before)


def test_rejects_bad_input(video):
    with pytest.raises(ValueError, match="unknown method"):
        train_imitator(ENV, video, method="nope", steps=256)
    with pytest.raises(ValueError, match="Hopper-v5"):
        train_imitator("Hopper-v5", video, steps=256)
    with pytest.raises(TypeError, match="demos must be"):
        train_imitator(ENV, [np.zeros((3, 64, 64), np.uint8)], steps=256)
    with pytest.raises(ValueError, match="control"):
        train_imitator(ENV, video, steps=256, control="nope")
    with pytest.raises(ValueError, match="record the demos with render_substeps=2"):
        train_imitator(ENV, video, steps=256, render_substeps=2)


@pytest.mark.slow
def test_killed_run_resumes_from_its_checkpoint(video, tmp_path, capsys):
    train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path, **TINY)
    record = train_imitator(ENV, video, steps=1024, seed=0, out_dir=tmp_path, **TINY)
    assert "resuming" in capsys.readouterr().out
    assert record["env_steps"] == 1024 and record["iterations"] == 4
    assert [p["iteration"] for p in record["learning_curve"]] == [1, 2, 3, 4]
    import pandas as pd

    log = pd.read_csv(tmp_path / "logs" / "progress.csv")  # rows of both sessions kept
    assert len(log) == 4 and log["time/total_timesteps"].is_monotonic_increasing


def test_an_interrupted_run_can_be_finished_from_its_checkpoint(video, tmp_path):
    train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path, **TINY)
    (tmp_path / "result.json").unlink()
    record = train_imitator(ENV, video, steps=4096, seed=0, out_dir=tmp_path,
                            finish_early=True, **TINY)
    assert record["finished_early"] and record["env_steps"] == 512
    assert record["config"]["steps"] == 4096 and record["eval_episodes"] == 3
    assert json.loads((tmp_path / "result.json").read_text())["env_steps"] == 512
    with pytest.raises(ValueError, match="has none"):
        train_imitator(ENV, video, steps=512, out_dir=tmp_path / "empty", finish_early=True,
                       **TINY)


@pytest.mark.slow
def test_nan_stops_with_clear_error_and_keeps_last_checkpoint(video, tmp_path, monkeypatch):
    train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path, **TINY)
    monkeypatch.setattr(StackDiscriminator, "reward",
                        lambda self, stacks, batch_size=1024: np.full(len(stacks), np.nan,
                                                                      np.float32))
    with pytest.raises(FloatingPointError, match="NaN"):
        train_imitator(ENV, video, steps=1024, seed=0, out_dir=tmp_path, **TINY)
    checkpoint = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert checkpoint["iteration"] == 2


@pytest.mark.parametrize("method", VIDEO_METHODS)
def test_video_only_methods_never_see_privileged_data(demo_set, method, monkeypatch):
    import importlib

    from ifo_kit.methods import module_name

    seen = {}

    def spy(config, demos, out_dir, **kwargs):
        seen["demos"] = demos
        return {}

    monkeypatch.setattr(importlib.import_module(module_name(method)), "run", spy)
    train_imitator(ENV, demo_set, method=method, steps=256)  # a DemoSet with states ...
    assert type(seen["demos"]) is VideoDemos  # ... reaches the method as video only
    assert not hasattr(seen["demos"], "privileged")
    assert all(a is b for a, b in zip(seen["demos"].videos, demo_set.videos))


@pytest.mark.slow
def test_gaifo_policy_reads_only_pixels(video, tmp_path):
    from ifo_kit import load_expert

    record = train_imitator(ENV, video, method="gaifo", steps=512, seed=0, out_dir=tmp_path,
                            **TINY)
    assert record["method"] == "gaifo" and record["env_steps"] == 512
    policy = load_expert(tmp_path / "policy")
    assert policy.observation == "pixels" and policy.obs_mean is None
    assert policy.policy.observation_space.shape == (4, 64, 64)
    env = make_env(ENV, observation="pixels", seed=0)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == (1,)


@pytest.mark.slow
def test_tcn_runs_end_to_end_with_a_nonnegative_reward(video, tmp_path):
    record = train_imitator(ENV, video, method="tcn", steps=512, seed=0, out_dir=tmp_path,
                            method_options={"tcn_steps": 20, "negative_gap": 2}, **TINY)
    assert record["method"] == "tcn" and record["env_steps"] == 512
    learned = [p["learned_return"] for p in record["learning_curve"]]
    assert learned[-1] is not None  # random-like pendulum episodes end within 256 steps
    assert all(value is None or value >= 0 for value in learned)


@pytest.mark.slow
def test_bco_runs_end_to_end(video, demo_set, tmp_path):
    record = train_imitator(ENV, video, method="bco", steps=600, seed=0, out_dir=tmp_path,
                            method_options={"alpha": 0.5, "iterations": 1, "epochs": 2},
                            eval_episodes=3, curve_episodes=1, progress_bar=False)
    assert record["method"] == "bco" and record["iterations"] == 2
    assert record["env_steps"] == 600  # 400 exploration + 0.5 * 400 after the demos
    assert len(record["learning_curve"]) == 2
    from ifo_kit.methods.bco import load_bco_policy

    policy = load_bco_policy(tmp_path)
    env = make_env(ENV, observation="pixels", seed=0)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == (1,) and -3 <= action[0] <= 3
    # its inverse model is kept too, and can be checked against privileged actions
    from ifo_kit.methods.bco import label_quality, load_inverse_dynamics

    quality = label_quality(load_inverse_dynamics(tmp_path), demo_set)
    assert quality["transitions"] == sum(len(a) for a in demo_set.privileged.actions)
    assert quality["correlation"].shape == (1,) and np.isfinite(quality["correlation"]).all()


@pytest.mark.slow
def test_resuming_someone_elses_run_is_refused(video, tmp_path):
    train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path, **TINY)
    with pytest.raises(ValueError, match="seed=0"):
        train_imitator(ENV, video, steps=1024, seed=1, out_dir=tmp_path, **TINY)


@pytest.mark.slow
def test_resuming_with_other_demos_or_reward_form_is_refused(demo_set, tmp_path):
    two = demo_set.subset(2)
    train_imitator(ENV, two, steps=256, seed=0, out_dir=tmp_path, **TINY)
    with pytest.raises(ValueError, match=r"n_demos=2 \(this run: .*n_demos=1\)"):
        train_imitator(ENV, demo_set.subset(1), steps=512, seed=0, out_dir=tmp_path, **TINY)
    other_video = demo_set.subset(4).video_only()
    other_video.videos = other_video.videos[2:]  # two demos, but not the same two
    with pytest.raises(ValueError, match="demo_video_sha256"):
        train_imitator(ENV, other_video, steps=512, seed=0, out_dir=tmp_path, **TINY)
    config = ImitationConfig(env_id=ENV, steps=512)
    config.disc.reward_form = "logit"
    with pytest.raises(ValueError, match="disc.reward_form='neg_log_d'"):
        train_imitator(ENV, two, config=config, out_dir=tmp_path, seed=0, **TINY)
    record = train_imitator(ENV, two, steps=512, seed=0, out_dir=tmp_path,
                            **{**TINY, "eval_episodes": 2})  # only steps and eval differ
    assert record["env_steps"] == 512 and record["n_demos"] == 2


@pytest.mark.parametrize("corruption", [b"", b"\x00" * 64, None])
@pytest.mark.slow
def test_a_corrupt_checkpoint_stops_the_run_with_the_fix(video, tmp_path, corruption):
    path = tmp_path / "checkpoint.pt"
    if corruption is None:  # a real checkpoint, truncated
        train_imitator(ENV, video, steps=256, seed=0, out_dir=tmp_path, **TINY)
        corruption = path.read_bytes()[:path.stat().st_size // 3]
    path.write_bytes(corruption)
    with pytest.raises(ValueError, match=re.escape(str(path)) + " is not a readable checkpoint"):
        train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path, **TINY)


class Interrupt(Exception):
    """Stands for a kill: nothing of the run's own code runs after it."""


def _interrupt_after_row(monkeypatch, iteration: int) -> None:
    """Raise right after the CSV row of ``iteration`` is logged, before its PPO update
    and checkpoint (the moment a kill -9 used to duplicate a row)."""
    from ifo_kit.logs import IterationLog

    original = IterationLog.write

    def write(self, key_values, key_excluded, step=0):
        original(self, key_values, key_excluded, step)
        if self.rows[-1].get("imitation/iteration") == iteration:
            raise Interrupt(iteration)

    monkeypatch.setattr(IterationLog, "write", write)


def _logged_iterations(run_dir) -> list:
    import pandas as pd

    return pd.read_csv(run_dir / "logs" / "progress.csv")["imitation/iteration"].tolist()


@pytest.mark.slow
def test_progress_log_has_one_row_per_iteration_after_interrupts(video, tmp_path):
    for stop_at in (2, 3):  # interrupted twice, each time right after a row is written
        with pytest.MonkeyPatch.context() as patch:
            _interrupt_after_row(patch, stop_at)
            with pytest.raises(Interrupt):
                train_imitator(ENV, video, steps=1024, seed=0, out_dir=tmp_path, **TINY)
        # on disk, as a kill would leave it: the checkpointed iterations, nothing more
        assert _logged_iterations(tmp_path) == list(range(1, stop_at))
    record = train_imitator(ENV, video, steps=1024, seed=0, out_dir=tmp_path, **TINY)
    assert record["iterations"] == 4
    assert _logged_iterations(tmp_path) == [1, 2, 3, 4]  # none lost, none twice


@pytest.mark.slow
def test_a_resumed_session_continues_its_episodes_instead_of_resetting(video, tmp_path,
                                                                       monkeypatch):
    seeds = []
    original = DummyVecEnv.reset

    def reset(self):
        seeds.append(list(self._seeds))  # the seeds this reset will use
        return original(self)

    monkeypatch.setattr(DummyVecEnv, "reset", reset)
    train_imitator(ENV, video, steps=256, seed=3, out_dir=tmp_path, **TINY)
    assert seeds == [[3]]
    seeds.clear()
    train_imitator(ENV, video, steps=512, seed=3, out_dir=tmp_path, **TINY)  # resumes at 1
    assert seeds == []   # the checkpoint's envs go on mid-episode (ifo_kit.env_state)


@pytest.mark.parametrize("env_id, sign", [("MountainCarContinuous-v0", -1.0),
                                          ("InvertedPendulum-v5", +1.0)])
@pytest.mark.slow
def test_constant_reward_control_pays_the_sign_of_how_episodes_end(env_id, sign, tmp_path):
    import pandas as pd

    from ifo_kit.domains import get_spec
    from ifo_kit.rewards import constant_reward_sign

    assert get_spec(env_id).episode_end == ("goal" if sign < 0 else "failure")
    assert constant_reward_sign(env_id) == sign
    fake_video = VideoDemos(env_id, [np.zeros((11, 64, 64), np.uint8)])
    train_imitator(env_id, fake_video, steps=256, seed=0, out_dir=tmp_path,
                   control="constant-reward", **{**TINY, "eval_episodes": 1})
    log = pd.read_csv(tmp_path / "logs" / "progress.csv")
    assert log["imitation/learned_reward_mean"].tolist() == [sign]  # every step, raw
    assert log["imitation/learned_reward_std"].tolist() == [0.0]  # a constant has no spread


def test_the_task_reward_control_pays_ppo_the_envs_reward_and_refuses_other_methods(
        tmp_path):
    import pandas as pd

    fake_video = VideoDemos(ENV, [np.zeros((11, 64, 64), np.uint8)])
    record = train_imitator(ENV, fake_video, steps=256, seed=0, out_dir=tmp_path,
                            control="task-reward", **{**TINY, "eval_episodes": 1})
    assert record["control"] == "task-reward"
    log = pd.read_csv(tmp_path / "logs" / "progress.csv")
    # InvertedPendulum pays 1 a step and 0 for the step on which the pole falls: a
    # random policy's short episodes make the mean lower than 1 and the spread not 0
    # (a constant reward's would be 0)
    assert 0.5 < log["imitation/learned_reward_mean"].item() < 1.0
    assert log["imitation/learned_reward_std"].item() > 0.1
    for method in ("gaifo", "bco", "gaifo-state-sac"):
        with pytest.raises(ValueError, match="task-reward control"):
            train_imitator(ENV, fake_video, method=method, steps=256, out_dir=tmp_path / method,
                           control="task-reward", **TINY)


@pytest.mark.parametrize("option", [
    {"spectral_norm": True}, {"gradient_penalty": 10.0}, {"random_shift": 4},
    {"view_augment": True}, {"replay_size": 512}, {"reward_form": "logit"},
    {"learning_rate": 1e-4}, {"steps_per_iteration": 3},
])
@pytest.mark.slow
def test_a_tiny_run_completes_with_each_discriminator_option(option, video, tmp_path):
    """Two PPO iterations of the method with one D option: the run finishes, its record
    carries the option (so the results table sees a variant), and D trained and was
    logged every iteration."""
    from ifo_kit.discriminator import DiscriminatorConfig

    record = train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path,
                            disc=DiscriminatorConfig(**option), **TINY)
    assert record["iterations"] == 2 and record["env_steps"] == 512
    assert np.isfinite(record["normalized_score"])
    for key, value in option.items():
        assert record["config"]["disc"][key] == value
    import pandas as pd

    log = pd.read_csv(tmp_path / "logs" / "progress.csv")
    assert len(log) == 2 and np.isfinite(log["disc/loss"]).all()
    assert log["disc/acc_imitator"].between(0, 1).all()
    assert np.isfinite(log["imitation/learned_reward_mean"]).all()
    if option.get("replay_size"):
        # the final D keeps its weights and leaves the replay (training state, up to
        # 168 MB) to the checkpoint, which a resume reads
        from ifo_kit.runs import load_checkpoint

        final = load_checkpoint(tmp_path / "reward_model.pt")
        resume = load_checkpoint(tmp_path / "checkpoint.pt")["reward_model"]
        assert final["replay"] is None and final["replay_count"] == 0
        assert np.asarray(resume["replay"]).shape == (512, 4, 64, 64)
        assert resume["replay_count"] > 0
        for name, weights in final["model"].items():
            assert torch.equal(weights, resume["model"][name]), name
