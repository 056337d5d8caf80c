"""Figures in the spirit of the paper's, written as PNG files.

The explored path (Fig. 22), N and energy over a run, the operational space (Figs. 19–21), the
joint responses q¹(t) (Fig. 10) and sweep tables.

Every function draws one figure on a :class:`matplotlib.figure.Figure` of its own (the Agg
canvas, no pyplot state, so it works headless and in threads), writes a PNG and returns its
path. :func:`plot_result` draws every figure of one ``result.json``; :func:`plot_sweep` those of
one sweep; :func:`plot_file` reads either kind of file and dispatches (``etsearch plot``).

Positions are in [m] in the visual-system frame, energies in [J], times in [s], angles in [rad].
"""

from __future__ import annotations

import io
import json
import math
import statistics
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from etsearch.errors import PlotInputError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from etsearch.config.scenario import Scenario
    from etsearch.experiments.intervals import Interval

__all__ = [
    "DEFAULT_DPI",
    "ENERGY_ERROR_FIGURE",
    "FIG10_TAU_DELAYS",
    "RESULT_FIGURES",
    "PlotInputError",
    "load_result",
    "load_sweep_result",
    "plot_file",
    "plot_history",
    "plot_joint_responses",
    "plot_result",
    "plot_search",
    "plot_space",
    "plot_sweep",
    "plot_truth_projections",
    "scenario_from_result",
    "search_figure",
    "sweep_figure",
    "truth_projections_figure",
]

#: Resolution of every written PNG, in [dots per inch]; 100 keeps each file below 200 kB.
DEFAULT_DPI = 100

#: The τ_delay values of Figure 10 and Table 1, in [s].
FIG10_TAU_DELAYS: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)

#: File names that :func:`plot_result` writes, in order.
RESULT_FIGURES: tuple[str, ...] = ("path.png", "history.png", "space.png", "joint_responses.png")

#: The extra figure of a simulated run: the planner's energy error per move.
ENERGY_ERROR_FIGURE = "energy_model_error.png"

#: Keys a ``result.json`` must hold for :func:`load_result` to accept it.
_RESULT_KEYS = (
    "scenario",
    "seed",
    "path",
    "final_position",
    "global_min_node",
    "global_min_N",
    "energy_budget_J",
    "energy_used_J",
    "nodes",
)

#: Sweep metrics drawn by :func:`plot_sweep`: row key -> axis label.
_SWEEP_METRICS: dict[str, str] = {
    "reached_fraction": "reached global min [fraction of seeds]",
    "iterations": "iterations [mean]",
    "avg_dis_new_m": "Avg_Dis_new, eq. (87) [m]",
    "energy_used_J": "energy used [J, mean]",
}


# --- reading -----------------------------------------------------------------------------------


def _read_json(path: Path) -> Any:
    if not path.is_file():
        raise PlotInputError(f"{path}: file not found")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlotInputError(f"{path}: not a JSON file ({exc})") from exc


