"""The reports the commands print and write, built apart from the commands.

Each builder returns the typed report a command writes (its ``to_dict()`` is exactly the keys
and order of its contract) or the (quantity, value) rows of the table it prints;
:func:`quantity_table` turns such rows into the two-column table every report command prints.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rich.markup import escape
from rich.table import Table

from etsearch.choices import Backend, Gravity, MotorModel, MotorPreset, StopReason
from etsearch.config.bundled import FileKind, bundled_name, resolve_file
from etsearch.search.report import EnergyRatio, RunReport

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario
    from etsearch.dynamics.drive_train import DriveTrainCheck
    from etsearch.dynamics.energy import MoveEnergy
    from etsearch.experiments.table1 import Table1Result
    from etsearch.search.loop import SearchResult
    from etsearch.search.world import MeasuredMove
    from etsearch.sim.backends import RunWorld

#: A table row: (quantity, value), both as text.
Row = tuple[str, str]


def quantity_table(title: str, rows: Sequence[Row], *, escape_keys: bool = False) -> Table:
    """A two-column table (quantity, value right-aligned) of ``rows`` under ``title``.

    Args:
        title: The table's title.
        rows: (quantity, value) pairs, in order.
        escape_keys: Escape Rich markup in the quantities (names with ``[unit]``).
    """
    table = Table(title=title)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for key, value in rows:
        table.add_row(escape(key) if escape_keys else key, value)
    return table


def energy_ratio_summary(moves: Sequence[MeasuredMove]) -> EnergyRatio | None:
    """The ``energy_ratio`` entry of ``result.json``: measured / model energy over the moves.

    Args:
        moves: The figures of the simulated moves (``World.moves``).

    Returns:
        The ratio's count, min, median and max, or None without simulated moves.
    """
    if not moves:
        return None
    ratios = np.array([m.energy_ratio for m in moves])
    return EnergyRatio(
        moves=int(ratios.size),
        min=float(ratios.min()),
        median=float(np.median(ratios)),
        max=float(ratios.max()),
    )


def run_report(
    result: SearchResult, scenario: Scenario, file: str, run_world: RunWorld
) -> RunReport:
    """The ``result.json`` of ``etsearch run`` (write its :meth:`~RunReport.to_dict`).

    Args:
        result: The search's result.
        scenario: The scenario it ran.
        file: The scenario file given on the command line.
        run_world: The world it ran in (backend, truth, the frames and moves it recorded).
    """
    world = run_world.world
    return RunReport(
        result=result,
        backend=Backend(run_world.backend),
        noise_source=scenario.noise.source,
        truth=None if run_world.truth is None else run_world.truth.summary().to_dict(),
        frames=tuple(m.summary for m in world.measurements if m.summary is not None),
        scenario_name=bundled_name(file, FileKind.SCENARIO),
        scenario_file=str(resolve_file(file, FileKind.SCENARIO).resolve()),
        scenario_config=scenario.model_dump(mode="json"),
        energy_ratio=energy_ratio_summary(world.moves),
    )


#: Why a run stopped, in words (:attr:`SearchResult.stop_reason` -> sentence).
STOP_REASONS: dict[str, str] = {
    StopReason.CONVERGED: "only measured nodes were left to choose from",
    StopReason.NO_AFFORDABLE_MOVE: "the energy left could pay for no further move",
    StopReason.MAX_ITERATIONS: "it reached policy.max_iterations",
    StopReason.BUDGET_OVERRUN: "a simulated move drew more energy than the budget had left",
    StopReason.NOT_WORTH_ENERGY: "no move was expected to save frames worth its energy "
    "(policy.frame_value_J)",
    StopReason.INTERRUPTED: "it was interrupted (Ctrl-C or SIGTERM; etsearch run --resume goes on)",
}


def outcome(result: SearchResult, true_n: ArrayLike | None = None) -> str:
    """Where the camera ended, relative to the best node, and why it stopped, in one sentence.

    Args:
        result: The run.
        true_n: The true N at every realistic node, shape (n,); with it the sentence counts the
            nodes better than the final one.

    Returns:
        For example "at the global minimum (true N 9.23); stopped because the energy left could
        pay for no further move", or "3.2 frames above the best node (true N 12.4 against 9.23;
        2 of 2 185 nodes are better); stopped because ...".
    """
    final, best = float(result.final_true_N), float(result.global_min_N)
    if result.reached_global_min:
        where = f"at the global minimum (true N {final:.3g}"
        if final > best:
            where += f", within the tolerance of the best {best:.3g}"
        where += ")"
    else:
        where = f"{final - best:.3g} frames above the best node "
        where += f"(true N {final:.3g} against {best:.3g}"
        if true_n is not None:
            values = np.asarray(true_n, dtype=float)
            better = int(np.count_nonzero(values < final))
            where += f"; {better:,} of {values.size:,} nodes are better".replace(",", " ")
        where += ")"
    why = STOP_REASONS.get(result.stop_reason, result.stop_reason.replace("_", " "))
    return f"{where}; stopped because {why}"


def first_measured(result: SearchResult) -> str:
    """When the final node was first measured, and what was spent after it, in words."""
    visit = result.final_first_visit
    where = "at the start" if visit == 0 else f"at visit {visit} of {len(result.path) - 1}"
    return (
        f"{where}, {result.energy_to_best_J:.4g} J in; "
        f"{result.energy_after_best_J:.4g} J spent after it"
    )


def run_summary_rows(report: RunReport, true_n: ArrayLike | None = None) -> list[Row]:
    """The (quantity, value) rows of the summary table ``etsearch run`` prints.

    The first row, ``outcome``, is :func:`outcome`'s sentence.
    """
    result = report.result
    rows = [
        ("outcome", outcome(result, true_n)),
        ("iterations", f"{result.iterations} (+{result.initial_moves} to initial nodes)"),
        ("stop reason", str(result.stop_reason)),
        ("final node", f"{result.final_node} at {np.round(result.final_position, 3).tolist()} m"),
        ("final N (measured / true)", f"{result.final_N:.3f} / {result.final_true_N:.3f}"),
        ("global minimum N", f"{result.global_min_N:.3f} (node {result.global_min_node})"),
        ("reached global minimum", str(result.reached_global_min)),
        ("energy used", f"{result.energy_used_J:.4g} of {result.energy_budget_J:.4g} J"),
        ("final node first measured", first_measured(result)),
        (
            "motion, mean power",
            f"{result.motion_s:.1f} s, {result.mean_power_W:.4g} W ({result.preset} drive train)",
        ),
        ("Avg_Dis_new (eq. 87)", f"{result.avg_dis_new_m:.4f} m"),
    ]
    if result.unfit_nodes:
        count = len(result.unfit_nodes)
        rows.append(
            (
                "marker not observable",
                f"at {count} measured node{'s' if count != 1 else ''} (never a final node)",
            )
        )
    r = report.energy_ratio
    if r is not None:
        rows.append(
            ("measured / model energy", f"{r.median:.4f} (min {r.min:.4f}, max {r.max:.4f})")
        )
    return rows


def truth_rows(report: dict[str, Any]) -> list[Row]:
    """The (quantity, value) rows ``etsearch truth`` prints from its ``truth.json`` report."""
    return [
        ("nodes", str(report["nodes"])),
        (
            "σ_true [DN] min / median / max",
            f"{report['sigma_min']:.3f} / {report['sigma_median']:.3f} / {report['sigma_max']:.3f}",
        ),
        (
            "N min / median / max",
            f"{report['N_min']:g} / {report['N_median']:g} / {report['N_max']:g}",
        ),
        ("global minimum", f"node {report['global_min_node']}"),
        ("local minima", str(len(report["local_minima"]))),
        ("gain [dB]", "{:.2f} to {:.2f}".format(*report["gain_db_range"])),
        ("interference σ [DN]", "{:.3f} to {:.3f}".format(*report["interference_range"])),
    ]


@dataclass(frozen=True)
class MoveReport:
    """The ``etsearch energy --json`` object of one move.

    Attributes:
        start: The start optical centre (X, Y, Z), in [m].
        end: The end optical centre, in [m].
        model: The motor model (``energy.motor_model``).
        gravity: Who holds the arm up (``energy.gravity``).
        preset: The drive-train preset (``energy.motors.preset``).
        move: The move's energy.
    """

    start: tuple[float, ...]
    end: tuple[float, ...]
    model: MotorModel
    gravity: Gravity
    preset: MotorPreset
    move: MoveEnergy

    def to_dict(self) -> dict[str, Any]:
        """``from``, ``to``, ``model``, ``gravity``, ``preset``, then the move's keys."""
        head = {"from": list(self.start), "to": list(self.end), "model": self.model}
        return head | {"gravity": self.gravity, "preset": self.preset, **self.move.to_dict()}


