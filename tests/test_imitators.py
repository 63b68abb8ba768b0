"""Shipped imitators load like experts and say how they were made."""

import json

import pytest

import numpy as np

from ifo_kit.imitators import (META_KEYS, install_imitator, load_imitator, shipped_imitators,
                               side_by_side)
from ifo_kit.train import train_imitator
from ifo_kit.demos import record_demos
from ifo_kit import load_expert

ENV = "InvertedPendulum-v5"


def test_install_copies_the_policy_with_its_provenance(tmp_path):
    demos = record_demos(load_expert(ENV), ENV, 1, seed=0, progress=False)
    record = train_imitator(ENV, demos.video_only(), steps=256, seed=0, out_dir=tmp_path / "run",
                            ppo_overrides={"n_steps": 256, "batch_size": 64},
                            eval_episodes=2, curve_episodes=1, progress_bar=False)
    folder = install_imitator(tmp_path / "run", "python -m ifo_kit train ...", tmp_path / "shipped")
    meta = json.loads((folder / "meta.json").read_text())
    assert folder.name == ENV and set(META_KEYS) <= set(meta)
    assert meta["normalized_score"] == record["normalized_score"]
    assert meta["variant"] == "ppo.batch_size=64;ppo.n_steps=256"  # the tiny PPO, named
    assert "not an expert" in meta["note"]
    installed, trained = load_expert(folder), load_expert(tmp_path / "run" / "policy")
    obs = demos.privileged.states[0][:5]
    assert (installed.predict(obs)[0] == trained.predict(obs)[0]).all()
    with pytest.raises(ValueError, match="not a finished run"):
        install_imitator(tmp_path, "x", tmp_path / "shipped")


def test_every_shipped_imitator_loads_and_an_absent_one_is_named():
    for env_id in shipped_imitators():
        imitator = load_imitator(env_id)
        # the paper's policy and video D, trained by PPO or SAC: no expert state or action
        assert imitator.meta["env_id"] == env_id
        assert imitator.meta["method"] in ("proprio", "proprio-sac"), imitator.meta
        assert set(META_KEYS) <= set(imitator.meta)
        assert 0.0 <= imitator.meta["eval_terminated_fraction"] <= 1.0
    with pytest.raises(FileNotFoundError, match="no imitator shipped for 'Nope-v0'"):
        load_imitator("Nope-v0")


@pytest.mark.slow
def test_every_shipped_imitator_scores_what_its_meta_records():
    """The first 5 of the 100 episodes its run was scored on (the same reset seeds) land
    where the recorded 100-episode mean says, within 4 standard errors of a 5-episode
    mean: a policy saved without its observation statistics, or the wrong run copied in,
    scores far off."""
    from ifo_kit.evaluation import FINAL_EVAL_SEED, evaluate, normalized_score

    n = 5
    for env_id in shipped_imitators():
        imitator = load_imitator(env_id)
        meta = imitator.meta
        result = evaluate(imitator, env_id, n_episodes=n, seed=FINAL_EVAL_SEED)
        score = normalized_score(env_id, result.mean)
        # one episode's standard deviation
        spread = meta["normalized_score_stderr"] * np.sqrt(meta["eval_episodes"])
        tolerance = 4 * spread / np.sqrt(n) + 0.01
        assert abs(score - meta["normalized_score"]) <= tolerance, (env_id, score, meta)


class _PushRight:
    """A policy that pushes the cart at full force: the pole falls within a few steps."""

    def predict(self, obs, deterministic=True):
        return np.array([3.0], dtype=np.float32), None


def test_side_by_side_cuts_to_the_shorter_episode_and_plays_in_real_time():
    expert = load_expert(ENV)
    clip = side_by_side(ENV, [expert, _PushRight()], seconds=2.0, seed=3, max_fps=10)
    alone = [record_demos(p, ENV, 1, seed=3, progress=False) for p in (expert, _PushRight())]
    fallen = len(alone[1].videos[0])                 # frames of the falling episode
    assert fallen < 2.0 / 0.04                       # it falls inside the two seconds
    step = 3                                         # ceil(1 / (0.04 s * 10 fps))
    assert clip.fps == round(1 / (0.04 * step))
    assert clip.frames.shape == (len(range(0, fallen, step)), 64, 128)
    assert clip.frames.dtype == np.uint8
    assert (clip.frames[:, :, :64] == alone[0].videos[0][:fallen:step]).all()   # expert left
    assert clip.returns == (alone[0].returns[0], alone[1].returns[0])
    with pytest.raises(ValueError, match="at least one policy"):
        side_by_side(ENV, [])
