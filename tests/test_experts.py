import json

import numpy as np
import pytest
import torch

import ifo_kit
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
    shipped = sorted(p.parent.name for p in PRETRAINED_DIR.glob("*/policy.zip"))
    assert shipped == sorted(PAPER_DOMAINS)
    for env_id in PAPER_DOMAINS:
        assert get_spec(env_id).ppo, env_id


@pytest.mark.slow
def test_sb3_evaluate_policy_accepts_an_expert():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(make_env("InvertedPendulum-v5"))
    env.reset(seed=0)
    mean, std = evaluate_policy(load_expert("InvertedPendulum-v5"), env, n_eval_episodes=2)
    assert mean == pytest.approx(1000.0) and std == pytest.approx(0.0)  # balances to the limit


def test_predict_follows_sb3s_batch_contract():
    expert = load_expert("InvertedPendulum-v5")
    obs = np.random.default_rng(1).normal(scale=0.05, size=(3, 4))
    actions, state = expert.predict(obs, state=None, episode_start=np.ones(3, bool))
    assert actions.shape == (3, 1) and state is None
    single, _ = expert.predict(obs[0])
    assert single.shape == (1,)
    np.testing.assert_allclose(single, actions[0], rtol=1e-6)


def test_expert_save_is_atomic_and_clears_a_killed_saves_leftovers(tmp_path):
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    directory = tmp_path / "copy"
    directory.mkdir()
    stale = directory / f".policy.zip.{dead}.tmp"  # what a save killed mid-write leaves
    stale.write_bytes(b"half a zip")
    load_expert("InvertedPendulum-v5").save(directory)
    assert sorted(p.name for p in directory.iterdir()) == ["meta.json", "obs_norm.npz",
                                                           "policy.zip"]


def test_load_expert_suggests_training_only_for_ids_gymnasium_has():
    with pytest.raises(FileNotFoundError, match="python -m ifo_kit expert --env Swimmer-v5"):
        load_expert("Swimmer-v5")
    with pytest.raises(FileNotFoundError, match="did you mean 'Hopper-v5'") as info:
        load_expert("Hopper-v9")
    assert "Train one" not in str(info.value)
    with pytest.raises(FileNotFoundError, match="discrete actions") as info:
        load_expert("MountainCar-v0")
    assert "Train one" not in str(info.value)


@pytest.mark.slow
def test_a_seeded_expert_repeats_whatever_thread_count_the_caller_set():
    # One thread against two already differs in the weights' last bits after 1024 steps
    # (PPO amplifies them: at 20k steps one seed balances with one thread and falls with
    # two), so the training must not inherit the caller's count.
    def weights(caller_threads):
        torch.set_num_threads(caller_threads)
        expert = ifo_kit.train_expert("InvertedPendulum-v5", steps=1024, seed=0,
                                      eval_episodes=0, progress_bar=False)
        assert torch.get_num_threads() == caller_threads  # restored for the caller
        assert expert.meta["torch_threads"] == 1
        return torch.nn.utils.parameters_to_vector(expert.policy.parameters()).detach()

    before = torch.get_num_threads()
    try:
        assert torch.equal(weights(2), weights(1))
    finally:
        torch.set_num_threads(before)
