"""The full-budget comparison: its tables, the claims read from them, and the words of the
README and notebook 05 that state those claims."""

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from ifo_kit.domains import get_spec
from ifo_kit.results import (SHIPPED_TABLE, claim_beats_baselines, claims_by_budget, curve_of,
                             load_results)
from ifo_kit.results.full_grid import (FULL_GRID_TABLE, LEARNING_SPEED_DEMOS,
                                       LEARNING_SPEED_ENV, LEARNING_SPEED_TABLE,
                                       full_budget_claims, full_budget_runs,
                                       learning_speed_runs)

ROOT = Path(__file__).resolve().parents[1]


def _notebook_markdown(name: str) -> str:
    cells = json.loads((ROOT / "notebooks" / name).read_text())["cells"]
    return "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "markdown")


def test_the_readme_and_notebook_05_state_the_verdicts_the_tables_give():
    full = full_budget_claims()
    lesson = claims_by_budget(load_results(SHIPPED_TABLE))["lesson"]
    readme = (ROOT / "README.md").read_text()
    notebook = " ".join(_notebook_markdown("05_baseline_comparison.ipynb").split())
    for claim, verdict in full.items():
        row = f"| {claim} | **{lesson[claim].verdict}** | **{verdict.verdict}** |"
        assert row in readme, f"README's claims table should have the row {row!r}"
        assert f"{claim}: **{verdict.verdict}**" in notebook, (
            f"notebook 05 should state the full-budget verdict of {claim!r}: "
            f"{verdict.verdict}")


def test_full_budget_runs_are_at_each_domains_full_budget():
    runs = full_budget_runs()
    assert len(runs)
    budgets = {env: get_spec(env).steps("imitation", "full") for env in runs["env_id"]}
    assert (runs["steps"] == runs["env_id"].map(budgets)).all()
    # the grid's own rows all enter
    grid = load_results(FULL_GRID_TABLE)
    assert len(grid) and set(grid["finished_at"]) <= set(runs["finished_at"])


def test_a_stale_or_variant_row_never_enters_a_claim(tmp_path):
    from ifo_kit.results import COLUMNS
    from ifo_kit.results.targets import FULL_BUDGET_TABLE

    runs = full_budget_runs()
    clean = claim_beats_baselines(runs)
    ok = load_results(FULL_GRID_TABLE)
    ok = ok[(ok["method"] == "gaifo") & (ok["control"].fillna("") == "")]
    assert len(ok), "the full-budget grid should hold GAIfO rows"
    intruders = pd.concat([ok.assign(expert="0" * 12, seed=ok["seed"] + 100,
                                     normalized_score=0.0),
                           ok.assign(variant="disc_lr=0.001", seed=ok["seed"] + 200,
                                     normalized_score=0.0)])
    extra = tmp_path / "extra.csv"
    intruders[list(COLUMNS)].to_csv(extra, index=False)
    polluted = claim_beats_baselines(full_budget_runs(FULL_BUDGET_TABLE, FULL_GRID_TABLE, extra))
    assert [e.describe() for e in polluted.evidence] == [e.describe() for e in clean.evidence]
    # and the same rows, current and published, do enter: the check above can fail
    admitted = intruders.assign(expert=ok["expert"].iloc[0], variant="")
    admitted[list(COLUMNS)].to_csv(extra, index=False)
    moved = claim_beats_baselines(full_budget_runs(FULL_BUDGET_TABLE, FULL_GRID_TABLE, extra))
    assert [e.describe() for e in moved.evidence] != [e.describe() for e in clean.evidence]


def test_figure_4_runs_have_a_point_every_iteration_at_one_demo_count():
    runs = learning_speed_runs()
    assert len(runs) and set(runs["n_demos"]) == {LEARNING_SPEED_DEMOS}
    assert set(runs["env_id"]) == {LEARNING_SPEED_ENV} and runs["steps"].nunique() == 1
    for _, row in runs.iterrows():
        iterations = [point[0] for point in curve_of(row)]
        assert iterations == list(range(1, len(iterations) + 1)), row["seed"]


