"""The discriminator study's bookkeeping: D's statistics per iteration from a run's log,
their last quarter, and one summary row per arm."""

import numpy as np
import pandas as pd
import pytest

from ifo_kit.research.study import (ARMS, arm_variants, collect_curves, last_quarter, quarter_means,
                                    read_curve, run_statistics, study_markdown, study_table)
from ifo_kit.results import rank_correlation
from synthetic_tables import run


def _write_log(run_dir, acc_imitator, reward_std):
    (run_dir / "logs").mkdir(parents=True)
    n = len(acc_imitator)
    pd.DataFrame({"disc/loss": np.ones(n), "disc/acc_expert": np.full(n, 0.9),
                  "disc/acc_imitator": acc_imitator, "imitation/iteration": np.arange(1, n + 1),
                  "imitation/learned_reward_mean": np.ones(n),
                  "imitation/learned_reward_std": reward_std,
                  "time/total_timesteps": 2048 * np.arange(1, n + 1)}).to_csv(
        run_dir / "logs" / "progress.csv", index=False)
    return run_dir


def test_last_quarter_averages_only_the_end_of_training(tmp_path):
    # D saturates in the second half of the default run, not in the arm's
    default = _write_log(tmp_path / "a", np.r_[np.full(4, 0.6), np.full(4, 1.0)], np.full(8, 0.5))
    arm = _write_log(tmp_path / "b", np.full(8, 0.7), np.r_[np.full(6, 0.1), 0.3, 0.5])
    curves = collect_curves({("", 0): default, ("gradient_penalty=10.0", 0): arm})
    assert len(curves) == 16 and set(curves["variant"]) == {"", "gradient_penalty=10.0"}
    tail = last_quarter(curves).set_index("variant")
    assert tail.loc["", "acc_imitator"] == pytest.approx(1.0)  # iterations 7 and 8
    assert tail.loc["gradient_penalty=10.0", "reward_std"] == pytest.approx(0.4)
    by_quarter = quarter_means(curves)                       # two iterations a quarter
    assert by_quarter.loc[("", 0)].tolist() == pytest.approx([0.6, 0.6, 1.0, 1.0])
    assert by_quarter.loc[("", 0), 4] == tail.loc["", "acc_imitator"]
    spread = quarter_means(curves[curves["variant"] != ""], "reward_std")   # one run: by seed
    assert spread.index.name == "seed"
    assert spread.loc[0].tolist() == pytest.approx([0.1, 0.1, 0.1, 0.4])
    with pytest.raises(ValueError, match="one domain"):
        quarter_means(pd.concat([curves.assign(env_id="Hopper-v5"),
                                 curves.assign(env_id="Walker2d-v5")]))


def test_study_table_gives_mean_stderr_and_difference_from_the_first_arm():
    default = [run("Hopper-v5", "proprio", 10, s, v) for s, v in enumerate([0.2, 0.4, 0.6])]
    arm = [{**run("Hopper-v5", "proprio", 10, s, v), "variant": "spectral_norm=True"}
           for s, v in enumerate([0.5, 0.7, 0.9])]
    rows = pd.DataFrame(default + arm)
    table = study_table(rows, arms={"default": "", "SN": "spectral_norm=True", "GP": "gp"})
    sn = table.set_index("arm").loc["SN"]
    assert sn["n_seeds"] == 3 and sn["seeds"] == "0,1,2"
    assert sn["mean"] == pytest.approx(0.7) and sn["stderr"] == pytest.approx(0.2 / np.sqrt(3))
    assert sn["vs_first"] == pytest.approx(0.3)
    # Welch: SE of the difference 0.163, df 4, t 2.776 -> +-0.453: the interval holds 0
    assert sn["ci_low"] == pytest.approx(0.3 - 2.776 * 0.2 * np.sqrt(2 / 3), abs=1e-3)
    assert sn["outcome"] == "undecidable"
    text = study_markdown(table)
    assert "| SN | 0,1,2 | 0.700 ± 0.115 | +0.300 [-0.15, +0.75] undecidable |" in text
    assert "| GP | - | not run |" in text
    assert "vs default (95% CI)" in text.splitlines()[0]


