"""comparison_table / comparison_markdown and aggregate on synthetic tables."""

import numpy as np
import pytest

from ifo_kit.results import (COMPARISON_COLUMNS, aggregate, bootstrap_ci, comparison_markdown,
                             comparison_table, iqm, load_results)
from synthetic_tables import make_table, run

HOPPER, CHEETAH, IP = "Hopper-v5", "HalfCheetah-v5", "InvertedPendulum-v5"


def seeds(env_id, method, values, n_demos=10, **kw):
    return [run(env_id, method, n_demos, seed, v, **kw) for seed, v in enumerate(values)]


# --- the comparison table --------------------------------------------------------------

@pytest.fixture
def hopper_table(tmp_path):
    rows = (seeds(HOPPER, "proprio", [0.5, 0.6, 0.7]) + seeds(HOPPER, "gaifo", [0.2, 0.3, 0.4])
            + seeds(HOPPER, "proprio", [0.28, 0.29, 0.30], control="constant-reward")
            # another budget: the control above does not apply to it
            + seeds(HOPPER, "proprio", [0.9], steps=1_000_000)
            + seeds(HOPPER, "proprio", [0.0, 0.0, 0.0], variant="disc_epochs=1")
            + seeds(HOPPER, "proprio", [0.1, 0.1, 0.1], control="random-video")
            # the control run with GAIfO's CNN policy: not the survival level
            + seeds(HOPPER, "gaifo", [0.05], control="constant-reward"))
    return make_table(tmp_path, rows)


def test_comparison_table_puts_each_score_beside_its_survival_level(hopper_table):
    frame = comparison_table(hopper_table)
    assert tuple(frame.columns) == COMPARISON_COLUMNS
    assert list(zip(frame["method"], frame["steps"])) == [
        ("proprio", 300_000), ("gaifo", 300_000), ("proprio", 1_000_000)]
    proprio = frame.iloc[0]
    assert proprio["mean"] == pytest.approx(0.6) and proprio["n_seeds"] == 3
    assert proprio["stderr"] == pytest.approx(0.1 / np.sqrt(3))
    # the survival level is the constant-reward control's with the state policy, never
    # the random-video one's nor a pixel policy's
    assert proprio["survival"] == pytest.approx(0.29) and proprio["survival_n"] == 3
    assert proprio["margin"] == pytest.approx(0.31)
    assert proprio["margin_stderr"] == pytest.approx(np.hypot(0.1, 0.01) / np.sqrt(3))
    assert frame.iloc[1]["margin"] == pytest.approx(0.01)
    full = frame.iloc[2]
    assert full["n_seeds"] == 1 and np.isnan(full["stderr"]) and np.isnan(full["survival"])


def test_comparison_markdown_has_a_section_per_domain_and_budget(hopper_table):
    text = comparison_markdown(hopper_table)
    assert "**Hopper-v5**, 300,000 env steps. Survival level: 0.290 ± 0.006 " \
           "(3 constant-reward run(s))." in text
    assert "| proprio | 10 | 3 | 0.600 ± 0.058 | 0.310 ± 0.058 |" in text
    assert "**Hopper-v5**, 1,000,000 env steps. Survival level: not measured" in text
    assert "| proprio | 10 | 1 | 0.900 | n/a |" in text
    assert comparison_markdown(comparison_table(hopper_table)) == text


def test_the_task_reward_ceiling_follows_the_survival_level_and_joins_no_score(tmp_path):
    from ifo_kit.results import ceiling_runs

    rows = (seeds(HOPPER, "proprio", [0.5, 0.6, 0.7])
            + seeds(HOPPER, "proprio", [0.28, 0.29, 0.30], control="constant-reward")
            + seeds(HOPPER, "proprio", [0.8, 0.9], control="task-reward")
            # SAC's ceiling is not PPO's, and another budget's is not this one's
            + seeds(HOPPER, "proprio-sac", [0.99], control="task-reward")
            + seeds(HOPPER, "proprio", [0.1], control="task-reward", steps=100_000))
    table = make_table(tmp_path, rows)
    assert ceiling_runs(table, "proprio-sac")["normalized_score"].tolist() == [0.99]
    frame = comparison_table(table)
    assert frame["method"].tolist() == ["proprio"]          # a control is not a method
    assert frame.iloc[0]["survival"] == pytest.approx(0.29)
    text = comparison_markdown(table)
    assert ("Survival level: 0.290 ± 0.006 (3 constant-reward run(s)). The same PPO on the "
            "env's own reward (the task-reward control, not imitation): 0.850 ± 0.050 "
            "(2 run(s)).") in text
    assert "0.990" not in text and "0.100" not in text


