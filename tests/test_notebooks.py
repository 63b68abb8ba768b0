"""The lessons: committed clean, built to one structure (stubbed exercises, a
predict-then-run experiment, recap, references, a link onwards, a final assert), and
executed end to end on the quick profile with the reference solutions in."""

import json
import re

import pytest

from ifo_kit.exercises import EXERCISES
from ifo_kit.pipeline import NOTEBOOK_DIR, NOTEBOOKS, execute_notebook

#: an executed quick-profile notebook, outputs included, stays this small (bytes)
MAX_EXECUTED_BYTES = 2_000_000


def cells(name):
    return json.loads((NOTEBOOK_DIR / name).read_text())["cells"]


def source(cell):
    return "".join(cell["source"])


def test_notebooks_committed_without_outputs():
    for path in sorted(NOTEBOOK_DIR.glob("*.ipynb")):
        for cell in json.loads(path.read_text())["cells"]:
            if cell["cell_type"] == "code":
                assert not cell["outputs"] and cell["execution_count"] is None, path.name


def test_every_cell_has_a_unique_id():
    # nbformat 4.5 requires cell ids; JupyterLab and nbconvert invent missing ones, so a
    # notebook without them changes on every save
    for path in sorted(NOTEBOOK_DIR.glob("*.ipynb")):
        ids = [cell.get("id") for cell in json.loads(path.read_text())["cells"]]
        assert all(ids) and len(set(ids)) == len(ids), path.name


def test_every_notebook_is_in_the_pipeline():
    assert sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb")) == sorted(NOTEBOOKS)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_ends_with_recap_references_and_an_assert_of_its_claim(name):
    book = cells(name)
    text = "\n".join(source(c) for c in book if c["cell_type"] == "markdown")
    assert re.search(r"^#+ Recap", text, re.M), name
    assert re.search(r"^#+ References", text, re.M), name
    index = NOTEBOOKS.index(name)
    if index + 1 < len(NOTEBOOKS):
        assert f"]({NOTEBOOKS[index + 1]})" in text, f"{name} links to the next notebook"
    last = book[-1]
    assert last["cell_type"] == "code" and "assert " in source(last), name


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_exercises_ship_as_stubs_and_a_guess_comes_before_the_experiment(name):
    prefix = name[:2] + "."
    checked = [c for c in cells(name) if "exercises.check(" in source(c)]
    keys = {k for c in checked for k in re.findall(r'exercises\.check\("([^"]+)"', source(c))}
    assert keys == {k for k in EXERCISES if k.startswith(prefix)}, name
    for cell in checked:
        assert "raise NotImplementedError" in source(cell) or "= ..." in source(cell), source(cell)
    sources = [source(c) for c in cells(name)]
    guess = next(i for i, s in enumerate(sources) if re.search(r"^MY_GUESS\w* = None", s, re.M))
    assert any("reveal(" in s for s in sources[guess + 1:]), name


@pytest.mark.notebook
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_executes_on_quick_profile(name, tmp_path):
    # execute_notebook raises CellExecutionError on the first failing cell, the final
    # assert included; what is left to check is that every cell ran and the copy is small.
    book = execute_notebook(name, output_dir=tmp_path, profile="quick")
    code = [c for c in book.cells if c.cell_type == "code"]
    assert all(c.execution_count is not None for c in code), name
    assert "assert " in code[-1].source
    executed = tmp_path / "notebooks" / name
    assert executed.stat().st_size < MAX_EXECUTED_BYTES, executed.stat().st_size
