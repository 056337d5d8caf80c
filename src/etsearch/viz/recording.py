"""Rerun recordings of search runs: ``etsearch run SCENARIO --record run.rrd``.

:class:`RerunRecorder` is a :class:`~etsearch.search.loop.SearchObserver`. It opens a file sink at
the start of the run and streams to it while the run goes (``RecordingStream.save``), so an
interrupted run leaves a readable file with what ran; it flushes and closes the file when the
run ends, and also when it raises (``on_finish(None)``). The default blueprint goes with the
file. The entity tree, the time lines and the blueprint are described in ``docs/recording.md``.

Time lines: ``iteration`` (a sequence: the number of moves made, the moves to the initial nodes
included, so 0 is the start node) and ``sim_time`` (a duration: seconds of physics, the
simulated moves' time with the MuJoCo backend, the model's settling times with the analytic
one).
"""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from etsearch.errors import ArgumentError, RecordingError
from etsearch.files import check_output_dir

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

    from etsearch.config.scenario import Scenario
    from etsearch.search.loop import PathRecord, SearchResult, SearchSetup
    from etsearch.search.policy import BasePolicy, Decision
    from etsearch.search.world import Frames, World
    from etsearch.viz.rerun_scene import SceneLogger

__all__ = [
    "CAMERA_ENTITIES",
    "RecordingError",
    "RerunRecorder",
    "check_record_path",
    "default_blueprint",
    "eye_for_nodes",
]

FloatArray = NDArray[np.float64]

#: MuJoCo camera name → entity path of its frustum.
CAMERA_ENTITIES: dict[str, str] = {
    "cam_zed2_left": "world/camera/left",
    "cam_zed2_right": "world/camera/right",
}

# viridis at five stops (low N is dark violet, high N yellow)
_VIRIDIS = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float
)


def check_record_path(path: str | Path) -> Path:
    """Check that a recording can be written to ``path``.

    Args:
        path: The ``.rrd`` file to write.

    Returns:
        The path.

    Raises:
        RecordingError: The suffix is not ``.rrd``, the path is a folder, or its parent folder
            does not exist or is not writable.
    """
    p = Path(path)
    if p.suffix != ".rrd":
        raise RecordingError(
            f"recording file {str(p)!r} must end in .rrd (the file the Rerun viewer opens)"
        )
    if p.is_dir():
        raise RecordingError(f"recording file {str(p)!r} is a folder; name a .rrd file")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise RecordingError(
            f"recording file {str(p)!r}: folder {str(parent)!r} does not exist; create it first"
        )
    try:  # a probe file, not os.access: that says yes to root on a read-only file system
        check_output_dir(parent, "recording folder")
    except ArgumentError as exc:
        raise RecordingError(f"recording file {str(p)!r}: {exc}") from exc
    return p


def _colours(values: FloatArray, lo: float, hi: float, alpha: int = 255) -> NDArray[np.uint8]:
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


class _Rows:
    """Rows of one entity and archetype, buffered for one ``send_columns``.

    Each row carries its times (``iteration`` as a sequence, ``sim_time`` as a duration in
    [s]) and a batch of ``length`` instances per field: an array (rows are concatenated) or a
    list (rows are joined); variable batch sizes are sent as partitions.
    """

    def __init__(self, entity: str, archetype: Any, timelines: tuple[str, ...]) -> None:
        self.entity = entity
        self.archetype = archetype
        self.timelines = timelines
        self.times: dict[str, list[float]] = {t: [] for t in timelines}
        self.fields: dict[str, list[Any]] = {}
        self.lengths: list[int] = []

    def add(self, times: dict[str, float], length: int = 1, **fields: Any) -> None:
        for t in self.timelines:
            self.times[t].append(times[t])
        for key, value in fields.items():
            self.fields.setdefault(key, []).append(value)
        self.lengths.append(int(length))

    def send(self, rec: rr.RecordingStream) -> None:
        import rerun as rr

        if not self.lengths:
            return
        indexes = [
            rr.TimeColumn(t, sequence=np.asarray(v, dtype=np.int64))
            if t == "iteration"
            else rr.TimeColumn(t, duration=np.asarray(v, dtype=float))
            for t, v in self.times.items()
        ]
        values = {
            key: np.concatenate([np.atleast_1d(v) for v in parts], axis=0)
            if isinstance(parts[0], np.ndarray)
            else [item for part in parts for item in part]
            for key, parts in self.fields.items()
        }
        columns = self.archetype.columns(**values)
        if any(n != 1 for n in self.lengths):
            columns = columns.partition(self.lengths)
        rec.send_columns(self.entity, indexes=indexes, columns=columns)
        self.times = {t: [] for t in self.timelines}
        self.fields = {}
        self.lengths = []