def _check_result(data: Any, source: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise PlotInputError(f"{source}: not a result.json (expected a JSON object)")
    missing = [key for key in _RESULT_KEYS if key not in data]
    if missing:
        raise PlotInputError(
            f"{source}: not a result.json of etsearch run (missing {', '.join(missing)})"
        )
    if not isinstance(data["path"], list) or not data["path"]:
        raise PlotInputError(f"{source}: result.json has an empty or invalid 'path'")
    for i, rec in enumerate(data["path"]):
        problem = _path_entry_problem(rec)
        if problem:
            raise PlotInputError(f"{source}: path[{i}] {problem}")
    for key in ("global_min_N", "final_position"):
        if not _is_number(data[key]) and not _is_point(data[key]):
            raise PlotInputError(f"{source}: {key} = {data[key]!r} is not a number or a point")
    return data


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _is_point(x: Any) -> bool:
    return isinstance(x, list) and len(x) == 3 and all(_is_number(v) for v in x)


def _path_entry_problem(rec: Any) -> str:
    """What is wrong with one entry of a result's ``path`` ("" when nothing is)."""
    if not isinstance(rec, dict):
        return f"is {rec!r}, not an object with index, position, N and energy_left_J"
    idx = rec.get("index")
    if not isinstance(idx, int) or isinstance(idx, bool) or idx < 0:
        return f"has index {idx!r}; need a node index >= 0"
    if not _is_point(rec.get("position")):
        return f"has position {rec.get('position')!r}; need [x, y, z] in m"
    for key in ("N", "energy_left_J"):
        if not _is_number(rec.get(key)):
            return f"has {key} = {rec.get(key)!r}; need a finite number"
    if not isinstance(rec.get("phase", "search"), str):
        return f"has phase {rec.get('phase')!r}; need start, initial or search"
    return ""


def load_result(path: str | Path) -> dict[str, Any]:
    """Read a ``result.json`` written by ``etsearch run``.

    Args:
        path: The file, or a run's output folder holding ``result.json``.

    Returns:
        The result object (:meth:`etsearch.search.loop.SearchResult.to_dict` plus the CLI's keys).

    Raises:
        PlotInputError: The file is missing, not JSON, or lacks the keys of a result.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "result.json"
    return _check_result(_read_json(path), str(path))


def _rows_from_runs(
    entries: Sequence[dict[str, Any]],
) -> tuple[dict[str, list[Any]], list[Any], list[dict[str, Any]]]:
    """Group ``runs.jsonl`` lines by their overrides: (vary, rows, runs) as :func:`run_sweep`."""
    groups: dict[str, list[dict[str, Any]]] = {}
    overrides: dict[str, dict[str, Any]] = {}
    for entry in entries:
        key = json.dumps(entry.get("overrides", {}), sort_keys=True, default=str)
        groups.setdefault(key, []).append(entry["run"])
        overrides[key] = dict(entry.get("overrides", {}))
    names = sorted({name for o in overrides.values() for name in o})
    vary = {
        name: sorted({json.dumps(o.get(name)) for o in overrides.values()})
        for name in names
        if len({json.dumps(o.get(name)) for o in overrides.values()}) > 1
    }
    rows = []
    per_run = [
        {**{name: overrides[key].get(name) for name in vary}, **run}
        for key, runs in groups.items()
        for run in runs
    ]
    for key, runs in groups.items():
        rows.append(
            {
                **{name: overrides[key].get(name) for name in vary},
                "runs": len(runs),
                "iterations": statistics.fmean(r["iterations"] for r in runs),
                "avg_dis_new_m": statistics.fmean(r["avg_dis_new_m"] for r in runs),
                "reached_fraction": sum(bool(r["reached_global_min"]) for r in runs) / len(runs),
                "energy_used_J": statistics.fmean(r["energy_used_J"] for r in runs),
                "stop_reasons": dict(Counter(r["stop_reason"] for r in runs)),
            }
        )
    return (
        {name: _axis_values(json.loads(v) for v in values) for name, values in vary.items()},
        rows,
        per_run,
    )


def load_sweep_result(path: str | Path) -> dict[str, Any]:
    """Read a sweep's output: ``sweep.json``, or the folder of ``etsearch sweep``.

    A folder with ``sweep.json`` is read from it; a folder with only ``runs.jsonl`` (a sweep
    that was stopped) is summarised from its finished runs, one row per set of overrides.

    Args:
        path: ``sweep.json``, ``runs.jsonl`` or the sweep's output folder.

    Returns:
        ``{"name", "vary", "rows", ...}`` as :func:`etsearch.experiments.sweep.run_sweep`
        returns it.

    Raises:
        PlotInputError: Nothing readable there, or the JSON is not a sweep summary.
    """
    from etsearch.experiments.sweep import RUNS_FILE, read_runs

    path = Path(path)
    folder = path if path.is_dir() else path.parent
    if path.is_dir() and (path / "sweep.json").is_file():
        path = path / "sweep.json"
    elif path.is_dir() or path.name == RUNS_FILE:
        runs = folder / RUNS_FILE
        entries = list(read_runs(runs).values())
        if not entries:
            raise PlotInputError(
                f"{folder}: no sweep.json and no finished runs in {RUNS_FILE} "
                "(give the output folder of etsearch sweep, or its sweep.json)"
            )
        vary, rows, per_run = _rows_from_runs(entries)
        return {
            "name": folder.name,
            "vary": vary,
            "rows": rows,
            "runs": per_run,
            "source": str(runs),
        }
    data = _read_json(path)
    if not (isinstance(data, dict) and isinstance(data.get("rows"), list) and "vary" in data):
        raise PlotInputError(f"{path}: not a sweep summary (sweep.json of etsearch sweep)")
    return data


def scenario_from_result(
    result: dict[str, Any], scenario_file: str | Path | None = None
) -> Scenario:
    """Rebuild the scenario a result was run with.

    Args:
        result: A ``result.json`` object.
        scenario_file: Used when the result has no ``scenario_config`` (written by an older
            ``etsearch run``), with the result's seed; ``--set`` overrides of that run are then
            lost.

    Returns:
        The scenario.

    Raises:
        PlotInputError: Neither ``scenario_config`` nor ``scenario_file`` is there.
        ScenarioError: The stored or given scenario does not validate.
    """
    from etsearch.config.scenario import load_scenario, parse_scenario

    config = result.get("scenario_config")
    if isinstance(config, dict):
        return parse_scenario(config, source="result.json scenario_config")
    if scenario_file is None:
        raise PlotInputError(
            "result.json has no scenario_config (written by an older etsearch run): "
            "pass --scenario FILE to redraw the space and the true N"
        )
    return load_scenario(scenario_file, [f"seed={int(result['seed'])}"])


# --- drawing helpers ---------------------------------------------------------------------------


def _figure(width: float, height: float) -> Figure:
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height))


def _save(fig: Figure, path: str | Path, dpi: int) -> Path:
    """Write the figure as an 8-bit palette PNG (a third of the RGBA size, same look)."""
    from PIL import Image

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    buffer.seek(0)
    with Image.open(buffer) as image:
        palette = image.convert("RGB").quantize(colors=256, dither=Image.Dither.NONE)
    palette.save(out, format="PNG", optimize=True)
    return out


def _path_arrays(result: dict[str, Any]) -> tuple[np.ndarray, list[str]]:
    visited = np.array([rec["position"] for rec in result["path"]], dtype=float)
    return visited, [rec.get("phase", "search") for rec in result["path"]]


# --- one run -----------------------------------------------------------------------------------


def plot_search(
    result: dict[str, Any],
    positions: ArrayLike,
    true_n: ArrayLike | None,
    path: str | Path,
    *,
    title: str | None = None,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Draw a run's path over the node cloud, nodes coloured by their true N (Figure 22).

    Args:
        result: A ``result.json`` object (:meth:`etsearch.search.loop.SearchResult.to_dict`).
        positions: Realistic node positions, shape (n, 3), in [m].
        true_n: True N at every node, shape (n,); ``None`` draws the nodes in grey (a rendered
            truth that is not at hand).
        path: Output file (``.png``).
        title: Figure title; the scenario name and outcome by default.
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.
    """
    return _save(search_figure(result, positions, true_n, title=title), path, dpi)


def search_figure(
    result: dict[str, Any],
    positions: ArrayLike,
    true_n: ArrayLike | None,
    *,
    title: str | None = None,
) -> Figure:
    """The figure of :func:`plot_search`: a 3-D view and the Y-Z side view with its colour bar.

    Args:
        result: A ``result.json`` object (:meth:`etsearch.search.loop.SearchResult.to_dict`).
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
    visited, phases = _path_arrays(result)
    fig = _figure(12.5, 5.2)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax3.scatter(*p.T, s=7, alpha=0.75, linewidths=0, depthshade=False, **cloud)
    ax3.plot(*visited.T, "-", color="tab:red", lw=0.9, alpha=0.8)
    ax3.scatter(*visited.T, color="tab:red", s=10, depthshade=False)
    g = result["global_min_node"]
    if not isinstance(g, int) or isinstance(g, bool) or not 0 <= g < p.shape[0]:
        raise PlotInputError(
            f"global_min_node = {g!r} is not a node of this scenario's {p.shape[0]} nodes "
            "(was the result made with another grid?)"
        )
    gmin = p[g]
    ax3.scatter(*gmin, marker="*", s=180, color="gold", edgecolors="k", label="global minimum")
    ax3.scatter(*visited[0], marker="o", s=60, color="white", edgecolors="k", label="start")
    fin = np.asarray(result["final_position"], dtype=float)
    ax3.scatter(*fin, marker="X", s=90, color="tab:red", edgecolors="k", label="final")
    ax3.set(xlabel="X_V [m]", ylabel="Y_V [m]", zlabel="Z_V [m]")
    ax3.zaxis.labelpad = 6
    ax3.legend(loc="upper left", fontsize=7)

    ax = fig.add_subplot(1, 2, 2)
    sc = ax.scatter(p[:, 1], p[:, 2], s=10, alpha=0.85, linewidths=0, **cloud)
    if true_n is not None:  # on the side view's right: it covers none of the 3-D panel's labels
        fig.colorbar(sc, ax=ax, fraction=0.05, pad=0.02, label="true N [frames]")
    ax.plot(visited[:, 1], visited[:, 2], "-", color="tab:red", lw=0.8)
    colors = {"start": "white", "initial": "tab:blue", "search": "tab:red", "return": "tab:green"}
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
    outcome = "reached" if result.get("reached_global_min") else "missed"
    fig.suptitle(
        title
        or (
            f"{result['scenario']} (seed {result['seed']}): {result.get('iterations', '?')} "
            f"iterations, global minimum {outcome}, E used {result['energy_used_J']:.3g} of "
            f"{result['energy_budget_J']:.3g} J, stop: {result.get('stop_reason', '?')}"
        ),
        fontsize=9,
    )
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.1, top=0.9, wspace=0.12)
    return fig


def plot_history(result: dict[str, Any], path: str | Path, *, dpi: int = DEFAULT_DPI) -> Path:
    """Draw N and the energy left over the visits of one run.

    Top: the N measured at each visit, the best measured so far and the true global minimum.
    Bottom: the energy left after each move against the budget and the threshold E_T.

    Args:
        result: A ``result.json`` object.
        path: Output file (``.png``).
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.
    """
    recs = result["path"]
    visit = np.arange(len(recs))
    n = np.array([r["N"] for r in recs], dtype=float)
    left = np.array([r["energy_left_J"] for r in recs], dtype=float)
    phases = [r.get("phase", "search") for r in recs]
    fig = _figure(8, 6)
    ax_n, ax_e = fig.subplots(2, 1, sharex=True)
    ax_n.plot(visit, n, "-", color="0.6", lw=0.8)
    colors = {"start": "white", "initial": "tab:blue", "search": "tab:red", "return": "tab:green"}
    for phase, color in colors.items():
        sel = [i for i, ph in enumerate(phases) if ph == phase]
        if sel:
            ax_n.scatter(visit[sel], n[sel], s=18, color=color, edgecolors="k", lw=0.4, label=phase)
    ax_n.step(visit, np.minimum.accumulate(n), where="post", color="k", lw=1.0, label="best so far")
    ax_n.axhline(
        float(result["global_min_N"]), ls="--", color="gold", lw=1.2, label="true global min"
    )
    ax_n.set(ylabel="N measured [frames]", title="N over the visits")
    ax_n.legend(fontsize=7, ncol=3)
    budget = float(result["energy_budget_J"])
    ax_e.plot(visit, left, "-o", ms=3, color="tab:green", label="energy left")
    ax_e.axhline(budget, ls=":", color="k", lw=1.0, label="E_bound")
    threshold = result.get("parameters", {}).get("e_threshold_J")
    if threshold is not None:
        ax_e.axhline(float(threshold), ls="--", color="tab:orange", lw=1.0, label="E_T")
    ax_e.set(
        xlabel="visit (0 = start node)",
        ylabel="energy left [J]",
        title=f"energy: {result['energy_used_J']:.3g} of {budget:.3g} J used",
    )
    ax_e.set_ylim(bottom=0.0)
    ax_e.legend(fontsize=7)
    fig.suptitle(f"{result['scenario']} (seed {result['seed']})", fontsize=9)
    fig.tight_layout()
    return _save(fig, path, dpi)


def plot_energy_model_error(
    result: dict[str, Any], path: str | Path, *, dpi: int = DEFAULT_DPI
) -> Path:
    """Draw the planner's relative error on each simulated move over the run.

    The error is ``energy_model_error`` of each path entry (price / measured − 1, before the
    move updated the online correction), in [%]; with ``energy.online_correction`` it should
    shrink towards the move-to-move spread as the moves correct the model.

    Args:
        result: A ``result.json`` object of a simulated (MuJoCo) run.
        path: Output file (``.png``).
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.

    Raises:
        PlotInputError: No path entry has an ``energy_model_error`` (not a simulated run).
    """
    errors = [
        float(r["energy_model_error"])
        for r in result["path"]
        if r.get("energy_model_error") is not None
    ]
    if not errors:
        raise PlotInputError("the result has no energy_model_error: it is not a simulated run")
    err = 100.0 * np.asarray(errors)
    move = np.arange(1, err.size + 1)
    params = result.get("parameters", {})
    corrected = bool(params.get("online_correction"))
    fig = _figure(8, 4)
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
        title=f"{result['scenario']} (seed {result['seed']}): {how}",
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path, dpi)


def plot_space(scenario: Scenario, path: str | Path, *, dpi: int = DEFAULT_DPI) -> Path:
    """Draw the camera operational space with its ideal and realistic nodes (Figs. 19–21).

    Left: the X-Z cross-section at Y = 0 with the sphere (75) and the cone line (76) (Fig. 19).
    Middle: the X-Y cross-section at the middle height with eqs. (82)–(83) (Fig. 20). Right: the
    node cloud, realistic nodes and the nodes the joint limits drop (Fig. 21).

    Args:
        scenario: The scenario (its space section and grid resolution).
        path: Output file (``.png``).
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.

    An arm other than the IRB 4600 has no closed form: its figure shows the numerical cell's
    candidates (:func:`_plot_numerical_space`).
    """
    if not scenario.closed_form:
        return _plot_numerical_space(scenario, path, dpi=dpi)
    geometry = scenario.geometry()
    nodes = scenario.nodes()
    pos = nodes.positions
    real = nodes.realistic
    h = nodes.resolution
    fig = _figure(15, 4.8)
    ax_xz, ax_xy = fig.add_subplot(1, 3, 1), fig.add_subplot(1, 3, 2)
    ax3 = fig.add_subplot(1, 3, 3, projection="3d")

    z = np.linspace(geometry.Z_min_op - 0.15, geometry.Z_max_op + 0.15, 400)
    ax_xz.plot(geometry.a1 + geometry.sphere_radius_at(z), z, label="sphere (75)")
    ax_xz.plot(geometry.L_M - geometry.tan_half_alpha * (z - geometry.d), z, label="cone (76)")
    groups = ((~real, "tab:red", "ideal, dropped"), (real, "tab:blue", "realistic"))
    mid = np.abs(pos[:, 1]) < 0.5 * h
    for keep, color, label in groups:
        ax_xz.scatter(pos[mid & keep, 0], pos[mid & keep, 2], s=8, c=color, label=label)
    for zz in (geometry.Z_min_op, geometry.Z_max_op):
        ax_xz.axhline(zz, ls=":", c="k", lw=0.8)
    ax_xz.set(xlabel="X_V [m]", ylabel="Z_V [m]", title="X-Z cross-section at Y_V = 0 (Fig. 19)")
    ax_xz.legend(fontsize=7)

    layers = np.unique(np.round(pos[:, 2], 9))
    z_mid = float(layers[np.argmin(np.abs(layers - 0.5 * (geometry.Z_min_op + geometry.Z_max_op)))])
    y_max = float(geometry.y_bounds(np.array([z_mid]))[0])
    y = np.linspace(-y_max, y_max, 301)
    x_lo, x_hi = geometry.x_bounds(y, np.full_like(y, z_mid))
    ax_xy.fill_betweenx(y, x_lo, x_hi, color="0.9", label="space, (82)-(83)")
    ax_xy.plot(x_lo, y, color="tab:orange", lw=1.0, label="X min (86)")
    ax_xy.plot(x_hi, y, color="tab:green", lw=1.0, label="X max (85)")
    layer = np.abs(pos[:, 2] - z_mid) < 0.5 * h
    for keep, color, label in groups:
        ax_xy.scatter(pos[layer & keep, 0], pos[layer & keep, 1], s=8, c=color, label=label)
    ax_xy.set(xlabel="X_V [m]", ylabel="Y_V [m]")
    ax_xy.set_title(f"X-Y cross-section at Z_V = {z_mid:.3f} m (Fig. 20)")
    ax_xy.legend(fontsize=7)

    ax3.scatter(*pos[real].T, s=2, c="tab:blue", alpha=0.5, label="realistic")
    ax3.scatter(*pos[~real].T, s=6, c="tab:red", label="dropped by the joint limits")
    ax3.set(xlabel="X_V [m]", ylabel="Y_V [m]", zlabel="Z_V [m]")
    ax3.set_title(
        f"nodes: {nodes.nodes_ideal} ideal, {nodes.nodes_realistic} realistic (Fig. 21)",
        fontsize=9,
    )
    ax3.legend(fontsize=7, loc="upper left")
    fig.suptitle(
        f"camera operational space ({scenario.name}, chain {geometry.chain}, "
        f"L_M = {geometry.L_M} m, grid {h * 1000:.0f} mm)",
        fontsize=9,
    )
    fig.tight_layout()
    return _save(fig, path, dpi)


def _plot_numerical_space(scenario: Scenario, path: str | Path, *, dpi: int) -> Path:
    """The numerical cell of a URDF arm: its candidates, which check dropped each, the arms.

    Left: the X-Z slice at Y = 0; middle: the X-Y layer at the middle height; right: the node
    cloud. Candidates are the lattice points in the view cone (81) below Z_max (67); each is
    realistic, or dropped by the first check it fails (reach looking down, dexterity,
    self-collision, the tool arm's envelope).
    """
    arm = scenario.arm_nodes()
    grid, cell = arm.grid, arm.cell
    pos, h = grid.positions, grid.resolution
    groups = (
        (~grid.reachable, "0.75", "not reached looking down"),
        (grid.reachable & ~grid.dexterous, "tab:orange", "not dexterous"),
        (grid.reachable & grid.dexterous & ~grid.collision_free, "tab:purple", "self-collision"),
        (
            grid.reachable & grid.dexterous & grid.collision_free & ~grid.clear_of_tool,
            "tab:red",
            "in the tool arm's envelope",
        ),
        (grid.realistic, "tab:blue", "realistic"),
    )
    fig = _figure(15, 4.8)
    ax_xz, ax_xy = fig.add_subplot(1, 3, 1), fig.add_subplot(1, 3, 2)
    ax3 = fig.add_subplot(1, 3, 3, projection="3d")
    mid = np.abs(pos[:, 1]) < 0.5 * h
    layers = np.unique(np.round(pos[:, 2], 9))
    z_mid = float(layers[np.argmin(np.abs(layers - np.median(pos[grid.realistic, 2])))])
    layer = np.abs(pos[:, 2] - z_mid) < 0.5 * h
    for keep, color, label in groups:
        ax_xz.scatter(pos[mid & keep, 0], pos[mid & keep, 2], s=8, c=color, label=label)
        ax_xy.scatter(pos[layer & keep, 0], pos[layer & keep, 1], s=8, c=color, label=label)
    for ax in (ax_xz, ax_xy):
        ax.plot([cell.L_M], [0.0], "k*", ms=9, label="marker")
    ax_xz.axvline(cell.tool_base_x, color="0.4", ls="--", lw=1, label="tool arm, axis 1")
    ax_xz.set(xlabel="X_V [m]", ylabel="Z_V [m]", title="X-Z slice at Y_V = 0")
    ax_xy.set(xlabel="X_V [m]", ylabel="Y_V [m]", title=f"X-Y layer at Z_V = {z_mid:.3f} m")
    ax_xz.legend(fontsize=7)
    ax3.scatter(*pos[grid.realistic].T, s=3, c="tab:blue", label="realistic")
    ax3.set(xlabel="X_V [m]", ylabel="Y_V [m]", zlabel="Z_V [m]")
    ax3.set_title(f"nodes: {pos.shape[0]} candidates, {grid.nodes_realistic} realistic", fontsize=9)
    fig.suptitle(
        f"numerical operational space ({scenario.name}, {cell.robot}, L_M = {cell.L_M} m, "
        f"L_VT = {cell.L_VT} m, grid {h * 1000:.0f} mm)",
        fontsize=9,
    )
    fig.tight_layout()
    return _save(fig, path, dpi)


def plot_joint_responses(
    path: str | Path,
    *,
    tau_delays: Sequence[float] = FIG10_TAU_DELAYS,
    tau_in: float | None = None,
    band: float | None = None,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Draw q¹(t) of Table 1's move for several τ_delay (Figure 10).

    The move is Table 1's, from P_initial = (−0.30, 0.05, 1.20) m to P_final =
    (−0.45, 0.45, 1.20) m with the camera facing down; q¹ follows eq. (48) (eq. (38) for
    τ_delay = 0). A dot marks each settling time.

    Args:
        path: Output file (``.png``).
        tau_delays: Delay constants τ_delay, in [s], each >= 0.
        tau_in: Controller time constant τ_in, in [s]; the default of
            :mod:`etsearch.dynamics.trajectory`.
        band: Settling band, a fraction of |Δq|; the default of :mod:`etsearch.dynamics.trajectory`.
        dpi: Resolution, in [dots per inch].

    Returns:
        The written path.

    Raises:
        ScenarioError: A τ is out of range.
    """
    from etsearch.dynamics.trajectory import (
        DEFAULT_SETTLING_BAND,
        DEFAULT_TAU_IN,
        joint_response,
        settling_time,
    )
    from etsearch.experiments.table1 import TABLE1_P_FINAL, TABLE1_P_INITIAL
    from etsearch.robot.space import camera_configurations

    tau_in = DEFAULT_TAU_IN if tau_in is None else tau_in
    band = DEFAULT_SETTLING_BAND if band is None else band
    qa, qb = camera_configurations(np.array([TABLE1_P_INITIAL, TABLE1_P_FINAL], dtype=float))
    q0, dq = float(qa[0]), float(qb[0] - qa[0])
    settle = [settling_time(tau_in, float(tau), band) for tau in tau_delays]
    t = np.linspace(0.0, 1.25 * max(settle), 1500)
    fig = _figure(8, 4.5)
    ax = fig.add_subplot()
    for tau, ts in zip(tau_delays, settle, strict=True):
        resp = joint_response(t, dq, tau_in, float(tau))
        (line,) = ax.plot(t, q0 + resp.q, lw=1.2, label=f"τ_delay = {tau:g} s (t_s = {ts:.2f} s)")
        q_ts = q0 + joint_response(np.array([ts]), dq, tau_in, float(tau)).q[0]
        ax.plot([ts], [q_ts], "o", ms=4, color=line.get_color())
    ax.axhline(q0 + dq, ls=":", color="k", lw=0.8, label="q¹ final")
    ax.set(
        xlabel="t [s]",
        ylabel="q¹(t) [rad]",
        title=f"q¹(t) of Table 1's move for varying τ_delay (Fig. 10), τ_in = {tau_in:g} s, "
        f"band {band:.0%}",
    )
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path, dpi)


def _cached_truth(result: dict[str, Any], positions: np.ndarray) -> np.ndarray | None:
    """The rendered true N map a result was scored on, if it is in the cache (else None)."""
    from etsearch.cachefile import cache_path
    from etsearch.dynamics.energy_rows import default_cache_dir
    from etsearch.sim.truth import load_cached_truth

    key = (result.get("truth") or {}).get("key")
    if not isinstance(key, str) or not key:
        return None
    path = cache_path(default_cache_dir(), "truth", key)
    if not path.is_file():
        return None
    truth = load_cached_truth(path, key, positions)
    return None if truth is None else truth.N


def plot_result(
    result_dict: dict[str, Any],
    out_dir: str | Path,
    *,
    scenario: Scenario | None = None,
    scenario_file: str | Path | None = None,
    true_n: ArrayLike | None = None,
    dpi: int = DEFAULT_DPI,
) -> list[Path]:
    """Write every figure of one run: the names of :data:`RESULT_FIGURES`.

    The node cloud comes from the scenario, rebuilt from the result's ``scenario_config`` (see
    :func:`scenario_from_result`) unless ``scenario`` is given. The true N is ``true_n`` when
    given, else the scenario's analytic field (``noise.source: field``); for another source
    without ``true_n`` the nodes of ``path.png`` are drawn in grey.

    Args:
        result_dict: A ``result.json`` object.
        out_dir: Output folder.
        scenario: The scenario of the run, if at hand.
        scenario_file: Fallback scenario file when the result holds no ``scenario_config``.
        true_n: True N at every realistic node, shape (n,) (a rendered truth map).
        dpi: Resolution, in [dots per inch].

    Returns:
        The written paths: path.png, history.png, space.png, joint_responses.png, and for a
        simulated run :data:`ENERGY_ERROR_FIGURE`.

    Raises:
        PlotInputError: The result is not a result, has no scenario, or its node count does not
            match the scenario's.
    """
    from etsearch.search.loop import analytic_world, setup_search

    result = _check_result(result_dict, "result")
    if scenario is None:
        scenario = scenario_from_result(result, scenario_file)
    setup = setup_search(scenario)
    if setup.positions.shape[0] != int(result["nodes"]):
        raise PlotInputError(
            f"the scenario has {setup.positions.shape[0]} realistic nodes but the result "
            f"{result['nodes']}: it was run with another scenario or other overrides"
        )
    if true_n is not None:
        true_n = np.asarray(true_n, dtype=float)
        if true_n.shape != (setup.positions.shape[0],):
            raise PlotInputError(
                f"true_n has shape {true_n.shape}, expected ({setup.positions.shape[0]},)"
            )
    elif getattr(scenario.noise, "source", "field") == "field":
        true_n = analytic_world(scenario, setup).true_n
    else:
        true_n = _cached_truth(result, setup.positions)
    out = Path(out_dir)
    names = dict(zip(("path", "history", "space", "joints"), RESULT_FIGURES, strict=True))
    taus = sorted({*FIG10_TAU_DELAYS, scenario.energy.tau_delay})
    simulated = any(r.get("energy_model_error") is not None for r in result["path"])
    extra = (
        [plot_energy_model_error(result, out / ENERGY_ERROR_FIGURE, dpi=dpi)] if simulated else []
    )
    return [
        plot_search(result, setup.positions, true_n, out / names["path"], dpi=dpi),
        plot_history(result, out / names["history"], dpi=dpi),
        plot_space(scenario, out / names["space"], dpi=dpi),
        plot_joint_responses(
            out / names["joints"],
            tau_delays=taus,
            tau_in=scenario.energy.tau_in,
            band=scenario.energy.settling_band,
            dpi=dpi,
        ),
        *extra,
    ]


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
    return _save(truth_projections_figure(positions, true_n, minima, title=title), path, dpi)


# --- sweeps ------------------------------------------------------------------------------------


def _axis_values(values: Iterable[Any]) -> list[Any]:
    """Distinct values in order of appearance, sorted when they are all numbers."""
    distinct = list(dict.fromkeys(values))
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in distinct):
        return sorted(distinct)
    return distinct


