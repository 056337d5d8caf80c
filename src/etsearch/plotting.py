"""Figures: the explored path over the node cloud, in the style of the paper's Figure 22."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["plot_search"]


def plot_search(
    result: dict[str, Any],
    positions: ArrayLike,
    true_n: ArrayLike,
    path: str | Path,
    *,
    title: str | None = None,
) -> Path:
    """Draw a run's path over the node cloud, nodes coloured by their true N, and save a PNG.

    Args:
        result: A ``result.json`` object (:meth:`etsearch.search.SearchResult.to_dict`).
        positions: Realistic node positions, shape (n, 3), in [m].
        true_n: True N at every node, shape (n,).
        path: Output file (``.png``).
        title: Figure title; the scenario name and outcome by default.

    Returns:
        The written path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = np.asarray(positions, dtype=float)
    n = np.asarray(true_n, dtype=float)
    visited = np.array([rec["position"] for rec in result["path"]], dtype=float)
    phases = [rec["phase"] for rec in result["path"]]
    fig = plt.figure(figsize=(12, 5.2))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    sc = ax3.scatter(*p.T, c=n, s=3, cmap="viridis", alpha=0.35, linewidths=0)
    ax3.plot(*visited.T, "-", color="tab:red", lw=1.0)
    ax3.scatter(*visited.T, color="tab:red", s=10)
    gmin = p[int(result["global_min_node"])]
    ax3.scatter(*gmin, marker="*", s=180, color="gold", edgecolors="k", label="global minimum")
    ax3.scatter(*visited[0], marker="o", s=60, color="white", edgecolors="k", label="start")
    fin = np.asarray(result["final_position"])
    ax3.scatter(*fin, marker="X", s=90, color="tab:red", edgecolors="k", label="final")
    ax3.set(xlabel="X_V [m]", ylabel="Y_V [m]", zlabel="Z_V [m]")
    ax3.legend(loc="upper left", fontsize=7)
    fig.colorbar(sc, ax=ax3, shrink=0.6, label="true N")

    ax = fig.add_subplot(1, 2, 2)
    ax.scatter(p[:, 1], p[:, 2], c=n, s=4, cmap="viridis", alpha=0.35, linewidths=0)
    ax.plot(visited[:, 1], visited[:, 2], "-", color="tab:red", lw=0.8)
    colors = {"start": "white", "initial": "tab:blue", "search": "tab:red"}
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
    outcome = "reached" if result["reached_global_min"] else "missed"
    fig.suptitle(
        title
        or (
            f"{result['scenario']} (seed {result['seed']}): {result['iterations']} iterations, "
            f"global minimum {outcome}, E used {result['energy_used_J']:.3g} of "
            f"{result['energy_budget_J']:.3g} J, stop: {result['stop_reason']}"
        ),
        fontsize=9,
    )
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
