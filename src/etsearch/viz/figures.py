"""Figures in the spirit of the paper's, written as PNG files (``etsearch plot``).

The figures live in modules of one concept each, re-exported here:

- :mod:`etsearch.viz.run_figures`: a run's figures, drawn from its
  :class:`~etsearch.search.report.RunReport` alone: the explored path (Fig. 22), N and energy
  over a run, the planner's energy error, the true N projections;
- :mod:`etsearch.viz.scenario_figures`: figures about the scenario itself, built from the
  scenario the report names: the operational space (Figs. 19–21), the joint responses q¹(t)
  (Fig. 10);
- :mod:`etsearch.viz.sweep_figures`: a sweep's table as lines or heat maps.

:func:`plot_result` draws every figure of one ``result.json``: the run's from the report, the
scenario's from its scenario (rebuilt from ``scenario_config``), and the node cloud and true N
under the path from that scenario too (its nodes and noise field; no search setup, no energy
rows). :func:`plot_sweep` draws those of one sweep; :func:`plot_file` reads either kind of file
and dispatches.

Positions are in [m] in the visual-system frame, energies in [J], times in [s], angles in [rad].
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from etsearch.choices import NoiseSource
from etsearch.errors import PlotInputError
from etsearch.search.report import RunReport, load_run_report, read_json
from etsearch.viz.canvas import DEFAULT_DPI
from etsearch.viz.run_figures import (
    plot_energy_model_error,
    plot_history,
    plot_search,
    plot_truth_projections,
    search_figure,
    truth_projections_figure,
)
from etsearch.viz.scenario_figures import FIG10_TAU_DELAYS, plot_joint_responses, plot_space
from etsearch.viz.sweep_figures import SweepSummary, load_sweep_result, plot_sweep, sweep_figure

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario

__all__ = [
    "DEFAULT_DPI",
    "ENERGY_ERROR_FIGURE",
    "FIG10_TAU_DELAYS",
    "RESULT_FIGURES",
    "PlotInputError",
    "SweepSummary",
    "load_result",
    "load_sweep_result",
    "plot_energy_model_error",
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

#: File names that :func:`plot_result` writes, in order.
RESULT_FIGURES: tuple[str, ...] = ("path.png", "history.png", "space.png", "joint_responses.png")


#: The extra figure of a simulated run: the planner's energy error per move.
ENERGY_ERROR_FIGURE = "energy_model_error.png"


#: Reads a ``result.json`` (or a run's folder) into its :class:`RunReport`.
load_result = load_run_report


def scenario_from_result(report: RunReport, scenario_file: str | Path | None = None) -> Scenario:
    """Rebuild the scenario a result was run with.

    Args:
        report: The run's report.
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

    config = report.scenario_config
    if config is not None:
        return parse_scenario(dict(config), source="result.json scenario_config")
    if scenario_file is None:
        raise PlotInputError(
            "result.json has no scenario_config (written by an older etsearch run): "
            "pass --scenario FILE to redraw the space and the true N"
        )
    return load_scenario(scenario_file, [f"seed={int(report.result.seed)}"])


def _cached_truth(truth: Mapping[str, Any] | None, positions: np.ndarray) -> np.ndarray | None:
    """The rendered true N map a result was scored on, if it is in the cache (else None).

    ``truth`` is the report's truth summary; its ``key`` names the cached map.
    """
    from etsearch.cachefile import cache_path
    from etsearch.dynamics.energy_rows import default_cache_dir
    from etsearch.sim.truth import load_cached_truth

    key = (truth or {}).get("key")
    if not isinstance(key, str) or not key:
        return None
    path = cache_path(default_cache_dir(), "truth", key)
    if not path.is_file():
        return None
    cached = load_cached_truth(path, key, positions)
    return None if cached is None else cached.N


def _scenario_truth(
    report: RunReport, scenario: Scenario, positions: np.ndarray, true_n: ArrayLike | None
) -> np.ndarray | None:
    """The true N under the path: ``true_n``, the scenario's field, or a cached rendered map."""
    if true_n is not None:
        n = np.asarray(true_n, dtype=float)
        if n.shape != (positions.shape[0],):
            raise PlotInputError(f"true_n has shape {n.shape}, expected ({positions.shape[0]},)")
        return n
    if getattr(scenario.noise, "source", NoiseSource.FIELD) == NoiseSource.FIELD:
        from etsearch.search.loop import scenario_field

        sigma = scenario_field(scenario).sigma(positions)
        return (sigma / scenario.noise.sigma_target) ** 2  # AnalyticWorld.true_n
    return _cached_truth(report.truth, positions)


def plot_result(
    report: RunReport,
    out_dir: str | Path,
    *,
    scenario: Scenario | None = None,
    scenario_file: str | Path | None = None,
    true_n: ArrayLike | None = None,
    dpi: int = DEFAULT_DPI,
) -> list[Path]:
    """Write every figure of one run: the names of :data:`RESULT_FIGURES`.

    The run's figures come from the report alone. The scenario's (space, joint responses) and
    the node cloud under the path come from the scenario, rebuilt from the report's
    ``scenario_config`` (see :func:`scenario_from_result`) unless ``scenario`` is given. The
    true N is ``true_n`` when given, else the scenario's analytic field (``noise.source:
    field``), else a cached rendered map; without one the nodes of ``path.png`` are grey.

    Args:
        report: The run's report (:func:`load_result`).
        out_dir: Output folder.
        scenario: The scenario of the run, if at hand.
        scenario_file: Fallback scenario file when the result holds no ``scenario_config``.
        true_n: True N at every realistic node, shape (n,) (a rendered truth map).
        dpi: Resolution, in [dots per inch].

    Returns:
        The written paths: path.png, history.png, space.png, joint_responses.png, and for a
        simulated run :data:`ENERGY_ERROR_FIGURE`.

    Raises:
        PlotInputError: The report has no scenario, or its node count does not match the
            scenario's.
    """
    if scenario is None:
        scenario = scenario_from_result(report, scenario_file)
    positions = scenario.nodes().realistic_positions
    if positions.shape[0] != int(report.result.nodes):
        raise PlotInputError(
            f"the scenario has {positions.shape[0]} realistic nodes but the result "
            f"{report.result.nodes}: it was run with another scenario or other overrides"
        )
    truth = _scenario_truth(report, scenario, positions, true_n)
    out = Path(out_dir)
    names = dict(zip(("path", "history", "space", "joints"), RESULT_FIGURES, strict=True))
    taus = sorted({*FIG10_TAU_DELAYS, scenario.energy.tau_delay})
    extra = (
        [plot_energy_model_error(report, out / ENERGY_ERROR_FIGURE, dpi=dpi)]
        if report.simulated
        else []
    )
    return [
        plot_search(report, positions, truth, out / names["path"], dpi=dpi),
        plot_history(report, out / names["history"], dpi=dpi),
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
    data = read_json(path)
    if isinstance(data, dict) and "rows" in data and "vary" in data:
        return plot_sweep(load_sweep_result(path), out, dpi=dpi)
    if isinstance(data, dict) and "path" in data and "scenario" in data:
        report = RunReport.from_dict(data, str(path))
        return plot_result(report, out, scenario_file=scenario_file, dpi=dpi)
    raise PlotInputError(
        f"{path}: neither a result.json (etsearch run) nor a sweep.json (etsearch sweep)"
    )
