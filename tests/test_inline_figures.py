"""Inline figures as palette PNGs: the same picture as matplotlib's, in fewer bytes, and
the formatter a notebook's figures go through once the hook is on."""

import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from IPython.core.pylabtools import print_figure  # noqa: E402
from PIL import Image  # noqa: E402

from ifo_kit.plotting.inline import compact_inline_figures, palette_png  # noqa: E402


@pytest.fixture
def line_figure():
    """Three panels of noisy curves, like a lesson's per-seed figures."""
    rng = np.random.default_rng(0)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4))
    for ax in axes:
        for seed in range(3):
            ax.plot(np.cumsum(rng.normal(size=300)), lw=1, label=f"seed {seed}")
        ax.axhline(0.0, ls=":", color="k")
        ax.legend(fontsize=7)
    yield fig
    plt.close("all")


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def test_a_palette_png_shows_the_same_picture_in_far_fewer_bytes(line_figure):
    original = print_figure(line_figure, "png", bbox_inches="tight")
    compact = palette_png(line_figure)
    assert Image.open(io.BytesIO(compact)).mode == "P"
    assert Image.open(io.BytesIO(compact)).size == Image.open(io.BytesIO(original)).size
    assert len(compact) < len(original) / 2, (len(compact), len(original))
    difference = np.abs(pixels(compact) - pixels(original))
    # per channel, out of 255: colours move by a few levels at most on average
    assert difference.mean() < 2.0 and np.percentile(difference, 99) < 40, difference.mean()


def test_fewer_colours_fewer_bytes_and_bad_sizes_are_refused(line_figure):
    small = palette_png(line_figure, colors=16)
    assert len(small) < len(palette_png(line_figure))
    assert len(Image.open(io.BytesIO(small)).getcolors()) <= 16
    for colors in (1, 257):
        with pytest.raises(ValueError, match="colors must be 2 to 256"):
            palette_png(line_figure, colors=colors)


def test_a_figure_without_axes_shows_nothing():
    assert palette_png(plt.figure()) is None


def test_outside_ipython_the_hook_does_nothing():
    assert compact_inline_figures() is False


@pytest.mark.slow
def test_in_a_notebook_every_figure_is_shown_as_a_palette_png():
    import base64

    import nbformat
    from nbclient import NotebookClient

    book = nbformat.v4.new_notebook()
    book.cells = [nbformat.v4.new_code_cell(source) for source in (
        "import matplotlib.pyplot as plt\n"
        "from ifo_kit.plotting import compact_inline_figures\n"
        "print(compact_inline_figures())",
        "fig, ax = plt.subplots(); ax.plot([1, 3, 2]); plt.show()",   # shown by plt.show()
        "fig, ax = plt.subplots(); ax.plot([1, 3, 2])")]              # ... and at the cell's end
    NotebookClient(book, kernel_name="python3", timeout=120).execute()
    assert book.cells[0].outputs[0]["text"].strip() == "True"
    for cell in book.cells[1:]:
        shown = [out["data"]["image/png"] for out in cell.outputs if "image/png" in
                 out.get("data", {})]
        assert len(shown) == 1, cell.outputs
        assert Image.open(io.BytesIO(base64.b64decode(shown[0]))).mode == "P"