def test_the_reference_arm_is_the_first_even_when_it_is_not_the_domains_default():
    # HalfCheetah: the method's default D (variant "") is the study's winner, and every arm
    # is still compared with the paper's D, the first arm
    paper = [{**run("HalfCheetah-v5", "proprio", 10, s, v),
              "variant": "reward_form=neg_log_d;random_shift=0"}
             for s, v in enumerate([0.05, 0.07, 0.09])]
    winner = [run("HalfCheetah-v5", "proprio", 10, s, v) for s, v in enumerate([0.19, 0.2, 0.21])]
    table = study_table(pd.DataFrame(paper + winner)).set_index("arm")
    paper_row = table.loc["the paper's D"]
    assert paper_row["vs_first"] == 0 and paper_row["outcome"] == ""
    best = table.loc["random shift + -logit D"]
    assert best["variant"] == "" and best["vs_first"] == pytest.approx(0.13)
    assert best["outcome"] == "win"


def test_arm_variants_read_each_arm_against_the_domains_default_d():
    hopper, cheetah = arm_variants("Hopper-v5"), arm_variants("HalfCheetah-v5")
    assert list(hopper) == list(ARMS) == list(cheetah)
    assert hopper["the paper's D"] == "" and hopper["reward -logit D"] == "reward_form=logit"
    assert cheetah["random shift + -logit D"] == ""
    assert cheetah["the paper's D"] == "reward_form=neg_log_d;random_shift=0"
    assert cheetah["random shift 4 px"] == "reward_form=neg_log_d"
    assert cheetah["reward -logit D"] == "random_shift=0"
    # one variant per arm on each domain: no two arms' rows can be mixed
    assert len(set(hopper.values())) == len(set(cheetah.values())) == len(ARMS)


def test_a_log_without_d_statistics_is_refused(tmp_path):
    (tmp_path / "logs").mkdir()
    pd.DataFrame({"time/total_timesteps": [2048]}).to_csv(tmp_path / "logs" / "progress.csv")
    with pytest.raises(ValueError, match="no column"):
        read_curve(tmp_path)


def test_run_statistics_puts_each_runs_score_beside_its_own_d_statistics():
    curves = pd.DataFrame({"variant": [""] * 8 + ["x"] * 4, "seed": [0] * 4 + [1] * 4 + [0] * 4,
                           "iteration": [1, 2, 3, 4] * 3,
                           "acc_expert": 0.5, "acc_imitator": [0, 0, 0, 0.9, 0, 0, 0, 0.7,
                                                               0, 0, 0, 0.2],
                           "reward_std": 1.0})
    rows = pd.DataFrame({"variant": [None, None, "x"], "seed": [0, 1, 0],
                         "normalized_score": [0.1, 0.2, 0.3]})
    runs = run_statistics(rows, curves).sort_values(["variant", "seed"])
    assert runs[["variant", "seed"]].values.tolist() == [["", 0], ["", 1], ["x", 0]]
    np.testing.assert_allclose(runs["acc_imitator"], [0.9, 0.7, 0.2])  # last quarter only
    np.testing.assert_allclose(runs["normalized_score"], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="more than one"):
        run_statistics(pd.concat([rows, rows]), curves)


def test_rank_correlation_and_its_permutation_p_value():
    rng = np.random.default_rng(0)
    x = rng.normal(size=30)
    rho, p = rank_correlation(x, np.exp(x))          # monotone: ranks agree exactly
    assert rho == pytest.approx(1.0) and p < 0.001
    rho, p = rank_correlation(x, -x ** 3)
    assert rho == pytest.approx(-1.0) and p < 0.001
    rho, p = rank_correlation(x, rng.normal(size=30))  # independent
    assert abs(rho) < 0.4 and p > 0.05
    # ties get average ranks: the same rho as pandas' Spearman
    a, b = np.array([1, 2, 2, 3, 5.0]), np.array([2, 1, 4, 4, 9.0])
    expected = pd.DataFrame({"a": a, "b": b}).corr(method="spearman").loc["a", "b"]
    assert rank_correlation(a, b, n_permutations=100)[0] == pytest.approx(expected)
    with pytest.raises(ValueError, match="n >= 3"):
        rank_correlation([1, 2], [1, 2])
    with pytest.raises(ValueError, match="NaN"):
        rank_correlation([1, 2, np.nan], [1, 2, 3])


