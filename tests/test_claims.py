"""paper_claims: every outcome of every claim on synthetic tables, and the shipped table."""

import numpy as np
import pytest

from ifo_kit.results import (HELD, NOT_HELD, TIE, UNDECIDED, ClaimVerdict, claims_by_budget,
                             claims_table, compare_means, load_results, paper_claims,
                             t_quantile, verdict_of)
from synthetic_tables import make_table, run

HOPPER, IP = "Hopper-v5", "InvertedPendulum-v5"
BEATS = "proprio beats the baselines"
FASTER = "proprio learns faster than GAIfO on InvertedPendulum"
DEMOS = "more demos help"


def scores(method, values, env_id=HOPPER, n_demos=10, **kw):
    return [run(env_id, method, n_demos, seed, score, **kw) for seed, score in enumerate(values)]


def baselines(gaifo, bco=(0.1, 0.12, 0.11), tcn=(0.05, 0.04, 0.06), **kw):
    return scores("gaifo", gaifo, **kw) + scores("bco", bco, **kw) + scores("tcn", tcn, **kw)


# --- the statistics underneath ---------------------------------------------------------

@pytest.mark.parametrize("df, expected", [(1, 12.706), (2, 4.303), (4, 2.776), (10, 2.228),
                                          (30, 2.042)])
def test_t_quantile_matches_the_t_table(df, expected):
    assert t_quantile(0.95, df) == pytest.approx(expected, abs=1e-3)


def test_compare_means_welch_interval():
    a, b = [0.7, 0.8, 0.9], [0.4, 0.5, 0.6]
    effect = compare_means(a, b, "x")
    half = t_quantile(0.95, 4) * np.hypot(0.1 / np.sqrt(3), 0.1 / np.sqrt(3))  # df = 4
    assert effect.effect == pytest.approx(0.3)
    assert (effect.ci_low, effect.ci_high) == pytest.approx((0.3 - half, 0.3 + half))
    assert effect.outcome == "win" and (effect.n_a, effect.n_b) == (3, 3)
    assert compare_means(b, a, "x").outcome == "loss"


def test_a_tie_is_never_a_win():
    tie = compare_means([0.5, 0.5, 0.5], [0.5, 0.5, 0.5], "tie")
    assert tie.outcome == UNDECIDED and tie.reason == "identical scores"
    close = compare_means([0.5, 0.6, 0.7], [0.55, 0.6, 0.65], "close")
    assert close.outcome == UNDECIDED and close.ci_low < 0 < close.ci_high


def test_too_few_seeds_state_no_interval():
    effect = compare_means([0.9, 0.9], [0.1, 0.1], "two seeds")
    assert effect.outcome == UNDECIDED and "fewer than 3 seeds" in effect.reason
    assert np.isnan(effect.ci_low)


def test_verdict_rule_needs_strict_wins_in_almost_all_cells():
    def outcomes(*names):
        return [compare_means([1.0, 1.1, 1.2], [0.0, 0.1, 0.2], "") if n == "win" else
                compare_means([0.0, 0.1, 0.2], [1.0, 1.1, 1.2], "") if n == "loss" else
                compare_means([0.5, 0.6, 0.7], [0.5, 0.6, 0.7], "") for n in names]

    assert verdict_of(outcomes("win") * 5) == HELD
    assert verdict_of(outcomes("win", "win", "win", "win", "undecidable")) == HELD   # 4/5
    assert verdict_of(outcomes("win", "win", "win", "undecidable", "undecidable")) == UNDECIDED
    assert verdict_of(outcomes("win", "win", "win", "loss", "loss")) == NOT_HELD
    assert verdict_of([]) == UNDECIDED


def test_one_loss_vetoes_a_claim_and_ties_at_the_ceiling_leave_the_count():
    win = compare_means([1.0, 1.1, 1.2], [0.0, 0.1, 0.2], "")
    loss = compare_means([0.0, 0.1, 0.2], [1.0, 1.1, 1.2], "")
    tie = compare_means([1.0] * 3, [1.0] * 3, "", ceiling=1.0)
    open_ = compare_means([0.5, 0.6, 0.7], [0.5, 0.6, 0.7], "")
    assert tie.outcome == TIE and "ceiling" in tie.reason
    assert verdict_of([win] * 9 + [loss]) == NOT_HELD          # 90% wins, but a loss
    assert verdict_of([win, win, tie, tie, tie]) == HELD       # 2 of 2 pairs left
    assert verdict_of([win, win, win, open_, tie, tie]) == UNDECIDED   # 3 of 4: 75%
    assert verdict_of([tie, tie]) == UNDECIDED                 # nothing left to compare