def move_report(
    start: Sequence[float], end: Sequence[float], scenario: Scenario, move: MoveEnergy
) -> MoveReport:
    """The ``etsearch energy --json`` report of one move (write its ``to_dict()``).

    Args:
        start: The start optical centre (X, Y, Z), in [m].
        end: The end optical centre, in [m].
        scenario: The scenario whose energy section priced it.
        move: The move's energy.
    """
    energy = scenario.energy
    return MoveReport(
        tuple(start), tuple(end), energy.motor_model, energy.gravity, energy.motors.preset, move
    )


def _per_joint(values: NDArray[np.float64], limits: NDArray[np.float64], unit: str) -> str:
    """``v1 v2 ... unit`` with `` (limits l1 l2 ...)`` when the preset has ratings."""
    text = " ".join(f"{v:.4g}" for v in values) + f" {unit}"
    if all(math.isfinite(v) for v in limits):
        text += " (limits " + " ".join(f"{v:.4g}" for v in limits) + ")"
    return text


def move_rows(move: MoveEnergy) -> list[Row]:
    """The (quantity, value) rows ``etsearch energy`` prints for one move."""
    if move.reference_duration_s is not None:
        timing = ("reference duration T", f"{move.reference_duration_s:.3f} s")
    else:
        timing = ("τ_delay used", f"{move.tau_delay_s or 0.0:.3f} s")
    rows = [
        ("energy", f"{move.energy_J:.6g} J"),
        ("duration", f"{move.duration_s:.3f} s (mean power {move.mean_power_W:.4g} W)"),
        ("settling time", f"{move.settling_s:.3f} s"),
        ("reference", str(move.reference)),
        timing,
        ("q_initial", " ".join(f"{v:.4f}" for v in move.q_initial) + " rad"),
        ("q_final", " ".join(f"{v:.4f}" for v in move.q_final) + " rad"),
        ("peak joint speeds", " ".join(f"{v:.3f}" for v in move.peak_speed) + " rad/s"),
        ("exceeds a speed limit", str(move.exceeds_speed_limit)),
        ("peak currents", _per_joint(move.peak_current_A, move.current_limit_A, "A")),
        ("peak joint torques", _per_joint(move.peak_torque_Nm, move.torque_limit_Nm, "N·m")),
    ]
    rows += [(f"  {key}", f"{value:.6g} J") for key, value in move.breakdown_J.items()]
    return rows


