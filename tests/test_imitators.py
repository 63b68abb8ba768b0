"""Shipped imitators load like experts and say how they were made."""

import json

import pytest

from ifo_kit.imitators import META_KEYS, install_imitator, load_imitator, shipped_imitators
from ifo_kit.imitation import train_imitator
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
        assert imitator.meta["env_id"] == env_id and imitator.meta["method"] == "proprio"
    with pytest.raises(FileNotFoundError, match="no imitator shipped for 'Nope-v0'"):
        load_imitator("Nope-v0")