def test_figure_4_runs_are_the_first_iterations_of_the_full_budget_runs():
    """A run's first iterations do not depend on its budget: where a seed ran at 30k (a
    point every iteration) and at the full budget (every ninth), the shared points agree
    to every digit."""
    fine = load_results(LEARNING_SPEED_TABLE)
    full = full_budget_runs(FULL_GRID_TABLE)
    shared = 0
    for _, row in fine.iterrows():
        control = row["control"] if isinstance(row["control"], str) else ""
        same = full[(full["env_id"] == row["env_id"]) & (full["method"] == row["method"])
                    & (full["n_demos"] == row["n_demos"]) & (full["seed"] == row["seed"])
                    & (full["control"].fillna("") == control)]
        points = {it: score for it, _, score in curve_of(row)}
        for _, other in same.iterrows():
            for it, _, score in curve_of(other):
                if it in points:
                    assert score == points[it], (row["method"], row["seed"], it)
                    shared += 1
    assert shared, "some seed should have run at both budgets"


def test_the_readme_claims_table_names_each_claim_once():
    readme = (ROOT / "README.md").read_text()
    for claim in full_budget_claims():
        assert len(re.findall(rf"^\| {re.escape(claim)} \|", readme, re.M)) == 1


def test_the_report_figures_are_drawn_from_the_committed_tables():
    from PIL import Image

    from ifo_kit.research import report

    assert report.stale_figures() == [], "run python -m ifo_kit report"
    readme = (ROOT / "README.md").read_text()
    for name in ("figure3_full_budget.png", "figure4_learning_speed.png"):
        path = report.FIGURES / name
        assert f"docs/figures/{name}" in readme
        with Image.open(path) as image:
            image.load()
            assert min(image.size) > 200


def _full_steps(env_id):
    return get_spec(env_id).steps("imitation", "full")


def _seeds(env_id, method, n_demos, values, **kw):
    from synthetic_tables import run

    return [run(env_id, method, n_demos, seed, value, steps=_full_steps(env_id), **kw)
            for seed, value in enumerate(values)]


def _demos_cells(domains, rises, flat, flat_seeds):
    """The method's 1- and 10-demo bars on ``domains``: a clear rise on ``rises``,
    overlapping seeds (undecidable) with ``flat_seeds`` a side on ``flat``."""
    rows = []
    for env in domains:
        if env in rises:
            rows += _seeds(env, "proprio", 10, [0.8 + 0.01 * s for s in range(3)])
            rows += _seeds(env, "proprio", 1, [0.3 + 0.01 * s for s in range(3)])
        elif env in flat:
            rows += _seeds(env, "proprio", 10, [0.4, 0.6, 0.5, 0.45, 0.55][:flat_seeds])
            rows += _seeds(env, "proprio", 1, [0.5, 0.4, 0.6, 0.55, 0.45][:flat_seeds])
    return rows


def test_the_planned_seeds_follow_the_grids_rule():
    from ifo_kit.results.full_grid import BAR_SEEDS, EXTENDED_SEEDS, planned_seeds

    assert (BAR_SEEDS, EXTENDED_SEEDS) == (3, 5)
    for env in ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5"):
        assert planned_seeds(env, "proprio") == planned_seeds(env, "gaifo") == 5
        assert planned_seeds(env, "bco") == planned_seeds(env, "tcn") == 3
    idp = "InvertedDoublePendulum-v5"
    assert planned_seeds(idp, "proprio") == planned_seeds(idp, "gaifo") == 3
    assert planned_seeds(idp, "proprio", demos_undecided={idp}) == 5
    assert planned_seeds(idp, "gaifo", demos_undecided={idp}) == 3


def test_more_demos_is_read_against_the_plan(tmp_path):
    """Held on a complete grid of rises; undecidable while a domain is still to land or an
    undecidable cell may get more seeds; did not hold once two cells of five are
    undecidable with every planned seed in, although none falls."""
    from ifo_kit.domains import PAPER_DOMAINS
    from ifo_kit.results.claims import HELD, NOT_HELD
    from ifo_kit.results.uncertainty import UNDECIDED
    from synthetic_tables import make_table

    hopper, idp, walker = "Hopper-v5", "InvertedDoublePendulum-v5", "Walker2d-v5"
    speed = make_table(tmp_path / "speed", _seeds(LEARNING_SPEED_ENV, "proprio", 10, [1.0] * 3))

    def verdict(name, rows):
        claims = full_budget_claims(runs=make_table(tmp_path / name, rows), speed_runs=speed)
        return claims["more demos help"]

    everywhere = set(PAPER_DOMAINS)
    assert verdict("all", _demos_cells(PAPER_DOMAINS, everywhere, (), 0)).verdict == HELD
    missing = verdict("missing", _demos_cells(PAPER_DOMAINS, everywhere - {walker}, (), 0))
    assert missing.verdict == UNDECIDED and "5 so far" in missing.rule
    # one undecidable cell of six with its 5 seeds a side: 5 of 6 rise, held
    one = verdict("one", _demos_cells(PAPER_DOMAINS, everywhere - {hopper}, {hopper}, 5))
    assert one.verdict == HELD
    # two of six, both final: at most 4 of 6 can rise, short of 80%
    two = verdict("two", _demos_cells(PAPER_DOMAINS, everywhere - {hopper, idp},
                                      {hopper, idp}, 5))
    assert two.verdict == NOT_HELD and two.counts["loss"] == 0
    assert sum(e.final for e in two.evidence) == 2
    # at 3 a side the same two cells get seeds 3-4 still: undecidable
    open_ = verdict("open", _demos_cells(PAPER_DOMAINS, everywhere - {hopper, idp},
                                         {hopper, idp}, 3))
    assert open_.verdict == UNDECIDED
    assert not any(e.final for e in open_.evidence)


