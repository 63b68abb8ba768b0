"""The report's result tables are what the kit prints from the committed result tables.

A number in the report (``docs/``) that no longer matches ``ifo_kit/results/*.csv`` is a
stale claim; these tests fail on it, so a results row that lands without ``python -m
ifo_kit report`` is caught. The machinery itself (``ifo_kit.research.report``) is tested on
small texts below.
"""

import pytest

from ifo_kit.__main__ import main
from ifo_kit.methods import COMPARISON_METHODS
from ifo_kit.research import report
from ifo_kit.results import SHIPPED_TABLE, aggregate, load_results


def test_every_generated_block_is_on_its_page():
    assert sorted(report.PAGES) == sorted(report.BLOCKS)
    assert report.misplaced_blocks() == []


@pytest.mark.parametrize("name", list(report.BLOCKS))
def test_each_generated_block_matches_the_committed_tables(name):
    text = (report.DOCS / report.PAGES[name]).read_text()
    start, end = report.block_spans(text)[name]
    assert text[start:end].strip("\n") == report.render_block(name), (
        f"block {name!r} of docs/{report.PAGES[name]} is stale: run python -m ifo_kit report")


def test_the_aggregate_prose_still_holds():
    # the comparison page says every method's interval lies below the survival level's
    agg = aggregate(load_results(SHIPPED_TABLE), COMPARISON_METHODS, verbose=False)
    assert all(agg.ci[m][1] < agg.survival[1][0] for m in agg.methods)


# ----------------------------------------------------------------- the machinery

RENDERERS = {"a": lambda: "| x |\n|---|\n| 1 |", "b": lambda: "two"}


def test_render_replaces_only_the_blocks_content():
    text = ("intro\n<!-- begin generated: a -->\nold table\n<!-- end generated: a -->\n"
            "middle\n<!-- begin generated: b -->\n<!-- end generated: b -->\nend\n")
    fresh = report.render(text, RENDERERS)
    assert fresh == ("intro\n<!-- begin generated: a -->\n\n| x |\n|---|\n| 1 |\n\n"
                     "<!-- end generated: a -->\nmiddle\n<!-- begin generated: b -->\n\ntwo\n\n"
                     "<!-- end generated: b -->\nend\n")
    assert report.stale_blocks(text, RENDERERS) == ["a", "b"]
    assert report.stale_blocks(fresh, RENDERERS) == []
    assert report.render(fresh, RENDERERS) == fresh  # idempotent


@pytest.mark.parametrize("text, message", [
    ("<!-- begin generated: a -->\nno end", "no end marker"),
    ("<!-- end generated: a -->", "without its begin"),
    ("<!-- begin generated: a -->\n<!-- begin generated: b -->", "begins inside"),
    ("<!-- begin generated: a --><!-- end generated: a -->"
     "<!-- begin generated: a --><!-- end generated: a -->", "appears twice"),
    ("<!-- begin generated: zz --><!-- end generated: zz -->", "unknown generated block"),
])
def test_malformed_markers_are_refused(text, message):
    with pytest.raises(ValueError, match=message):
        report.render(text, RENDERERS)


def test_a_block_out_of_place_is_named(tmp_path):
    block = "<!-- begin generated: grid-status -->\n<!-- end generated: grid-status -->\n"
    home, other = tmp_path / report.PAGES["grid-status"], tmp_path / "walker2d.md"
    home.write_text(block)
    other.write_text(block)
    problems = report.misplaced_blocks([home, other, tmp_path / "gone.md"])
    assert any("'grid-status'" in p and "walker2d.md" in p for p in problems)
    assert any("'comparison'" in p and "no page" in p for p in problems)
    assert any("gone.md: no such page" in p for p in problems)
    other.write_text("")
    assert not any("'grid-status'" in p for p in report.misplaced_blocks([home, other]))


def test_report_check_fails_on_a_stale_block_and_report_mends_it(tmp_path, capsys):
    page = tmp_path / "page.md"
    page.write_text("# kit\n<!-- begin generated: grid-status -->\n| stale |\n"
                    "<!-- end generated: grid-status -->\n")
    assert main(["report", "--page", str(page), "--check"]) == 1
    assert "stale grid-status" in capsys.readouterr().out
    assert "| stale |" in page.read_text()  # --check changes nothing
    assert main(["report", "--page", str(page)]) == 0
    assert report.render_block("grid-status") in page.read_text()
    assert main(["report", "--readme", str(page), "--check"]) == 0  # the old spelling

