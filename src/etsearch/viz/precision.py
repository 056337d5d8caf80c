"""The figure of precision against the number of averaged frames (``etsearch precision --out``).

Log–log axes: the 3D precision (``precision_m``, in [mm]), the depth spread and its first-order
prediction z² / (f · b) · std(disparity), and the left eye's centre spread (in [px], right
axis), against N, with the −1/2 slope drawn through the N = 1 point for reference.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from etsearch.errors import PlotInputError
from etsearch.viz.canvas import DEFAULT_DPI, new_figure, save_png

__all__ = ["plot_precision"]


def plot_precision(result: dict[str, Any], path: str | Path, *, dpi: int = DEFAULT_DPI) -> Path:
    """Draw precision against N from :meth:`PrecisionResult.to_dict` and write a PNG.

    Args:
        result: The result's plain-JSON view (``points`` with ``n``, ``precision_m``,
            ``depth_spread_m``, ``depth_predicted_m``, ``centre_spread_px``).
        path: The PNG to write.
        dpi: Resolution in [dots per inch].

    Raises:
        PlotInputError: Fewer than two measured points (e.g. a node where the marker is not
            observable).
    """
    points = [p for p in result.get("points", []) if p.get("precision_m")]
    if len(points) < 2:
        raise PlotInputError(
            f"node {result.get('node')}: fewer than two N with a measured precision "
            f"({result.get('reason') or 'not enough detections'})"
        )
    ns = [p["n"] for p in points]
    mm = [1e3 * p["precision_m"] for p in points]
    fig = new_figure(6.4, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    ax.loglog(ns, mm, "o-", label="3D precision (√trace cov)")
    ax.loglog(ns, [1e3 * p["depth_spread_m"] for p in points], "s--", label="depth spread")
    ax.loglog(
        ns, [1e3 * p["depth_predicted_m"] for p in points], ":", label="z²/(f·b)·std(disparity)"
    )
    ax.loglog(ns, [mm[0] * (n / ns[0]) ** -0.5 for n in ns], "k-", lw=0.6, label="slope −1/2")
    ax.set_xlabel("frames averaged N")
    ax.set_ylabel("spread [mm]")
    right = ax.twinx()
    right.loglog(ns, [p["centre_spread_px"]["left"] for p in points], "^-", color="tab:red")
    right.set_ylabel("left centre spread [px]", color="tab:red")
    ax.set_title(
        f"node {result['node']}: depth {result['depth_m']:.2f} m, "
        f"slope {result.get('slope_precision') or float('nan'):.3f}"
    )
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return save_png(fig, path, dpi)