def test_a_final_undecidable_pair_counts_as_not_won_and_a_pending_one_as_open():
    from dataclasses import replace

    win = compare_means([1.0, 1.1, 1.2], [0.0, 0.1, 0.2], "")
    open_ = compare_means([0.5, 0.6, 0.7], [0.5, 0.6, 0.7], "")
    closed = replace(open_, final=True)
    assert not open_.final and "final" not in open_.describe()
    assert closed.describe().endswith("(the CI contains 0; final: its bars have every seed "
                                      "the grid gives them)")
    assert verdict_of([win] * 4 + [closed]) == HELD                  # 4 of 5 won
    assert verdict_of([win] * 3 + [open_] * 2) == UNDECIDED          # both may still win
    assert verdict_of([win] * 3 + [open_, closed]) == UNDECIDED      # 4 of 5 at best
    assert verdict_of([win] * 3 + [closed] * 2) == NOT_HELD          # 3 of 5
    assert verdict_of([win] * 4, pending=1) == UNDECIDED             # the fifth may lose
    assert verdict_of([win] * 4, pending=0) == HELD
    assert verdict_of([win, closed], pending=3) == UNDECIDED         # 4 of 5 at best
    assert verdict_of([win, closed, closed], pending=2) == NOT_HELD  # 3 of 5 at best
    assert verdict_of([], pending=2) == UNDECIDED
    with pytest.raises(ValueError, match="pending"):
        verdict_of([win], pending=-1)


def test_the_decision_margin_says_how_many_more_wins_hold_a_claim_and_non_wins_end_it():
    """4 compared pairs (1 win, 1 open, 1 final, 1 tie) and 2 to land: 5 count, held needs
    4 wins, so 3 more of the 3 open ones; no spare. Ending the open ones as final
    undecidable pairs, one by one, turns the verdict at exactly ``spare + 1``."""
    from dataclasses import replace

    from ifo_kit.results import decision_margin

    win = compare_means([1.0, 1.1, 1.2], [0.0, 0.1, 0.2], "")
    open_ = compare_means([0.5, 0.6, 0.7], [0.5, 0.6, 0.7], "")
    closed = replace(open_, final=True)
    tie = compare_means([1.0] * 3, [1.0] * 3, "", ceiling=1.0)
    assert decision_margin([win, open_, closed, tie], pending=2) == {
        "wins": 1, "open": 3, "more_wins": 3, "spare": 0}
    assert decision_margin([win] * 4) == {"wins": 4, "open": 0, "more_wins": 0, "spare": 0}
    # 2 wins and 10 open: held needs ceil(0.8 * 12) = 10 wins, 8 more, so 2 spare
    assert decision_margin([win] * 2 + [open_] * 10)["spare"] == 2
    for ended in range(4):
        now = [win] * 2 + [closed] * ended + [open_] * (10 - ended)
        assert decision_margin(now)["spare"] == 2 - ended
        assert verdict_of(now) == (NOT_HELD if ended > 2 else UNDECIDED)
    # the claim's own words for it
    claim = ClaimVerdict("c", verdict_of([win] * 2 + [open_] * 10), (win,) * 2 + (open_,) * 10,
                         "rule")
    assert claim.standing.startswith("To hold: 8 more wins of the 10 pairs still open, with "
                                     "no loss; if 3 more end without a win, it did not hold")
    assert claim.standing in claim.summary
    assert replace(claim, verdict=NOT_HELD).standing == ""


def test_a_tie_at_the_ceiling_needs_as_many_seeds_as_a_win():
    one_seed = compare_means([1.0] * 3, [1.0], "", ceiling=1.0)
    assert one_seed.outcome == UNDECIDED and "seeds" in one_seed.reason
    assert compare_means([1.0] * 3, [1.0] * 3, "", ceiling=1.0).outcome == TIE


# --- claim 1: proprio beats the baselines ----------------------------------------------

def test_beats_baselines_held_on_strict_wins(tmp_path):
    table = make_table(tmp_path, scores("proprio", [0.8, 0.85, 0.9]) + baselines([0.5, 0.55, 0.6]))
    claim = paper_claims(table)[BEATS]
    assert isinstance(claim, ClaimVerdict) and claim.verdict == HELD
    assert claim.counts == {"win": 3, "loss": 0, TIE: 0, "undecidable": 0}
    gaifo = claim.evidence[0]
    assert gaifo.label.endswith("proprio - gaifo") and gaifo.effect == pytest.approx(0.3)
    assert gaifo.ci_low > 0 and (gaifo.n_a, gaifo.n_b) == (3, 3)