def test_a_baseline_pair_is_final_when_both_bars_have_their_seeds(tmp_path):
    from ifo_kit.results import claims_table
    from synthetic_tables import make_table

    hopper = "Hopper-v5"
    speed = make_table(tmp_path / "speed", _seeds(LEARNING_SPEED_ENV, "proprio", 10, [1.0] * 3))
    bco = _seeds(hopper, "bco", 10, [0.5, 0.4, 0.6])
    for n, final in ((3, False), (5, True)):     # the method gets 5 seeds on Hopper
        rows = _seeds(hopper, "proprio", 10, [0.4, 0.6, 0.5, 0.45, 0.55][:n]) + bco
        claim = full_budget_claims(runs=make_table(tmp_path / str(n), rows), speed_runs=speed)
        (pair,) = claim["proprio beats the baselines"].evidence
        assert pair.outcome == "undecidable" and pair.final == final
        table = claims_table(claim)
        assert table.loc[table["against"] == "bco", "final"].tolist() == [final]


def test_figure_4_at_all_its_seeds_without_a_win_did_not_hold(tmp_path):
    from ifo_kit.results.claims import HELD, NOT_HELD
    from ifo_kit.results.uncertainty import UNDECIDED
    from synthetic_tables import make_table, run

    def verdict(name, n_seeds, proprio_reach, gaifo_reach):
        rows = [run(LEARNING_SPEED_ENV, method, LEARNING_SPEED_DEMOS, seed, 1.0,
                    reach=reach(seed))
                for seed in range(n_seeds)
                for method, reach in (("proprio", proprio_reach), ("gaifo", gaifo_reach))]
        table = make_table(tmp_path / name, rows)
        return full_budget_claims(runs=table, speed_runs=table)[
            "proprio learns faster than GAIfO on InvertedPendulum"].verdict

    close = (lambda s: 5 + s % 3, lambda s: 5 + (s + 1) % 3)     # the CI spans 0
    assert verdict("ten", 10, *close) == NOT_HELD
    assert verdict("nine", 9, *close) == UNDECIDED               # seed 9 still to land
    assert verdict("won", 10, lambda s: 2 + s % 2, lambda s: 7 + s % 2) == HELD


def test_the_learning_speed_report_reads_each_method_against_the_control():
    from ifo_kit.research.report import learning_speed_block
    from ifo_kit.results import first_reached, published_runs, survival_runs

    runs = learning_speed_runs()

    def mean_iterations(rows):
        return sum(first_reached(curve_of(row), 0.95, unit="iteration")[0]
                   for _, row in rows.iterrows()) / len(rows)

    control = mean_iterations(survival_runs(runs))
    block = learning_speed_block()
    for method in ("proprio", "gaifo"):
        rows = published_runs(runs)
        effect = control - mean_iterations(rows[rows["method"] == method])
        line = next(l for l in block.splitlines() if f"control - {method}:" in l)
        assert f"control - {method}: {effect:+.3f}" in line, line


