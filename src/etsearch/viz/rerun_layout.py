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
    "blocked_sightlines",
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


def blocked_sightlines(eye: FloatArray, points: FloatArray, boxes: FloatArray) -> int:
    """How many of the segments from ``eye`` to ``points`` pass through one of ``boxes``.

    Args:
        eye: The eye, shape (3,), in [m].
        points: What should be seen, shape (n, 3), in [m].
        boxes: ``(lo, hi)`` corners of axis-aligned boxes, shape (k, 2, 3), in [m].
    """
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 2, 3)
    if boxes.shape[0] == 0:
        return 0
    e = np.asarray(eye, dtype=float)
    d = np.asarray(points, dtype=float) - e  # (n, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (boxes[None, :, 0, :] - e) / d[:, None, :]  # (n, k, 3)
        t2 = (boxes[None, :, 1, :] - e) / d[:, None, :]
    inside = (boxes[None, :, 0, :] <= e) & (e <= boxes[None, :, 1, :])  # a zero component
    parallel = d[:, None, :] == 0.0
    near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2)).max(axis=2)
    far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2)).min(axis=2)
    hit = (far >= np.maximum(near, 0.0)) & (near <= 1.0)
    return int(hit.any(axis=1).sum())


def eye_for_nodes(
    positions: FloatArray, boxes: FloatArray | None = None, landmarks: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """Where the 3-D view's eye starts: beside the node cloud, looking at its centre.

    The eye stands on the -Y side of the cell and above it, so that the camera arm (at the
    origin), the nodes and the marker (on +X) are all in view and the path reads from the side.
    Where one of the scene's ``boxes`` (a cabinet) stands in the way, the eye goes higher
    (looking down over it), then round the cloud, 20° at a time either way, to the first place
    from which no sight line (to the cloud's centre and corners and to the ``landmarks``)
    passes through a box, or else to the place with the fewest.

    Args:
        positions: The nodes, shape (n, 3), in [m], world frame.
        boxes: The scene's boxes as ``(lo, hi)`` corners, shape (k, 2, 3), in [m]
            (``SceneLogger.scene_boxes``); None or empty: the first place.
        landmarks: Other points to keep in sight, shape (m, 3), in [m] (the arm's base, the
            marker); the origin when None.

    Returns:
        ``(eye, target)``, each shape (3,), in [m].
    """
    p = np.asarray(positions, dtype=float)
    lo, hi = p.min(axis=0), p.max(axis=0)
    target = 0.5 * (lo + hi)
    extent = float(np.ptp(p, axis=0).max())
    distance = max(2.5, 4.0 * extent)  # the arm's base and the marker too, not only the nodes
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    seen = np.vstack([target, corners, np.zeros((1, 3)) if landmarks is None else landmarks])
    eyes = [target + distance * d / np.linalg.norm(d) for d in _eye_directions()]
    if boxes is None:
        return eyes[0], target
    best = (len(seen) + 1, eyes[0])
    for eye in eyes:
        blocked = blocked_sightlines(eye, seen, boxes)
        if blocked == 0:
            return eye, target
        if blocked < best[0]:
            best = (blocked, eye)
    return best[1], target


def _eye_directions() -> list[FloatArray]:
    """The eye's directions from the cloud, in the order tried: higher, then round the cloud."""
    directions = []
    for turn in (0, 20, -20, 40, -40, 60, -60, 90, -90, 120, -120, 150, -150, 180):
        for rise in (0.5, 0.9, 1.4):
            a = np.radians(turn)
            x = -0.15 * np.cos(a) + 0.85 * np.sin(a)  # (-0.15, -0.85) turned by `turn` degrees
            y = -0.15 * np.sin(a) - 0.85 * np.cos(a)
            directions.append(np.array([x, y, rise]))
    return directions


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