def test_a_pixel_policy_control_is_kept_apart_from_the_survival_level(hopper_table):
    from ifo_kit.results import survival_runs

    assert set(survival_runs(hopper_table)["method"]) == {"proprio"}
    pixel = survival_runs(hopper_table, method="gaifo")
    assert pixel["normalized_score"].tolist() == [0.05]
    gaifo = comparison_table(hopper_table).query("method == 'gaifo'").iloc[0]
    assert gaifo["survival"] == pytest.approx(0.29) and gaifo["survival_n"] == 3


def test_a_survival_level_without_methods_is_listed_not_dropped(tmp_path):
    rows = (seeds(HOPPER, "proprio", [0.5, 0.6, 0.7])
            + seeds("InvertedDoublePendulum-v5", "proprio", [0.98, 0.94],
                    control="constant-reward", steps=200_000))
    text = comparison_markdown(make_table(tmp_path, rows))
    assert text.index("**Hopper-v5**") < text.index("**InvertedDoublePendulum-v5**")
    assert ("**InvertedDoublePendulum-v5**, 200,000 env steps. Survival level: 0.960 ± 0.020 "
            "(2 constant-reward run(s)); no method has run at this budget yet.") in text
    only_controls = make_table(tmp_path / "controls", rows[3:])
    assert comparison_table(only_controls).empty
    assert "no method has run" in comparison_markdown(only_controls)


def test_an_empty_table_has_an_empty_comparison(tmp_path):
    empty = load_results(tmp_path / "missing.csv")
    assert comparison_table(empty).empty
    assert comparison_markdown(empty) == "No published runs.\n"


# --- the aggregate ---------------------------------------------------------------------

def test_aggregate_iqm_and_stratified_interval(tmp_path):
    a = [0.1, 0.5, 0.6, 0.9]
    b = [0.3, 0.35, 0.4, 1.0]
    rows = (seeds(HOPPER, "proprio", a) + seeds(CHEETAH, "proprio", b)
            + seeds(HOPPER, "gaifo", [0.2] * 4) + seeds(CHEETAH, "gaifo", [0.1] * 4))
    result = aggregate(make_table(tmp_path, rows), ("proprio", "gaifo"), n_resamples=300)
    assert result.domains == (HOPPER, CHEETAH) and result.runs_per_stratum == 4
    assert result.iqm["proprio"] == pytest.approx(iqm(a + b))
    assert result.ci["proprio"] == pytest.approx(
        bootstrap_ci(a + b, n_resamples=300, strata=[HOPPER] * 4 + [CHEETAH] * 4))
    low, high = result.ci["proprio"]
    assert min(a + b) <= low < result.iqm["proprio"] < high <= max(a + b)
    # constant within each domain: a stratified resample keeps 4 runs of each domain, so
    # the IQM cannot move (an unstratified one would mix the domains and move it)
    assert result.iqm["gaifo"] == pytest.approx(0.15)
    assert result.ci["gaifo"] == pytest.approx((0.15, 0.15))
    frame = result.to_frame()
    assert list(frame["runs per domain"]) == [4, 4] and list(frame["domains"]) == [2, 2]
    assert result.survival is None  # no control runs in this table
    assert any("survival level not aggregated" in reason for reason in result.excluded)


def test_aggregate_puts_the_survival_level_beside_the_methods(tmp_path):
    hopper_control, cheetah_control = [0.29, 0.28, 0.30, 0.31], [0.02, 0.0, 0.01, 0.03]
    rows = (seeds(HOPPER, "proprio", [0.1, 0.5, 0.6, 0.9])
            + seeds(CHEETAH, "proprio", [0.3, 0.35, 0.4, 1.0])
            + seeds(HOPPER, "proprio", hopper_control, control="constant-reward")
            + seeds(CHEETAH, "proprio", cheetah_control, control="constant-reward")
            # another budget's control and a pixel policy's control never enter
            + seeds(HOPPER, "proprio", [0.9] * 4, control="constant-reward", steps=100_000)
            + seeds(HOPPER, "gaifo", [0.9] * 4, control="constant-reward"))
    result = aggregate(make_table(tmp_path, rows), ("proprio",), n_resamples=300)
    centre, interval = result.survival
    assert centre == pytest.approx(iqm(hopper_control + cheetah_control))
    assert interval == pytest.approx(bootstrap_ci(
        hopper_control + cheetah_control, n_resamples=300, strata=[HOPPER] * 4 + [CHEETAH] * 4))
    frame = result.to_frame()
    assert frame["method"].tolist() == ["proprio", result.SURVIVAL_LABEL]
    assert frame["IQM"].iloc[-1] == pytest.approx(centre)
    # three control runs where the methods have four: the level is not aggregated
    thin = aggregate(make_table(tmp_path / "thin", rows[:8] + rows[8:11] + rows[12:16]),
                     ("proprio",), n_resamples=50)
    assert thin.survival is None