def test_the_report_mends_a_stale_verdict_in_the_readme_and_notebook_05(tmp_path):
    from ifo_kit.research.report import update_verdict_statements

    readme, notebook = tmp_path / "README.md", tmp_path / "05.ipynb"
    readme.write_text((ROOT / "README.md").read_text())
    notebook.write_text((ROOT / "notebooks" / "05_baseline_comparison.ipynb").read_text())
    assert update_verdict_statements(readme, notebook, check=True) == []
    claim, verdict = next(iter(full_budget_claims().items()))
    wrong = "held" if verdict.verdict != "held" else "did not hold"
    readme.write_text(re.sub(rf"(\| {re.escape(claim)} \| \*\*[^|]*\*\* \| )\*\*[^|]*\*\*",
                             rf"\1**{wrong}**", readme.read_text()))
    notebook.write_text(notebook.read_text().replace(f"{claim}: **{verdict.verdict}**",
                                                     f"{claim}: **{wrong}**"))
    before = readme.read_text(), notebook.read_text()
    assert len(update_verdict_statements(readme, notebook, check=True)) == 2
    assert (readme.read_text(), notebook.read_text()) == before      # check changes nothing
    assert len(update_verdict_statements(readme, notebook)) == 2
    assert readme.read_text() == (ROOT / "README.md").read_text()
    assert notebook.read_text() == (ROOT / "notebooks" / "05_baseline_comparison.ipynb").read_text()
    readme.write_text(readme.read_text().replace(f"| {claim} |", "| some other claim |"))
    with pytest.raises(ValueError, match="no claims-table row"):
        update_verdict_statements(readme, notebook)


def _table_rows(block):
    """A generated Markdown table's body rows, as lists of stripped cells."""
    return [[c.strip() for c in line.strip("|").split("|")]
            for line in block.splitlines() if line.startswith("| ") and "---" not in line][1:]


def test_the_cost_table_counts_every_landed_cell_and_adds_up():
    from ifo_kit.research.report import full_grid_cost_block, full_grid_status_block

    cost = {r[0]: r for r in _table_rows(full_grid_cost_block())}
    total = cost.pop("Figure 3, all domains")
    status = {r[0]: int(r[2].split("/")[0]) for r in _table_rows(full_grid_status_block())}
    assert set(cost) == set(status)
    for env_id, (_, _, n, hours, _) in cost.items():
        assert int(n) >= status[env_id], f"{env_id}: fewer runs costed than cells done"
    assert int(total[2]) == sum(int(r[2]) for r in cost.values())
    assert abs(float(total[3]) - sum(float(r[3]) for r in cost.values())) <= 0.05 * len(cost)
    # the hours are the counted rows' own wall-clock seconds
    from ifo_kit.methods import COMPARISON_METHODS
    from ifo_kit.results import published_runs, survival_runs

    runs = full_budget_runs()
    methods = published_runs(runs)
    counted = pd.concat([methods[methods["method"].isin(COMPARISON_METHODS)], survival_runs(runs)])
    assert int(total[2]) == len(counted)
    assert float(total[3]) == pytest.approx(counted["wall_seconds"].astype(float).sum() / 3600,
                                            abs=0.05)


def test_an_undecidable_pair_at_three_seeds_asks_for_more_of_the_bars_the_rule_extends(tmp_path):
    from ifo_kit.results.full_grid import seeds_to_add
    from synthetic_tables import make_table

    hopper = "Hopper-v5"
    close = [0.4, 0.6, 0.5]
    rows = (_seeds(hopper, "proprio", 10, close) + _seeds(hopper, "gaifo", 10, [0.5, 0.4, 0.6])
            + _seeds(hopper, "bco", 10, [0.45, 0.55, 0.5]))
    bars = seeds_to_add(make_table(tmp_path / "open", rows))
    assert [(b["method"], b["n_demos"], b["seeds"], b["planned"]) for b in bars] == [
        ("gaifo", 10, 3, 5), ("proprio", 10, 3, 5)]          # BCO's bar stays at 3
    proprio = next(b for b in bars if b["method"] == "proprio")
    assert {label.rsplit(" - ", 1)[-1] for label in proprio["because"]} == {"gaifo", "bco"}
    # decided pairs, or pairs short of 3 seeds a side, ask for nothing
    won = _seeds(hopper, "proprio", 10, [0.9, 0.91, 0.92]) + _seeds(hopper, "gaifo", 10,
                                                                  [0.1, 0.11, 0.12])
    assert seeds_to_add(make_table(tmp_path / "won", won)) == []
    short = _seeds(hopper, "proprio", 10, close) + _seeds(hopper, "gaifo", 10, [0.5])
    assert seeds_to_add(make_table(tmp_path / "short", short)) == []