def test_curves_of_another_domain_do_not_enter_a_domains_table():
    # the same (variant, seed) in two domains' studies: D saturated on HalfCheetah only
    curves = pd.DataFrame({"env_id": ["Hopper-v5"] * 4 + ["HalfCheetah-v5"] * 4,
                           "variant": "", "seed": 0, "iteration": [1, 2, 3, 4] * 2,
                           "acc_expert": 0.5, "acc_imitator": [0.5] * 4 + [1.0] * 4,
                           "reward_std": 1.0})
    hopper = pd.DataFrame([run("Hopper-v5", "proprio", 10, 0, 0.3)])
    table = study_table(hopper, curves, arms={"default": ""})
    assert table.loc[0, "d_acc_imitator_last_quarter"] == pytest.approx(0.5)
    assert run_statistics(hopper, curves)["acc_imitator"].tolist() == [0.5]
    both = pd.concat([hopper, pd.DataFrame([run("HalfCheetah-v5", "proprio", 10, 0, 0.1)])])
    with pytest.raises(ValueError, match="one domain"):
        study_table(both, curves)


def test_the_shipped_study_is_read_one_domain_at_a_time():
    from ifo_kit.research.study import shipped_study

    rows, curves = shipped_study("Hopper-v5")
    assert set(rows["env_id"]) == {"Hopper-v5"} and set(curves["env_id"]) == {"Hopper-v5"}
    assert set(rows["variant"]) <= set(arm_variants("Hopper-v5").values())
    assert (rows["steps"] == 200_000).all()
    seeds = rows.groupby("variant")["seed"].nunique()
    assert seeds[""] >= 10 and seeds.min() >= 3              # every arm with 3 seeds or more
    assert not rows.duplicated(["variant", "seed"]).any()
    # every run of the table has its D statistics
    assert len(run_statistics(rows, curves)) == len(rows)
    with pytest.raises(ValueError, match="no Walker2d-v5 rows"):
        shipped_study("Walker2d-v5")


def test_the_shipped_sac_curves_are_of_the_shipped_runs():
    """Every shipped off-policy curve belongs to a results row of the same domain, method,
    D and seed, and covers that run's longest budget (its last D update within 2,000 env steps
    of it); D's accuracies are fractions."""
    from ifo_kit.results import PROPRIO_SAC_TABLE, load_results
    from ifo_kit.research.study import SAC_CURVES, shipped_sac_curves

    shipped = pd.read_csv(SAC_CURVES, keep_default_na=False)
    table = load_results(PROPRIO_SAC_TABLE)
    assert shipped[["acc_expert", "acc_imitator"]].stack().between(0, 1).all()
    for (env_id, method, variant), curves in shipped.groupby(["env_id", "method", "variant"]):
        rows, mine = shipped_sac_curves(env_id, variant, method=method)
        assert len(mine) == len(curves)
        assert sorted(rows["seed"]) == sorted(curves["seed"].unique())
        for seed, run_curve in mine.groupby("seed"):
            row = rows[rows["seed"] == seed].iloc[0]
            same_run = table[(table["env_id"] == env_id) & (table["seed"] == seed)
                             & (table["variant"].fillna("") == variant)
                             & (table["method"] == method) & (table["control"] == "")]
            assert row["steps"] == same_run["steps"].max()
            assert run_curve["env_steps"].is_monotonic_increasing
            assert row["steps"] - 2_000 <= run_curve["env_steps"].max() <= row["steps"]
    with pytest.raises(ValueError, match="no shipped proprio-sac curves"):
        shipped_sac_curves("Hopper-v5", "reward_form=logit")


def test_the_shipped_sac_curves_at_a_shorter_budget_are_the_runs_up_to_it():
    """Walker2d's 300k runs with HalfCheetah's D were evaluated at 100k too: asked for 100k,
    the rows are those evaluations and the curves stop at 100k, the same values as the whole
    curves' first stretch."""
    from ifo_kit.research.study import shipped_sac_curves

    cheetah_d = "reward_form=logit;random_shift=4"
    longest_rows, whole = shipped_sac_curves("Walker2d-v5", cheetah_d)
    rows, curves = shipped_sac_curves("Walker2d-v5", cheetah_d, steps=100_000)
    assert (longest_rows["steps"] > 100_000).all() and (rows["steps"] == 100_000).all()
    assert list(rows["seed"]) == sorted(rows["seed"]) == sorted(longest_rows["seed"])
    assert curves["env_steps"].max() <= 100_000 < whole["env_steps"].max()
    assert 0 < len(curves) < len(whole)
    pd.testing.assert_frame_equal(curves, whole[whole["env_steps"] <= 100_000]
                                  .reset_index(drop=True))
    # the same seed, a different evaluation: the 100k score is not the 300k one
    assert not rows["normalized_score"].equals(longest_rows["normalized_score"])
    with pytest.raises(ValueError, match="at 12345 env steps"):
        shipped_sac_curves("Walker2d-v5", cheetah_d, steps=12_345)


