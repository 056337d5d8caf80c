"""What a Rerun recording of a run looks like: its entities, their styles, colours and layout.

The entity tree and the blueprint are described in ``docs/recording.md``. Nothing here writes a
file; :class:`etsearch.viz.recording.RerunRecorder` logs what this module describes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    import rerun.blueprint as rrb
    from rerun import AsComponents

__all__ = [
    "CAMERA_ENTITIES",
    "ROW_ENTITIES",
    "colours",
    "default_blueprint",
    "eye_for_nodes",
    "static_styles",
]

FloatArray = NDArray[np.float64]

CAMERA_ENTITIES: dict[str, str] = {
    "cam_zed2_left": "world/camera/left",
    "cam_zed2_right": "world/camera/right",
}

# viridis at five stops (low N is dark violet, high N yellow)
_VIRIDIS = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float
)


def colours(values: FloatArray, lo: float, hi: float, alpha: int = 255) -> NDArray[np.uint8]:
    """Viridis colours of ``values`` on [lo, hi], shape (n, 4), uint8 RGBA (256-entry table)."""
    v = np.asarray(values, dtype=float)
    scale = 255.0 / (hi - lo) if hi > lo else 0.0
    idx = np.clip((v - lo) * scale, 0.0, 255.0)
    idx = np.where(np.isfinite(idx), idx, 0.0).astype(np.intp)
    table = _LUT if alpha == 255 else np.concatenate([_LUT[:, :3], np.full((256, 1), alpha)], 1)
    return table[idx].astype(np.uint8, copy=False)


def _viridis_lut() -> NDArray[np.uint8]:
    x = np.linspace(0.0, len(_VIRIDIS) - 1, 256)
    k = np.minimum(x.astype(int), len(_VIRIDIS) - 2)
    f = (x - k)[:, None]
    rgb = _VIRIDIS[k] * (1.0 - f) + _VIRIDIS[k + 1] * f
    return np.concatenate([np.round(rgb), np.full((256, 1), 255.0)], axis=1).astype(np.uint8)


_LUT = _viridis_lut()


def eye_for_nodes(positions: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Where the 3-D view's eye starts: beside the node cloud, looking at its centre.

    The eye stands on the -Y side of the cell and above it, so that the camera arm (at the
    origin), the nodes and the marker (on +X) are all in view and the path reads from the side.

    Args:
        positions: The nodes, shape (n, 3), in [m], world frame.

    Returns:
        ``(eye, target)``, each shape (3,), in [m].
    """
    p = np.asarray(positions, dtype=float)
    target = 0.5 * (p.min(axis=0) + p.max(axis=0))
    extent = float(np.ptp(p, axis=0).max())
    distance = max(2.5, 4.0 * extent)  # the arm's base and the marker too, not only the nodes
    direction = np.array([-0.15, -0.85, 0.5])
    eye = target + distance * direction / np.linalg.norm(direction)
    return eye, target


def default_blueprint(
    *, frames: bool = True, eye: tuple[FloatArray, FloatArray] | None = None
) -> rrb.Blueprint:
    """The layout sent with a recording, fitted to the run.

    Args:
        frames: Whether the run renders camera frames (the ``mujoco`` backend): then the two
            eyes' noisy and clean images and the σ plot get views; an analytic run has none,
            so it gets no empty panels.
        eye: ``(eye, target)`` of the 3-D view, in [m] (:func:`eye_for_nodes`); ``None`` leaves
            the viewer's automatic framing.

    Returns:
        The blueprint: the 3-D cell on the left; on the right the image tabs (with frames), the
        energy left, the energy per move, N and (with frames) σ; the time panel on ``iteration``.
    """
    import rerun.blueprint as rrb

    def eye_tabs(side: str) -> rrb.Tabs:
        origin = f"world/camera/{side}"
        return rrb.Tabs(
            rrb.Spatial2DView(
                name=f"{side} (noisy)",
                origin=origin,
                contents=["$origin/noisy", "$origin/noisy/marker"],
            ),
            rrb.Spatial2DView(name=f"{side} (clean)", origin=origin, contents="$origin/clean"),
        )

    eye_controls = None
    if eye is not None:
        position, target = eye
        eye_controls = rrb.EyeControls3D(
            position=[float(v) for v in position],
            look_target=[float(v) for v in target],
            eye_up=[0.0, 0.0, 1.0],
        )
    cell = rrb.Spatial3DView(
        name="cell",
        origin="world",
        contents=["+ $origin/**", "- world/camera/left/clean", "- world/camera/right/clean"],
        eye_controls=eye_controls,
    )
    plots: list[Any] = [
        rrb.TimeSeriesView(name="energy left [J]", origin="plots/energy_left"),
        rrb.TimeSeriesView(name="energy per move [J]", origin="plots/move_energy"),
        rrb.TimeSeriesView(name="N [frames]", origin="plots/N"),
    ]
    shares = [1.0, 1.0, 1.0]
    if frames:
        plots = [rrb.Horizontal(eye_tabs("left"), eye_tabs("right")), *plots]
        plots.append(rrb.TimeSeriesView(name="σ [DN]", origin="plots/sigma"))
        # a world with frames is the simulated one: its moves are measured, so the planner's
        # relative energy error per move exists
        plots.append(
            rrb.TimeSeriesView(
                name="planner's energy error", origin="plots/move/energy_model_error"
            )
        )
        shares = [2.0, *shares, 1.0, 1.0]
    return rrb.Blueprint(
        rrb.Horizontal(cell, rrb.Vertical(*plots, row_shares=shares), column_shares=[3, 2]),
        rrb.TimePanel(timeline="iteration"),
    )


