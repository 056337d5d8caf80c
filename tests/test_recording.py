"""Rerun recordings: the file reads back with the SDK's reader, with the entities and times."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader
from rerun.error_utils import RerunWarning

from etsearch import load_scenario, scenario_path
from etsearch.bench.record import bench_record
from etsearch.cli.app import main
from etsearch.search.baselines import make_policy
from etsearch.search.loop import SearchSetup, analytic_world, run_search, setup_search
from etsearch.search.policy import PaperPolicy, idw_estimate
from etsearch.search.world import AnalyticWorld, Measurement, MoveOutcome
from etsearch.viz.recording import (
    RecordingError,
    RerunRecorder,
    check_record_path,
    default_blueprint,
    eye_for_nodes,
)
from etsearch.viz.rerun_layout import blocked_sightlines
from etsearch.viz.rerun_scene import SceneLogger

OVERRIDES = ["space.grid_resolution=0.06", "policy.max_iterations=5"]


@cache
def _scenario(extra: Sequence[str] = ()) -> Any:
    return load_scenario(scenario_path("paper_fig22"), [*OVERRIDES, *extra])


@cache
def _setup() -> SearchSetup:
    return setup_search(_scenario())


def _read(path: Path) -> dict[str, list[dict[str, Any]]]:
    """Every chunk of the file's recording, by entity: static flag, timelines, columns, rows."""
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1
    out: dict[str, list[dict[str, Any]]] = {}
    for chunk in reader.stream().collect().stream():
        batch = chunk.to_record_batch()
        out.setdefault(chunk.entity_path, []).append(
            {
                "static": chunk.is_static,
                "timelines": set(chunk.timeline_names),
                "columns": set(batch.schema.names),
                "batch": batch,
            }
        )
    return out


def _times(chunks: list[dict[str, Any]], timeline: str) -> np.ndarray:
    """The values of a time line over the chunks, sorted; durations in [s]."""
    values = []
    for c in chunks:
        if timeline in c["columns"]:
            v = np.asarray(c["batch"].column(timeline).to_numpy(zero_copy_only=False))
            if np.issubdtype(v.dtype, np.timedelta64):
                v = v.astype("timedelta64[ns]").astype(np.int64) * 1e-9
            values.append(v)
    return np.sort(np.concatenate(values)) if values else np.zeros(0)


def _has(chunks: list[dict[str, Any]], column: str, *, static: bool | None = None) -> bool:
    return any(column in c["columns"] and (static is None or c["static"] == static) for c in chunks)


# --- the path and its errors ---------------------------------------------------------------------


def test_check_record_path(tmp_path: Path) -> None:
    assert check_record_path(tmp_path / "a.rrd") == tmp_path / "a.rrd"
    with pytest.raises(RecordingError, match=r"must end in \.rrd"):
        check_record_path(tmp_path / "a.txt")
    with pytest.raises(RecordingError, match="does not exist"):
        check_record_path(tmp_path / "missing" / "a.rrd")
    (tmp_path / "d.rrd").mkdir()
    with pytest.raises(RecordingError, match="is a folder"):
        check_record_path(tmp_path / "d.rrd")
    with pytest.raises(RecordingError, match="jpeg_quality"):
        RerunRecorder(tmp_path / "a.rrd", jpeg_quality=0)


