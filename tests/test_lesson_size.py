"""Every lesson and appendix fits its size: at most 2,500 markdown words and at most 15
minutes, a minute being 200 markdown words or a minute of the notebook's quick-profile run
time (measured, stored with its command in ``pipeline.QUICK_PROFILE_SECONDS``)."""

import json

import pytest

from ifo_kit.pipeline import (MAX_MARKDOWN_WORDS, MAX_MINUTES, NOTEBOOK_DIR, NOTEBOOKS,
                              QUICK_PROFILE_SECONDS, WORDS_PER_MINUTE, markdown_words,
                              notebook_minutes)


def test_words_are_counted_from_the_markdown_cells_only(tmp_path):
    book = {"cells": [{"cell_type": "markdown", "source": ["# Title\n", "two words"]},
                      {"cell_type": "code", "source": ["x = 1  # not counted"]}]}
    (tmp_path / "nb.ipynb").write_text(json.dumps(book))
    assert markdown_words("nb.ipynb", tmp_path) == 4


def test_every_notebook_has_an_entry_in_the_timing_table():
    assert set(QUICK_PROFILE_SECONDS) == set(NOTEBOOKS)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_markdown_words(name):
    words = markdown_words(name)
    assert words <= MAX_MARKDOWN_WORDS, f"{name}: {words} markdown words"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_minutes(name):
    if QUICK_PROFILE_SECONDS[name] is None:
        pytest.skip(f"{name}: quick-profile run time not measured yet "
                    "(pipeline.QUICK_PROFILE_SECONDS)")
    minutes = notebook_minutes(name)
    assert minutes == pytest.approx(markdown_words(name) / WORDS_PER_MINUTE
                                    + QUICK_PROFILE_SECONDS[name] / 60)
    assert minutes <= MAX_MINUTES, (f"{name}: {markdown_words(name)} words / {WORDS_PER_MINUTE} "
                                    f"+ {QUICK_PROFILE_SECONDS[name]:.0f} s = {minutes:.1f} min")


def test_the_notebook_folder_is_where_the_sizes_are_read():
    assert all((NOTEBOOK_DIR / name).exists() for name in NOTEBOOKS)
