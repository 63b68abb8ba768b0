"""What lessons 04-05 and appendices 07-10 say about the kit's results, checked on the
shipped tables (``ifo_kit/results/*.csv``), so a table that changes under a notebook's
prose fails here, not in front of a reader."""

import numpy as np
import pandas as pd
import pytest

from ifo_kit.results import (FULL_BUDGET_TABLE, PROPRIO_SAC_TABLE, SHIPPED_TABLE, TARGETS,
                             aggregate, ceiling_runs, compare_means, comparison_table,
                             load_results, paper_claims, published_runs, survival_runs)


@pytest.fixture(scope="module")
def shipped():
    return load_results(SHIPPED_TABLE)


@pytest.fixture(scope="module")
def full_budget():
    return load_results(FULL_BUDGET_TABLE)


def method_runs(table, env_id, steps, n_demos=10, method="proprio"):
    rows = published_runs(table)
    return rows[(rows["env_id"] == env_id) & (rows["method"] == method)
                & (rows["n_demos"] == n_demos) & (rows["steps"] == steps)].sort_values("seed")


def survival_level(table, env_id, steps):
    rows = survival_runs(table)
    rows = rows[(rows["env_id"] == env_id) & (rows["steps"] == steps)]
    assert len(rows), (env_id, steps)
    return float(rows["normalized_score"].mean())


# ------------------------------------------------------------------------------ lesson 04

def test_hopper_evidence_is_ten_seeds_at_200k_and_three_at_1m_with_ten_demos(shipped, full_budget):
    at_200k = method_runs(shipped, "Hopper-v5", 200_000)
    at_1m = method_runs(full_budget, "Hopper-v5", 1_000_000)
    assert at_200k["seed"].tolist() == list(range(10))      # no 1-demo run mixed in
    assert at_1m["seed"].tolist() == [0, 1, 2]


def test_hopper_at_1m_every_seed_is_above_standing_by_many_errors(full_budget):
    at_1m = method_runs(full_budget, "Hopper-v5", 1_000_000)
    margin = at_1m["normalized_score"] - survival_level(full_budget, "Hopper-v5", 1_000_000)
    assert (margin > 3 * at_1m["normalized_score_stderr"] + 0.01).all(), margin
    assert at_1m["normalized_score"].median() < TARGETS["Hopper-v5"].score   # the target is missed


def test_hopper_at_200k_the_seeds_spread_over_more_than_the_margin(shipped):
    scores = method_runs(shipped, "Hopper-v5", 200_000)["normalized_score"]
    margin = scores.mean() - survival_level(shipped, "Hopper-v5", 200_000)
    stderr = scores.std(ddof=1) / np.sqrt(len(scores))
    assert scores.max() - scores.min() > abs(margin)
    assert abs(margin) < 2 * stderr                            # a trend, not a result


def test_mountain_car_minus_log_d_never_arrives_and_the_logit_form_does(full_budget):
    mc = full_budget[(full_budget["env_id"] == "MountainCarContinuous-v0") & ~full_budget["stale"]
                     & (full_budget["steps"] == 200_000) & (full_budget["n_demos"] == 10)]
    paper = mc[(mc["control"] == "") & (mc["variant"] == "")]["normalized_score"]
    logit = mc[mc["variant"] == "reward_form=logit"]["normalized_score"]
    control = mc[mc["control"] == "constant-reward"]["normalized_score"]
    assert len(paper) == len(logit) == len(control) == 3
    assert paper.max() < 0.2 and logit.min() > 0.95 and control.min() > 0.95


def test_the_shipped_imitators_come_from_video_and_beat_standing(shipped, full_budget):
    from ifo_kit import load_imitator

    hopper = load_imitator("Hopper-v5").meta
    assert hopper["method"] == "proprio"
    assert hopper["normalized_score"] > survival_level(full_budget, "Hopper-v5", 1_000_000)


def test_the_method_runs_without_an_entropy_bonus_on_most_domains():
    from ifo_kit.domains import PAPER_DOMAINS
    from ifo_kit.methods.runner import imitation_ppo_kwargs
    from ifo_kit.runs import ImitationConfig

    beta = {env: imitation_ppo_kwargs(ImitationConfig(env_id=env))["ent_coef"]
            for env in PAPER_DOMAINS}
    assert sum(value == 0 for value in beta.values()) >= 3, beta
    assert all(value < 0.01 for value in beta.values()), beta


# ------------------------------------------------------------------------------ lesson 05

