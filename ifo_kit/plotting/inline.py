"""Figures shown inline in a notebook as palette PNGs: the same picture in a third of the
bytes.

A line plot uses a few dozen colours (the lines, their anti-aliased edges, the text), yet
matplotlib writes it as 32-bit RGBA: a 1288 x 338 three-panel figure of notebook 04 takes
167 KB that way and 53 KB quantised to a 256-colour palette, with no difference the eye
can find. An executed notebook carries every figure as base64, so this is what keeps a
lesson's executed copy small enough to open, diff and ship. Images with smooth gradients
(``imshow`` of frames, saliency maps) lose more to a palette: pass ``colors`` or skip
the hook where that matters.

Use: ``compact_inline_figures()`` once, in a notebook's import cell. Outside IPython (a
script, the test suite) it does nothing and says so.
"""

from __future__ import annotations

import io

#: colours of the palette: the most a palette PNG holds
PALETTE_COLORS = 256


def palette_png(fig, colors: int = PALETTE_COLORS) -> bytes | None:
    """``fig`` as a PNG whose pixels index a palette of at most ``colors`` colours.

    Args:
        fig: a matplotlib ``Figure``.
        colors: palette size, 2 to 256.

    Returns:
        The PNG's bytes, cropped to the drawn area as the inline backend crops
        (``bbox_inches="tight"``, the figure's dpi); None for a figure with no axes, as
        IPython returns (nothing is shown).
    """
    from IPython.core.pylabtools import print_figure
    from PIL import Image

    if not 2 <= colors <= PALETTE_COLORS:
        raise ValueError(f"colors must be 2 to {PALETTE_COLORS}, got {colors}")
    rgba = print_figure(fig, "png", bbox_inches="tight")
    if rgba is None:
        return None
    image = Image.open(io.BytesIO(rgba)).convert("RGB")   # the figure's background is opaque
    quantised = image.quantize(colors=colors, method=Image.Quantize.MEDIANCUT)
    out = io.BytesIO()
    quantised.save(out, "PNG", optimize=True)
    return out.getvalue()


def compact_inline_figures(colors: int = PALETTE_COLORS) -> bool:
    """Show every matplotlib figure of this IPython session as a :func:`palette_png`.

    Selects the inline backend (``%matplotlib inline``, Jupyter's default) and registers
    the ``image/png`` formatter for ``Figure``, which that backend's ``plt.show()`` and its
    end-of-cell display both go through.

    Returns:
        True where registered (inside IPython or Jupyter), False elsewhere.
    """
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    if shell is None:
        return False
    from matplotlib.figure import Figure

    # the inline backend registers its own formatter when it is first loaded (by the
    # first figure, lazily): load it now, so that it cannot replace this one later
    shell.run_line_magic("matplotlib", "inline")
    shell.display_formatter.formatters["image/png"].for_type(
        Figure, lambda fig: palette_png(fig, colors))
    return True
