import json

import numpy as np
import pytest

from ifo_kit import load_expert, make_env
from ifo_kit.domains import PAPER_DOMAINS, get_spec
from ifo_kit.evaluation import load_references, normalized_score
from ifo_kit.experts import PRETRAINED_DIR, ppo_kwargs


@pytest.mark.parametrize("env_id", PAPER_DOMAINS)
def test_shipped_expert_loads_acts_and_documents_itself(env_id):
    expert = load_expert(env_id)
    for key in ("command", "seed", "steps", "return_mean", "return_std", "eval_episodes"):
        assert key in expert.meta, key
    assert expert.meta["eval_episodes"] >= 50
    env = make_env(env_id, seed=0)
    obs, _ = env.reset(seed=0)
    action, _ = expert.predict(obs, deterministic=True)
    assert env.action_space.contains(np.asarray(action, dtype=env.action_space.dtype))


@pytest.mark.parametrize("env_id", PAPER_DOMAINS)
def test_reference_returns_give_expert_one_random_zero(env_id):
    ref = load_references()[env_id]
    assert ref.n_episodes >= 100 and ref.expert_return > ref.random_return
    assert normalized_score(env_id, ref.expert_return) == pytest.approx(1.0)
    assert normalized_score(env_id, ref.random_return) == pytest.approx(0.0)


def test_expert_save_load_round_trip_acts_identically(tmp_path):
    expert = load_expert("InvertedPendulum-v5")
    expert.save(tmp_path / "copy")
    copy = load_expert(tmp_path / "copy")
    obs = np.random.default_rng(0).normal(size=(16, 4))
    np.testing.assert_array_equal(expert.predict(obs)[0], copy.predict(obs)[0])
    assert json.loads((tmp_path / "copy" / "meta.json").read_text()) == expert.meta


def test_load_expert_names_what_is_shipped():
    with pytest.raises(FileNotFoundError, match="shipped experts"):
        load_expert("NoSuchEnv-v0")


def test_linear_learning_rate_notation():
    kwargs = ppo_kwargs({"learning_rate": "lin_3e-4", "gamma": 0.99})
    assert kwargs["learning_rate"](1.0) == pytest.approx(3e-4)
    assert kwargs["learning_rate"](0.5) == pytest.approx(1.5e-4)
    with pytest.raises(ValueError):
        ppo_kwargs({"learning_rate": "cosine"})


def test_every_paper_domain_ships_an_expert():
    assert sorted(p.parent.name for p in PRETRAINED_DIR.glob("*/policy.zip")) == sorted(PAPER_DOMAINS)
    for env_id in PAPER_DOMAINS:
        assert get_spec(env_id).ppo, env_id