def test_the_grids_queue_holds_every_cell_of_figure_3_and_every_seed_asked_for():
    from ifo_kit.research.grid_queue import RUN_ORDER, asked_cells, queue
    from ifo_kit.research.report import _figure3_cells
    from ifo_kit.results.full_grid import cell_key, seeds_to_add

    planned = {cell_key(c) for c in queue(RUN_ORDER)}
    missing = {cell_key(c) for c in _figure3_cells()} - planned
    assert not missing, f"RUN_ORDER should run these cells of Figure 3: {sorted(missing)}"
    asked = {(b["env_id"], b["method"], b["n_demos"], seed, "") for b in seeds_to_add()
             for seed in range(b["seeds"], b["planned"])}
    assert asked == {cell_key(c) for c in asked_cells()}
    assert asked <= {cell_key(c) for c in queue(RUN_ORDER, asked=asked_cells())}


def test_what_is_still_to_run_counts_every_missing_cell_and_adds_up():
    from ifo_kit.research.report import full_grid_remaining_block, full_grid_status_block
    from ifo_kit.results.full_grid import seeds_to_add

    remaining = {r[0]: r for r in _table_rows(full_grid_remaining_block())}
    total = remaining.pop("all domains")
    status = {r[0]: [int(x) for x in r[2].split(" / ")]
              for r in _table_rows(full_grid_status_block())}
    extra = {}
    for bar in seeds_to_add():
        extra[bar["env_id"]] = extra.get(bar["env_id"], 0) + bar["planned"] - bar["seeds"]
    for env_id, (done, of) in status.items():
        expected = of - done + extra.get(env_id, 0)
        got = int(remaining[env_id][1].split()[0]) if env_id in remaining else 0
        assert got == expected, env_id
    assert int(total[1]) == sum(int(r[1].split()[0]) for r in remaining.values())
    for r in list(remaining.values()) + [total]:
        own, guessed = (float(x.split()[0]) for x in r[2:4])
        # each of the three is rounded to 0.1 on its own
        assert float(r[4]) == pytest.approx(own + guessed, abs=0.15)
    # every run to go is costed, at its domain's own rate or extrapolated
    for r in list(remaining.values()) + [total]:
        counted = sum(int(x.split("(")[1].rstrip(")")) for x in r[2:4])
        assert counted == int(r[1].split()[0]), r


def test_a_run_to_go_is_costed_at_its_own_rate_or_by_its_ratio_to_the_method():
    """BCO costs 3 times the method on domain A (the mean of its two runs there), so one
    BCO run on domain B, where only the method landed (2 h), is 3 x 2 = 6 h; a control
    with no run anywhere has no rate."""
    import pandas as pd

    from ifo_kit.research.grid_queue import estimated_hours, run_rates

    def row(env_id, method, hours, control=None):
        return {"env_id": env_id, "method": method, "control": control,
                "wall_seconds": hours * 3600}

    rows = pd.DataFrame([row("A", "proprio", 1.0), row("A", "proprio", 1.0),
                         row("A", "bco", 2.0), row("A", "bco", 4.0),
                         row("B", "proprio", 2.0)])
    mean, ratio = run_rates(rows)
    assert mean[("A", "bco")] == pytest.approx(3.0) and mean[("B", "proprio")] == 2.0
    assert ratio == {"bco": pytest.approx(3.0)}
    assert estimated_hours("A", "bco", mean, ratio) == (pytest.approx(3.0), "own")
    assert estimated_hours("B", "bco", mean, ratio) == (pytest.approx(6.0), "extrapolated")
    assert estimated_hours("B", "constant-reward", mean, ratio) == (None, None)
    assert estimated_hours("C", "bco", mean, ratio) == (None, None)   # no method run on C


def test_the_ratio_to_the_method_pools_hours_over_domains():
    """GAIfO costs 8 times the method on a cheap domain (0.8 h v 0.1 h) and 3 times on an
    expensive one (3 h v 1 h): pooled, (0.8 + 3) / (0.1 + 1) = 3.45, where a mean of the
    two ratios (5.5) would price a third expensive domain's run at almost twice its
    likely cost."""
    import pandas as pd

    from ifo_kit.research.grid_queue import estimated_hours, run_rates

    rows = pd.DataFrame([{"env_id": env, "method": method, "control": None,
                          "wall_seconds": hours * 3600}
                         for env, method, hours in [("cheap", "proprio", 0.1),
                                                    ("cheap", "gaifo", 0.8),
                                                    ("costly", "proprio", 1.0),
                                                    ("costly", "gaifo", 3.0),
                                                    ("other", "proprio", 2.0)]])
    mean, ratio = run_rates(rows)
    assert ratio["gaifo"] == pytest.approx(3.8 / 1.1)
    assert estimated_hours("other", "gaifo", mean, ratio) == (
        pytest.approx(2.0 * 3.8 / 1.1), "extrapolated")


