"""The README's result tables are what the kit prints from the committed result tables.

A number in the README that no longer matches ``ifo_kit/results/*.csv`` is a stale claim;
these tests fail on it, so a results row that lands without ``python -m ifo_kit report``
is caught. The machinery itself (``ifo_kit.report``) is tested on small texts below.
"""

import pytest

from ifo_kit import report
from ifo_kit.__main__ import main
from ifo_kit.methods import COMPARISON_METHODS
from ifo_kit.results import SHIPPED_TABLE, aggregate, load_results

README = report.README.read_text()


def test_the_readme_has_every_generated_block():
    assert sorted(report.block_spans(README)) == sorted(report.BLOCKS)


@pytest.mark.parametrize("name", list(report.BLOCKS))
def test_each_generated_block_matches_the_committed_tables(name):
    start, end = report.block_spans(README)[name]
    assert README[start:end].strip("\n") == report.render_block(name), (
        f"README block {name!r} is stale: run python -m ifo_kit report")


def test_the_aggregate_prose_still_holds():
    # the README says every method's interval lies below the survival level's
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


def test_report_check_fails_on_a_stale_block_and_report_mends_it(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text("# kit\n<!-- begin generated: grid-status -->\n| stale |\n"
                      "<!-- end generated: grid-status -->\n")
    assert main(["report", "--readme", str(readme), "--check"]) == 1
    assert "stale grid-status" in capsys.readouterr().out
    assert "| stale |" in readme.read_text()  # --check changes nothing
    assert main(["report", "--readme", str(readme)]) == 0
    assert report.render_block("grid-status") in readme.read_text()
    assert main(["report", "--readme", str(readme), "--check"]) == 0
