"""Figures shown inline in a notebook as palette PNGs: the same picture in about a third
of the bytes, which keeps an executed lesson (every figure in base64) small enough to
open, diff and ship. Images with smooth gradients (``imshow`` of frames) lose more to a
palette: pass ``colors`` or skip the hook there.

Use: ``compact_inline_figures()`` once, in a notebook's import cell (outside IPython it
does nothing).
"""

from __future__ import annotations

import io

#: colours of the palette: the most a palette PNG holds
PALETTE_COLORS = 256


def palette_png(fig, colors: int = PALETTE_COLORS) -> bytes | None:
    """``fig`` as a PNG of at most ``colors`` (2 to 256) palette colours, cropped as the
    inline backend crops (``bbox_inches="tight"``); None for a figure with no axes."""
    from IPython.core.pylabtools import print_figure
    from PIL import Image

    if not 2 <= colors <= PALETTE_COLORS:
        raise ValueError(f"colors must be 2 to {PALETTE_COLORS}, got {colors}")
    rgba = print_figure(fig, "png", bbox_inches="tight")
    if rgba is None:
        return None
    image = Image.open(io.BytesIO(rgba)).convert("RGB")   # the figure's background is opaque
    out = io.BytesIO()
    image.quantize(colors=colors, method=Image.Quantize.MEDIANCUT).save(out, "PNG",
                                                                          optimize=True)
    return out.getvalue()


def compact_inline_figures(colors: int = PALETTE_COLORS) -> bool:
    """Show every matplotlib figure of this IPython session as a :func:`palette_png`
    (selects the inline backend and registers the ``image/png`` formatter of ``Figure``).
    Returns True where registered, False outside IPython."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    if shell is None:
        return False
    from matplotlib.figure import Figure

    # the inline backend registers its own formatter when first loaded (lazily, by the
    # first figure): load it now, so that it cannot replace this one later
    shell.run_line_magic("matplotlib", "inline")
    shell.display_formatter.formatters["image/png"].for_type(
        Figure, lambda fig: palette_png(fig, colors))
    return True