class RerunRecorder:
    """Writes a Rerun recording of one search run (a :class:`~etsearch.search.loop.SearchObserver`).

    The file sink opens at the start of the run. What each visit logs is buffered and sent in
    columns (one ``send_columns`` per entity) at most ``flush_s`` apart, at the end of the run,
    and when the run raises; so an exception loses nothing, and a killed process (no Python
    left to flush) loses at most the last ``flush_s`` of the run.

    Args:
        path: The ``.rrd`` file; checked at once (:func:`check_record_path`), written from the
            start of the run.
        trajectory_hz: Rate of the arm poses logged during each move, in [Hz]; 0 logs the poses
            at the nodes only.
        image_width: Frames wider than this are downscaled (area average) before they are
            JPEG-encoded, in [px]; None keeps the full size.
        jpeg_quality: JPEG quality of the logged frames, 1–100.
        flush_s: Longest wall time between two sends to the file, in [s], >= 0 (0: every visit).
        application_id: Rerun application id (the viewer groups recordings by it).

    Raises:
        RecordingError: ``path`` cannot be written, or an option is out of range.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        trajectory_hz: float = 30.0,
        image_width: int | None = 640,
        jpeg_quality: int = 85,
        flush_s: float = 1.0,
        application_id: str = "etsearch",
    ) -> None:
        self.path = check_record_path(path)
        if not trajectory_hz >= 0.0:
            raise RecordingError(f"trajectory_hz = {trajectory_hz} Hz; need >= 0")
        if image_width is not None and image_width < 16:
            raise RecordingError(f"image_width = {image_width} px; need >= 16 or None")
        if not 1 <= jpeg_quality <= 100:
            raise RecordingError(f"jpeg_quality = {jpeg_quality}; need 1..100")
        if not flush_s >= 0.0:
            raise RecordingError(f"flush_s = {flush_s} s; need >= 0")
        self.trajectory_hz = float(trajectory_hz)
        self.image_width = image_width
        self.jpeg_quality = int(jpeg_quality)
        self.flush_s = float(flush_s)
        self.application_id = application_id
        #: Number of visits logged so far.
        self.visits = 0
        #: Wall time spent inside the recorder's callbacks, in [s].
        self.busy_s = 0.0
        #: Part of ``busy_s`` spent pricing energy rows for the explorable set, in [s]: rows the
        #: policy's next decision reads from the cache instead (extra only after the last visit).
        self.rows_s = 0.0
        self._rec: rr.RecordingStream | None = None
        self._finished = False

    # --- SearchObserver --------------------------------------------------------------------------

    def on_start(self, setup: SearchSetup, world: World, policy: BasePolicy) -> None:
        """Open the file, log the static scene (geometry, frusta, initial nodes, plot styles)."""
        t0 = time.perf_counter()
        try:
            self._on_start(setup, world, policy)
        finally:
            self.busy_s += time.perf_counter() - t0

    def on_visit(
        self,
        record: PathRecord,
        iteration: int,
        world: World,
        policy: BasePolicy,
        decision: Decision | None,
    ) -> None:
        """Log the move that arrived (arm poses over ``sim_time``) and the state at the node."""
        t0 = time.perf_counter()
        try:
            self._on_visit(record, iteration, world, policy, decision)
        finally:
            self.busy_s += time.perf_counter() - t0

    def on_finish(self, result: SearchResult | None) -> None:
        """Log the outcome (or that the run was interrupted), flush and close the file."""
        t0 = time.perf_counter()
        try:
            self._on_finish(result)
        finally:
            self.busy_s += time.perf_counter() - t0

    def _on_start(self, setup: SearchSetup, world: World, policy: BasePolicy) -> None:
        import rerun as rr

        from etsearch.search.loop import analytic_world
        from etsearch.viz.rerun_scene import SceneLogger

        if self._rec is not None or self._finished:
            raise RecordingError("a RerunRecorder records one run; make a new one for the next")
        scenario = setup.scenario
        rec = rr.RecordingStream(self.application_id, recording_id=str(uuid.uuid4()))
        self._eye = eye_for_nodes(np.asarray(setup.positions))
        self._frames_layout = _takes_frames(world)
        blueprint = default_blueprint(frames=self._frames_layout, eye=self._eye)
        rec.save(self.path, default_blueprint=blueprint)
        self._rec = rec
        self._sim = _simulator(world)
        frames = getattr(world, "frames", None)
        if frames is not None and hasattr(frames, "rendered_eyes"):
            # show both eyes; each eye has its own noise stream, so the run does not change
            frames.rendered_eyes = ("left", "right")
        backend = "mujoco" if self._sim is not None else "analytic"
        rec.send_recording_name(f"{scenario.name} seed {scenario.seed} ({backend})")
        self._setup = setup
        self._positions = np.asarray(setup.positions, dtype=float)
        if self._sim is not None:
            cell = self._sim.cell
            self._qpos = np.array(self._sim.data.qpos)
        else:
            cell = _kinematic_cell(scenario)
            self._qpos = np.zeros(cell.model.nq)
            self._qpos[cell.tool_qpos] = cell.tool_home
        self._cam_qpos = np.asarray(cell.cam_qpos)
        # Only the camera arm moves; the tool arm holds its pose (never actuated).
        self._scene: SceneLogger = SceneLogger(
            cell.model, cameras=CAMERA_ENTITIES, joints=tuple(int(i) for i in cell.cam_qpos)
        )
        truth = analytic_world(scenario, setup).true_n
        self._n_range = (float(truth.min()), float(truth.max()))
        self._sim_time = 0.0
        self._last_node: int | None = None
        self._last_frames: Frames | None = None
        self._path: list[int] = []
        self._surrogate_positions = False
        self._last_send = time.perf_counter()
        self._poses: dict[str, list[Any]] = {"visit_t": [], "visit_i": [], "visit": []}
        self._poses |= {"traj_t": [], "traj": []}
        both = ("iteration", "sim_time")
        self._rows = {
            name: _Rows(entity, archetype, both)
            for name, entity, archetype in (
                ("visited", "world/nodes/visited", rr.Points3D),
                ("surrogate", "world/nodes/surrogate", rr.Points3D),
                ("explorable", "world/nodes/explorable", rr.Points3D),
                ("best", "world/nodes/best", rr.Points3D),
                ("path", "world/nodes/path", rr.LineStrips3D),
                ("energy_left", "plots/energy_left", rr.Scalars),
                ("move_model", "plots/move_energy/model", rr.Scalars),
                ("move_measured", "plots/move_energy/measured", rr.Scalars),
                ("model_error", "plots/move/energy_model_error", rr.Scalars),
                ("tracking_error", "plots/move/tracking_error_rad", rr.Scalars),
                ("settling", "plots/move/settling_s", rr.Scalars),
                ("peak_current", "plots/move/peak_current_A", rr.Scalars),
                ("saturated", "plots/move/saturated_s", rr.Scalars),
                ("n_current", "plots/N/current", rr.Scalars),
                ("n_best", "plots/N/best", rr.Scalars),
                ("events", "events", rr.TextLog),
            )
        }

        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._scene.log_geometry(rec)
        self._scene.log_static_poses(rec, self._qpos)
        cam = scenario.camera()
        self._camera = cam
        width, height = cam.resolution
        scale = 1.0 if self.image_width is None else min(1.0, self.image_width / width)
        self._pinhole_size = (round(width * scale), round(height * scale))
        for entity in CAMERA_ENTITIES.values():
            rec.log(entity, _pinhole(cam, self._pinhole_size), static=True)
        p = self._positions
        initial = np.asarray(setup.initial, dtype=np.int64)
        rec.log(
            "world/nodes/initial",
            rr.Points3D(
                p[initial],
                radii=0.015,
                colors=[230, 60, 60],
            ),
            static=True,
        )
        static: dict[str, Any] = {
            "world/nodes/visited": rr.Points3D.from_fields(radii=0.012),
            "world/nodes/surrogate": rr.Points3D.from_fields(radii=0.004),
            "world/nodes/explorable": rr.Points3D.from_fields(
                radii=0.006, colors=[80, 170, 255, 70]
            ),
            "world/nodes/best": rr.Points3D.from_fields(radii=0.02, colors=[255, 200, 0]),
            "world/nodes/path": rr.LineStrips3D.from_fields(radii=0.003, colors=[255, 255, 255]),
            "plots/energy_left": rr.SeriesLines(names="energy left [J]", colors=[40, 120, 200]),
            "plots/move_energy/model": rr.SeriesPoints(names="model [J]", colors=[40, 120, 200]),
            "plots/move_energy/measured": rr.SeriesPoints(
                names="measured [J]", colors=[230, 120, 30]
            ),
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
        for entity, style in static.items():
            rec.log(entity, style, static=True)
        self._rows["events"].add(
            {"iteration": 0, "sim_time": 0.0},
            text=[
                f"start: scenario {scenario.name}, seed {scenario.seed}, {backend} backend, "
                f"{p.shape[0]} nodes, policy {scenario.policy.name}, "
                f"E_bound {scenario.energy.e_bound:.4g} J"
            ],
            level=["INFO"],
        )
        del policy

    def _on_visit(
        self,
        record: PathRecord,
        iteration: int,
        world: World,
        policy: BasePolicy,
        decision: Decision | None,
    ) -> None:
        rec = self._rec
        if rec is None:
            return
        node = int(record.index)
        step = self.visits
        self.visits += 1
        self._log_move(node, record, world)
        times = {"iteration": step, "sim_time": self._sim_time}
        self._poses["visit_i"].append(step)
        self._poses["visit_t"].append(self._sim_time)
        self._poses["visit"].append(self._scene.compute(self._node_qpos(node)))
        self._path.append(node)
        self._log_nodes(rec, times, record, policy)
        rows = self._rows
        rows["energy_left"].add(times, scalars=np.array([record.energy_left_J]))
        if record.energy_model_J is not None:
            rows["move_model"].add(times, scalars=np.array([record.energy_model_J]))
        if record.energy_measured_J is not None:
            rows["move_measured"].add(times, scalars=np.array([record.energy_measured_J]))
        for name, value in (
            ("model_error", record.energy_model_error),
            ("tracking_error", record.tracking_error_rad),
            ("settling", record.settling_s),
            ("peak_current", max(record.peak_current_A) if record.peak_current_A else None),
            ("saturated", record.saturated_s),
        ):
            if value is not None:
                rows[name].add(times, scalars=np.array([float(value)]))
        rows["n_current"].add(times, scalars=np.array([record.N]))
        rows["n_best"].add(times, scalars=np.array([min(policy.explored.values())]))
        text = (
            f"{record.phase} visit {step}: node {node}, N = {record.N:.4g}, "
            f"{record.move_energy_J:.4g} J spent, {record.energy_left_J:.4g} J left"
        )
        if decision is not None:
            text += (
                f" (search iteration {iteration}, N̂ = {decision.value:.4g}, "
                f"{decision.n_explorable} explorable)"
            )
        rows["events"].add(times, text=[text], level=["INFO"])
        self._last_node = node
        measurements = world.measurements
        frames = measurements[-1].frames if measurements else None
        if frames is not None:
            self._log_frames(rec, times, node, frames)
            summary = measurements[-1].summary
            if summary is not None and "marker_detected" in summary:
                self._log_marker(rec, summary)
        if time.perf_counter() - self._last_send >= self.flush_s:
            self._send()

    def _on_finish(self, result: SearchResult | None) -> None:
        rec = self._rec
        if rec is None or self._finished:
            return
        self._finished = True
        times = {"iteration": max(self.visits - 1, 0), "sim_time": self._sim_time}
        try:
            if result is None:
                self._rows["events"].add(
                    times, text=["interrupted: the run raised"], level=["ERROR"]
                )
            else:
                self._rows["events"].add(
                    times,
                    text=[
                        f"finish: {result.stop_reason} after {result.iterations} iterations; "
                        f"final node {result.final_node}, N = {result.final_N:.4g} "
                        f"(true {result.final_true_N:.4g}, global minimum "
                        f"{result.global_min_N:.4g}); {result.energy_used_J:.4g} J used"
                    ],
                    level=["INFO"],
                )
            self._send()
        finally:
            self.close()

    def flush(self) -> None:
        """Send the buffered rows and wait until the file has them."""
        if self._rec is not None:
            self._send()
            self._rec.flush(timeout_sec=30.0)

    def close(self) -> None:
        """Flush the recording and close the file (safe to call twice)."""
        rec, self._rec = self._rec, None
        self._finished = True
        if rec is not None:
            rec.flush(timeout_sec=30.0)
            rec.disconnect()

    # --- pieces --------------------------------------------------------------------------------

    def _send(self) -> None:
        """Send every buffered row to the file."""
        import rerun as rr

        from etsearch.viz.rerun_scene import ScenePoses

        rec = self._rec
        if rec is None:
            return
        buf = self._poses
        if buf["traj"]:
            self._scene.send_poses(
                rec,
                ScenePoses.concat(buf["traj"]),
                [rr.TimeColumn("sim_time", duration=np.concatenate(buf["traj_t"]))],
            )
        if buf["visit"]:
            self._scene.send_poses(
                rec,
                ScenePoses.concat(buf["visit"]),
                [
                    rr.TimeColumn("iteration", sequence=np.asarray(buf["visit_i"])),
                    rr.TimeColumn("sim_time", duration=np.asarray(buf["visit_t"])),
                ],
            )
        for values in buf.values():
            values.clear()
        for rows in self._rows.values():
            rows.send(rec)
        self._last_send = time.perf_counter()

    def _node_qpos(self, node: int) -> FloatArray:
        if self._sim is not None:
            return np.array(self._sim.data.qpos)
        q = self._qpos.copy()
        q[self._cam_qpos] = self._setup.configurations[node]
        return q

    def _log_move(self, node: int, record: PathRecord, world: World) -> None:
        """Advance ``sim_time`` by the move that arrived at ``node``; keep its poses on the way."""
        source = self._last_node
        if source is None or record.phase == "start":
            return
        if self._sim is not None:
            moves = world.moves
            move = moves[-1] if moves else None
            if move is None:
                self._sim_time += float(record.settling_s or 0.0)
                return
            times, q_cam, duration = move.trajectory_t, move.trajectory_q, move.sim_time_s
            if self.trajectory_hz > 0.0 and times.size:
                keep = _decimate(times, self.trajectory_hz)
                times, q_cam = times[keep], q_cam[keep]
            else:
                times = np.zeros(0)
        else:
            times, q_cam, duration = self._designed_move(source, node)
        if times.size:
            q = np.repeat(self._qpos[None, :], times.size, axis=0)
            q[:, self._cam_qpos] = q_cam
            self._poses["traj_t"].append(self._sim_time + times)
            self._poses["traj"].append(self._scene.compute(q))
        self._sim_time += float(duration)

    def _designed_move(self, source: int, target: int) -> tuple[FloatArray, FloatArray, float]:
        """The designed joint response of an analytic move up to its end.

        Eqs. 47–49 for the delayed step, the loop's response to the minimum-jerk reference for
        the smooth one.
        """
        from etsearch.dynamics.trajectory import joint_response

        rows = self._setup.rows
        q = self._setup.configurations
        model = rows.model
        dq = q[target] - q[source]
        if model.smooth:
            # The smooth reference's duration depends on the drive limits: ask the model.
            planned = model.energies(q[source], q[target])
            scale, settle = float(planned.scale_s[0]), float(planned.duration_s[0])
        else:
            scale, settle = _move_timing(rows, source, target)
        if self.trajectory_hz <= 0.0 or settle <= 0.0:
            return np.zeros(0), np.zeros((0, 6)), settle
        times = np.arange(0.0, settle, 1.0 / self.trajectory_hz)
        smooth = model.profile(scale).smooth if model.smooth else None
        if smooth is not None:
            return times, q[source] + np.multiply.outer(smooth.designed(times), dq), settle
        resp = joint_response(times, dq, model.settings.tau_in, scale)
        return times, q[source] + resp.q, settle

    def _log_nodes(
        self,
        rec: rr.RecordingStream,
        times: dict[str, float],
        record: PathRecord,
        policy: BasePolicy,
    ) -> None:
        p = self._positions
        lo, hi = self._n_range
        rows = self._rows
        idx = np.fromiter(policy.explored, dtype=np.int64)
        vals = np.fromiter(policy.explored.values(), dtype=float)
        rows["visited"].add(times, idx.size, positions=p[idx], colors=_colours(vals, lo, hi))
        estimate = policy.surrogate()
        if estimate is not None:
            if not self._surrogate_positions:  # the nodes never move: positions once, static
                import rerun as rr

                rec.log("world/nodes/surrogate", rr.Points3D.from_fields(positions=p), static=True)
                self._surrogate_positions = True
            rows["surrogate"].add(times, p.shape[0], colors=_colours(estimate, lo, hi))
        misses, t0 = policy.rows.misses, time.perf_counter()
        mask, _, _ = policy.explorable(record.index, record.energy_left_J)
        if policy.rows.misses != misses:  # a row the next decision would have priced anyway
            self.rows_s += time.perf_counter() - t0
        rows["explorable"].add(times, int(mask.sum()), positions=p[mask])
        best = int(idx[np.lexsort((idx, vals))[0]])
        rows["best"].add(
            times,
            positions=p[best][None, :],
            labels=[f"best: node {best}, N = {policy.explored[best]:.3g}"],
        )
        rows["path"].add(times, strips=[p[self._path]])

    def _log_frames(
        self, rec: rr.RecordingStream, times: dict[str, float], node: int, frames: Frames
    ) -> None:
        """Log the frames of the last measurement when they are new and taken at ``node``."""
        import rerun as rr

        if frames is self._last_frames or int(frames.node) != node:
            return
        self._last_frames = frames
        if not self._frames_layout:  # frames from a world that was not expected to render
            rec.send_blueprint(default_blueprint(frames=True, eye=self._eye))
            self._frames_layout = True
        rec.set_time("iteration", sequence=int(times["iteration"]))
        rec.set_time("sim_time", duration=float(times["sim_time"]))
        for side in ("left", "right"):
            entity = f"world/camera/{side}"
            for kind, images in (("clean", frames.clean), ("noisy", frames.noisy)):
                image = images.get(side)
                if image is None:
                    continue
                jpeg, size = self._encode(np.asarray(image))
                if size != self._pinhole_size:
                    self._pinhole_size = size
                    for e in CAMERA_ENTITIES.values():
                        rec.log(e, _pinhole(self._camera, size), static=True)
                rec.log(f"{entity}/{kind}", rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))
        for name, value in (("estimate", frames.sigma_estimate), ("true", frames.sigma_true)):
            if value is not None:
                rec.log(f"plots/sigma/{name}", rr.Scalars(float(value)))

    def _log_marker(self, rec: rr.RecordingStream, summary: Mapping[str, Any]) -> None:
        """The detected centre on both noisy images and the triangulated point in 3-D.

        ``world/camera/{left,right}/noisy/marker``: the detected centre (u, v), scaled to the
        logged image's size; ``world/marker/estimate``: the triangulated position, in [m];
        ``world/marker/truth``: the disk face's true centre. Where the marker is not observable
        the centres and the estimate are cleared, so no stale point stays on screen.
        """
        import rerun as rr

        scale = self._pinhole_size[0] / float(self._camera.resolution[0])
        eyes = summary.get("marker_eyes") or {}
        for side in ("left", "right"):
            entity = f"world/camera/{side}/noisy/marker"
            det = eyes.get(side) or {}
            if det.get("detected"):
                centre = [[float(det["u"]) * scale, float(det["v"]) * scale]]
                rec.log(entity, rr.Points2D(centre, radii=[2.0], colors=[[0, 255, 0]]))
            else:
                rec.log(entity, rr.Clear(recursive=False))
        truth = summary.get("marker_truth")
        if truth is not None:
            rec.log("world/marker/truth", rr.Points3D([truth], radii=[0.004], colors=[[255, 0, 0]]))
        position = summary.get("marker_position")
        if position is not None:
            label = f"error {1e3 * float(summary['marker_error_m']):.2f} mm"
            rec.log(
                "world/marker/estimate",
                rr.Points3D([position], radii=[0.006], colors=[[0, 255, 0]], labels=[label]),
            )
        else:
            rec.log("world/marker/estimate", rr.Clear(recursive=False))

    def _encode(self, image: NDArray[np.uint8]) -> tuple[bytes, tuple[int, int]]:
        """Downscale (area average) and JPEG-encode an RGB frame; the bytes and (width, height)."""
        import cv2

        rgb = image if image.ndim == 3 else np.repeat(image[..., None], 3, axis=2)
        img: NDArray[np.uint8] = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
        h, w = img.shape[:2]
        if self.image_width is not None and w > self.image_width:
            nh = max(1, round(h * self.image_width / w))
            img = np.asarray(
                cv2.resize(img, (self.image_width, nh), interpolation=cv2.INTER_AREA), np.uint8
            )
            h, w = img.shape[:2]
        ok, buf = cv2.imencode(
            ".jpg", img[..., ::-1], [int(cv2.IMWRITE_JPEG_QUALITY), self.jpeg_quality]
        )
        if not ok:
            raise RecordingError(f"JPEG encoding of a {w}×{h} frame failed")
        return buf.tobytes(), (w, h)


def _takes_frames(world: object) -> bool:
    """Whether the world renders camera frames at every node (a :class:`FrameTaker`)."""
    from etsearch.sim.frames import FrameTaker

    return isinstance(getattr(world, "frames", None), FrameTaker)


def _simulator(world: object) -> Any:
    """The world's MuJoCo simulator (``world.sim`` with a model, data and cell), or None."""
    sim = getattr(world, "sim", None)
    if sim is None or not all(hasattr(sim, a) for a in ("model", "data", "cell")):
        return None
    return sim