def _label(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


#: The per-run key of each sweep metric (``runs`` entries of ``sweep.json``, ``runs.jsonl``).
_RUN_KEYS: dict[str, str] = {
    "reached_fraction": "reached_global_min",
    "iterations": "iterations",
    "avg_dis_new_m": "avg_dis_new_m",
    "energy_used_J": "energy_used_J",
}


def _row_runs(sweep: dict[str, Any], row: dict[str, Any], varied: Sequence[str]) -> list[Any]:
    """The runs of one sweep row: the entries of ``sweep["runs"]`` with the row's values."""
    return [
        run
        for run in sweep.get("runs") or []
        if all(run.get(name) == row.get(name) for name in varied)
    ]


def _row_interval(metric: str, runs: Sequence[dict[str, Any]]) -> Interval | None:
    """The 95 % interval of a row's metric over its runs (Wilson for the fraction of seeds)."""
    from etsearch.experiments.intervals import mean_interval, wilson_interval

    key = _RUN_KEYS[metric]
    values = [r[key] for r in runs if key in r]
    if not values or len(values) != len(runs):
        return None
    if metric == "reached_fraction":
        return wilson_interval(sum(bool(v) for v in values), len(values))
    return mean_interval([float(v) for v in values])


def plot_sweep(sweep: dict[str, Any], out_dir: str | Path, *, dpi: int = DEFAULT_DPI) -> list[Path]:
    """Draw a sweep's table into ``OUT/sweep_<name>.png`` (see :func:`sweep_figure`).

    Args:
        sweep: A sweep summary (:func:`etsearch.experiments.sweep.run_sweep`, ``sweep.json``).
        out_dir: Output folder; the file is ``sweep_<name>.png``.
        dpi: Resolution, in [dots per inch].

    Returns:
        The written paths (one).

    Raises:
        PlotInputError: The sweep has no rows.
    """
    name = str(sweep.get("name") or "sweep").replace("/", "_")
    return [_save(sweep_figure(sweep), Path(out_dir) / f"sweep_{name}.png", dpi)]


def sweep_figure(sweep: dict[str, Any]) -> Figure:
    """A sweep's table as a figure: lines for one varied field, heat maps for two.

    Each panel is one metric of the rows: the fraction of seeds that reached the global
    minimum, the mean iterations, the mean Avg_Dis_new (eq. (87)) and the mean energy used.
    With more than two varied fields, the rows are drawn in order along one axis. Lines carry
    the 95 % interval over the row's seeds when the sweep has its runs (Wilson for the
    fraction, Student t for the means), and every axis but the fraction's starts at zero.

    Args:
        sweep: A sweep summary (:func:`etsearch.experiments.sweep.run_sweep`, ``sweep.json``).

    Returns:
        The figure (10 x 7 in), one panel a metric.

    Raises:
        PlotInputError: The sweep has no rows.
    """
    rows = sweep.get("rows") or []
    if not rows:
        raise PlotInputError(f"sweep {sweep.get('name', '?')!r} has no rows to plot")
    varied = list(sweep.get("vary") or {})
    metrics = [m for m in _SWEEP_METRICS if all(m in r for r in rows)]
    fig = _figure(10, 7)
    axes = fig.subplots(2, 2).ravel()
    if len(varied) == 2:
        xs = _axis_values(r[varied[0]] for r in rows)
        ys = _axis_values(r[varied[1]] for r in rows)
        for ax, metric in zip(axes, metrics, strict=False):
            grid = np.full((len(ys), len(xs)), np.nan)
            for r in rows:
                grid[ys.index(r[varied[1]]), xs.index(r[varied[0]])] = float(r[metric])
            limits = (0.0, 1.0) if metric == "reached_fraction" else (None, None)
            im = ax.imshow(
                grid, origin="lower", aspect="auto", cmap="viridis", vmin=limits[0], vmax=limits[1]
            )
            for (i, j), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7, color="w")
            ax.set_xticks(range(len(xs)), [_label(x) for x in xs], fontsize=7)
            ax.set_yticks(range(len(ys)), [_label(y) for y in ys], fontsize=7)
            ax.set(xlabel=varied[0], ylabel=varied[1], title=_SWEEP_METRICS[metric])
            fig.colorbar(im, ax=ax)
    else:
        numeric = len(varied) == 1 and all(
            isinstance(r[varied[0]], int | float) and not isinstance(r[varied[0]], bool)
            for r in rows
        )
        order = sorted(range(len(rows)), key=lambda i: rows[i][varied[0]]) if numeric else None
        order = order or list(range(len(rows)))
        if numeric:
            x = np.array([float(rows[i][varied[0]]) for i in order])
        else:
            x = np.arange(len(order), dtype=float)
        ticks = [", ".join(_label(rows[i].get(k)) for k in varied) or "all" for i in order]
        runs = [_row_runs(sweep, rows[i], varied) for i in order]
        for ax, metric in zip(axes, metrics, strict=False):
            y = np.array([float(rows[i][metric]) for i in order])
            ax.plot(x, y, "-o", ms=4)
            bands = [_row_interval(metric, r) for r in runs]
            if all(b is not None for b in bands):
                low = np.array([b.low for b in bands if b is not None])
                high = np.array([b.high for b in bands if b is not None])
                ax.fill_between(x, low, high, alpha=0.2, linewidth=0, label="95 % interval")
                ax.legend(fontsize=7, loc="best")
            if not numeric:
                ax.set_xticks(x, ticks, fontsize=7, rotation=30)
            ax.set(xlabel=", ".join(varied) or "row", ylabel=_SWEEP_METRICS[metric])
            ax.grid(alpha=0.3)
            if metric == "reached_fraction":
                ax.set_ylim(-0.05, 1.05)
            else:  # from zero, so that a difference of a few per cent looks like one
                ax.set_ylim(bottom=0.0)
    for ax in axes[len(metrics) :]:
        ax.set_visible(False)
    counts = sorted({int(r.get("runs", 0)) for r in rows})
    per_row = (
        f"{counts[0]} runs a row" if len(counts) == 1 else f"{counts[0]}-{counts[-1]} runs a row"
    )
    fig.suptitle(f"sweep {sweep.get('name', '')}: {per_row}", fontsize=10)
    fig.tight_layout()
    return fig


