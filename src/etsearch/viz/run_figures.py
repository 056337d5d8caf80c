"""Figures of one run, drawn from its :class:`~etsearch.search.report.RunReport` alone.

The explored path (Fig. 22), N and energy over the visits, the planner's energy error on the
simulated moves, and the true N map seen along each axis. The path figure draws the run's path
over a node cloud and a true N map that the caller passes in (they are the scenario's, not the
run's: :func:`etsearch.viz.figures.plot_result` takes them from the scenario the report names).

Positions are in [m] in the visual-system frame, energies in [J].
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from etsearch.errors import PlotInputError
from etsearch.viz.canvas import DEFAULT_DPI, new_figure, save_png

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from etsearch.search.report import RunReport

__all__ = [
    "plot_energy_model_error",
    "plot_history",
    "plot_search",
    "plot_truth_projections",
    "search_figure",
    "truth_projections_figure",
]

#: The colour of each path phase (``PathRecord.phase``).
PHASE_COLORS = {
    "start": "white",
    "initial": "tab:blue",
    "search": "tab:red",
    "remeasure": "tab:orange",
    "return": "tab:green",
}


def _path_arrays(report: RunReport) -> tuple[np.ndarray, list[str]]:
    """The visited positions, shape (k, 3), in [m], and the phase of each visit."""
    path = report.result.path
    visited = np.array([rec.position for rec in path], dtype=float)
    return visited, [rec.phase for rec in path]


def plot_search(
    report: RunReport,
    positions: ArrayLike,
    true_n: ArrayLike | None,
    path: str | Path,
    *,
    title: str | None = None,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Draw a run's path over the node cloud, nodes coloured by their true N (Figure 22).

    Args:
        report: The run's report (``result.json``, :func:`etsearch.search.report.load_run_report`).
        positions: Realistic node positions, shape (n, 3), in [m].
        true_n: True N at every node, shape (n,); ``None`` draws the nodes in grey (a rendered
            truth that is not at hand).
        path: Output file (``.png``).
        title: Figure title; the scenario name and outcome by default.
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.
    """
    return save_png(search_figure(report, positions, true_n, title=title), path, dpi)


def search_figure(
    report: RunReport,
    positions: ArrayLike,
    true_n: ArrayLike | None,
    *,
    title: str | None = None,
) -> Figure:
    """The figure of :func:`plot_search`: a 3-D view and the Y-Z side view with its colour bar.

    Args:
        report: The run's report (``result.json``, :func:`etsearch.search.report.load_run_report`).
        positions: Realistic node positions, shape (n, 3), in [m].
        true_n: True N at every node, shape (n,); ``None`` draws the nodes in grey (a rendered
            truth that is not at hand).
        title: Figure title; the scenario name and outcome by default.

    Returns:
        The figure (12.5 x 5.2 in): the 3-D axes, the side view and, with ``true_n``, the
        colour bar of true N [frames] right of the side view.
    """
    p = np.asarray(positions, dtype=float)
    cloud: dict[str, Any] = {"color": "0.6"}
    if true_n is not None:
        n_map = np.asarray(true_n, dtype=float)
        cloud = {"c": n_map, "cmap": "viridis", "vmin": n_map.min(), "vmax": n_map.max()}
    result = report.result
    visited, phases = _path_arrays(report)
    fig = new_figure(12.5, 5.2)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax3.scatter(*p.T, s=7, alpha=0.75, linewidths=0, depthshade=False, **cloud)
    ax3.plot(*visited.T, "-", color="tab:red", lw=0.9, alpha=0.8)
    ax3.scatter(*visited.T, color="tab:red", s=10, depthshade=False)
    g = result.global_min_node
    if not isinstance(g, int) or isinstance(g, bool) or not 0 <= g < p.shape[0]:
        raise PlotInputError(
            f"global_min_node = {g!r} is not a node of this scenario's {p.shape[0]} nodes "
            "(was the result made with another grid?)"
        )
    gmin = p[g]
    ax3.scatter(*gmin, marker="*", s=180, color="gold", edgecolors="k", label="global minimum")
    ax3.scatter(*visited[0], marker="o", s=60, color="white", edgecolors="k", label="start")
    fin = np.asarray(result.final_position, dtype=float)
    ax3.scatter(*fin, marker="X", s=90, color="tab:red", edgecolors="k", label="final")
    ax3.set(xlabel="X_V [m]", ylabel="Y_V [m]", zlabel="Z_V [m]")
    ax3.zaxis.labelpad = 6
    ax3.legend(loc="upper left", fontsize=7)

    ax = fig.add_subplot(1, 2, 2)
    sc = ax.scatter(p[:, 1], p[:, 2], s=10, alpha=0.85, linewidths=0, **cloud)
    if true_n is not None:  # on the side view's right: it covers none of the 3-D panel's labels
        fig.colorbar(sc, ax=ax, fraction=0.05, pad=0.02, label="true N [frames]")
    ax.plot(visited[:, 1], visited[:, 2], "-", color="tab:red", lw=0.8)
    colors = PHASE_COLORS
    for phase, color in colors.items():
        sel = [i for i, ph in enumerate(phases) if ph == phase]
        if sel:
            ax.scatter(
                visited[sel, 1],
                visited[sel, 2],
                s=14,
                color=color,
                edgecolors="k",
                linewidths=0.4,
                label=phase,
                zorder=3,
            )
    ax.scatter(gmin[1], gmin[2], marker="*", s=180, color="gold", edgecolors="k", zorder=4)
    ax.scatter(fin[1], fin[2], marker="X", s=90, color="tab:red", edgecolors="k", zorder=4)
    ax.set(xlabel="Y_V [m]", ylabel="Z_V [m]", title="side view (Y-Z)")
    ax.legend(fontsize=7)
    outcome = "reached" if result.reached_global_min else "missed"
    fig.suptitle(
        title
        or (
            f"{result.scenario} (seed {result.seed}): {result.iterations} "
            f"iterations, global minimum {outcome}, E used {result.energy_used_J:.3g} of "
            f"{result.energy_budget_J:.3g} J, stop: {result.stop_reason}"
        ),
        fontsize=9,
    )
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.1, top=0.9, wspace=0.12)
    return fig


