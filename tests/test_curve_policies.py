import json

import numpy as np
import pandas as pd
import pytest

from ifo_kit import load_expert, make_env
from ifo_kit.cli import main
from ifo_kit.demos import record_demos
from ifo_kit.evaluation import RandomPolicy, evaluate
from ifo_kit.train import train_imitator
from ifo_kit.research.curve_policies import (COLUMNS, RESCORED_COLUMNS, kept_policies, median_curve,
                                             reevaluate_curve, rescore_peaks)
from ifo_kit.results import first_reached, peak_against_final

ENV = "InvertedPendulum-v5"
TINY = dict(ppo_overrides={"n_steps": 256, "batch_size": 64}, eval_episodes=3,
            curve_episodes=2, progress_bar=False)


@pytest.fixture(scope="module")
def video():
    env = make_env(ENV)
    return record_demos(RandomPolicy(env.action_space, seed=0), ENV, 2, seed=0,
                        progress=False).video_only()


@pytest.fixture(scope="module")
def run_dir(video, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    train_imitator(ENV, video, steps=768, seed=0, out_dir=out, **TINY)
    return out


@pytest.mark.slow
def test_a_run_keeps_the_policy_each_curve_point_evaluated(run_dir):
    record = json.loads((run_dir / "result.json").read_text())
    kept = kept_policies(run_dir)
    assert [steps for steps, _ in kept] == [p["env_steps"] for p in record["learning_curve"]]
    for (steps, folder), point in zip(kept, record["learning_curve"]):
        # the kept policy is the one the curve evaluated: its episodes repeat exactly
        again = evaluate(load_expert(folder), ENV, TINY["curve_episodes"],
                         seed=500_000 + point["iteration"])
        assert again.mean == pytest.approx(point["true_return"], abs=1e-9)
        assert load_expert(folder).meta["steps"] == steps
    # the last kept policy is the final one
    final = evaluate(load_expert(run_dir / "policy"), ENV, 3, seed=1)
    last = evaluate(load_expert(kept[-1][1]), ENV, 3, seed=1)
    np.testing.assert_array_equal(final.returns, last.returns)


def test_a_run_keeps_d_weights_at_each_curve_point_and_the_last_are_the_final_ds(run_dir):
    import torch

    from ifo_kit.methods.runner import CURVE_DISCRIMINATORS
    from ifo_kit.runs import load_checkpoint

    record = json.loads((run_dir / "result.json").read_text())
    files = sorted((run_dir / CURVE_DISCRIMINATORS).glob("step_*.pt"))
    assert [int(f.stem.split("_")[1]) for f in files] == [
        p["env_steps"] for p in record["learning_curve"]]
    kept = [load_checkpoint(f, required=("model",)) for f in files]
    assert all(set(state) == {"model"} for state in kept)   # weights only: no optimiser
    final = load_checkpoint(run_dir / "reward_model.pt")["model"]
    for name, weights in final.items():
        assert torch.equal(kept[-1]["model"][name], weights)
    # D trained between the points: the first kept D is not the final one
    assert any(not torch.equal(kept[0]["model"][name], weights)
               for name, weights in final.items())


def test_reevaluation_scores_every_kept_policy_beside_its_recorded_point(run_dir):
    record = json.loads((run_dir / "result.json").read_text())
    table = reevaluate_curve(run_dir, episodes=4, progress=False)
    assert list(table.columns) == list(COLUMNS) and len(table) == 3
    assert table["point"].tolist() == pytest.approx(
        [p["normalized_return"] for p in record["learning_curve"]])
    assert (table["score_stderr"] >= 0).all() and (table["episodes"] == 4).all()
    # each score is that kept policy's normalised return on the re-evaluation's resets
    from ifo_kit.research.curve_policies import REEVALUATION_SEED
    from ifo_kit.evaluation import normalized_score

    for (_, folder), score in zip(kept_policies(run_dir), table["score"]):
        again = evaluate(load_expert(folder), ENV, 4, seed=REEVALUATION_SEED)
        assert score == pytest.approx(float(np.mean(normalized_score(ENV, again.returns))))
    # InvertedPendulum ends every episode but the full ones on a fall
    assert table["terminated_fraction"].between(0, 1).all()


@pytest.mark.slow
def test_a_resumed_run_keeps_its_first_session_policies(video, tmp_path):
    train_imitator(ENV, video, steps=512, seed=0, out_dir=tmp_path, **TINY)
    first = {steps: (folder / "policy.zip").read_bytes()
             for steps, folder in kept_policies(tmp_path)}
    train_imitator(ENV, video, steps=1024, seed=0, out_dir=tmp_path, **TINY)
    kept = dict(kept_policies(tmp_path))
    assert sorted(kept) == [256, 512, 768, 1024]
    assert all((kept[steps] / "policy.zip").read_bytes() == data
               for steps, data in first.items())


@pytest.mark.slow
def test_pixel_policies_are_not_kept(video, tmp_path):
    train_imitator(ENV, video, method="gaifo", steps=256, seed=0, out_dir=tmp_path, **TINY)
    with pytest.raises(FileNotFoundError, match="no kept policies"):
        kept_policies(tmp_path)


def test_the_peak_is_chosen_on_the_recorded_points_not_the_new_scores():
    table = pd.DataFrame({"env_steps": [100, 200, 300], "point": [0.9, 0.2, 0.5],
                          "score": [0.6, 0.8, 0.3], "score_stderr": [0.03, 0.03, 0.04],
                          "terminated_fraction": [0.0] * 3, "episodes": [20] * 3})
    peak = peak_against_final(table)
    # the highest point is at 100 steps; the best new score (0.8 at 200) would be the
    # maximum of noisy numbers again
    assert peak["peak_at"] == 100 and peak["peak_score"] == pytest.approx(0.6)
    assert peak["final_at"] == 300 and peak["given_back"] == pytest.approx(0.3)
    assert peak["given_back_stderr"] == pytest.approx(0.05)
    assert peak["decided"]                       # 0.3 > 1.96 * 0.05
    close = table.assign(score=[0.32, 0.8, 0.3])
    assert not peak_against_final(close)["decided"]
    with pytest.raises(ValueError, match="no kept policy has a learning-curve point"):
        peak_against_final(table.assign(point=np.nan))


def test_rescored_peaks_measure_the_gap_on_new_episodes_only_where_a_run_was_rescored():
    from ifo_kit.results import curve_peaks, record_to_row

    def row(seed, variant=""):
        curve = [{"iteration": k + 1, "env_steps": 100 * (k + 1), "normalized_return": v}
                 for k, v in enumerate([0.9, 0.2, 0.5])]
        return {**record_to_row({"env_id": ENV, "method": "proprio", "n_demos": 10,
                                 "seed": seed, "profile": "full", "normalized_score": 0.3,
                                 "normalized_score_stderr": 0.01, "learning_curve": curve},
                                steps_budget=300), "variant": variant}

    peaks = curve_peaks(pd.DataFrame([row(0), row(1), row(0, variant="replay_size=0")]))
    # seed 0's kept policies scored again: its recorded peak (0.9 at 100) scores 0.35 on the
    # new episodes, its last 0.45, so the recorded gap (0.6) was the peak's luck, and the
    # last policy is decidedly the better one
    rescored = pd.DataFrame({"env_id": ENV, "method": "proprio", "control": "", "variant": "",
                             "seed": 0, "steps": 300, "env_steps": [100, 200, 300],
                             "point": [0.9, 0.2, 0.5], "score": [0.35, 0.2, 0.45],
                             "score_stderr": [0.03, 0.03, 0.04],
                             "terminated_fraction": 0.0, "episodes": 20})
    table = rescore_peaks(peaks, rescored)
    assert list(table.columns) == list(peaks.columns) + list(RESCORED_COLUMNS)
    first = table.iloc[0]
    assert first["given_back"] == pytest.approx(0.6)
    assert (first["peak_rescored"], first["last_rescored"]) == (0.35, 0.45)
    assert first["given_back_rescored"] == pytest.approx(-0.1)
    assert first["given_back_rescored_stderr"] == pytest.approx(0.05)
    assert bool(first["given_back_decided"])                # |-0.1| > 1.96 * 0.05
    # another seed, and the same seed of another variant, were not re-evaluated
    for _, other in table.iloc[1:].iterrows():
        assert np.isnan(other["peak_rescored"]) and pd.isna(other["given_back_decided"])
    with pytest.raises(ValueError, match="peaks lacks"):
        rescore_peaks(peaks.drop(columns="variant"), rescored)


def test_reevaluation_needs_two_episodes_for_a_standard_error(run_dir):
    with pytest.raises(ValueError, match="episodes must be >= 2"):
        reevaluate_curve(run_dir, episodes=1, progress=False)


def test_cli_curve_prints_the_table_and_the_verdict(run_dir, tmp_path, capsys):
    csv_path = tmp_path / "curve.csv"
    assert main(["curve", str(run_dir), "--episodes", "3", "--no-progress",
                 "--csv", str(csv_path)]) == 0
    out = capsys.readouterr().out
    assert "3 kept policies, 3 episodes each" in out and "given back" in out
    assert len(pd.read_csv(csv_path)) == 3
    assert main(["curve", str(run_dir), "--episodes", "3", "--no-progress", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["curve"]) == 3 and summary["final_at"] == 768
    # the printed verdict is the JSON's, and its inequality reads the right way round
    assert ("(decided: |difference| > 1.96 SE)" if summary["decided"]
            else "(not decided: |difference| <= 1.96 SE)") in out


def test_cli_curve_on_a_folder_without_kept_policies_is_one_line(tmp_path, capsys):
    assert main(["curve", str(tmp_path)]) == 2
    assert "holds no kept policies" in capsys.readouterr().err


def test_a_runs_reevaluation_is_added_under_its_name_and_replaced_when_redone(run_dir,
                                                                              tmp_path):
    from ifo_kit.research.curve_policies import RUN_COLUMNS, add_reevaluation, load_reevaluations

    path = tmp_path / "reevaluations.csv"
    table = reevaluate_curve(run_dir, episodes=2, progress=False)
    other = table.assign(score=0.5)
    add_reevaluation(run_dir, table, path)
    # a second run's rows (another seed) stay when the first run is redone
    two = pd.concat([load_reevaluations(path), load_reevaluations(path).assign(seed=7)])
    two.to_csv(path, index=False)
    add_reevaluation(run_dir, other, path)
    saved = load_reevaluations(path)
    assert list(saved.columns) == list(RUN_COLUMNS + COLUMNS) and len(saved) == 6
    first = saved[saved["seed"] == 0]
    # named as the results table names the run (its PPO settings are a variant)
    assert (first["score"] == 0.5).all()
    assert (first["variant"] == "ppo.batch_size=64;ppo.n_steps=256").all()
    assert first[["env_id", "method", "steps"]].drop_duplicates().values.tolist() == [
        [ENV, "proprio", 768]]
    np.testing.assert_allclose(saved[saved["seed"] == 7]["score"], table["score"], atol=1e-6)


def _arm(scores_by_seed, steps=(100, 200, 300), **run):
    run = {"env_id": "Hopper-v5", "method": "proprio", "control": "", "variant": "",
           "steps": 300, **run}
    return pd.DataFrame([{**run, "seed": seed, "env_steps": at, "score": score}
                         for seed, scores in scores_by_seed.items()
                         for at, score in zip(steps, scores)])


def test_the_median_curve_is_taken_point_by_point_and_first_reached_finds_its_crossing():
    # seed 2 stands still; seed 0 dips at 200 steps where seed 1 peaks
    arm = _arm({0: [0.5, 0.3, 0.95], 1: [0.2, 0.92, 0.91], 2: [0.1, 0.1, 0.1]})
    median = median_curve(arm)
    assert median.index.tolist() == [100, 200, 300]
    assert median.tolist() == pytest.approx([0.2, 0.3, 0.91])
    assert first_reached(median, 0.9) == (300, True)     # no seed's own crossing (200) counts
    assert first_reached(median, 0.2) == (100, True)
    assert first_reached(median, 0.95) == (300, False)   # never: its last point, censored
    recorded = median_curve(arm.assign(point=arm["score"] + 1.0), column="point")
    assert recorded.tolist() == pytest.approx([1.2, 1.3, 1.91])


def test_the_median_curve_refuses_two_arms_or_points_that_differ():
    one, other = _arm({0: [0.1, 0.2, 0.3]}), _arm({1: [0.1, 0.2, 0.3]}, variant="x")
    with pytest.raises(ValueError, match="the rows of one arm"):
        median_curve(pd.concat([one, other]))
    shifted = _arm({1: [0.1, 0.2, 0.3]}, steps=(100, 200, 400))
    with pytest.raises(ValueError, match="different env steps"):
        median_curve(pd.concat([one, shifted]))


@pytest.mark.parametrize("which", ["full_budget", "proprio_sac"])
def test_the_shipped_reevaluations_are_of_the_shipped_runs(which):
    """Each run in a shipped re-evaluation table is a row of its results table: its
    recorded points are that row's learning curve (all of it for the full-budget runs;
    from the first kept policy on for the off-policy runs, which kept theirs from 110k),
    and its last kept policy is at the row's budget. For the full-budget runs that policy
    is the final one, and it scores on the new episodes what the row's final evaluation
    did. The shipped off-policy runs took their last point one SAC update before their
    final policy (``proprio_sac.Progress`` now takes it after), and one update moved
    HalfCheetah seed 1 from 1.003 to 0.986 on the same 20 episodes, so there the two
    scores are not the same policy's."""
    import math

    from ifo_kit.research.curve_policies import (REEVALUATION_TABLE, RUN_COLUMNS,
                                                 SAC_REEVALUATION_TABLE, load_reevaluations)
    from ifo_kit.results import FULL_BUDGET_TABLE, curve_array, load_results
    from ifo_kit.results.records import PROPRIO_SAC_TABLE

    reevaluations, results = {"full_budget": (REEVALUATION_TABLE, FULL_BUDGET_TABLE),
                              "proprio_sac": (SAC_REEVALUATION_TABLE, PROPRIO_SAC_TABLE)}[which]
    shipped = load_reevaluations(reevaluations)
    full = load_results(results)
    full["control"] = full["control"].fillna("")
    full["variant"] = full["variant"].fillna("")
    assert len(shipped)
    for key, table in shipped.groupby(list(RUN_COLUMNS)):
        match = np.logical_and.reduce([full[c] == v for c, v in zip(RUN_COLUMNS, key)])
        (row,) = [row for _, row in full[match].iterrows()]
        table = table.sort_values("env_steps")
        curve = curve_array(row)
        if which == "proprio_sac":
            curve = curve[curve[:, 1] >= table["env_steps"].min()]
        np.testing.assert_allclose(table["env_steps"], curve[:, 1])
        np.testing.assert_allclose(table["point"], curve[:, 2], rtol=1e-5, atol=1e-6)
        last = table.iloc[-1]
        assert last["env_steps"] == row["env_steps"]
        if which == "proprio_sac":
            continue
        both = math.hypot(last["score_stderr"], row["normalized_score_stderr"])
        assert abs(last["score"] - row["normalized_score"]) <= 3 * both + 1e-3, (key, last)