# --- dispatch ----------------------------------------------------------------------------------


def plot_file(
    path: str | Path,
    out_dir: str | Path | None = None,
    *,
    scenario_file: str | Path | None = None,
    dpi: int = DEFAULT_DPI,
) -> list[Path]:
    """Draw the figures of a run's ``result.json`` or of a sweep's output (``etsearch plot``).

    Args:
        path: ``result.json`` or a run folder holding it; ``sweep.json``, ``runs.jsonl`` or a
            sweep's output folder.
        out_dir: Output folder; the input's folder by default.
        scenario_file: Fallback scenario for a result without ``scenario_config``.
        dpi: Resolution, in [dots per inch].

    Returns:
        The written paths.

    Raises:
        PlotInputError: The file is missing, not JSON, or neither a result nor a sweep.
    """
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    out = Path(out_dir) if out_dir is not None else folder
    if path.is_dir():
        if (path / "result.json").is_file():
            return plot_result(load_result(path), out, scenario_file=scenario_file, dpi=dpi)
        return plot_sweep(load_sweep_result(path), out, dpi=dpi)
    if path.suffix == ".jsonl":
        return plot_sweep(load_sweep_result(path), out, dpi=dpi)
    data = _read_json(path)
    if isinstance(data, dict) and "rows" in data and "vary" in data:
        return plot_sweep(load_sweep_result(path), out, dpi=dpi)
    if isinstance(data, dict) and "path" in data and "scenario" in data:
        return plot_result(
            _check_result(data, str(path)), out, scenario_file=scenario_file, dpi=dpi
        )
    raise PlotInputError(
        f"{path}: neither a result.json (etsearch run) nor a sweep.json (etsearch sweep)"
    )
