"""The notebooks: committed clean, built to one structure, and executed end to end on the
quick profile with the reference solutions in.

Lessons (01-06): stubbed exercises, a predict-then-run experiment, a recap, references, a
link to the next lesson, at most three asserts (each one a claim of the lesson), the core
only. Appendices (07 on): question, prediction, figures, readings, recap, references, a
link to the next appendix, a final assert of what they claim."""

import json
import re

import pytest

from ifo_kit.exercises import EXERCISES
from ifo_kit.pipeline import APPENDICES, LESSONS, NOTEBOOK_DIR, NOTEBOOKS, execute_notebook

#: an executed quick-profile notebook, outputs included, stays this small (bytes)
MAX_EXECUTED_BYTES = 2_000_000
#: asserts a lesson may keep (the results' own checks live in tests/test_lesson_claims.py)
MAX_LESSON_ASSERTS = 3


def cells(name):
    return json.loads((NOTEBOOK_DIR / name).read_text())["cells"]


def source(cell):
    return "".join(cell["source"])


def markdown(name):
    return "\n".join(source(c) for c in cells(name) if c["cell_type"] == "markdown")


def code(name):
    return [source(c) for c in cells(name) if c["cell_type"] == "code"]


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


def test_every_notebook_is_in_the_pipeline_lessons_first():
    assert sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb")) == sorted(NOTEBOOKS)
    assert NOTEBOOKS == LESSONS + APPENDICES
    numbers = [int(name[:2]) for name in NOTEBOOKS]
    assert numbers == sorted(numbers) and max(map(int, (n[:2] for n in LESSONS))) < min(
        int(n[:2]) for n in APPENDICES)


def _links_onward(name, sequence):
    index = sequence.index(name)
    if index + 1 < len(sequence):
        assert f"]({sequence[index + 1]})" in markdown(name), f"{name} links to the next one"


def _ends_with_an_assert(name):
    last = cells(name)[-1]
    assert last["cell_type"] == "code" and "assert " in source(last), name


@pytest.mark.parametrize("name", LESSONS)
def test_lesson_ends_with_recap_references_and_an_assert_of_its_claim(name):
    text = markdown(name)
    assert re.search(r"^#+ Recap", text, re.M), name
    assert re.search(r"^#+ References", text, re.M), name
    _links_onward(name, LESSONS)
    _ends_with_an_assert(name)


@pytest.mark.parametrize("name", LESSONS)
def test_lesson_keeps_at_most_three_asserts_and_only_the_core(name):
    asserts = sum(len(re.findall(r"^\s*assert\b", s, re.M)) for s in code(name))
    assert asserts <= MAX_LESSON_ASSERTS, f"{name}: {asserts} asserts"
    research = r"ifo_kit\.research|ifo_kit import research"
    assert not any(re.search(research, s) for s in code(name)), \
        f"{name} imports the research wing"


@pytest.mark.parametrize("name", APPENDICES)
def test_appendix_is_question_prediction_figures_reading_recap(name):
    text = markdown(name)
    headings = [h.strip() for h in re.findall(r"^#+ (.+)$", text, re.M)]
    order = [next((i for i, h in enumerate(headings) if h.startswith(start)), None)
             for start in ("Question", "Prediction", "Figure", "Recap", "References")]
    assert None not in order and order == sorted(order), (name, headings)
    assert "**Reading.**" in text or any(h.startswith("Reading") for h in headings), name
    _links_onward(name, APPENDICES)
    _ends_with_an_assert(name)


@pytest.mark.parametrize("name", APPENDICES)
def test_appendix_trains_nothing(name):
    training = re.compile(r"\b(train_imitator|train_expert|run_grid|record_demos|reevaluate_curve|"
                          r"probe_runs|probe_over_training)\(")
    assert not any(training.search(s) for s in code(name)), name


@pytest.mark.parametrize("name", LESSONS)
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
    code_cells = [c for c in book.cells if c.cell_type == "code"]
    assert all(c.execution_count is not None for c in code_cells), name
    assert "assert " in code_cells[-1].source
    executed = tmp_path / "notebooks" / name
    assert executed.stat().st_size < MAX_EXECUTED_BYTES, executed.stat().st_size