def test_cli_bad_record_path_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["run", str(scenario_path("paper_fig22")), "--out", str(tmp_path), "--no-plot"]
    with pytest.raises(SystemExit) as exc:
        main([*args, "--record", str(tmp_path / "run.mp4")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "must end in .rrd" in err[0]
    assert not (tmp_path / "result.json").exists()  # checked before any work


def test_cli_run_record_writes_a_recording(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    overrides = [arg for o in OVERRIDES for arg in ("--set", o)]
    args = ["run", str(scenario_path("paper_fig22")), *overrides, "--out", str(tmp_path)]
    with pytest.raises(SystemExit) as exc:
        main([*args, "--no-plot", "--record", str(path)])
    assert exc.value.code == 0
    result = json.loads((tmp_path / "result.json").read_text())
    visits = _times(_read(path)["/plots/N/current"], "iteration")
    np.testing.assert_array_equal(visits, np.arange(len(result["path"])))


# --- a real short analytic run, read back ---------------------------------------------------------


def test_analytic_run_reads_back_with_entities_and_times(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    scenario = _scenario()
    result = run_search(scenario, setup=_setup(), observer=RerunRecorder(path))
    visits = len(result.path)
    reader = RrdReader(path)
    assert len(reader.blueprints()) == 1  # the default blueprint went with the recording
    assert reader.recordings()[0].application_id == "etsearch"
    ent = _read(path)

    # the arms: geometry once, static, under each body; link poses over both time lines
    link = "/world/cell/camera_arm/cam_link2"
    assert _has(ent[f"{link}/capsules"], "Capsules3D:radii", static=True)
    assert _has(ent["/world/cell/camera_arm/cam_link1/boxes"], "Boxes3D:half_sizes", static=True)
    assert _has(ent["/world/cell/scene/marker/cylinders"], "Cylinders3D:radii", static=True)
    assert _has(ent["/world/cell/tool_arm/tool_base"], "Transform3D:translation", static=True)
    assert _has(ent[link], "Transform3D:quaternion", static=False)
    np.testing.assert_array_equal(_times(ent[link], "iteration"), np.arange(visits))
    # poses along the designed responses: many more samples on sim_time than visits
    sim = _times(ent[link], "sim_time")
    assert sim.size > 3 * visits and np.all(np.diff(sim) >= 0)

    # the camera: pinhole at the Zed-2 intrinsics, pose over time
    for side in ("left", "right"):
        chunks = ent[f"/world/camera/{side}"]
        pinhole = next(c for c in chunks if "Pinhole:image_from_camera" in c["columns"])
        assert pinhole["static"]
        res = pinhole["batch"].column("Pinhole:resolution").to_pylist()[0][0]
        assert res == pytest.approx([640, 360])  # 1920 × 1080 downscaled to image_width 640
        k = np.asarray(pinhole["batch"].column("Pinhole:image_from_camera").to_pylist()[0][0])
        cam = scenario.camera()
        assert k[0] == pytest.approx(cam.focal_length * 640 / cam.sensor_width, rel=1e-5)
        assert _has(chunks, "Transform3D:quaternion", static=False)

    # the node cloud
    for name in ("visited", "surrogate", "explorable", "best"):
        chunks = ent[f"/world/nodes/{name}"]
        np.testing.assert_array_equal(_times(chunks, "iteration"), np.arange(visits))
    assert _has(ent["/world/nodes/initial"], "Points3D:positions", static=True)
    assert _has(ent["/world/nodes/path"], "LineStrips3D:strips", static=False)
    # the surrogate: every node once, static; its colours (N̂) at every visit
    n_nodes = _setup().positions.shape[0]
    surrogate = ent["/world/nodes/surrogate"]
    positions = next(c for c in surrogate if "Points3D:positions" in c["columns"])
    assert positions["static"]
    assert len(positions["batch"].column("Points3D:positions").to_pylist()[0]) == n_nodes
    colours = next(c for c in surrogate if "Points3D:colors" in c["columns"] and not c["static"])
    assert {len(v) for v in colours["batch"].column("Points3D:colors").to_pylist()} == {n_nodes}

    # the scalar series
    for name in ("energy_left", "N/current", "N/best"):
        chunks = ent[f"/plots/{name}"]
        assert _has(chunks, "Scalars:scalars", static=False)
        np.testing.assert_array_equal(_times(chunks, "iteration"), np.arange(visits))
    left = [
        v[0]
        for c in ent["/plots/energy_left"]
        if "Scalars:scalars" in c["columns"]
        for v in c["batch"].column("Scalars:scalars").to_pylist()
    ]
    np.testing.assert_allclose(sorted(left, reverse=True), [p.energy_left_J for p in result.path])
    assert _times(ent["/plots/move_energy/model"], "iteration").size == visits - 1
    # sim_time of the last visit: the modelled settling times of every move
    assert _times(ent["/plots/N/current"], "sim_time")[-1] > 0.0
    assert "/events" in ent


def _scene_boxes() -> tuple[np.ndarray, np.ndarray]:
    """The scene's boxes of the test scenario's cell, shape (k, 2, 3), and its landmarks."""
    from etsearch.viz.recording import _kinematic_cell

    cell = _kinematic_cell(_scenario())
    logger = SceneLogger(cell.model, joints=tuple(int(i) for i in cell.cam_qpos))
    return logger.scene_boxes(), logger.body_positions(("cam_base", "cam_link2", "marker"))


def test_sightlines_through_boxes_are_counted() -> None:
    box = np.array([[[1.0, -1.0, -1.0], [2.0, 1.0, 1.0]]])  # x in [1, 2]
    eye = np.zeros(3)
    points = np.array([[3.0, 0.0, 0.0], [0.5, 0.0, 0.0], [3.0, 5.0, 0.0], [1.5, 0.0, 0.0]])
    # through it; short of it; beside it; ending inside it
    assert blocked_sightlines(eye, points, box) == 2
    assert blocked_sightlines(eye, points[[0]], box) == 1
    assert blocked_sightlines(eye, points[[0]], np.empty((0, 2, 3))) == 0
    # parallel to a face, outside the slab in y: never through
    assert blocked_sightlines(np.array([0.0, 2.0, 0.0]), np.array([[3.0, 2.0, 0.0]]), box) == 0


def test_the_eye_goes_over_or_round_a_box_in_its_way() -> None:
    nodes = np.array([[1.0, -0.2, 1.0], [1.4, 0.2, 1.4]])
    eye, target = eye_for_nodes(nodes)
    # a wall between the first eye and the nodes, as high as the first eye
    wall = np.array([[[0.0, -1.6, 0.0], [2.4, -1.4, float(eye[2])]]])
    assert blocked_sightlines(eye, nodes, wall) == 2
    moved, same_target = eye_for_nodes(nodes, wall)
    np.testing.assert_allclose(same_target, target)
    assert blocked_sightlines(moved, np.vstack([nodes, target, np.zeros(3)]), wall) == 0
    np.testing.assert_allclose(np.linalg.norm(moved - target), np.linalg.norm(eye - target))
    np.testing.assert_allclose(eye_for_nodes(nodes, np.empty((0, 2, 3)))[0], eye)


def _blueprint_views(path: Path) -> list[dict[str, Any]]:
    """Each blueprint of the file, in order: its views by kind, time line and 3-D eye."""
    reader = RrdReader(path)
    layouts = []
    for store in reader.blueprints():
        views: dict[str, list[str]] = {}
        layout: dict[str, Any] = {"views": views, "timeline": None, "eye": None}
        for chunk in reader.stream(store=store).collect().stream():
            batch = chunk.to_record_batch()
            names = batch.schema.names
            if "ViewBlueprint:class_identifier" in names:
                kind = batch.column("ViewBlueprint:class_identifier").to_pylist()[0][0]
                origin = batch.column("ViewBlueprint:space_origin").to_pylist()[0][0]
                views.setdefault(kind, []).append(origin.strip("/"))
            if "TimePanelBlueprint:timeline" in names:
                layout["timeline"] = batch.column("TimePanelBlueprint:timeline").to_pylist()[0][0]
            columns = ("EyeControls3D:position", "EyeControls3D:look_target")
            if all(c in names for c in columns):
                layout["eye"] = [np.asarray(batch.column(c).to_pylist()[0][0]) for c in columns]
        layouts.append(layout)
    return layouts


def test_an_analytic_run_gets_no_image_views_and_an_eye_on_the_nodes(tmp_path: Path) -> None:
    assert isinstance(default_blueprint(), rr.blueprint.Blueprint)
    path = tmp_path / "bp.rrd"
    run_search(_scenario(), setup=_setup(), observer=RerunRecorder(path))
    (layout,) = _blueprint_views(path)
    views = layout["views"]
    assert views["3D"] == ["world"]
    assert "2D" not in views  # the analytic world renders no frames
    assert sorted(views["TimeSeries"]) == ["plots/N", "plots/energy_left", "plots/move_energy"]
    assert layout["timeline"] == "iteration"
    # The 3-D view looks at the centre of the node cloud from 2.5 m or more away.
    positions = _setup().positions
    eye, target = layout["eye"]
    centre = 0.5 * (positions.min(axis=0) + positions.max(axis=0))
    np.testing.assert_allclose(target, centre, atol=1e-6)
    assert np.linalg.norm(eye - target) >= 2.5 - 1e-5 and eye[2] > target[2]  # float32 there
    # ... from where no cabinet of the cell stands between it and the nodes, the arm or the
    # marker; the former eye, on the -Y side at 0.5 rise, looked through a cabinet.
    boxes, landmarks = _scene_boxes()
    np.testing.assert_allclose(eye, eye_for_nodes(positions, boxes, landmarks)[0], atol=1e-5)
    seen = np.vstack([centre, positions[:: max(1, len(positions) // 50)], landmarks])
    assert blocked_sightlines(eye.astype(float), seen, boxes) == 0
    assert blocked_sightlines(eye_for_nodes(positions)[0], seen, boxes) > 0
    # The initial nodes carry no labels (they overlapped); the best node keeps its one label.
    ent = _read(path)
    assert not _has(ent["/world/nodes/initial"], "Points3D:labels")
    assert _has(ent["/world/nodes/best"], "Points3D:labels")


def test_a_world_with_frames_gets_the_image_views_and_sigma(tmp_path: Path) -> None:
    path = tmp_path / "frames_bp.rrd"
    scenario = _scenario()
    world = _FramedWorld(analytic_world(scenario, _setup()))
    run_search(scenario, setup=_setup(), world=world, observer=RerunRecorder(path))
    # The fake world is no FrameTaker: the layout without images went with the file, the one
    # with images was sent at the first frames (the viewer shows the newest).
    layouts = _blueprint_views(path)
    assert len(layouts) == 2
    (views,) = [layout["views"] for layout in layouts if "2D" in layout["views"]]
    assert sorted(views["2D"]) == ["world/camera/left"] * 2 + ["world/camera/right"] * 2
    assert sorted(views["TimeSeries"]) == [
        "plots/N",
        "plots/energy_left",
        "plots/move/energy_model_error",
        "plots/move_energy",
        "plots/sigma",
    ]


# --- frames (a fake world whose measurements carry frames, as MujocoWorld's do) -----------------


@dataclass
class _Frames:
    node: int
    clean: dict[str, np.ndarray]
    noisy: dict[str, np.ndarray]
    sigma_estimate: float
    sigma_true: float
    N: float


@dataclass
class _FramedWorld:
    """An analytic world that also leaves a pair of small frames at every measured node."""

    inner: AnalyticWorld
    measurements: list[Measurement] = field(default_factory=list)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(5))

    @property
    def positions(self) -> np.ndarray:
        return self.inner.positions

    @property
    def moves(self) -> tuple[()]:
        return ()

    def begin(self, node: int) -> None:
        self.inner.begin(node)

    def move(self, source: int, target: int) -> MoveOutcome:
        return self.inner.move(source, target)

    def close(self) -> None:
        pass

    def keep_frames(self, count: int = 1) -> None:
        del count

    def observe_final(self, node: int, n_frames: float) -> None:
        del node, n_frames

    def measure(self, node: int, rng: np.random.Generator) -> Measurement:
        n = self.inner.measure(node, rng).N
        clean = {s: np.full((72, 128, 3), 90 + 10 * k, np.uint8) for k, s in enumerate("lr")}
        clean = {"left": clean["l"], "right": clean["r"]}
        noisy = {
            s: np.clip(img + self.rng.normal(0, 8, img.shape), 0, 255).astype(np.uint8)
            for s, img in clean.items()
        }
        frames = _Frames(node, clean, noisy, 8.0 * np.sqrt(n), 8.0, n)
        self.measurements.append(Measurement(node, n, frames.sigma_estimate, 8.0, frames))
        return self.measurements[-1]


def test_frames_are_logged_jpeg_downscaled_with_sigma(tmp_path: Path) -> None:
    path = tmp_path / "frames.rrd"
    scenario = _scenario()
    world = _FramedWorld(analytic_world(scenario, _setup()))
    recorder = RerunRecorder(path, image_width=64, trajectory_hz=0.0)
    result = run_search(scenario, setup=_setup(), world=world, observer=recorder)
    ent = _read(path)
    measured = len({p.index for p in result.path})
    for side in ("left", "right"):
        for kind in ("clean", "noisy"):
            chunks = ent[f"/world/camera/{side}/{kind}"]
            assert _has(chunks, "EncodedImage:blob", static=False)
            media = [
                m
                for c in chunks
                if "EncodedImage:media_type" in c["columns"]
                for m in c["batch"].column("EncodedImage:media_type").to_pylist()
            ]
            assert media and all(m == ["image/jpeg"] for m in media)
            assert _times(chunks, "iteration").size == measured
        pinhole = next(
            c for c in ent[f"/world/camera/{side}"] if "Pinhole:resolution" in c["columns"]
        )
        assert pinhole["batch"].column("Pinhole:resolution").to_pylist()[-1][0] == [64, 36]
    assert _times(ent["/plots/sigma/estimate"], "iteration").size == measured
    assert _times(ent["/plots/sigma/true"], "iteration").size == measured
    # trajectory_hz = 0: the link poses at the nodes only
    link = ent["/world/cell/camera_arm/cam_link2"]
    assert _times(link, "sim_time").size == len(result.path)


# --- interrupted runs -----------------------------------------------------------------------------


class _BoomError(RuntimeError):
    pass


@dataclass
class _FailingWorld:
    """Raises on the ``fail_at``-th move."""

    inner: Any
    fail_at: int
    count: int = 0

    @property
    def positions(self) -> np.ndarray:
        return self.inner.positions

    def begin(self, node: int) -> None:
        self.inner.begin(node)

    def measure(self, node: int, rng: np.random.Generator) -> Measurement:
        return self.inner.measure(node, rng)

    def move(self, source: int, target: int) -> MoveOutcome:
        self.count += 1
        if self.count == self.fail_at:
            raise _BoomError("the arm hit something")
        return self.inner.move(source, target)

    def __getattr__(self, name: str) -> Any:  # moves, measurements, close of the inner world
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


def test_a_symlink_at_the_recording_path_is_replaced_not_followed(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("someone else's file")
    path = tmp_path / "run.rrd"
    path.symlink_to(victim)
    run_search(_scenario(), setup=_setup(), observer=RerunRecorder(path))
    assert victim.read_text() == "someone else's file"
    assert not path.is_symlink() and RrdReader(path).store() is not None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd", "victim.txt"]  # no temp


def test_interrupted_run_leaves_a_readable_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.rrd"
    path.write_bytes(b"the previous recording")
    scenario = _scenario()
    world = _FailingWorld(analytic_world(scenario, _setup()), fail_at=3)
    with pytest.raises(_BoomError):
        run_search(scenario, setup=_setup(), world=world, observer=RerunRecorder(path))
    assert path.read_bytes() == b"the previous recording"  # left whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.partial.rrd", "broken.rrd"]
    path = tmp_path / "broken.partial.rrd"
    ent = _read(path)
    # the start node and the two moves that ran
    np.testing.assert_array_equal(_times(ent["/plots/energy_left"], "iteration"), [0, 1, 2])
    texts = [
        t
        for c in ent["/events"]
        if "TextLog:text" in c["columns"]
        for t in c["batch"].column("TextLog:text").to_pylist()
    ]
    assert any("interrupted" in t[0] for t in texts)
    assert RrdReader(path).store() is not None  # the file was closed properly (footer)


@dataclass
class _Peek:
    """Reads the file in the middle of the run, after ``after`` visits."""

    recorder: RerunRecorder
    after: int
    seen: np.ndarray | None = None
    visits: int = 0

    def on_start(self, *args: Any) -> None:
        self.recorder.on_start(*args)

    def on_visit(self, *args: Any) -> None:
        self.recorder.on_visit(*args)
        self.visits += 1
        if self.visits == self.after:
            self.recorder.flush()
            # the file is still open: no footer yet, as after a killed process; it reads anyway
            with pytest.warns(RerunWarning, match="no footer"):
                entities = _read(self.recorder.writing_path)
            self.seen = _times(entities["/plots/N/current"], "iteration")

    def on_finish(self, result: Any) -> None:
        self.recorder.on_finish(result)


@pytest.mark.parametrize("flush_s", [0.0, 3600.0])
def test_the_file_is_written_while_the_run_goes(tmp_path: Path, flush_s: float) -> None:
    recorder = RerunRecorder(tmp_path / "live.rrd", flush_s=flush_s)
    peek = _Peek(recorder, after=3)
    result = run_search(_scenario(), setup=_setup(), observer=peek)
    # flush() sends what is buffered; with flush_s = 0 every visit is sent at once anyway
    np.testing.assert_array_equal(peek.seen, [0, 1, 2])
    final = _times(_read(recorder.path)["/plots/N/current"], "iteration")
    np.testing.assert_array_equal(final, np.arange(len(result.path)))


def test_move_timing_matches_the_energy_model() -> None:
    # The delayed step's τ_delay rule, replicated by the recorder without pricing the move.
    from etsearch.viz.recorded_moves import move_timing

    setup = setup_search(_scenario(("energy.reference=delayed_step",)))
    rows = setup.rows
    n = setup.positions.shape[0]
    pairs = [(0, j) for j in range(1, n, 3)] + [(n - 1, j) for j in range(0, n - 1, 5)]
    scaled = 0
    for a, b in pairs:
        batch = rows.model.energies(setup.configurations[a], setup.configurations[b][None, :])
        tau, settle = move_timing(rows, a, b)
        assert tau == pytest.approx(float(batch.tau_delay_s[0]), rel=1e-12)
        assert settle == pytest.approx(float(batch.settling_s[0]), rel=1e-12)
        scaled += tau != rows.model.settings.tau_delay
    assert scaled > 0  # some moves were slowed to respect the speed limits


@dataclass
class _Tee:
    """Two observers; the second may raise to stop the run."""

    first: Any
    stop_after: int
    visits: int = 0

    def on_start(self, *args: Any) -> None:
        self.first.on_start(*args)

    def on_visit(self, *args: Any) -> None:
        self.first.on_visit(*args)
        self.visits += 1
        if self.visits > self.stop_after:
            raise KeyboardInterrupt

    def on_finish(self, result: Any) -> None:
        self.first.on_finish(result)


def test_mujoco_backend_two_moves_then_interrupted(tmp_path: Path) -> None:
    from etsearch.sim.world import MujocoWorld

    path = tmp_path / "mujoco.rrd"
    scenario = _scenario()
    setup = _setup()
    field_ = analytic_world(scenario, setup).field
    world = MujocoWorld(scenario, setup.positions, setup.configurations, setup.rows, field_)
    with pytest.raises(KeyboardInterrupt):
        run_search(scenario, setup=setup, world=world, observer=_Tee(RerunRecorder(path), 2))
    ent = _read(path.with_name("mujoco.partial.rrd"))
    np.testing.assert_array_equal(_times(ent["/plots/energy_left"], "iteration"), [0, 1, 2])
    assert _times(ent["/plots/move_energy/measured"], "iteration").size == 2
    for name in (
        "energy_model_error",
        "tracking_error_rad",
        "settling_s",
        "peak_current_A",
        "saturated_s",
    ):  # every simulated move's figures
        assert _times(ent[f"/plots/move/{name}"], "iteration").size == 2, name
    # the simulated link poses at about 30 Hz over the two moves' physics time
    sim = _times(ent["/world/cell/camera_arm/cam_link1"], "sim_time")
    total = sum(m.settling_s + m.dwell_s for m in world.moves)
    assert sim[-1] == pytest.approx(total, abs=1e-6)
    assert sim.size >= 25 * total
    assert world.moves and world.moves[-1].trajectory_q.shape[1] == 6
    if world.measurements[-1].frames is not None:  # the world renders frames
        for side in ("left", "right"):
            noisy = ent[f"/world/camera/{side}/noisy"]
            np.testing.assert_array_equal(_times(noisy, "iteration"), [0, 1, 2])
            # the detected centre (or its clearing) on every noisy image
            marker = ent[f"/world/camera/{side}/noisy/marker"]
            np.testing.assert_array_equal(_times(marker, "iteration"), [0, 1, 2])
        assert _times(ent["/plots/sigma/estimate"], "iteration").size == 3
        np.testing.assert_array_equal(_times(ent["/world/marker/truth"], "iteration"), [0, 1, 2])
        seen = [bool((m.summary or {})["marker_detected"]) for m in world.measurements]
        estimate = ent["/world/marker/estimate"]
        np.testing.assert_array_equal(_times(estimate, "iteration"), [0, 1, 2])
        points = [c for c in estimate if any("Points3D:positions" in n for n in c["columns"])]
        assert sum(c["batch"].num_rows for c in points) == sum(seen)


def test_mujoco_recording_keeps_the_newest_frames_only(tmp_path: Path) -> None:
    from etsearch.sim.world import MujocoWorld
    from etsearch.viz.rerun_images import encode_frame

    path = tmp_path / "kept.rrd"
    scenario = _scenario()
    setup = _setup()
    field_ = analytic_world(scenario, setup).field
    world = MujocoWorld(scenario, setup.positions, setup.configurations, setup.rows, field_)
    assert world.frames_kept == 0  # a run without a recording keeps no frames
    recorder = RerunRecorder(path)
    with pytest.raises(KeyboardInterrupt):
        run_search(scenario, setup=setup, world=world, observer=_Tee(recorder, 1))
    assert world.frames_kept == 1  # the recorder asked for the newest measurement's frames
    *older, newest = world.measurements
    assert older and all(m.frames is None and m.summary is not None for m in older)
    frames = newest.frames
    assert frames is not None
    ent = _read(recorder.partial_path)
    for side in ("left", "right"):
        noisy = ent[f"/world/camera/{side}/noisy"]
        np.testing.assert_array_equal(_times(noisy, "iteration"), [0, 1])
        blobs = [
            bytes(b)
            for c in noisy
            if "EncodedImage:blob" in c["columns"]
            for row in c["batch"].column("EncodedImage:blob").to_pylist()
            for b in row
        ]
        jpeg, _ = encode_frame(
            np.asarray(frames.noisy[side]), recorder.image_width, recorder.jpeg_quality
        )
        assert blobs[-1] == bytes(jpeg)  # the last image logged is the kept frame


# --- the scene logger on every geom type --------------------------------------------------------

_MJCF = """
<mujoco>
  <asset>
    <mesh name="tet" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1"/>
    <body name="cam_link" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.1 0.2 0.3"/>
      <geom type="capsule" size="0.05 0.2" pos="0 0 0.5"/>
      <geom type="cylinder" size="0.05 0.2"/>
      <geom type="sphere" size="0.1"/>
      <geom type="ellipsoid" size="0.1 0.2 0.3"/>
      <geom type="mesh" mesh="tet"/>
      <geom type="box" size="0.1 0.1 0.1" group="3"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_scene_logger_draws_every_geom_type(tmp_path: Path) -> None:
    model = mujoco.MjModel.from_xml_string(_MJCF)
    scene = SceneLogger(model, root="world")
    path = tmp_path / "scene.rrd"
    rec = rr.RecordingStream("etsearch_test")
    rec.save(path)
    scene.log_geometry(rec)
    scene.log_static_poses(rec, np.zeros(model.nq))
    rec.set_time("iteration", sequence=0)
    scene.log_poses(rec, np.zeros(model.nq))
    scene.send_trajectory(rec, np.linspace(0, 1, 11), np.linspace(0, 1, 11)[:, None])
    rec.flush()
    rec.disconnect()
    ent = _read(path)
    body = "/world/camera_arm/cam_link"
    boxes = ent[f"{body}/boxes"][0]["batch"]
    assert len(boxes.column("Boxes3D:half_sizes").to_pylist()[0]) == 1  # group 3 skipped
    capsule = ent[f"{body}/capsules"][0]["batch"]
    assert capsule.column("Capsules3D:lengths").to_pylist()[0] == pytest.approx([0.4])
    # Rerun's capsule starts at its origin: shifted down by one half-length
    assert capsule.column("Capsules3D:translations").to_pylist()[0][0] == pytest.approx([0, 0, 0.3])
    assert len(ent[f"{body}/ellipsoids"][0]["batch"].column("Ellipsoids3D:half_sizes")[0]) == 2
    assert _has(ent[f"{body}/cylinders"], "Cylinders3D:radii", static=True)
    mesh = next(k for k in ent if k.startswith(f"{body}/mesh_"))
    assert _has(ent[mesh], "Mesh3D:vertex_positions", static=True)
    assert _has(ent["/world/scene/world/boxes"], "Boxes3D:half_sizes", static=True)
    assert _times(ent[body], "sim_time").size == 11  # the trajectory, one column
    assert _times(ent[body], "iteration").size == 1


# --- the policy's surrogate ---------------------------------------------------------------------


def _policy(name: str) -> Any:
    setup = _setup()
    return make_policy(
        name,
        positions=setup.positions,
        rows=setup.rows,
        e_threshold=1e6,
        rng=np.random.default_rng(0),
        k_est=5.0,
        k_sd=50.0,
    )


def test_paper_surrogate_is_eq4_over_all_nodes() -> None:
    policy = _policy("paper")
    assert isinstance(policy, PaperPolicy)
    assert policy.surrogate() is None
    for node, n in ((0, 10.0), (7, 4.0), (30, 20.0)):
        policy.observe(node, n)
    est = policy.surrogate()
    assert est is not None and est.shape == (policy.positions.shape[0],)
    expected = idw_estimate(policy.positions, [0, 7, 30], [10.0, 4.0, 20.0], 5.0)[0]
    np.testing.assert_allclose(est, expected)
    assert est[7] == pytest.approx(4.0) and est.min() >= 4.0 and est.max() <= 20.0


def test_surrogate_is_none_without_a_model_and_leaves_gp_state_alone() -> None:
    for name in ("random", "brute_force"):
        policy = _policy(name)
        policy.observe(0, 5.0)
        assert policy.surrogate() is None
    gp = _policy("gp_ei")
    for node, n in ((0, 10.0), (7, 4.0), (30, 20.0), (45, 8.0)):
        gp.observe(node, n)
    assert gp.surrogate() is None  # no kernel fitted yet
    gp.decide(0, 1e9)
    fits, kernel = gp._fits, repr(gp._kernel)
    mean = gp.surrogate()
    assert mean is not None and mean.shape == (gp.positions.shape[0],)
    assert np.all(np.isfinite(mean))
    assert (gp._fits, repr(gp._kernel)) == (fits, kernel)


# --- the bench ------------------------------------------------------------------------------------


@pytest.mark.slow
def test_bench_record_reports_the_ratio(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ticks: list[tuple[int, int]] = []
    result = bench_record(
        _scenario(), repeats=1, folder=tmp_path, progress=lambda d, n: ticks.append((d, n))
    ).to_dict()
    assert ticks == [(k, 5) for k in range(1, 6)]  # 2 cold runs, 1 warm-up, 2 warm runs
    keys = ("run_s", "record_s", "ratio", "recorder_s", "ratio_recorder", "search_ratio")
    for key in (*keys, "per_visit_ms", "rrd_bytes"):
        assert np.isfinite(result[key]), key
    assert result["ratio"] == pytest.approx(result["record_s"] / result["run_s"])
    assert result["visits"] >= 2 and result["rrd_bytes"] > 0 and result["recorder_s"] > 0
    with pytest.raises(RecordingError, match="repeats"):
        bench_record(_scenario(), repeats=0)
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "bench",
                "record",
                "--repeats",
                "1",
                "--json",
                *[arg for o in OVERRIDES for arg in ("--set", o)],
            ]
        )
    assert exc.value.code == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["scenario"] == "paper_fig22" and printed["ratio"] > 0


def test_a_pose_run_records_each_visited_poses_optical_axis(tmp_path: Path) -> None:
    poses = "space.orientations=[down,tilt_20]"
    scenario = load_scenario(scenario_path("paper_fig22"), [*OVERRIDES, poses])
    setup = setup_search(scenario)
    path = tmp_path / "poses.rrd"
    recorder = RerunRecorder(path)
    result = run_search(scenario, setup=setup, observer=recorder)
    chunks = _read(path)["/world/nodes/axes"]
    last = max(chunks, key=lambda c: _times([c], "iteration").max())["batch"]
    vectors = np.asarray(last.column("Arrows3D:vectors")[-1].as_py())
    axes = setup.nodes.realistic_rotations[[p.index for p in result.path], :, 0]
    np.testing.assert_allclose(vectors, 0.12 * axes, atol=1e-6)
    assert "/world/nodes/axes" not in _read_paper_axes(tmp_path)


def _read_paper_axes(tmp_path: Path) -> dict[str, Any]:
    path = tmp_path / "down.rrd"
    run_search(_scenario(), setup=_setup(), observer=RerunRecorder(path))
    return _read(path)
