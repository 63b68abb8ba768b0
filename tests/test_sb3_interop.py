"""Every shipped policy.zip is a Stable-Baselines3 model: ``PPO.load`` (``SAC.load`` for an
off-policy imitator, see its meta.json) reads it and, on the same normalised observations,
predicts exactly the deterministic actions of ``load_expert`` / ``load_imitator``."""

import json
import random
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC

from ifo_kit.experts import PRETRAINED_DIR, load_expert
from ifo_kit.imitators import IMITATOR_DIR
from ifo_kit.methods import OFF_POLICY_METHODS

SHIPPED = sorted(PRETRAINED_DIR.glob("*/policy.zip")) + sorted(IMITATOR_DIR.glob("*/policy.zip"))
IDS = [f"{path.parent.parent.name}/{path.parent.name}" for path in SHIPPED]


def sb3_class(folder: Path):
    """SAC for a policy trained off-policy (its meta.json names the method), else PPO."""
    meta = json.loads((folder / "meta.json").read_text())
    return SAC if meta.get("method") in OFF_POLICY_METHODS else PPO


def raw_observations(expert, n: int = 512, seed: int = 0) -> np.ndarray:
    """(n, obs_dim) raw observations around the expert's own statistics, some of them far
    enough out to be clipped by the normalisation."""
    rng = np.random.default_rng(seed)
    dim = expert.policy.observation_space.shape[0]
    if expert.obs_mean is None:
        return rng.normal(size=(n, dim)) * 3.0
    return expert.obs_mean + np.sqrt(expert.obs_var) * rng.normal(size=(n, dim)) * 3.0


def normalise_as_documented(obs, norm):
    """What a user applies to observations before ``model.predict`` (the README's lines)."""
    if "normalised" in norm.files and not norm["normalised"]:
        return obs          # trained without normalisation (the off-policy imitator)
    z = (np.asarray(obs, np.float64) - norm["mean"]) / np.sqrt(norm["var"] + norm["epsilon"])
    return np.clip(z, -norm["clip_obs"], norm["clip_obs"]).astype(np.float32)


def test_every_shipped_policy_is_covered():
    assert len(SHIPPED) >= 9
    assert {path.parent.parent for path in SHIPPED} == {PRETRAINED_DIR, IMITATOR_DIR}
    assert SAC in {sb3_class(path.parent) for path in SHIPPED}  # the off-policy imitator


@pytest.mark.parametrize("zip_path", SHIPPED, ids=IDS)
def test_sb3_loads_the_zip_and_acts_as_the_kit(zip_path):
    folder = zip_path.parent
    cls = sb3_class(folder)
    model = cls.load(zip_path, device="cpu")
    expert = load_expert(folder)
    assert type(model.policy) is type(expert.policy)
    ours, theirs = expert.policy.state_dict(), model.policy.state_dict()
    assert ours.keys() == theirs.keys()
    assert all(torch.equal(ours[name], theirs[name]) for name in ours)

    raw = raw_observations(expert)
    norm = np.load(folder / "obs_norm.npz")
    normalised = normalise_as_documented(raw, norm)
    assert np.asarray(normalised).tobytes() == np.asarray(expert.normalize(raw)).tobytes()
    kit_actions, _ = expert.predict(raw)
    sb3_actions, _ = model.predict(normalised, deterministic=True)
    assert kit_actions.shape == sb3_actions.shape == (len(raw),) + model.action_space.shape
    assert kit_actions.tobytes() == sb3_actions.tobytes()
    one, _ = model.predict(normalised[0], deterministic=True)   # a single observation too
    assert one.tobytes() == expert.predict(raw[0])[0].tobytes()


@pytest.mark.parametrize("zip_path", SHIPPED, ids=IDS)
def test_saving_again_keeps_every_parameter_and_action(zip_path, tmp_path):
    """The writer is lossless: a policy saved again loads with the kit and with SB3 to the
    same parameters, bit for bit, and the same actions (and so the same fingerprint, which
    every results row and demo file records)."""
    expert = load_expert(zip_path.parent)
    expert.save(tmp_path)
    again = load_expert(tmp_path)
    assert again.fingerprint == expert.fingerprint
    raw = raw_observations(expert, seed=1)
    actions, _ = expert.predict(raw)
    assert again.predict(raw)[0].tobytes() == actions.tobytes()
    model = sb3_class(zip_path.parent).load(tmp_path / "policy.zip", device="cpu")
    assert model.predict(expert.normalize(raw), deterministic=True)[0].tobytes() == \
        actions.tobytes()


def test_the_imitators_were_trained_on_the_shipped_experts():
    """Each imitator's meta.json records the fingerprint of the expert whose video it
    learned from: the shipped expert's parameters are still those."""
    for zip_path in sorted(IMITATOR_DIR.glob("*/policy.zip")):
        meta = json.loads((zip_path.parent / "meta.json").read_text())
        assert load_expert(meta["env_id"]).fingerprint == meta["expert"], meta["env_id"]


def test_saving_draws_no_random_number(tmp_path):
    """Runs save a policy at every learning-curve point: saving must leave every random
    number generator where it was, or the run's numbers would depend on saving."""
    expert = load_expert("InvertedPendulum-v5")
    states = (torch.get_rng_state(), np.random.get_state()[1].copy(), random.getstate())
    expert.save(tmp_path)
    assert torch.equal(torch.get_rng_state(), states[0])
    assert np.array_equal(np.random.get_state()[1], states[1])
    assert random.getstate() == states[2]