def test_the_sac_levers_study_holds_each_arm_up_to_its_budget():
    """Every run in the off-policy levers study is at 100k with 10 demos, one row per (arm,
    seed); each curve stops at 100k, so the runs trained on to 300k are summarised over
    their first 100k; an arm without runs is left out and the table says "not run"."""
    from ifo_kit.research.study import (SAC_LEVER_ARMS, last_quarter, sac_levers_study,
                                        shipped_sac_curves, study_markdown, study_table)

    rows, curves = sac_levers_study()
    assert (rows["steps"] == 100_000).all() and (rows["n_demos"] == 10).all()
    assert set(rows["variant"]) <= set(SAC_LEVER_ARMS.values())
    assert not rows.duplicated(["variant", "seed"]).any()
    assert curves["env_steps"].max() <= 100_000
    first = next(iter(SAC_LEVER_ARMS.values()))
    assert len(rows[rows["variant"] == first]) >= 3          # the reference arm ran
    # the reference's runs went on to 300k: the study reads them only up to 100k
    whole = shipped_sac_curves("Walker2d-v5", first)[1]
    assert whole["env_steps"].max() > 100_000
    table = study_table(rows, curves, arms=SAC_LEVER_ARMS)
    reference = table.iloc[0]
    cut = last_quarter(curves[curves["variant"] == first])["acc_imitator"].mean()
    assert reference["d_acc_imitator_last_quarter"] == pytest.approx(cut)
    assert reference["d_acc_imitator_last_quarter"] != pytest.approx(
        last_quarter(whole)["acc_imitator"].mean(), abs=1e-4)
    assert reference["mean"] == pytest.approx(
        rows.loc[rows["variant"] == first, "normalized_score"].mean())
    markdown = study_markdown(table)
    for arm, variant in SAC_LEVER_ARMS.items():
        ran = (rows["variant"] == variant).any()
        assert (f"| {arm} | - | not run |" in markdown) == (not ran)
    # an arm that never ran is left out of the rows, and the table says so
    untried = {**SAC_LEVER_ARMS, "untried": "reward_form=logit;random_shift=12"}
    same_rows, _ = sac_levers_study(arms=untried)
    assert len(same_rows) == len(rows)
    assert "| untried | - | not run |" in study_markdown(
        study_table(same_rows, curves, arms=untried))
    with pytest.raises(ValueError, match="no shipped proprio-sac run of these arms"):
        sac_levers_study("Hopper-v5")


def test_the_sac_oracle_study_puts_each_d_beside_the_other_on_the_same_seeds():
    """Video D and state D under SAC on Walker2d: each arm's rows are its own method's at
    100k, on the same seeds, with D's curves cut at 100k; two arms of one variant are
    refused (the table tells arms apart by variant)."""
    from ifo_kit.research.study import SAC_ORACLE_ARMS, sac_oracle_study, study_table

    rows, curves, arms = sac_oracle_study()
    assert list(arms) == list(SAC_ORACLE_ARMS)
    assert (rows["steps"] == 100_000).all() and curves["env_steps"].max() <= 100_000
    for arm, (method, variant) in SAC_ORACLE_ARMS.items():
        mine = rows[rows["variant"] == variant]
        assert set(mine["method"]) == {method}, arm
        assert sorted(mine["seed"]) == [0, 1, 2]
        assert set(curves.loc[curves["variant"] == variant, "method"]) == {method}
    table = study_table(rows, curves, arms=arms)
    assert list(table["arm"]) == list(SAC_ORACLE_ARMS) and (table["n_seeds"] == 3).all()
    assert table["d_acc_imitator_last_quarter"].between(0, 1).all()
    same = {"a": ("proprio-sac", "reward_form=logit"),
            "b": ("gaifo-state-sac", "reward_form=logit")}
    with pytest.raises(ValueError, match="variants must differ"):
        sac_oracle_study(arms=same)
    with pytest.raises(ValueError, match="no shipped proprio-sac/gaifo-state-sac run"):
        sac_oracle_study("Hopper-v5")