#: The entities logged at every visit, buffered as columns: (row name, entity path, the name of
#: its ``rerun`` archetype).
ROW_ENTITIES: tuple[tuple[str, str, str], ...] = (
    ("visited", "world/nodes/visited", "Points3D"),
    ("surrogate", "world/nodes/surrogate", "Points3D"),
    ("explorable", "world/nodes/explorable", "Points3D"),
    ("best", "world/nodes/best", "Points3D"),
    ("path", "world/nodes/path", "LineStrips3D"),
    ("energy_left", "plots/energy_left", "Scalars"),
    ("move_model", "plots/move_energy/model", "Scalars"),
    ("move_measured", "plots/move_energy/measured", "Scalars"),
    ("model_error", "plots/move/energy_model_error", "Scalars"),
    ("tracking_error", "plots/move/tracking_error_rad", "Scalars"),
    ("settling", "plots/move/settling_s", "Scalars"),
    ("peak_current", "plots/move/peak_current_A", "Scalars"),
    ("saturated", "plots/move/saturated_s", "Scalars"),
    ("n_current", "plots/N/current", "Scalars"),
    ("n_best", "plots/N/best", "Scalars"),
    ("events", "events", "TextLog"),
)


def static_styles() -> dict[str, AsComponents]:
    """The static style of every node set and plot, by entity path (radii in [m], RGBA colours).

    Returns:
        Entity path -> the rerun archetype logged there once, static.
    """
    import rerun as rr

    return {
        "world/nodes/visited": rr.Points3D.from_fields(radii=0.012),
        "world/nodes/surrogate": rr.Points3D.from_fields(radii=0.004),
        "world/nodes/explorable": rr.Points3D.from_fields(radii=0.006, colors=[80, 170, 255, 70]),
        "world/nodes/best": rr.Points3D.from_fields(radii=0.02, colors=[255, 200, 0]),
        "world/nodes/path": rr.LineStrips3D.from_fields(radii=0.003, colors=[255, 255, 255]),
        "plots/energy_left": rr.SeriesLines(names="energy left [J]", colors=[40, 120, 200]),
        "plots/move_energy/model": rr.SeriesPoints(names="model [J]", colors=[40, 120, 200]),
        "plots/move_energy/measured": rr.SeriesPoints(names="measured [J]", colors=[230, 120, 30]),
        "plots/move/energy_model_error": rr.SeriesPoints(
            names="price / measured − 1", colors=[220, 50, 50]
        ),
        "plots/move/tracking_error_rad": rr.SeriesPoints(names="tracking error [rad]"),
        "plots/move/settling_s": rr.SeriesPoints(names="settling [s]"),
        "plots/move/peak_current_A": rr.SeriesPoints(names="peak current, any joint [A]"),
        "plots/move/saturated_s": rr.SeriesPoints(names="time at a drive limit [s]"),
        "plots/N/current": rr.SeriesLines(names="N at the node", colors=[120, 120, 120]),
        "plots/N/best": rr.SeriesLines(names="best N so far", colors=[230, 180, 0]),
        "plots/sigma/estimate": rr.SeriesLines(names="σ estimate", colors=[200, 60, 160]),
        "plots/sigma/true": rr.SeriesLines(names="σ true", colors=[90, 90, 90]),
    }