def test_comparison_reads_every_score_beside_its_survival_level(shipped):
    cells = comparison_table(shipped).set_index(["env_id", "steps", "method", "n_demos"])
    cells = cells.sort_index()
    ip = cells.loc[("InvertedPendulum-v5", 30_000)]
    assert (ip["survival"] >= 0.98).all() and (ip.loc["tcn", "mean"] >= 0.98).all()
    hopper = cells.loc[("Hopper-v5", 200_000, "proprio", 10)]
    assert abs(hopper["margin"]) < 2 * hopper["stderr"], hopper
    cheetah = cells.loc[("HalfCheetah-v5", 200_000, "proprio", 10)]
    assert cheetah["n_seeds"] >= 3 and cheetah["margin"] > 2 * cheetah["margin_stderr"], cheetah
    bco = cells.loc[("Hopper-v5", 200_000, "bco", 10)]
    assert bco["mean"] < hopper["survival"]


def test_none_of_the_papers_claims_is_decided_and_every_aggregate_is_below_standing(shipped):
    from ifo_kit.methods import COMPARISON_METHODS

    assert {claim.verdict for claim in paper_claims(shipped).values()} == {"undecidable"}
    pooled = aggregate(shipped, COMPARISON_METHODS, verbose=False)
    assert len(pooled.domains) >= 2 and pooled.survival is not None
    assert all(pooled.ci[m][1] < pooled.survival[1][0] for m in pooled.methods), pooled


# ------------------------------------------------------------------------ appendix 07

def test_discriminator_study_hopper_and_halfcheetah(shipped):
    from ifo_kit.research.study import arm_variants, run_statistics, shipped_study, study_table
    from ifo_kit.results.uncertainty import rank_correlation

    rows, curves = shipped_study("Hopper-v5")
    arms = study_table(rows, curves).set_index("arm")
    level = survival_level(shipped, "Hopper-v5", 200_000)
    assert arms.loc["reward -logit D", "mean"] < level - 0.2
    assert (arms["d_acc_imitator_last_quarter"].dropna() > 0.75).all()
    assert "win" not in set(arms["outcome"])
    variants = arm_variants("Hopper-v5")
    runs = run_statistics(rows, curves)
    pooled = runs[runs["variant"].isin([v for a, v in variants.items() if a != "reward -logit D"])]
    for column in ("acc_imitator", "reward_std"):
        assert rank_correlation(pooled[column], pooled["normalized_score"])[1] > 0.05

    rows, curves = shipped_study("HalfCheetah-v5")
    cheetah = study_table(rows, curves).set_index("arm")
    assert (cheetah["d_acc_imitator_last_quarter"].dropna() > 0.9).all()
    assert set(cheetah.index[cheetah["outcome"] == "win"]) == {"random shift + -logit D"}
    winner = rows[rows["variant"] == arm_variants("HalfCheetah-v5")["random shift + -logit D"]]
    control = survival_runs(shipped)
    control = control[(control["env_id"] == "HalfCheetah-v5") & (control["steps"] == 200_000)]
    outcome = compare_means(winner["normalized_score"], control["normalized_score"], "w").outcome
    assert outcome == "win"


# ------------------------------------------------------------------------ appendix 08

CHEETAH_D = "reward_form=logit;random_shift=4"


def _sac(table, env_id, variant, steps):
    rows = table[(table["env_id"] == env_id) & (table["status"] == "ok")
                 & (table["method"] == "proprio-sac") & (table["variant"] == variant)]
    return rows[rows["steps"] == steps]


def test_off_policy_halfcheetah_and_walker(shipped, full_budget):
    sac = load_results(PROPRIO_SAC_TABLE)
    target = TARGETS["HalfCheetah-v5"].score
    ppo = method_runs(full_budget, "HalfCheetah-v5", 1_000_000)
    assert _sac(sac, "HalfCheetah-v5", CHEETAH_D, 300_000)["normalized_score"].median() >= target
    assert ppo["normalized_score"].median() < target
    at_100k = _sac(sac, "HalfCheetah-v5", CHEETAH_D, 100_000)["normalized_score"]
    paper_d = _sac(sac, "HalfCheetah-v5", "", 100_000)["normalized_score"]
    assert compare_means(paper_d, at_100k, "p").outcome == "undecidable"
    ceiling = ceiling_runs(sac, method="proprio-sac")
    ceiling = ceiling[(ceiling["env_id"] == "Walker2d-v5") & (ceiling["steps"] == 100_000)]
    assert len(ceiling) == 3 and (ceiling["eval_terminated_fraction"] > 0.95).all()
    assert ceiling["normalized_score"].median() < survival_level(shipped, "Walker2d-v5", 200_000)