def test_the_substeps_lever_reads_the_study_and_the_full_budget_table():
    from ifo_kit.research.study import SUBSTEP_ARMS, study_table, substeps_study

    rows, curves = substeps_study()
    assert set(rows["env_id"]) == {"HalfCheetah-v5"} and (rows["steps"] == 200_000).all()
    assert set(rows["variant"]) <= set(SUBSTEP_ARMS.values())
    assert not rows.duplicated(["variant", "seed"]).any()
    # the five-frame runs come from the full-budget table, the one-frame runs from the study
    five = rows[rows["variant"].str.contains("render_substeps=5")]
    assert len(five) >= 3 and len(rows[rows["variant"] == ""]) >= 6
    table = study_table(rows, curves, arms=SUBSTEP_ARMS)
    assert list(table["arm"]) == list(SUBSTEP_ARMS)
    assert (table["n_seeds"] >= 2).all()
    with pytest.raises(ValueError, match="no render-substeps rows for Hopper-v5"):
        substeps_study("Hopper-v5")


def test_the_walker_1m_levers_are_the_methods_runs_only():
    from ifo_kit.research.study import WALKER_1M_ARMS, full_budget_study, study_table

    rows, curves = full_budget_study()
    assert (rows["method"] == "proprio").all() and (rows["control"] == "").all()
    assert (rows["steps"] == 1_000_000).all() and set(rows["env_id"]) == {"Walker2d-v5"}
    assert not rows.duplicated(["variant", "seed"]).any()
    # the paper's D, the slower D and the default ran at least four seeds each; the
    # oracle's rows share the default's empty variant and are kept out by the method
    # check above
    for arm in ("the paper's D", "D learning rate 1e-4", "gradient penalty 10 + replay"):
        assert (rows["variant"] == WALKER_1M_ARMS[arm]).sum() >= 4
    table = study_table(rows, curves, arms=WALKER_1M_ARMS)
    assert list(table["arm"]) == list(WALKER_1M_ARMS)
    # every shipped curve is of a run in the rows
    shipped = set(zip(curves["variant"], curves["seed"].astype(int)))
    assert shipped <= set(zip(rows["variant"], rows["seed"].astype(int)))
    with pytest.raises(ValueError, match="no full-budget proprio run"):
        full_budget_study("Hopper-v5", arms={"stack stride 4": "stack_stride=4"})


def test_each_walker_1m_arm_names_the_variant_its_runs_are_recorded_under():
    """The arms' variants are what ``variant_of`` writes for those runs today, so a change of
    the domain's default D cannot leave the lesson reading another arm's rows."""
    from dataclasses import asdict

    from ifo_kit.discriminator import DiscriminatorConfig
    from ifo_kit.results import variant_of
    from ifo_kit.research.study import WALKER_1M_ARMS

    runs = {"the paper's D": ({}, 1), "D learning rate 1e-4": ({"learning_rate": 1e-4}, 1),
            "random shift 4 px": ({"random_shift": 4}, 1), "stack stride 4": ({}, 4),
            "gradient penalty 10": ({"gradient_penalty": 10.0}, 1),
            "gradient penalty 10 + replay": ({"gradient_penalty": 10.0,
                                              "replay_size": 10240}, 1),
            "gradient penalty 10 + replay, D learning rate 1e-4": (
                {"gradient_penalty": 10.0, "replay_size": 10240, "learning_rate": 1e-4}, 1)}
    assert set(runs) == set(WALKER_1M_ARMS)
    for arm, (options, stride) in runs.items():
        record = {"env_id": "Walker2d-v5", "method": "proprio",
                  "config": {"disc": asdict(DiscriminatorConfig(**options)),
                             "stack_stride": stride}}
        assert variant_of(record) == WALKER_1M_ARMS[arm], arm


def test_each_seed_is_listed_under_every_arm_that_ran_it():
    from ifo_kit.research.study import per_seed_markdown

    rows = pd.DataFrame([run("HalfCheetah-v5", "proprio", 10, 0, 0.16, variant=""),
                         run("HalfCheetah-v5", "proprio", 10, 0, 0.04,
                             variant="render_substeps=5"),
                         run("HalfCheetah-v5", "proprio", 10, 3, 0.14, variant="")])
    markdown = per_seed_markdown(rows, {"one frame": "", "five frames": "render_substeps=5"})
    lines = markdown.splitlines()
    assert lines[0] == "| seed | one frame | five frames |"
    assert lines[2:] == ["| 0 | 0.160 | 0.040 |", "| 3 | 0.140 | – |"]