def table1_table(result: Table1Result, title: str) -> Table:
    """The table ``etsearch energy table1`` prints from a Table 1 result (``table1()``)."""
    table = Table(title=title)
    for col in ("τ_delay [s]", "E [J]", "paper E [ws]", "t_s [s]", "paper t_s [s]"):
        table.add_column(col, justify="right")
    for r in result.rows:
        table.add_row(
            f"{r.tau_delay:.1f}",
            f"{r.energy_J:.4g}",
            f"{r.paper_energy_ws:.3f}",
            f"{r.settling_s:.3f}",
            f"{r.paper_settling_s:.2f}",
        )
    return table


def _cells(values: Any, fmt: str, *, inf: str = "no rating") -> list[str]:
    """One cell per joint: ``fmt`` of each value, ``inf`` where it is infinite."""
    return [inf if not np.isfinite(v) else format(v, fmt) for v in np.asarray(values, float)]


def drive_train_table(check: DriveTrainCheck, title: str) -> Table:
    """The table ``etsearch energy drive-train`` prints: one row per figure, one column a joint."""
    m = check.motors
    rpm = 60.0 / (2.0 * np.pi)
    verdicts = check.verdicts()
    rows: list[tuple[str, list[str]]] = [
        ("a r·q̇max [rpm]", _cells(check.motor_speed * rpm, ".0f")),
        ("  n_rated [rpm]", _cells(m.n_rated * rpm, ".0f")),
        ("  n_max [rpm]", _cells(m.n_max * rpm, ".0f")),
        ("  / n_rated", _cells(check.speed_over_rated, ".2f")),
        ("  / n_max", _cells(check.speed_over_max, ".2f")),
        ("  speed", verdicts["speed"]),
        ("b gravity [N·m]", _cells(check.gravity, ".0f")),
        ("  T_peak·r [N·m]", _cells(check.peak_joint_torque, ".0f")),
        ("  T_rated·r [N·m]", _cells(check.rated_joint_torque, ".0f")),
        ("  peak margin", _cells(check.peak_margin, ".2f", inf="–")),
        ("  rated margin", _cells(check.rated_margin, ".2f", inf="–")),
        ("  peak torque", verdicts["peak_torque"]),
        ("c holding [A]", _cells(check.holding_current, ".2f")),
        ("  I_rated [A]", _cells(m.I_rated, ".2f")),
        ("  / I_rated", _cells(check.holding_over_rated, ".2f")),
        ("  holding", verdicts["holding_current"]),
        ("d r²J_m [kg·m²]", _cells(check.reflected_inertia, ".3g")),
        ("  M_ii [kg·m²]", _cells(check.link_inertia, ".3g")),
        ("  r²J_m / M_ii", _cells(check.inertia_ratio, ".3g")),
    ]
    table = Table(title=title)
    table.add_column("check", no_wrap=True)
    for j in range(1, 7):
        table.add_column(f"J{j}", justify="right", no_wrap=True)
    for key, cells in rows:
        table.add_row(escape(key), *cells)
    return table