def test_beats_baselines_did_not_hold_when_a_baseline_wins(tmp_path):
    table = make_table(tmp_path, scores("proprio", [0.5, 0.55, 0.6]) + baselines([0.8, 0.85, 0.9]))
    claim = paper_claims(table)[BEATS]
    assert claim.verdict == NOT_HELD and claim.counts["loss"] == 1


def test_beats_baselines_undecidable_at_the_ceiling_and_within_the_ci(tmp_path):
    ceiling = make_table(tmp_path, scores("proprio", [1.0] * 3, env_id=IP)
                         + scores("gaifo", [1.0] * 3, env_id=IP))
    claim = paper_claims(ceiling)[BEATS]
    assert claim.verdict == UNDECIDED and claim.evidence[0].outcome == TIE
    assert "ceiling" in claim.evidence[0].reason
    noisy = make_table(tmp_path / "b", scores("proprio", [0.4, 0.6, 0.8])
                       + scores("gaifo", [0.45, 0.55, 0.65]))
    claim = paper_claims(noisy)[BEATS]
    assert claim.verdict == UNDECIDED and claim.evidence[0].reason == "the CI contains 0"


def test_beats_baselines_ignores_oracles_controls_and_variants(tmp_path):
    rows = (scores("proprio", [0.8, 0.85, 0.9]) + baselines([0.5, 0.55, 0.6])
            + scores("gail", [1.0, 1.0, 1.0])  # an oracle, not one of the paper's baselines
            + scores("proprio", [0.0] * 3, control="constant-reward")
            + scores("proprio", [0.0] * 3, variant="reward_form=logit"))
    claim = paper_claims(make_table(tmp_path, rows))[BEATS]
    assert claim.verdict == HELD and len(claim.evidence) == 3
    assert not any("gail" in e.label for e in claim.evidence)
    assert claim.evidence[0].effect == pytest.approx(0.3)  # the 0.0 rows did not count


def test_cells_pair_only_at_the_same_demos_and_budget(tmp_path):
    rows = (scores("proprio", [0.9, 0.9, 0.95], n_demos=1)
            + scores("gaifo", [0.1, 0.1, 0.15], n_demos=10)
            + scores("bco", [0.1, 0.1, 0.15], n_demos=1, steps=50_000))
    assert paper_claims(make_table(tmp_path, rows))[BEATS].evidence == ()


# --- claim 2: proprio learns faster than GAIfO -----------------------------------------

def curves(method, reach_iterations, last=40):
    return [run(IP, method, 10, seed, 1.0, reach=it, last=last)
            for seed, it in enumerate(reach_iterations)]


@pytest.mark.parametrize("proprio, gaifo, verdict", [
    ((10, 11, 12), (30, 31, 33), HELD),
    ((30, 31, 33), (10, 11, 12), NOT_HELD),
    ((10, 20, 30), (12, 22, 28), UNDECIDED)])
def test_learns_faster_each_outcome(tmp_path, proprio, gaifo, verdict):
    table = make_table(tmp_path, curves("proprio", proprio) + curves("gaifo", gaifo))
    claim = paper_claims(table)[FASTER]
    assert claim.verdict == verdict
    assert claim.evidence[0].effect == pytest.approx(np.mean(gaifo) - np.mean(proprio))


def test_a_censored_run_never_decides_in_its_own_favour(tmp_path):
    # one proprio run never reaches 0.95: its count (its last iteration, 16) is a lower
    # bound, so it cannot make proprio win
    rows = curves("proprio", (10, 11)) + [run(IP, "proprio", 10, 2, 0.5, reach=None, last=16)] \
        + curves("gaifo", (36, 38, 40))
    claim = paper_claims(make_table(tmp_path, rows))[FASTER]
    assert claim.verdict == UNDECIDED
    assert "1 proprio run(s) never reached" in claim.evidence[0].reason


def test_learns_faster_undecidable_without_both_methods(tmp_path):
    claim = paper_claims(make_table(tmp_path, curves("proprio", (10, 11, 12))))[FASTER]
    assert claim.verdict == UNDECIDED and claim.evidence == ()


# --- claim 3: more demos help ----------------------------------------------------------

@pytest.mark.parametrize("few, many, verdict", [
    ((0.3, 0.35, 0.4), (0.7, 0.75, 0.8), HELD),
    ((0.7, 0.75, 0.8), (0.3, 0.35, 0.4), NOT_HELD),
    ((0.3, 0.5, 0.7), (0.35, 0.5, 0.65), UNDECIDED)])
def test_more_demos_each_outcome(tmp_path, few, many, verdict):
    rows = scores("proprio", few, n_demos=1) + scores("proprio", many, n_demos=10)
    claim = paper_claims(make_table(tmp_path, rows))[DEMOS]
    assert claim.verdict == verdict
    assert claim.evidence[0].label == "Hopper-v5, 300000 steps: 10 demos - 1 demo"