def test_off_policy_reevaluated_dips_are_worse_policies():
    from ifo_kit.research.curve_policies import (SAC_REEVALUATION_TABLE, load_reevaluations,
                                                 median_curve)

    again = load_reevaluations(SAC_REEVALUATION_TABLE)
    again = again[(again["env_id"] == "HalfCheetah-v5") & (again["variant"] == CHEETAH_D)
                  & (again["steps"] == 300_000)]
    median = median_curve(again)
    assert again["seed"].nunique() >= 3 and median.loc[270_000] < 0.3
    assert median.loc[285_000:].min() >= TARGETS["HalfCheetah-v5"].score


# ------------------------------------------------------------------------ appendix 09

def test_walker2d_at_1m_ceiling_oracle_and_default_d(full_budget):
    from ifo_kit.research.study import WALKER_1M_ARMS, full_budget_study, study_table

    def walker_1m(rows):
        return rows[(rows["env_id"] == "Walker2d-v5") & (rows["steps"] == 1_000_000)]

    rows, curves = full_budget_study("Walker2d-v5", steps=1_000_000)
    paper = walker_1m(rows[rows["variant"] == WALKER_1M_ARMS["the paper's D"]])["normalized_score"]
    ceiling = walker_1m(ceiling_runs(full_budget))["normalized_score"]
    published = published_runs(full_budget)
    oracle = walker_1m(published[published["method"] == "gaifo-state"])["normalized_score"]
    standing = walker_1m(survival_runs(full_budget))["normalized_score"].mean()
    target = TARGETS["Walker2d-v5"]
    assert len(paper) >= 8 and len(ceiling) >= 3 and len(oracle) >= 6
    assert ceiling.median() >= target.score and ceiling.median() - standing >= target.margin
    assert ceiling.min() > paper.max()
    assert oracle.median() >= target.score
    assert compare_means(oracle, paper, "o").outcome == "win"
    arms = {a: v for a, v in WALKER_1M_ARMS.items() if (rows["variant"] == v).any()}
    table = study_table(rows, curves, arms=arms).set_index("arm")
    assert table.loc["gradient penalty 10 + replay", "outcome"] == "win"
    default = rows[rows["variant"] == WALKER_1M_ARMS["gradient penalty 10 + replay"]]
    default = default["normalized_score"]
    assert len(default) >= 10 and default.median() < target.score
    assert 0 < default.median() - standing < target.margin
    assert ((paper - standing) >= target.margin).sum() == 1


# ------------------------------------------------------------------------ appendix 10

def test_reevaluated_peaks_hopper_gave_back_and_walker_never_reaches_the_target():
    from ifo_kit.research.curve_policies import load_reevaluations, median_curve
    from ifo_kit.results.curves import peak_against_final

    again = load_reevaluations()
    again = again[again["control"] == ""]
    hopper = again[(again["env_id"] == "Hopper-v5") & (again["variant"] == "")
                   & (again["seed"] == 1)]
    verdict = peak_against_final(hopper)
    assert verdict["peak_score"] > 0.9 and verdict["decided"] and verdict["given_back"] > 0.3
    assert np.corrcoef(hopper["point"], hopper["score"])[0, 1] > 0.8
    walker = again[(again["env_id"] == "Walker2d-v5") & (again["variant"] == "")]
    assert walker["seed"].nunique() >= 9
    assert median_curve(walker).max() < TARGETS["Walker2d-v5"].score


def test_lesson_figure_helpers_draw_one_panel_per_arm():
    import matplotlib

    matplotlib.use("Agg")
    from ifo_kit.plotting.lessons import plot_reevaluated_arms, seed_style

    table = pd.DataFrame({"seed": [0, 0, 1, 1], "env_steps": [1000, 2000, 1000, 2000],
                          "point": [0.1, 0.5, 0.2, 0.3], "score": [0.1, 0.4, 0.2, 0.35]})
    fig = plot_reevaluated_arms({"arm a": table, "arm b": table}, survival={"arm a": 0.2},
                                target={"arm a": 0.8, "arm b": 0.8})
    assert len([ax for ax in fig.axes if ax.has_data()]) == 2
    assert len(fig.legends[0].get_texts()) <= 8
    assert seed_style(0) != seed_style(1) and seed_style(0) != seed_style(4)


def test_lesson_05_fig3_from_the_shipped_table_keeps_its_legend_to_eight_entries(shipped):
    import matplotlib

    matplotlib.use("Agg")
    from ifo_kit.domains import PAPER_DOMAINS
    from ifo_kit.plotting import plot_score_by_demos
    from ifo_kit.plotting.comparison import MAX_LEGEND_ENTRIES

    fig = plot_score_by_demos(shipped, domains=PAPER_DOMAINS)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert len(labels) <= MAX_LEGEND_ENTRIES == 8, labels
    assert any("expert (1.0)" in t.get_text() for t in fig.texts) or "expert (1.0)" in labels
