"""The canvas every figure of :mod:`etsearch.viz` is drawn on and the PNG it is written as.

A figure is a :class:`matplotlib.figure.Figure` of its own (the Agg canvas, no pyplot state, so
it works headless and in threads); :func:`save_png` writes it as an 8-bit palette PNG.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

from etsearch.files import atomic_write_bytes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["DEFAULT_DPI", "new_figure", "save_png"]

#: Resolution of every written PNG, in [dots per inch]; 100 keeps each file below 200 kB.
DEFAULT_DPI = 100


def new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` [in] on its own canvas."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height))


def save_png(fig: Figure, path: str | Path, dpi: int) -> Path:
    """Write the figure as an 8-bit palette PNG (a third of the RGBA size, same look).

    Encoded in memory and written atomically (:func:`etsearch.files.atomic_write_bytes`): a
    symlink at ``path`` is replaced, not followed, and a failed write leaves the previous file.
    """
    from PIL import Image

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    buffer.seek(0)
    with Image.open(buffer) as image:
        palette = image.convert("RGB").quantize(colors=256, dither=Image.Dither.NONE)
    encoded = io.BytesIO()
    palette.save(encoded, format="PNG", optimize=True)
    return atomic_write_bytes(path, encoded.getvalue())
