"""The report's result tables are what the kit prints from the committed result tables, and
the README stays a front door whose links, commands and code work.

A number in the report (``docs/``) that no longer matches ``ifo_kit/results/*.csv`` is a
stale claim; these tests fail on it, so a results row that lands without ``python -m
ifo_kit report`` is caught. The machinery itself (``ifo_kit.research.report``) is tested on
small texts below.
"""

import importlib.util
import re
import shlex

import numpy as np
import pytest

from ifo_kit.cli import build_parser, main
from ifo_kit.methods import COMPARISON_METHODS
from ifo_kit.research import report
from ifo_kit.results import SHIPPED_TABLE, aggregate, load_results

README = report.README.read_text()
DOC_FILES = sorted(report.DOCS.glob("*.md"))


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


# ----------------------------------------------------------------- the front door

def test_the_readme_is_a_front_door():
    assert README.count("\n") <= 350  # what `wc -l README.md` counts


def _prose(text: str) -> str:
    """``text`` without its fenced code blocks (a link there is code, not a link)."""
    return re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)


def _anchors(text: str) -> set[str]:
    """The anchors GitHub gives a Markdown file's headings."""
    anchors = set()
    for heading in re.findall(r"^#{1,6} (.+)$", _prose(text), flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        anchors.add(slug)
    return anchors


@pytest.mark.parametrize("page", [report.README] + DOC_FILES, ids=lambda p: p.name)
def test_every_relative_link_points_to_a_file_that_exists(page):
    targets = re.findall(r"\]\(([^)\s]+)\)", _prose(page.read_text()))
    assert targets or page.name != "index.md"
    for target in targets:
        if re.match(r"[a-z]+:", target):
            continue  # a web address
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path) if path else page
        assert resolved.exists(), f"{page.name} links to {target}, which does not exist"
        if anchor and resolved.suffix == ".md":
            assert anchor in _anchors(resolved.read_text()), (
                f"{page.name} links to {target}: no such heading")


def test_every_command_the_readme_names_is_real():
    commands = set(re.findall(r"python -m ifo_kit ([a-z][\w-]*)", README))
    assert {"pipeline", "report", "sweep", "train"} <= commands
    for command in sorted(commands):
        with pytest.raises(SystemExit) as exit_:
            build_parser().parse_args([command, "--help"])
        assert exit_.value.code == 0, command
    for module in set(re.findall(r"python -m (ifo_kit\.[\w.]+)", README)):
        assert importlib.util.find_spec(module) is not None, module


def test_every_command_line_in_the_readme_parses():
    blocks = re.findall(r"^```bash\n(.*?)^```", README, flags=re.S | re.M)
    lines = "\n".join(blocks).replace("\\\n", " ").splitlines()
    parsed = 0
    for line in lines:
        line = line.split(" #")[0].strip()
        if not line.startswith("python -m ifo_kit "):
            continue
        build_parser().parse_args(shlex.split(line)[3:])  # an unknown option exits
        parsed += 1
    assert parsed >= 10


def _section(text: str, heading: str) -> str:
    start = text.index(f"\n{heading}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end >= 0 else None]


def test_the_readme_results_summary_quotes_the_report():
    # every score in the one-screen summary is a number the report's pages hold
    summary = _section(README, "## Results at a glance")
    report_text = "\n".join(page.read_text() for page in DOC_FILES)
    numbers = set(re.findall(r"(?<![\w.])-?\d+\.\d+", summary))
    assert len(numbers) >= 10
    missing = [n for n in sorted(numbers)
               if not re.search(rf"(?<![\w.]){re.escape(n)}(?!\d)", report_text)]
    assert missing == []


def test_the_readme_loads_a_shipped_policy_with_plain_sb3():
    from ifo_kit.experts import load_expert

    section = _section(README, "### Loading a shipped policy with plain Stable-Baselines3")
    code = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    assert not re.search(r"^\s*(import|from) ifo_kit", code, flags=re.M)  # plain SB3
    names: dict = {}
    exec(compile(code, "README snippet", "exec"), names)
    expected, _ = load_expert(names["folder"]).predict(names["obs"])
    np.testing.assert_allclose(names["action"], expected, rtol=1e-6, atol=1e-6)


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