def test_a_stratum_with_fewer_than_three_runs_is_excluded_not_bootstrapped(tmp_path, capsys):
    rows = (seeds(HOPPER, "proprio", [0.5, 0.6, 0.7]) + seeds(HOPPER, "gaifo", [0.2, 0.3, 0.4])
            + seeds(CHEETAH, "proprio", [0.9, 0.9, 0.9]) + seeds(CHEETAH, "gaifo", [0.1, 0.2]))
    result = aggregate(make_table(tmp_path, rows), ("proprio", "gaifo"), n_resamples=100)
    assert result.domains == (HOPPER,)  # for every method, not just for gaifo
    assert result.iqm["proprio"] == pytest.approx(0.6)
    printed = capsys.readouterr().out
    assert "HalfCheetah-v5: fewer than 3 runs for {'gaifo': 2}: not bootstrapped" in printed
    assert any("HalfCheetah" in reason for reason in result.excluded)


def test_aggregate_refuses_when_no_stratum_has_three_runs(tmp_path):
    rows = seeds(IP, "proprio", [1.0, 1.0]) + seeds(IP, "gaifo", [1.0, 1.0])
    with pytest.raises(ValueError, match="InvertedPendulum-v5: fewer than 3 runs"):
        aggregate(make_table(tmp_path, rows), ("proprio", "gaifo"), verbose=False)


def test_methods_are_aggregated_over_the_same_domains(tmp_path, capsys):
    rows = (seeds(HOPPER, "proprio", [0.5, 0.6, 0.7]) + seeds(HOPPER, "gaifo", [0.2, 0.3, 0.4])
            # only proprio ran HalfCheetah: it must not enter proprio's aggregate either
            + seeds(CHEETAH, "proprio", [0.0, 0.0, 0.0]))
    result = aggregate(make_table(tmp_path, rows), ("proprio", "gaifo"), n_resamples=100)
    assert result.domains == (HOPPER,) and result.iqm["proprio"] == pytest.approx(0.6)
    assert "HalfCheetah-v5: not every method ran it" in capsys.readouterr().out


def test_every_domain_weighs_the_same(tmp_path, capsys):
    rows = (seeds(HOPPER, "proprio", [0.5, 0.6, 0.7, 0.0, 0.0]) + seeds(HOPPER, "gaifo", [0.2] * 3)
            + seeds(CHEETAH, "proprio", [0.4] * 3) + seeds(CHEETAH, "gaifo", [0.1] * 3))
    result = aggregate(make_table(tmp_path, rows), ("proprio", "gaifo"), n_resamples=100)
    assert result.runs_per_stratum == 3
    assert result.iqm["proprio"] == pytest.approx(iqm([0.5, 0.6, 0.7, 0.4, 0.4, 0.4]))
    assert "proprio uses its 3 lowest seeds of 5" in capsys.readouterr().out


def test_aggregate_uses_one_demo_count(tmp_path):
    rows = (seeds(HOPPER, "proprio", [0.5, 0.6, 0.7]) + seeds(HOPPER, "gaifo", [0.2, 0.3, 0.4])
            + seeds(HOPPER, "proprio", [0.0, 0.0, 0.0], n_demos=1))
    result = aggregate(make_table(tmp_path, rows), ("proprio", "gaifo"), n_resamples=100)
    assert result.n_demos == 10 and result.iqm["proprio"] == pytest.approx(0.6)
    with pytest.raises(ValueError, match="no domain where every method"):
        aggregate(make_table(tmp_path / "b", rows), ("proprio", "gaifo"), n_demos=1,
                  verbose=False)
