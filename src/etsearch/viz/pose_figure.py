"""The figure of ``etsearch compare-orientations --plot``: which way the camera ended up looking.

Three panels, lengths in [m] in the visual-system frame:

* from the side (x, z): every position of the searched grid, light grey where the camera may
  look ``down`` there (the marker images inside the frame with the scenario's margin) and red
  where only a tilted pose keeps the marker in frame; each seed's final pose as an arrow along
  its optical axis, the fixed mode's in grey, the searched mode's coloured by orientation; the
  marker as a star;
* from above (x, y): each column of positions, grey where looking down works at one of its
  heights at least, and the final positions (squares: fixed mode);
* per seed: the final observation's precision in both modes, in [mm] (a missing bar: the
  marker was not observable there, or the world renders nothing).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from etsearch.experiments.orientation_comparison import OrientationComparison
from etsearch.robot.node_grid import NodeGrid
from etsearch.viz.canvas import DEFAULT_DPI, new_figure, save_png

__all__ = ["plot_orientations"]

#: Arrow length along a final pose's optical axis, in [m].
_ARROW_M = 0.25


def plot_orientations(
    comparison: OrientationComparison,
    nodes: NodeGrid,
    marker: np.ndarray,
    out: str | Path,
    *,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Draw the three panels of the module docstring; write a PNG.

    Args:
        comparison: The runs (:mod:`etsearch.experiments.orientation_comparison`).
        nodes: The searched mode's pose grid.
        marker: The marker's position, shape (3,), in [m].
        out: The PNG to write.
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.
    """
    fig = new_figure(15.0, 4.8)
    side, top, bars = (fig.add_subplot(1, 3, k) for k in (1, 2, 3))
    n = nodes.positions_ideal()
    xyz = nodes.positions[:n]
    if "down" in nodes.orientations:
        k = nodes.orientations.index("down")
        ok = nodes.realistic[k * n : (k + 1) * n]
        side.scatter(xyz[ok, 0], xyz[ok, 2], s=4, c="0.75", label="down sees the marker")
        side.scatter(xyz[~ok, 0], xyz[~ok, 2], s=5, c="C3", marker="x", label="only tilts do")
        # from above, a column of positions is grey where down works at any of its heights
        columns, where = np.unique(nodes.lattice[:n, :2], axis=0, return_inverse=True)
        any_ok = np.zeros(columns.shape[0], dtype=bool)
        np.logical_or.at(any_ok, where.ravel(), ok)
        xy = columns * nodes.resolution
        top.scatter(xy[any_ok, 0], xy[any_ok, 1], s=4, c="0.75")
        top.scatter(xy[~any_ok, 0], xy[~any_ok, 1], s=5, c="C3", marker="x")
    colours = {name: f"C{k % 10}" for k, name in enumerate(nodes.orientations) if name != "down"}
    colours["down"] = "k"
    for row in comparison.rows:
        p, arrow = np.asarray(row.final_position), np.asarray(row.final_axis) * _ARROW_M
        colour = "0.45" if row.mode == "fixed" else colours.get(row.final_orientation, "k")
        side.annotate(
            "",
            xy=(p[0] + arrow[0], p[2] + arrow[2]),
            xytext=(p[0], p[2]),
            arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.5},
        )
        marker_style = "s" if row.mode == "fixed" else "o"
        top.plot(p[0], p[1], marker_style, c=colour, ms=6, mec="k", mew=0.4)
    for name, colour in colours.items():
        side.plot([], [], "-", c=colour, label=f"searched: {name}")
    side.plot([], [], "-", c="0.45", label="fixed: down")
    for ax, j in ((side, 2), (top, 1)):
        ax.plot(marker[0], marker[j], "*", c="k", ms=12)
    side.set_title("from the side: final poses' optical axes")
    top.set_title("from above: final positions (square: fixed)")
    for ax, (a, b) in ((side, ("x", "z")), (top, ("x", "y"))):
        ax.set_xlabel(f"{a} [m]")
        ax.set_ylabel(f"{b} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    side.legend(fontsize=7, loc="upper right")
    pairs = comparison.pairs()
    seeds = np.arange(len(pairs))
    for offset, k, label, colour in ((-0.2, 0, "fixed (down)", "0.5"), (0.2, 1, "searched", "C0")):
        values = [pair[k].precision_m for pair in pairs]
        mm = np.array([np.nan if v is None else 1000.0 * v for v in values])
        bars.bar(seeds + offset, mm, width=0.4, color=colour, label=label)
    bars.set_xticks(seeds, [str(pair[0].seed) for pair in pairs])
    bars.set_xlabel("seed")
    bars.set_ylabel("final precision [mm]")
    bars.set_title("final observation's precision")
    if all(r.precision_m is None for r in comparison.rows):
        bars.text(
            0.5,
            0.5,
            "no precision: the world renders nothing",
            ha="center",
            transform=bars.transAxes,
        )
    bars.grid(True, axis="y", alpha=0.3)
    bars.legend(fontsize=8)
    return save_png(fig, out, dpi=dpi)
