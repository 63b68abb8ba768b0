"""The lessons execute end to end on the quick profile; their last cells assert what
each lesson claims. Committed notebooks carry no outputs."""

import json

import pytest

from ifo_kit.pipeline import NOTEBOOK_DIR, NOTEBOOKS, execute_notebook


def test_notebooks_committed_without_outputs():
    for path in sorted(NOTEBOOK_DIR.glob("*.ipynb")):
        book = json.loads(path.read_text())
        for cell in book["cells"]:
            if cell["cell_type"] == "code":
                assert not cell["outputs"] and cell["execution_count"] is None, path.name


def test_every_notebook_is_in_the_pipeline():
    assert sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb")) == sorted(NOTEBOOKS)


@pytest.mark.notebook
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_executes_on_quick_profile(name, tmp_path):
    book = execute_notebook(name, output_dir=tmp_path, profile="quick")
    errors = [o for c in book.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    assert (tmp_path / "notebooks" / name).exists()
