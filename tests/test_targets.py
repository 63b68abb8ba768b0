"""The targets' verdicts follow the median over three seeds, decided early only when the
missing seeds cannot change it; the README's full-budget table prints them from the rows."""

import pytest

from ifo_kit.results import load_results, shipped_expert
from ifo_kit.results.targets import (FULL_BUDGET_TABLE, TARGETS, full_budget_markdown,
                                     median_verdict, target_verdict)
from synthetic_tables import make_table, run


@pytest.mark.parametrize("scores, verdict", [
    ([0.95, 0.91, 0.2], "yes"),                 # the median, 0.91, reaches 0.9
    ([0.95, 0.85, 0.2], "no, by 0.050"),
    ([0.95, 0.95], "yes"),                      # no third seed can pull the median below
    ([0.203, 0.314], "no, by ≥ 0.586"),         # nor lift it above the higher of two
    ([0.95, 0.2], "open: 2 of 3 seeds"),        # the third seed decides
    ([0.671], "open: 1 of 3 seeds"),
    ([], "open: 0 of 3 seeds"),
    ([0.1, 0.95, 0.92, 0.5, 0.99], "yes"),      # more seeds: the median of all of them
])
def test_the_median_of_three_seeds_decides_and_missing_seeds_keep_it_open(scores, verdict):
    assert median_verdict(scores, 0.9) == verdict


def test_a_margin_target_needs_the_control_on_the_same_budget():
    assert TARGETS["Hopper-v5"].margin == 0.3 and TARGETS["HalfCheetah-v5"].margin is None
    method = [0.95, 0.92, 0.91]
    assert target_verdict("Hopper-v5", method, [0.6, 0.6, 0.6]) == "yes"
    assert target_verdict("Hopper-v5", method, [0.7, 0.7]) == "margin: no, by 0.080"
    assert "control was not run" in target_verdict("Hopper-v5", method)
    assert target_verdict("HalfCheetah-v5", [0.7, 0.71, 0.2]) == "yes"   # no margin asked
    assert target_verdict("InvertedPendulum-v5", [1.0]) == "–"          # no target


def _line(markdown, *cells):
    lines = [line for line in markdown.splitlines() if all(c in line for c in cells)]
    assert len(lines) == 1, (cells, markdown)
    return [cell.strip() for cell in lines[0].strip("|").split("|")]


def test_the_full_budget_table_judges_only_the_methods_own_current_rows(tmp_path):
    rows = [run("Hopper-v5", "proprio", 10, seed, score, steps=1_000_000)
            for seed, score in [(0, 0.95), (1, 0.93), (2, 0.5)]]
    rows += [run("Hopper-v5", "proprio", 10, seed, 0.6, steps=1_000_000,
                 control="constant-reward") for seed in (0, 1, 2)]
    rows += [run("Hopper-v5", "proprio", 10, 0, 0.99, steps=1_000_000,
                 variant="gradient_penalty=10.0")]
    rows += [run("Hopper-v5", "gaifo-state", 10, seed, 0.95, steps=1_000_000)
             for seed in (0, 1, 2)]
    stale = run("Walker2d-v5", "proprio", 10, 0, 0.95, steps=1_000_000)
    rows += [{**stale, "expert": "an-old-one"}]
    for row in rows:
        row.update(return_mean=1000.0, wall_seconds=3600.0)
    # how the method's evaluation episodes ended: seed 2's row predates the column
    for row, fell in zip(rows[:3], [0.34, 0.0, ""]):
        row["eval_terminated_fraction"] = fell
    markdown = full_budget_markdown(make_table(tmp_path, rows))

    method = _line(markdown, "| Hopper-v5 | proprio |")
    assert method[3:6] == ["0, 1, 2", "0.950 ± 0.010, 0.930 ± 0.010, 0.500 ± 0.010", "0.930"]
    assert method[7] == "34%, 0%, –"
    assert method[9] == "yes"                  # 0.93 ≥ 0.9, and 0.33 over the control's 0.6
    assert method[10] == "60, 60, 60 min"
    assert _line(markdown, "control: constant-reward")[7] == "–"   # not recorded at all
    # a variant, a control, an oracle (it reads the expert's states) and a stale row are
    # listed, never judged
    assert _line(markdown, "gradient_penalty=10.0")[8:10] == ["–", "–"]
    assert _line(markdown, "| gaifo-state (oracle) |")[8:10] == ["–", "–"]
    assert _line(markdown, "control: constant-reward")[8:10] == ["–", "–"]
    assert _line(markdown, "Walker2d-v5", "stale")[8:10] == ["–", "–"]
    assert shipped_expert("Walker2d-v5") != "an-old-one"


def test_the_shipped_full_budget_table_renders_every_finished_row():
    table = load_results(FULL_BUDGET_TABLE)
    markdown = full_budget_markdown(table)
    listed = sum(line.split("|")[4].count(",") + 1 for line in markdown.splitlines()[2:])
    assert listed == int((table["status"] == "ok").sum())   # every seed of every line
