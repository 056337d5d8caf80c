"""Rerun recordings of search runs: ``etsearch run SCENARIO --record run.rrd``.

:class:`RerunRecorder` is a :class:`~etsearch.search.loop.SearchObserver`. It opens a file sink at
the start of the run and streams to it while the run goes (``RecordingStream.save``); it
flushes and closes the file when the run ends, and also when it raises (``on_finish(None)``).
The stream goes to a temporary file beside the target (:attr:`RerunRecorder.writing_path`),
renamed onto the target only when the run finished, so a symlink at the target is replaced,
never followed, and a failed or interrupted run leaves the previous recording whole; an
interrupted run's readable recording of what ran is renamed to ``NAME.partial.rrd``
(:attr:`RerunRecorder.partial_path`). The default blueprint goes with the file. The entity tree,
the time lines and the blueprint are described in ``docs/recording.md``.

Time lines: ``iteration`` (a sequence: the number of moves made, the moves to the initial nodes
included, so 0 is the start node) and ``sim_time`` (a duration: seconds of physics, the
simulated moves' time with the MuJoCo backend, the model's settling times with the analytic
one).
"""

from __future__ import annotations

import time
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from etsearch.errors import RecordingError
from etsearch.files import temporary_name
from etsearch.viz.recorded_moves import decimate, designed_move
from etsearch.viz.rerun_columns import ColumnRows
from etsearch.viz.rerun_images import encode_frame, eye_pinhole, log_marker
from etsearch.viz.rerun_layout import (
    CAMERA_ENTITIES,
    ROW_ENTITIES,
    colours,
    default_blueprint,
    eye_for_nodes,
    static_styles,
)
from etsearch.viz.rrd_files import check_record_path, move_into_place

#: Length of the arrow drawn along each visited pose's optical axis, in [m].
AXIS_ARROW_M = 0.12

