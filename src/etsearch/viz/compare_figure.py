"""One figure of several runs (``etsearch compare --plot``): their paths and N against energy.

Three panels: the paths seen from above (x, y) and from the side (x, z), in [m] in the
visual-system frame, each run in its own colour with its start (circle) and final node (star);
and the lowest N measured so far against the energy used, in [J], one step per visit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from etsearch.search.compare import RunComparison
from etsearch.viz.canvas import DEFAULT_DPI, new_figure, save_png

__all__ = ["plot_comparison"]


def plot_comparison(comparison: RunComparison, out: str | Path, *, dpi: int = DEFAULT_DPI) -> Path:
    """Draw the runs' paths and their best N against the energy used; write a PNG.

    Args:
        comparison: The runs (:func:`etsearch.search.compare.compare_runs`).
        out: The PNG to write.
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.
    """
    fig = new_figure(15.0, 4.8)
    top, side, curve = (fig.add_subplot(1, 3, k) for k in (1, 2, 3))
    for k, (figures, report) in enumerate(zip(comparison.runs, comparison.reports, strict=True)):
        colour = f"C{k % 10}"
        result = report.result
        xyz = np.array([rec.position for rec in result.path], dtype=float)  # (visits, 3)
        label = f"{k + 1}: {figures.scenario} s{figures.seed}"
        if figures.policy:
            label += f" ({figures.policy})"
        for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
            ax.plot(xyz[:, i], xyz[:, j], "-", color=colour, lw=1.0, alpha=0.8, label=label)
            ax.plot(xyz[0, i], xyz[0, j], "o", color=colour, ms=6)
            ax.plot(xyz[-1, i], xyz[-1, j], "*", color=colour, ms=12, mec="k", mew=0.5)
        used = np.array([result.energy_budget_J - rec.energy_left_J for rec in result.path])
        best = np.minimum.accumulate(np.array([rec.N for rec in result.path], dtype=float))
        curve.step(used, best, where="post", color=colour, label=label)
        curve.axhline(result.global_min_N, color=colour, ls=":", lw=0.8)
    for ax, (a, b) in ((top, ("x", "y")), (side, ("x", "z"))):
        ax.set_xlabel(f"{a} [m]")
        ax.set_ylabel(f"{b} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    top.set_title("paths from above (o start, * final)")
    side.set_title("paths from the side")
    curve.set_xlabel("energy used [J]")
    curve.set_ylabel("lowest N measured so far")
    curve.set_yscale("log")
    curve.set_title("best N against energy (dotted: global minimum)")
    curve.grid(True, alpha=0.3)
    curve.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return save_png(fig, out, dpi)