def _kinematic_cell(scenario: Scenario) -> Any:
    """The scenario's MuJoCo cell, for the link poses of the analytic backend."""
    from etsearch.sim.cell import build_cell

    return build_cell(
        scenario.cell_layout(),
        scenario.motors(),
        resolution=scenario.robot.resolution,
    )


def _pinhole(cam: Any, size: tuple[int, int]) -> Any:
    """The Pinhole of an eye of ``cam`` for images of ``size`` = (width, height) in [px]."""
    from etsearch.viz.rerun_scene import camera_pinhole

    return camera_pinhole(
        size[0],
        size[1],
        focal_length=cam.focal_length,
        sensor_width=cam.sensor_width,
        sensor_height=cam.sensor_height,
    )


def _move_timing(rows: Any, source: int, target: int) -> tuple[float, float]:
    """τ_delay and settling time of the model's move, in [s], without pricing its energy.

    The speed-limit rule of :meth:`etsearch.dynamics.energy.EnergyModel.energies`: a move whose peak
    joint speed would pass a limit is slowed to the smallest τ_delay on the 5 % ladder that
    respects it (``speed_limit: time_scale``). The peak speed falls about as 1/τ_delay, so the
    search starts at the rung that rule predicts and steps from there (two or three unit
    responses instead of one per rung).
    """
    from etsearch.dynamics.energy import TIME_SCALE_LADDER

    model = rows.model
    s = model.settings
    q = rows.configurations
    dq = np.abs(q[target] - q[source])
    if not np.any(dq > 0.0):
        return float(s.tau_delay), 0.0
    prof = model.profile()
    ratio = float((dq / np.asarray(model.robot.max_speed, dtype=float)).max())
    tau = prof.tau_delay
    if s.speed_limit == "time_scale" and ratio * prof.peak_speed > 1.0 + 1e-12:
        start = s.tau_delay if s.tau_delay > 0.0 else s.tau_in

        def ok(k: int) -> bool:
            return bool(model.profile(start * TIME_SCALE_LADDER**k).peak_speed * ratio <= 1.0)

        # peak speed × τ_delay is nearly constant: start next to the answer, then step
        k = max(0, math.floor(math.log(ratio * model.profile(start).peak_speed, TIME_SCALE_LADDER)))
        k = min(k, 2000)
        if ok(k):
            while k > 0 and ok(k - 1):
                k -= 1
        else:
            while k < 2000 and not ok(k + 1):
                k += 1
            k += 1
        tau = start * TIME_SCALE_LADDER**k
    return float(tau), float(model.profile(tau).settling_s)


def _decimate(times: FloatArray, rate_hz: float) -> NDArray[np.int64]:
    """Indices of ``times`` about 1/rate_hz apart, the first and last included."""
    t = np.asarray(times, dtype=float)
    slots = np.floor((t - t[0]) * rate_hz + 1e-9).astype(np.int64)
    keep = np.flatnonzero(np.diff(slots, prepend=-1) > 0)
    return np.unique(np.append(keep, t.size - 1))