if TYPE_CHECKING:
    import rerun as rr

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
        #: Where the stream goes while the run goes: a temporary file beside :attr:`path`.
        self.writing_path = temporary_name(self.path)
        #: Where an interrupted run's recording goes: ``NAME.partial.rrd`` beside :attr:`path`.
        self.partial_path = self.path.with_name(f"{self.path.stem}.partial.rrd")
        self._complete = False
        #: Why the recording of a finished run could not be written (a full disk), else None.
        #: ``on_finish`` keeps the error here instead of raising it, so the run's result is
        #: still returned and saved; the caller reports it (``etsearch run`` exits 2).
        self.error: RecordingError | None = None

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
        """Log the outcome (or that the run was interrupted), flush and close the file.

        A file that cannot be written whole is kept as :attr:`error`, not raised.
        """
        t0 = time.perf_counter()
        try:
            self._on_finish(result)
        finally:
            self.busy_s += time.perf_counter() - t0

    def _on_start(self, setup: SearchSetup, world: World, policy: BasePolicy) -> None:
        if self._rec is not None or self._finished:
            raise RecordingError("a RerunRecorder records one run; make a new one for the next")
        self._sim = _simulator(world)
        self._prepare(setup)  # the scene first: the view's eye keeps clear of its boxes
        rec = self._open(setup, world)
        self._log_static(rec, setup)
        self._log_start_event(setup)
        del policy

    def _open(self, setup: SearchSetup, world: World) -> rr.RecordingStream:
        """Open the file sink with the blueprint fitted to the run, and name the recording."""
        import rerun as rr

        scenario = setup.scenario
        rec = rr.RecordingStream(self.application_id, recording_id=str(uuid.uuid4()))
        landmarks = self._scene.body_positions(("cam_base", "cam_link2", "marker"))
        self._eye = eye_for_nodes(setup.positions, self._scene.scene_boxes(), landmarks)
        self._frames_layout = _takes_frames(world)
        blueprint = default_blueprint(frames=self._frames_layout, eye=self._eye)
        rec.save(self.writing_path, default_blueprint=blueprint)
        self._rec = rec
        frames = getattr(world, "frames", None)
        if frames is not None and hasattr(frames, "rendered_eyes"):
            # show both eyes; each eye has its own noise stream, so the run does not change
            frames.rendered_eyes = ("left", "right")
        world.keep_frames(1)  # a world that drops its frames keeps the newest (read per visit)
        rec.send_recording_name(f"{scenario.name} seed {scenario.seed} ({self._backend})")
        return rec

    @property
    def _backend(self) -> str:
        return "mujoco" if self._sim is not None else "analytic"

    def _prepare(self, setup: SearchSetup) -> None:
        """The cell's resting pose, the scene logger, the colour range and empty buffers."""
        from etsearch.search.loop import analytic_world
        from etsearch.viz.rerun_scene import SceneLogger

        scenario = setup.scenario
        self._setup = setup
        self._positions = np.asarray(setup.positions, dtype=float)
        rotations = setup.nodes.realistic_rotations
        self._axes = None if rotations is None else np.ascontiguousarray(rotations[:, :, 0])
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
        self._reset_buffers()

    def _reset_buffers(self) -> None:
        """The run's state before its first visit: time, path and the buffered rows."""
        import rerun as rr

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
            name: ColumnRows(entity, getattr(rr, archetype), both)
            for name, entity, archetype in ROW_ENTITIES
        }

    def _log_static(self, rec: rr.RecordingStream, setup: SearchSetup) -> None:
        """The static scene: geometry, resting poses, the eyes' frusta, initial nodes, styles."""
        import rerun as rr

        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._scene.log_geometry(rec)
        self._scene.log_static_poses(rec, self._qpos)
        cam = setup.scenario.camera()
        self._camera = cam
        width, height = cam.resolution
        scale = 1.0 if self.image_width is None else min(1.0, self.image_width / width)
        self._pinhole_size = (round(width * scale), round(height * scale))
        for entity in CAMERA_ENTITIES.values():
            rec.log(entity, eye_pinhole(cam, self._pinhole_size), static=True)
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
        for entity, style in static_styles().items():
            rec.log(entity, style, static=True)

    def _log_start_event(self, setup: SearchSetup) -> None:
        scenario = setup.scenario
        self._rows["events"].add(
            {"iteration": 0, "sim_time": 0.0},
            text=[
                f"start: scenario {scenario.name}, seed {scenario.seed}, {self._backend} backend, "
                f"{self._positions.shape[0]} nodes, policy {scenario.policy.name}, "
                f"E_bound {scenario.energy.e_bound:.4g} J"
            ],
            level=["INFO"],
        )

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
        self._log_scalars(times, record, policy)
        self._log_visit_event(times, step, node, record, iteration, decision)
        self._last_node = node
        self._log_measurement(rec, times, node, world)
        if time.perf_counter() - self._last_send >= self.flush_s:
            self._send()

    def _log_scalars(self, times: dict[str, float], record: PathRecord, policy: BasePolicy) -> None:
        """The plots of a visit: energy left, the move's figures, N at the node and the best N."""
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

    def _log_visit_event(
        self,
        times: dict[str, float],
        step: int,
        node: int,
        record: PathRecord,
        iteration: int,
        decision: Decision | None,
    ) -> None:
        text = (
            f"{record.phase} visit {step}: node {node}, N = {record.N:.4g}, "
            f"{record.move_energy_J:.4g} J spent, {record.energy_left_J:.4g} J left"
        )
        if decision is not None:
            text += (
                f" (search iteration {iteration}, N̂ = {decision.value:.4g}, "
                f"{decision.n_explorable} explorable)"
            )
        self._rows["events"].add(times, text=[text], level=["INFO"])

    def _log_measurement(
        self, rec: rr.RecordingStream, times: dict[str, float], node: int, world: World
    ) -> None:
        """The frames of the last measurement and the marker found in them, when there are."""
        measurements = world.measurements
        frames = measurements[-1].frames if measurements else None
        if frames is not None:
            self._log_frames(rec, times, node, frames)
            summary = measurements[-1].summary
            if summary is not None and "marker_detected" in summary:
                scale = self._pinhole_size[0] / float(self._camera.resolution[0])
                log_marker(rec, summary, scale)

    def _on_finish(self, result: SearchResult | None) -> None:
        rec = self._rec
        if rec is None or self._finished:
            return
        self._finished = True
        times = {"iteration": max(self.visits - 1, 0), "sim_time": self._sim_time}
        self._complete = result is not None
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
            try:
                self.close()
            except RecordingError as exc:  # the run itself is whole: let its result be saved
                self.error = exc

    def flush(self) -> None:
        """Send the buffered rows and wait until the file has them."""
        if self._rec is not None:
            self._send()
            self._rec.flush(timeout_sec=30.0)

    def close(self) -> None:
        """Flush the recording, close the file and rename it into place (safe to call twice).

        After a finished run (``on_finish`` with a result) the file replaces :attr:`path`;
        otherwise it becomes :attr:`partial_path` and :attr:`path` is left as it was.

        Raises:
            RecordingError: The file of a finished run could not be written (a full disk, a
                quota); the previous recording at :attr:`path` is left whole and the temporary
                file removed.
        """
        rec, self._rec = self._rec, None
        self._finished = True
        if rec is None:
            return
        try:
            rec.flush(timeout_sec=30.0)
            rec.disconnect()
        finally:
            target = self.path if self._complete else self.partial_path
            move_into_place(self.writing_path, target, check=self._complete)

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
                keep = decimate(times, self.trajectory_hz)
                times, q_cam = times[keep], q_cam[keep]
            else:
                times = np.zeros(0)
        else:
            times, q_cam, duration = designed_move(self._setup, source, node, self.trajectory_hz)
        if times.size:
            q = np.repeat(self._qpos[None, :], times.size, axis=0)
            q[:, self._cam_qpos] = q_cam
            self._poses["traj_t"].append(self._sim_time + times)
            self._poses["traj"].append(self._scene.compute(q))
        self._sim_time += float(duration)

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
        rows["visited"].add(times, idx.size, positions=p[idx], colors=colours(vals, lo, hi))
        estimate = policy.surrogate()
        if estimate is not None:
            if not self._surrogate_positions:  # the nodes never move: positions once, static
                import rerun as rr

                rec.log("world/nodes/surrogate", rr.Points3D.from_fields(positions=p), static=True)
                self._surrogate_positions = True
            rows["surrogate"].add(times, p.shape[0], colors=colours(estimate, lo, hi))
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
        if self._axes is not None:  # a pose grid: where each visited pose looked
            import rerun as rr

            rec.set_time("iteration", sequence=int(times["iteration"]))
            rec.set_time("sim_time", duration=float(times["sim_time"]))
            seen = np.asarray(self._path, dtype=np.int64)
            rec.log(
                "world/nodes/axes",
                rr.Arrows3D(origins=p[seen], vectors=AXIS_ARROW_M * self._axes[seen]),
            )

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
                jpeg, size = encode_frame(np.asarray(image), self.image_width, self.jpeg_quality)
                if size != self._pinhole_size:
                    self._pinhole_size = size
                    for e in CAMERA_ENTITIES.values():
                        rec.log(e, eye_pinhole(self._camera, size), static=True)
                rec.log(f"{entity}/{kind}", rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))
        for name, value in (("estimate", frames.sigma_estimate), ("true", frames.sigma_true)):
            if value is not None:
                rec.log(f"plots/sigma/{name}", rr.Scalars(float(value)))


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
