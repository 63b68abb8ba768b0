"""Execute the notebooks headlessly, in order (the lessons, then the appendices).

Each runs in a fresh kernel with ``IFO_PROFILE`` (budgets), ``IFO_OUTPUT_DIR`` (where it
writes artifacts) and ``IFO_SOLUTIONS=1`` (the exercise checks test the reference
solutions) set; the executed copy is written to ``<output>/notebooks/``, the committed
notebooks are never modified.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"

#: The lessons, in the order they build on each other.
LESSONS = ("01_expert_training.ipynb", "02_video_capture.ipynb", "03_discriminator.ipynb",
           "04_proprioceptive_ppo.ipynb", "05_baseline_comparison.ipynb",
           "06_viewpoint_mismatch.ipynb")
#: The appendices: the studies behind the lessons, read from the shipped tables (no
#: training); they may import ``ifo_kit.research``.
APPENDICES = ("07_discriminator_study.ipynb", "08_off_policy.ipynb", "09_walker2d.ipynb",
              "10_reevaluated_peaks.ipynb")
NOTEBOOKS = LESSONS + APPENDICES

#: A notebook's size in minutes: its markdown words at WORDS_PER_MINUTE plus its
#: quick-profile run time; no notebook may exceed MAX_MARKDOWN_WORDS or MAX_MINUTES.
WORDS_PER_MINUTE = 200
MAX_MARKDOWN_WORDS = 2500
MAX_MINUTES = 15.0

#: Seconds each notebook took on the quick profile on a 2-core CPU machine, as printed
#: ("done in N s") by ``OMP_NUM_THREADS=1 python -m ifo_kit pipeline --profile quick --out
#: <a fresh folder>`` with one other single-threaded job beside it (times vary with load).
QUICK_PROFILE_SECONDS = {
    "01_expert_training.ipynb": 57,
    "02_video_capture.ipynb": 23,
    "03_discriminator.ipynb": 36,
    "04_proprioceptive_ppo.ipynb": 152,
    "05_baseline_comparison.ipynb": 84,
    "06_viewpoint_mismatch.ipynb": 44,
    "07_discriminator_study.ipynb": 11,
    "08_off_policy.ipynb": 11,
    "09_walker2d.ipynb": 16,
    "10_reevaluated_peaks.ipynb": 9,
}


def markdown_words(name: str, notebook_dir: Path = NOTEBOOK_DIR) -> int:
    """Whitespace-separated words in a notebook's markdown cells."""
    import json

    cells = json.loads((Path(notebook_dir) / name).read_text())["cells"]
    return sum(len("".join(c["source"]).split()) for c in cells if c["cell_type"] == "markdown")


def notebook_minutes(name: str, notebook_dir: Path = NOTEBOOK_DIR) -> float | None:
    """A notebook's size in minutes (``None`` where its run time is not measured)."""
    seconds = QUICK_PROFILE_SECONDS.get(name)
    if seconds is None:
        return None
    return markdown_words(name, notebook_dir) / WORDS_PER_MINUTE + seconds / 60


#: Wall-clock limit (s) for any one notebook cell, per profile.
CELL_TIMEOUT_S = {"quick": 1800, "full": 24 * 3600, "paper": 72 * 3600}


def write_site(output_dir) -> Path:
    """The site (:func:`ifo_kit.site.build_site`) of a pipeline's output folder, from
    ``OUT/notebooks`` and the report, into ``OUT/site``; returns its index."""
    from ifo_kit.site import build_site

    out = Path(output_dir)
    return build_site(out / "notebooks", NOTEBOOK_DIR.parent / "docs", out / "site", LESSONS,
                      APPENDICES)


def execute_notebook(name: str, output_dir: str | os.PathLike = "output",
                     profile: str = "quick", notebook_dir: Path = NOTEBOOK_DIR,
                     solutions: bool = True):
    """Run one notebook top to bottom; returns the executed ``nbformat`` node. With
    ``solutions`` the exercise checks test the reference solutions, so it runs to the end
    though its exercise cells hold the stubs.

    Raises ``nbclient.exceptions.CellExecutionError`` (the failing cell's traceback) if a
    cell fails, after writing the partial executed copy.
    """
    import nbformat
    from nbclient import NotebookClient

    from ifo_kit.domains import check_profile
    from ifo_kit.exercises import SOLUTIONS_ENV

    check_profile(profile)
    output_dir = Path(output_dir).resolve()
    (output_dir / "notebooks").mkdir(parents=True, exist_ok=True)
    source = Path(notebook_dir) / name
    notebook = nbformat.read(source, as_version=4)
    settings = {"IFO_PROFILE": profile, "IFO_OUTPUT_DIR": str(output_dir),
                SOLUTIONS_ENV: "1" if solutions else "0"}
    previous = {k: os.environ.get(k) for k in settings}
    os.environ.update(settings)   # the kernel inherits the environment
    try:
        NotebookClient(notebook, timeout=CELL_TIMEOUT_S[profile], kernel_name="python3",
                       resources={"metadata": {"path": str(source.parent)}}).execute()
    finally:
        nbformat.write(notebook, output_dir / "notebooks" / name)
        for key, value in previous.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    return notebook


def run_pipeline(output_dir: str | os.PathLike = "output", profile: str = "quick",
                 notebooks=NOTEBOOKS) -> list[tuple[str, float]]:
    """Execute ``notebooks`` in order, stopping at the first failure; returns (name,
    seconds) each. Then, a failure included, writes the site to ``<output>/site/``."""
    timings = []
    try:
        for index, name in enumerate(notebooks, 1):
            print(f"[{index}/{len(notebooks)}] {name} ({profile} profile) ...", flush=True)
            start = time.time()
            execute_notebook(name, output_dir, profile)
            timings.append((name, time.time() - start))
            print(f"[{index}/{len(notebooks)}] {name} done in {timings[-1][1]:.0f} s",
                  flush=True)
    finally:   # the pages, a failed notebook's too (marked on the index)
        if (Path(output_dir) / "notebooks").is_dir():
            print("site written to", write_site(output_dir))
    print(f"executed notebooks written to {Path(output_dir).resolve() / 'notebooks'}")
    return timings
