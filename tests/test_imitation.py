import json

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from ifo_kit import make_env
from ifo_kit.demos import VideoDemos, record_demos
from ifo_kit.discriminator import StackDiscriminator
from ifo_kit.evaluation import RandomPolicy
from ifo_kit.imitation import train_imitator
from ifo_kit.rewards import HideTrueReward, ReturnScaler

ENV = "InvertedPendulum-v5"
TINY = dict(ppo_overrides={"n_steps": 256, "batch_size": 64}, eval_episodes=3,
            curve_episodes=1, progress_bar=False)


@pytest.fixture(scope="module")
def video():
    env = make_env(ENV)
    demos = record_demos(RandomPolicy(env.action_space, seed=0), ENV, 4, seed=0,
                         progress=False)
    return demos.video_only()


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


def test_nan_stops_with_clear_error_and_keeps_last_checkpoint(video, tmp_path, monkeypatch):
    import torch

    train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path, **TINY)
    monkeypatch.setattr(StackDiscriminator, "reward",
                        lambda self, stacks, batch_size=1024: np.full(len(stacks), np.nan,
                                                                      np.float32))
    with pytest.raises(FloatingPointError, match="NaN"):
        train_imitator(ENV, video, steps=1024, seed=0, out_dir=tmp_path, **TINY)
    checkpoint = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    assert checkpoint["iteration"] == 2


def test_video_only_methods_never_see_privileged_data(video):
    assert isinstance(video, VideoDemos)
    assert not hasattr(video, "privileged")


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


def test_tcn_runs_end_to_end_with_a_nonnegative_reward(video, tmp_path):
    record = train_imitator(ENV, video, method="tcn", steps=512, seed=0, out_dir=tmp_path,
                            method_options={"tcn_steps": 20, "negative_gap": 2}, **TINY)
    assert record["method"] == "tcn" and record["env_steps"] == 512
    assert all(p["learned_return"] is None or p["learned_return"] >= 0
               for p in record["learning_curve"])


def test_bco_runs_end_to_end(video, tmp_path):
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


def test_resuming_someone_elses_run_is_refused(video, tmp_path):
    train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path, **TINY)
    with pytest.raises(ValueError, match="seed=0"):
        train_imitator(ENV, video, steps=1024, seed=1, out_dir=tmp_path, **TINY)