def test_the_seeds_a_pair_may_still_ask_for_are_the_locomotion_bars_not_yet_asked():
    """On Hopper with 10 demos: GAIfO with 1 seed may get 2 more beyond its 0-2, the
    method with 5 none; a bar already asked for is not counted twice; the other bars
    of the method and GAIfO on the three locomotion domains may each get seeds 3-4."""
    import collections

    import pandas as pd

    from ifo_kit.research.report import seeds_that_may_be_asked
    from ifo_kit.results.full_grid import LOCOMOTION

    def rows(method, n_demos, seeds):
        return [{"env_id": "Hopper-v5", "method": method, "n_demos": n_demos, "seed": s,
                 "control": ""} for s in range(seeds)]

    counted = pd.DataFrame(rows("proprio", 10, 5) + rows("gaifo", 10, 1)
                           + rows("proprio", 1, 4)
                           + [dict(r, control="constant-reward") for r in rows("proprio", 10, 3)])
    asked = [{"env_id": "Walker2d-v5", "method": "gaifo", "n_demos": 1}]
    may = collections.Counter(
        (env, m) for env, m in seeds_that_may_be_asked(counted, asked, demos_undecided=(),
                                                       settled=()))
    # Hopper: gaifo 10 demos 2, gaifo 1 demo 2, proprio 1 demo (4 landed) 1, proprio 10: 0
    assert may[("Hopper-v5", "gaifo")] == 4 and may[("Hopper-v5", "proprio")] == 1
    assert may[("Walker2d-v5", "gaifo")] == 2            # its 1-demo bar is asked already
    assert may[("Walker2d-v5", "proprio")] == 4 and may[("HalfCheetah-v5", "gaifo")] == 4
    assert set(env for env, _ in may) == set(LOCOMOTION)


def test_a_baseline_bar_whose_pair_cannot_change_may_ask_for_no_more_seeds(tmp_path):
    """GAIfO's bar on Hopper beside the method's 5 seeds: lost clearly at 3 seeds, it is
    settled (seeds_to_add never asks for it); at 2 seeds, or close to the method, or
    beside a method bar of 3 seeds that may still grow, it is not."""
    import pandas as pd

    from ifo_kit.research.report import seeds_that_may_be_asked
    from ifo_kit.results.full_grid import seeds_to_add, settled_baseline_bars
    from synthetic_tables import make_table

    hopper = "Hopper-v5"
    method = _seeds(hopper, "proprio", 10, [0.7, 0.72, 0.74, 0.71, 0.73])
    lost = _seeds(hopper, "gaifo", 10, [0.03, 0.05, 0.04])
    table = make_table(tmp_path / "settled", method + lost)
    assert settled_baseline_bars(table) == {(hopper, "gaifo", 10)}
    assert seeds_to_add(table) == []
    assert settled_baseline_bars(make_table(tmp_path / "two", method + lost[:2])) == set()
    close = _seeds(hopper, "gaifo", 10, [0.5, 0.9, 0.8])
    assert settled_baseline_bars(make_table(tmp_path / "close", method + close)) == set()
    assert settled_baseline_bars(make_table(tmp_path / "three", method[:3] + lost)) == set()
    # the cost table's "may still ask" leaves the settled bar out, and only it
    counted = pd.DataFrame([{"env_id": hopper, "method": m, "n_demos": 10, "seed": s,
                             "control": ""} for m, n in (("proprio", 5), ("gaifo", 3))
                            for s in range(n)])
    unsettled = seeds_that_may_be_asked(counted, [], demos_undecided=(), settled=())
    settled = seeds_that_may_be_asked(counted, [], demos_undecided=(),
                                      settled={(hopper, "gaifo", 10)})
    assert unsettled.count((hopper, "gaifo")) == 4       # its 10-demo bar and its 1-demo bar
    assert settled.count((hopper, "gaifo")) == 2          # the 1-demo bar only
    assert len(unsettled) - len(settled) == 2