def test_a_flat_line_at_the_ceiling_is_undecidable(tmp_path):
    rows = scores("proprio", [1.0] * 3, env_id=IP, n_demos=1) \
        + scores("proprio", [1.0] * 3, env_id=IP, n_demos=10)
    claim = paper_claims(make_table(tmp_path, rows))[DEMOS]
    assert claim.verdict == UNDECIDED and claim.evidence[0].effect == 0.0
    assert "ceiling" in claim.evidence[0].reason


# --- the shipped table -----------------------------------------------------------------

def test_shipped_table_no_longer_counts_a_flat_line_or_ties():
    """The shipped InvertedPendulum grid (30k steps, 3 seeds): proprio scores 1.0 with 1
    and 10 demos, as do GAIfO and TCN. The old checker said "more demos help: True" on
    the +0.000 change and counted ties with GAIfO as wins; only BCO's 0.015 is a strict
    loss to proprio, one pair of three, so the claim stays undecidable."""
    claims = paper_claims(load_results())
    demos = claims[DEMOS]
    assert demos.verdict == UNDECIDED
    ip = [e for e in demos.evidence if e.label.startswith("InvertedPendulum-v5")]
    assert len(ip) == 1 and ip[0].effect == 0.0 and "ceiling" in ip[0].reason
    beats = claims[BEATS]
    assert beats.verdict == UNDECIDED
    ip_pairs = [e for e in beats.evidence if e.label.startswith("InvertedPendulum-v5")]
    ties = [e for e in ip_pairs if not e.label.endswith("- bco")]
    assert len(ties) == 2 and all("ceiling" in e.reason and e.outcome == TIE for e in ties)
    (bco,) = [e for e in ip_pairs if e.label.endswith("- bco")]
    assert bco.outcome == "win" and bco.ci_low > 0.9
    verdict, summary = claims[FASTER]  # unpacks as (verdict, summary)
    assert verdict in (HELD, NOT_HELD, UNDECIDED) and "iterations to 0.95" in summary


def test_a_verdict_unpacks_into_its_word_and_a_printable_summary(tmp_path):
    rows = [run("Hopper-v5", method, 10, seed, score + 0.01 * seed)
            for method, score in (("proprio", 0.8), ("gaifo", 0.3), ("bco", 0.1), ("tcn", 0.2))
            for seed in range(3)]
    verdict, summary = paper_claims(make_table(tmp_path, rows))[BEATS]
    assert verdict == HELD
    assert isinstance(summary, str) and "proprio - gaifo" in summary


def test_learning_speed_is_compared_per_cell_never_pooled(tmp_path):
    rows = []
    for n_demos, (fast, slow) in ((1, (2, 8)), (10, (8, 2))):   # opposite in the two cells
        for seed in range(3):
            rows.append(run(IP, "proprio", n_demos, seed, 1.0, reach=fast + seed % 2))
            rows.append(run(IP, "gaifo", n_demos, seed, 1.0, reach=slow + seed % 2))
    claim = paper_claims(make_table(tmp_path, rows))[FASTER]
    assert len(claim.evidence) == 2 and [c["n_demos"] for c in claim.cells] == [1, 10]
    assert [e.outcome for e in claim.evidence] == ["win", "loss"]
    assert claim.verdict == NOT_HELD     # pooled, the two cells would cancel to a tie


def test_claims_are_read_at_each_budget_apart_and_tabled_per_pair(tmp_path):
    from ifo_kit.domains import get_spec

    lesson, full = get_spec(HOPPER).lesson_steps, get_spec(HOPPER).steps("imitation", "full")
    rows = (scores("proprio", [0.3, 0.32, 0.31], steps=lesson)
            + baselines([0.3, 0.33, 0.29], steps=lesson)
            + scores("proprio", [0.9, 0.92, 0.91], steps=full)
            + baselines([0.3, 0.33, 0.29], steps=full)
            + scores("proprio", [0.5, 0.5, 0.5], steps=12_345))   # neither budget
    by_budget = claims_by_budget(make_table(tmp_path, rows))
    assert by_budget["full"][BEATS].verdict == HELD
    assert by_budget["lesson"][BEATS].verdict != HELD
    table = claims_table(by_budget["full"])
    beats = table[table["claim"] == BEATS]
    assert sorted(beats["against"]) == ["bco", "gaifo", "tcn"]
    assert set(beats["steps"]) == {full} and (beats["outcome"] == "win").all()
    assert (beats["ci_low"] > 0).all() and (beats["n_proprio"] == 3).all()