def plot_history(report: RunReport, path: str | Path, *, dpi: int = DEFAULT_DPI) -> Path:
    """Draw N and the energy left over the visits of one run.

    Top: the N measured at each visit, the best measured so far and the true global minimum.
    Bottom: the energy left after each move against the budget and the threshold E_T.

    Args:
        report: The run's report.
        path: Output file (``.png``).
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.
    """
    result = report.result
    recs = result.path
    visit = np.arange(len(recs))
    n = np.array([r.N for r in recs], dtype=float)
    left = np.array([r.energy_left_J for r in recs], dtype=float)
    phases = [r.phase for r in recs]
    fig = new_figure(8, 6)
    ax_n, ax_e = fig.subplots(2, 1, sharex=True)
    ax_n.plot(visit, n, "-", color="0.6", lw=0.8)
    colors = PHASE_COLORS
    for phase, color in colors.items():
        sel = [i for i, ph in enumerate(phases) if ph == phase]
        if sel:
            ax_n.scatter(visit[sel], n[sel], s=18, color=color, edgecolors="k", lw=0.4, label=phase)
    ax_n.step(visit, np.minimum.accumulate(n), where="post", color="k", lw=1.0, label="best so far")
    ax_n.axhline(float(result.global_min_N), ls="--", color="gold", lw=1.2, label="true global min")
    ax_n.set(ylabel="N measured [frames]", title="N over the visits")
    ax_n.legend(fontsize=7, ncol=3)
    budget = float(result.energy_budget_J)
    ax_e.plot(visit, left, "-o", ms=3, color="tab:green", label="energy left")
    ax_e.axhline(budget, ls=":", color="k", lw=1.0, label="E_bound")
    threshold = result.parameters.get("e_threshold_J")
    if threshold is not None:
        ax_e.axhline(float(threshold), ls="--", color="tab:orange", lw=1.0, label="E_T")
    ax_e.set(
        xlabel="visit (0 = start node)",
        ylabel="energy left [J]",
        title=f"energy: {result.energy_used_J:.3g} of {budget:.3g} J used",
    )
    ax_e.set_ylim(bottom=0.0)
    ax_e.legend(fontsize=7)
    fig.suptitle(f"{result.scenario} (seed {result.seed})", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path, dpi)


