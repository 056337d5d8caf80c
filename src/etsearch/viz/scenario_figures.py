"""Figures about a scenario itself, not about a run: its operational space and joint responses.

These are drawn from the scenario (a run's figures take the scenario its report names, see
:func:`etsearch.viz.figures.plot_result`): the camera operational space with its nodes
(Figs. 19–21, or the numerical cell of a URDF arm) and q¹(t) of Table 1's move (Figure 10).

Positions are in [m] in the visual-system frame, times in [s], angles in [rad].
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import singledispatch
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from etsearch.robot.cell import CameraCell, ClosedFormCell, NumericalCell
from etsearch.viz.canvas import DEFAULT_DPI, new_figure, save_png

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario

__all__ = ["FIG10_TAU_DELAYS", "plot_joint_responses", "plot_space"]

#: The τ_delay values of Figure 10 and Table 1, in [s].
FIG10_TAU_DELAYS: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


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

    The figure is drawn from the scenario's cell (:meth:`~etsearch.config.scenario.Scenario.cell`),
    each kind of cell its own way: section 5's figures for the IRB 4600's closed form
    (:func:`_plot_closed_form_space`); the numerical cell's candidates for any other arm
    (:func:`_plot_numerical_space`).
    """
    return _plot_cell_space(scenario.cell(), scenario, path, dpi)


@singledispatch
def _plot_cell_space(cell: CameraCell, scenario: Scenario, path: str | Path, dpi: int) -> Path:
    """The operational-space figure of one kind of cell (one drawer registered per kind)."""
    raise TypeError(f"no operational-space figure for a {type(cell).__name__}")


@_plot_cell_space.register(ClosedFormCell)
def _plot_closed_form_space(
    cell: ClosedFormCell, scenario: Scenario, path: str | Path, dpi: int
) -> Path:
    """Section 5's figures: the cross-sections with eqs. (75)–(76), (82)–(83), the node cloud."""
    geometry = cell.geometry()
    nodes = scenario.nodes()
    pos = nodes.positions
    real = nodes.realistic
    h = nodes.resolution
    fig = new_figure(15, 4.8)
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
    return save_png(fig, path, dpi)


@_plot_cell_space.register(NumericalCell)
def _plot_numerical_space(
    cell: NumericalCell, scenario: Scenario, path: str | Path, dpi: int
) -> Path:
    """The numerical cell of a URDF arm: its candidates, which check dropped each, the arms.

    Left: the X-Z slice at Y = 0; middle: the X-Y layer at the middle height; right: the node
    cloud. Candidates are the lattice points in the view cone (81) below Z_max (67); each is
    realistic, or dropped by the first check it fails (reach looking down, dexterity,
    self-collision, the tool arm's envelope).
    """
    arm = cell.arm_nodes()
    grid, layout = arm.grid, arm.cell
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
    fig = new_figure(15, 4.8)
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
        ax.plot([layout.L_M], [0.0], "k*", ms=9, label="marker")
    ax_xz.axvline(layout.tool_base_x, color="0.4", ls="--", lw=1, label="tool arm, axis 1")
    ax_xz.set(xlabel="X_V [m]", ylabel="Z_V [m]", title="X-Z slice at Y_V = 0")
    ax_xy.set(xlabel="X_V [m]", ylabel="Y_V [m]", title=f"X-Y layer at Z_V = {z_mid:.3f} m")
    ax_xz.legend(fontsize=7)
    ax3.scatter(*pos[grid.realistic].T, s=3, c="tab:blue", label="realistic")
    ax3.set(xlabel="X_V [m]", ylabel="Y_V [m]", zlabel="Z_V [m]")
    ax3.set_title(f"nodes: {pos.shape[0]} candidates, {grid.nodes_realistic} realistic", fontsize=9)
    fig.suptitle(
        f"numerical operational space ({scenario.name}, {layout.robot}, L_M = {layout.L_M} m, "
        f"L_VT = {layout.L_VT} m, grid {h * 1000:.0f} mm)",
        fontsize=9,
    )
    fig.tight_layout()
    return save_png(fig, path, dpi)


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
    fig = new_figure(8, 4.5)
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
    return save_png(fig, path, dpi)
