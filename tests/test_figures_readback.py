"""Figures read back: PNG size, the axes that must be there, what must be visible, no overlap."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from PIL import Image

from etsearch.choices import StopReason
from etsearch.experiments.intervals import mean_interval, wilson_interval
from etsearch.search.report import RunReport
from etsearch.search.result import PathRecord, SearchResult
from etsearch.viz import figures


def _cloud() -> tuple[np.ndarray, np.ndarray]:
    """A 12 x 12 x 6 block of nodes, in [m], and an N map falling towards one corner."""
    axes = (np.linspace(1.1, 1.7, 12), np.linspace(-0.2, 0.2, 12), np.linspace(1.3, 1.9, 6))
    p = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    n = 4.0 + 60.0 * np.linalg.norm(p - p[-1], axis=1) / np.ptp(p, axis=0).max()
    return p, n


def _result(p: np.ndarray, n: np.ndarray) -> RunReport:
    order = [0, 40, 300, 500, int(np.argmin(n))]
    phases = ["start", "initial", "initial", "search", "search"]
    path = tuple(
        PathRecord(i, tuple(p[i].tolist()), float(n[i]), 1.0e4 - 2.0e3 * k, 2.0e3 * (k > 0), ph)
        for k, (i, ph) in enumerate(zip(order, phases, strict=True))
    )
    g = int(np.argmin(n))
    result = SearchResult(
        scenario="synthetic",
        seed=0,
        iterations=2,
        initial_moves=2,
        path=path,
        final_node=g,
        final_position=tuple(p[g].tolist()),
        final_N=float(n[g]),
        final_true_N=float(n[g]),
        global_min_node=g,
        global_min_N=float(n[g]),
        reached_global_min=True,
        regret_N=0.0,
        energy_budget_J=1.0e4,
        energy_used_J=9.0e3,
        avg_dis_new_m=0.1,
        stop_reason=StopReason.CONVERGED,
        best_explored_node=g,
        best_explored_N=float(n[g]),
        ended_at_best_explored=True,
        explored_nodes=5,
        nodes=int(p.shape[0]),
    )
    return RunReport(result)


def _coloured_share(image: Image.Image, box: tuple[int, int, int, int]) -> float:
    """Share of the pixels in ``box`` that are coloured like the viridis cloud.

    Coloured: channels at least 40 levels apart (not white, grey or black); the red path, the
    gold star and the red cross (red well above both green and blue) do not count.
    """
    rgb = np.asarray(image.convert("RGB").crop(box), dtype=int).reshape(-1, 3)
    chroma = rgb.max(axis=1) - rgb.min(axis=1)
    reddish = (rgb[:, 0] > rgb[:, 1] + 40) & (rgb[:, 0] > rgb[:, 2] + 40)
    return float(((chroma > 40) & ~reddish).mean())


def test_path_png_has_its_size_and_a_visible_n_coloured_cloud(tmp_path: Path) -> None:
    p, n = _cloud()
    path = figures.plot_search(_result(p, n), p, n, tmp_path / "path.png", dpi=100)
    with Image.open(path) as image:
        assert image.size == (1250, 520)
        # The 3-D panel (left) and the side view (right) both show the cloud in viridis.
        in_3d = _coloured_share(image, (60, 60, 500, 480))
        in_side = _coloured_share(image, (680, 60, 1150, 480))
    grey = figures.plot_search(_result(p, n), p, None, tmp_path / "grey.png", dpi=100)
    with Image.open(grey) as image:
        grey_3d = _coloured_share(image, (60, 60, 500, 480))
        grey_side = _coloured_share(image, (680, 60, 1150, 480))
    # Measured: 4.6 % and 0.7 % coloured with the N map, under 0.1 % with grey nodes.
    assert in_3d > 0.03 > 0.002 > grey_3d
    assert in_side > 0.003 > 0.001 > grey_side


def test_path_colour_bar_covers_no_label_of_the_3d_panel() -> None:
    p, n = _cloud()
    fig = figures.search_figure(_result(p, n), p, n)
    ax3, side, bar = fig.axes
    assert ax3.name == "3d" and side.get_xlabel() == "Y_V [m]"
    assert bar.get_ylabel() == "true N [frames]"
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    panel = ax3.get_tightbbox(renderer)  # the axes with its tick and axis labels (Z_V [m])
    assert not panel.overlaps(bar.get_tightbbox(renderer))
    assert not panel.overlaps(side.get_tightbbox(renderer))
    assert ax3.get_zlabel() == "Z_V [m]"


def _sweep(seeds: int = 20) -> dict[str, Any]:
    """A one-field sweep whose energy differs by 0.4 % between rows, with its runs."""
    rng = np.random.default_rng(3)
    values = [1.0, 5.0, 10.0]
    runs, rows = [], []
    for k, value in enumerate(values):
        reached = [bool(i < 5 + 7 * k) for i in range(seeds)]
        energy = 1.0e4 * (1 + 0.002 * k) + rng.normal(0, 5.0, seeds)
        row_runs = [
            {"policy.k_est": value, "reached_global_min": r, "iterations": 20 + k,
             "avg_dis_new_m": 0.1, "energy_used_J": float(e)}
            for r, e in zip(reached, energy, strict=True)
        ]  # fmt: skip
        runs += row_runs
        rows.append(
            {"policy.k_est": value, "runs": seeds, "reached_fraction": sum(reached) / seeds,
             "iterations": 20.0 + k, "avg_dis_new_m": 0.1, "energy_used_J": float(energy.mean())}
        )  # fmt: skip
    return {"name": "synthetic", "vary": {"policy.k_est": values}, "rows": rows, "runs": runs}


def test_sweep_lines_carry_wilson_and_t_intervals_on_zero_based_axes(tmp_path: Path) -> None:
    sweep = _sweep()
    fig = figures.sweep_figure(sweep)
    reached, iterations, distance, energy = fig.axes
    assert energy.get_ylabel() == "energy used [J, mean]"
    for ax in (reached, iterations, distance, energy):
        (band,) = [c for c in ax.collections if isinstance(c, PolyCollection)]
        assert band.get_label() == "95 % interval"
    # The band of the fraction panel is Wilson's interval of each row (5, 12, 19 of 20).
    vertices = reached.collections[0].get_paths()[0].vertices
    for k, successes in enumerate((5, 12, 19)):
        ci = wilson_interval(successes, 20)
        at_x = vertices[np.isclose(vertices[:, 0], [1.0, 5.0, 10.0][k])][:, 1]
        assert min(at_x) == pytest.approx(ci.low) and max(at_x) == pytest.approx(ci.high)
    first = [r["energy_used_J"] for r in sweep["runs"] if r["policy.k_est"] == 1.0]
    energy_band = energy.collections[0].get_paths()[0].vertices
    assert energy_band[:, 1].max() >= mean_interval(first).high - 1e-6
    # A 0.4 % difference in energy stays small: the axis starts at zero.
    assert energy.get_ylim()[0] == 0.0 and iterations.get_ylim()[0] == 0.0
    assert reached.get_ylim() == pytest.approx((-0.05, 1.05))
    (path,) = figures.plot_sweep(sweep, tmp_path, dpi=100)
    with Image.open(path) as image:
        assert image.size == (1000, 700)


def test_a_sweep_without_runs_draws_lines_without_bands() -> None:
    sweep = {k: v for k, v in _sweep(seeds=4).items() if k != "runs"}
    fig = figures.sweep_figure(sweep)
    assert all(not ax.collections for ax in fig.axes)
    assert all(len(ax.lines) == 1 for ax in fig.axes)


def test_true_n_projections_have_units_and_no_overlapping_labels(tmp_path: Path) -> None:
    p, n = _cloud()
    minima = [int(np.argmin(n))]
    fig = figures.truth_projections_figure(p, n, minima, title="projections")
    *panels, bar = fig.axes
    assert [(a.get_xlabel(), a.get_ylabel()) for a in panels] == [
        ("X_V [m]", "Y_V [m]"),
        ("X_V [m]", "Z_V [m]"),
        ("Y_V [m]", "Z_V [m]"),
    ]
    assert bar.get_ylabel() == "true N [frames]"
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw_without_rendering()
    boxes = [a.get_tightbbox(renderer) for a in fig.axes]
    for k, box in enumerate(boxes):
        for other in boxes[k + 1 :]:
            assert not box.overlaps(other)
    path = figures.plot_truth_projections(p, n, tmp_path / "truth.png", minima, dpi=100)
    with Image.open(path) as image:
        # 15 × 4.6 in at 100 dpi; matplotlib 3.9 (the floor) rounds the height down a pixel
        assert image.size[0] == 1500 and abs(image.size[1] - 460) <= 1
    with pytest.raises(figures.PlotInputError, match=r"true_n has shape \(3,\)"):
        figures.truth_projections_figure(p, n[:3])