def plot_energy_model_error(report: RunReport, path: str | Path, *, dpi: int = DEFAULT_DPI) -> Path:
    """Draw the planner's relative error on each simulated move over the run.

    The error is ``energy_model_error`` of each path entry (price / measured − 1, before the
    move updated the online correction), in [%]; with ``energy.online_correction`` it should
    shrink towards the move-to-move spread as the moves correct the model.

    Args:
        report: The report of a simulated (MuJoCo) run.
        path: Output file (``.png``).
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.

    Raises:
        PlotInputError: No path entry has an ``energy_model_error`` (not a simulated run).
    """
    result = report.result
    errors = [float(r.energy_model_error) for r in result.path if r.energy_model_error is not None]
    if not errors:
        raise PlotInputError("the result has no energy_model_error: it is not a simulated run")
    err = 100.0 * np.asarray(errors)
    move = np.arange(1, err.size + 1)
    params = result.parameters
    corrected = bool(params.get("online_correction"))
    fig = new_figure(8, 4)
    ax = fig.subplots()
    ax.axhline(0.0, color="k", lw=0.8)
    ax.plot(move, err, "-o", ms=3, color="tab:red", lw=0.8, label="price / measured − 1")
    window = 5
    running = [
        float(np.median(np.abs(err[max(0, k - window + 1) : k + 1]))) for k in range(err.size)
    ]
    ax.plot(move, running, "-", color="tab:blue", lw=1.5, label=f"median |error|, last {window}")
    scale = params.get("energy_correction_scale")
    how = f"online correction on (θ = {scale:.3f} at the end)" if corrected else "no correction"
    ax.set(
        xlabel="simulated move",
        ylabel="planner's energy error [%]",
        title=f"{result.scenario} (seed {result.seed}): {how}",
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path, dpi)


def truth_projections_figure(
    positions: ArrayLike, true_n: ArrayLike, minima: Sequence[int] = (), *, title: str = ""
) -> Figure:
    """The true N map seen along each axis: X-Y, X-Z and Y-Z projections of the nodes.

    Nodes with a high N are drawn first, so that the low-N nodes (the ones a search looks
    for) stay on top; the local minima are red stars.

    Args:
        positions: The nodes, shape (n, 3), in [m], visual-system frame.
        true_n: True N at every node, shape (n,), in [frames].
        minima: Indices of the local minima to mark.
        title: Figure title.

    Returns:
        The figure (15 x 4.6 in): three panels and one colour bar of true N [frames], laid out
        so that no label overlaps another (constrained layout).

    Raises:
        PlotInputError: ``true_n`` does not have one value per node.
    """
    from matplotlib.figure import Figure

    p = np.asarray(positions, dtype=float)
    n = np.asarray(true_n, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != (p.shape[0],):
        raise PlotInputError(
            f"true_n has shape {n.shape}; need one value per node, ({p.shape[0]},)"
        )
    fig = Figure(figsize=(15, 4.6), layout="constrained")
    axes = fig.subplots(1, 3)
    order = np.argsort(n)[::-1]
    marked = np.asarray(list(minima), dtype=int)
    views = [
        (0, 1, "X_V [m]", "Y_V [m]"),
        (0, 2, "X_V [m]", "Z_V [m]"),
        (1, 2, "Y_V [m]", "Z_V [m]"),
    ]
    clouds = []
    for ax, (i, j, xlabel, ylabel) in zip(axes, views, strict=True):
        clouds.append(
            ax.scatter(p[order, i], p[order, j], c=n[order], cmap="viridis", s=30, linewidths=0)
        )
        if marked.size:
            ax.scatter(p[marked, i], p[marked, j], marker="*", s=160, c="red", label="local minima")
        ax.set(xlabel=xlabel, ylabel=ylabel)
        ax.set_aspect("equal", adjustable="datalim")
    if marked.size:
        axes[0].legend(loc="upper right", fontsize=8)
    fig.colorbar(clouds[0], ax=axes, label="true N [frames]", shrink=0.9)
    if title:
        fig.suptitle(title)
    return fig


def plot_truth_projections(
    positions: ArrayLike,
    true_n: ArrayLike,
    path: str | Path,
    minima: Sequence[int] = (),
    *,
    title: str = "",
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Write :func:`truth_projections_figure` as a PNG; returns the written path.

    Args:
        positions: The nodes, shape (n, 3), in [m].
        true_n: True N at every node, shape (n,), in [frames].
        path: Output file (``.png``).
        minima: Indices of the local minima to mark.
        title: Figure title.
        dpi: Resolution, in [dots per inch].
    """
    return save_png(truth_projections_figure(positions, true_n, minima, title=title), path, dpi)
