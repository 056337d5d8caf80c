"""Poses: orientations, the pose grid, its configurations, the pose distance and view terms."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from etsearch.config.scenario import load_scenario
from etsearch.errors import ScenarioError
from etsearch.robot.camera import StereoCamera
from etsearch.robot.kinematics import fk
from etsearch.robot.orientations import (
    marker_in_frame,
    marker_pixels,
    optical_axes,
    orientation_names,
    parse_orientations,
    pose_coordinates,
    rotations_for,
)
from etsearch.robot.space import CAMERA_DOWN_ROTATION, SpaceSettings
from etsearch.search.pose_kernel import angle_correlation, split_coordinates
from etsearch.vision.lens_model import Vignetting, VignettingModel
from etsearch.vision.view_terms import marker_in_camera, view_factor

FOUR = "space.orientations=[down,tilt_10,tilt_20,look_at]"
COARSE = "space.grid_resolution=0.06"
MARKER = np.array([2.83, 0.0, 0.0])
CENTRES = np.array([[1.3, 0.1, 1.7], [1.5, -0.3, 1.5], [1.2, 0.0, 1.9], [2.83, 0.0, 1.5]])


def test_orientation_names_are_canonical_and_bad_ones_are_refused() -> None:
    assert orientation_names(["down", "tilt_10", 15, 20.5, "look_at"]) == (
        "down",
        "tilt_10",
        "tilt_15",
        "tilt_20.5",
        "look_at",
    )
    for bad, words in [
        (["down", "sideways"], "choose down, look_at"),
        (["down", "tilt_10", 10.0], "repeats tilt_10"),
        ([95.0], "(0, 90)"),
        (["tilt_0"], "(0, 90)"),
        ([], "empty"),
        ([True], "not an orientation"),
    ]:
        with pytest.raises(ScenarioError, match=re_escape(words)):
            parse_orientations(bad)
    with pytest.raises(ScenarioError, match=r"orientations\[1\]"):
        SpaceSettings(orientations=("down", "up"))


def re_escape(text: str) -> str:
    import re

    return re.escape(text)


@pytest.mark.parametrize("name", ["down", "tilt_10", "tilt_20", "look_at"])
@pytest.mark.parametrize("roll", ["marker_plane", "level_baseline"])
def test_every_rotation_is_proper_and_tilts_by_its_angle(name: str, roll: str) -> None:
    (o,) = parse_orientations([name])
    rot = rotations_for(o, CENTRES, MARKER, roll)
    assert np.allclose(np.einsum("nji,njk->nik", rot, rot), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(rot), 1.0)
    axis = optical_axes(rot)
    tilt = np.degrees(np.arccos(-axis[:, 2]))
    to_m = MARKER - CENTRES
    below = np.degrees(np.arctan2(np.hypot(to_m[:, 0], to_m[:, 1]), -to_m[:, 2]))
    want = {"down": 0.0, "tilt_10": 10.0, "tilt_20": 20.0}.get(name)
    assert np.allclose(tilt, below if want is None else want, atol=1e-9)
    if name == "down":
        assert np.allclose(rot, CAMERA_DOWN_ROTATION)
        return
    # the axis turns towards the marker: in the vertical plane through C and M
    side = np.cross(np.array([0.0, 0.0, 1.0]), to_m)
    assert np.allclose(np.sum(axis * side, axis=1), 0.0, atol=1e-12)
    baseline, down_px = rot[:, :, 1], rot[:, :, 2]
    if roll == "marker_plane":  # image columns level, baseline in the marker's plane
        assert np.allclose(down_px[:, 2], 0.0, atol=1e-12)
        assert np.allclose(np.sum(baseline * side, axis=1), 0.0, atol=1e-12)
    else:
        assert np.allclose(baseline[:, 2], 0.0, atol=1e-12)


def test_look_at_images_the_marker_at_the_centre_between_the_eyes() -> None:
    (o,) = parse_orientations(["look_at"])
    rot = rotations_for(o, CENTRES, MARKER)
    cam = marker_in_camera(CENTRES, rot, MARKER)
    assert np.allclose(cam[:, 1:], 0.0, atol=1e-12)
    assert np.allclose(cam[:, 0], np.linalg.norm(MARKER - CENTRES, axis=1))
    camera = StereoCamera()
    left, right = marker_pixels(CENTRES, rot, MARKER, camera)
    w, h = camera.resolution
    assert np.allclose(left[:, 1], h / 2) and np.allclose(right[:, 1], h / 2)
    assert np.allclose((left[:, 0] + right[:, 0]) / 2, w / 2)
    assert np.all(left[:, 0] > right[:, 0])  # the left eye sees it to the right of centre


def test_the_frame_check_counts_pixels_from_the_edge() -> None:
    camera = StereoCamera()
    rot = np.broadcast_to(CAMERA_DOWN_ROTATION, (4, 3, 3))
    left, right = marker_pixels(CENTRES, rot, MARKER, camera)
    edge = np.minimum.reduce(
        [left[:, 0], right[:, 0], camera.resolution[0] - np.maximum(left[:, 0], right[:, 0])]
    )
    for margin in (0.0, 20.0, 200.0):
        inside = marker_in_frame(CENTRES, rot, MARKER, camera, margin)
        rows_ok = np.minimum(left[:, 1], right[:, 1]) >= margin
        assert np.array_equal(inside, (edge >= margin) & rows_ok)


def test_pose_coordinates_measure_position_and_weighted_chord() -> None:
    (o,) = parse_orientations(["tilt_20"])
    c = CENTRES[:2]
    rot = np.concatenate(
        [np.broadcast_to(CAMERA_DOWN_ROTATION, (1, 3, 3)), rotations_for(o, c[:1], MARKER)]
    )
    coords = pose_coordinates(np.repeat(c[:1], 2, axis=0), rot, 2.0)
    d = np.linalg.norm(coords[0] - coords[1])
    assert d == pytest.approx(2.0 * 2.0 * math.sin(math.radians(20.0) / 2.0))
    assert pose_coordinates(c, None, 2.0) is not None
    assert pose_coordinates(c, None, 2.0).shape == (2, 3)
    pos, axes = split_coordinates(coords)
    assert np.allclose(pos, c[:1]) and np.allclose(axes, optical_axes(rot))
    corr = angle_correlation(axes, [0])
    assert corr[0, 0] == 1.0 and 0.0 < corr[1, 0] < 1.0
    assert angle_correlation(None, [0]) == 1.0


def test_the_view_factor_is_one_looking_down_and_follows_its_two_terms() -> None:
    down = np.broadcast_to(CAMERA_DOWN_ROTATION, (4, 3, 3))
    vig = Vignetting(VignettingModel.COS4, strength=0.5)
    assert np.allclose(view_factor(CENTRES, down, CAMERA_DOWN_ROTATION, MARKER, vig), 1.0)
    (o,) = parse_orientations(["look_at"])
    rot = rotations_for(o, CENTRES, MARKER)
    to_m = MARKER - CENTRES
    cos_phi = -to_m[:, 2] / np.linalg.norm(to_m, axis=1)  # the marker's angle off straight down
    # depth term alone: z grows from h to the distance, (1 / cos φ)^k
    depth = view_factor(CENTRES, rot, CAMERA_DOWN_ROTATION, MARKER, None, 2.0)
    assert np.allclose(depth, cos_phi**-2)
    # edge term alone: looking down the marker is seen where cos⁴^s leaves cos^(4s) φ' of the
    # light, φ' its angle off the axis (φ' = φ here); at the centre it gets all of it
    edge = view_factor(CENTRES, rot, CAMERA_DOWN_ROTATION, MARKER, vig, 0.0)
    assert np.allclose(edge, np.sqrt(cos_phi**2.0))
    # the default k = 2 s cancels the two terms at every pose (the MuJoCo calibration)
    for name in ("tilt_10", "tilt_20", "look_at"):
        (o,) = parse_orientations([name])
        r = rotations_for(o, CENTRES, MARKER)
        assert np.allclose(view_factor(CENTRES, r, CAMERA_DOWN_ROTATION, MARKER, vig), 1.0)
        other = view_factor(CENTRES, r, CAMERA_DOWN_ROTATION, MARKER, vig, 2.0)
        assert not np.allclose(other, 1.0)  # a different exponent does not cancel


@pytest.fixture(scope="module")
def pose_scenario():
    return load_scenario("paper", [FOUR, COARSE, "backend=analytic"])


def test_a_pose_grid_holds_every_position_once_per_orientation(pose_scenario) -> None:
    nodes = pose_scenario.nodes()
    paper = load_scenario("paper", [COARSE]).nodes()
    n = paper.nodes_ideal
    assert nodes.nodes_ideal == 4 * n and nodes.positions_ideal() == n
    assert nodes.orientations == ("down", "tilt_10", "tilt_20", "look_at")
    # down's block is the paper's realistic set: the frame check at margin 0 removes nothing
    # the view cone keeps, and the paper's grid (down alone) has no frame check at all
    assert np.array_equal(nodes.realistic[:n], paper.realistic)
    counts = nodes.poses_per_orientation()
    assert sum(counts.values()) == nodes.nodes_realistic
    assert counts["down"] == paper.nodes_realistic
    assert nodes.angle_weight_m == pytest.approx(
        np.median(np.linalg.norm(nodes.realistic_positions - MARKER, axis=1))
    )
    margin = load_scenario("paper", [FOUR, COARSE, "space.marker_margin_px=20"]).nodes()
    assert margin.poses_per_orientation()["down"] < counts["down"]


def test_every_pose_configuration_puts_the_camera_in_its_pose(pose_scenario) -> None:
    nodes = pose_scenario.nodes()
    q = pose_scenario.configurations(nodes)
    assert np.isfinite(q).all()
    camera = pose_scenario.camera()
    pose = fk(q)
    pos, rot = pose.position, pose.rotation
    assert np.allclose(rot, nodes.realistic_rotations, atol=1e-9)
    centre = pos + camera.optical_centre * rot[:, :, 0]
    assert np.allclose(centre, nodes.realistic_positions, atol=1e-9)


def test_mujoco_images_the_marker_where_the_pose_grid_predicts(pose_scenario) -> None:
    from etsearch.sim.frames import render_cell
    from etsearch.sim.observe import MarkerObserver

    scenario = load_scenario("paper", [FOUR, COARSE, "lens.model=none"])
    nodes = scenario.nodes()
    q = scenario.configurations(nodes)
    cell = render_cell(scenario)
    data = mujoco.MjData(cell.model)
    observer = MarkerObserver(cell.model, scenario.camera())
    picks = [int(np.flatnonzero(nodes.realistic_orientation == k)[3]) for k in range(4)]
    for node in picks:
        cell.reset(data, q[node])
        mujoco.mj_forward(cell.model, data)
        seen = observer.predicted(data)
        truth = observer.truth(data)
        assert np.linalg.norm(truth[:2] - MARKER[:2]) < 1e-6  # the disk sits on the marker
        p, r = (
            nodes.realistic_positions[node : node + 1],
            nodes.realistic_rotations[node : node + 1],
        )
        left, right = marker_pixels(p, r, truth, scenario.camera())
        assert np.linalg.norm(seen["left"] - left[0]) < 0.05
        assert np.linalg.norm(seen["right"] - right[0]) < 0.05


def test_space_reports_poses_and_a_run_over_them_records_each_orientation(tmp_path, capsys) -> None:
    import json

    from etsearch.cli import main

    def cli(*args: str) -> None:
        with pytest.raises(SystemExit) as exc:
            main(["-q", *args])
        assert exc.value.code in (0, None)

    cli("space", "paper", "--set", FOUR, "--set", COARSE, "--json")
    space = json.loads(capsys.readouterr().out)
    assert space["poses_realistic"] == sum(space["poses_per_orientation"].values())
    assert list(space["poses_per_orientation"]) == ["down", "tilt_10", "tilt_20", "look_at"]
    out = tmp_path / "run"
    cli(
        "run",
        "paper",
        "--set",
        FOUR,
        "--set",
        COARSE,
        "--backend",
        "analytic",
        "--out",
        str(out),
        "--no-plot",
    )
    result = json.loads((out / "result.json").read_text())
    scenario = load_scenario("paper", [FOUR, COARSE])
    nodes = scenario.nodes()
    names = nodes.realistic_orientation_names()
    axes = optical_axes(nodes.realistic_rotations)
    for entry in result["path"]:
        assert entry["orientation"] == names[entry["index"]]
        assert np.allclose(entry["optical_axis"], axes[entry["index"]])
    assert result["final_orientation"] == names[result["final_node"]]
    assert len({e["orientation"] for e in result["path"]}) > 1


def test_compare_orientations_runs_both_modes_per_seed_with_the_contract_keys(capsys) -> None:
    import json

    from etsearch.cli import main
    from etsearch.experiments.orientation_comparison import ROW_KEYS

    args = ["--set", FOUR, "--set", COARSE, "--set", "backend=analytic", "--seeds", "1"]
    with pytest.raises(SystemExit) as exc:
        main(["-q", "compare-orientations", "paper", *args, "--json"])
    assert exc.value.code in (0, None)
    report = json.loads(capsys.readouterr().out)
    rows = report["rows"]
    assert [(r["mode"], r["seed"]) for r in rows] == [("fixed", 0), ("searched", 0)]
    assert all(list(r)[: len(ROW_KEYS)] == list(ROW_KEYS) for r in rows)
    assert {r["final_orientation"] for r in rows if r["mode"] == "fixed"} == {"down"}
    # the analytic world has no marker: nothing unseen, no precision to compare
    assert all(r["unobservable_visited"] == 0 and r["precision_m"] is None for r in rows)
    assert report["summary"]["precision_compared"] == 0
    # the fixed mode is the paper's grid: the same run as the scenario with down alone
    paper = load_scenario("paper", [COARSE, "backend=analytic"])
    from etsearch.search.loop import run_search

    assert rows[0]["final_N"] == run_search(paper).final_N
    with pytest.raises(SystemExit) as exc:
        main(["-q", "compare-orientations", "paper", "--seeds", "1"])
    assert exc.value.code == 2
    assert "lists space.orientations [down] only" in capsys.readouterr().err


def test_a_urdf_arms_poses_are_solved_numerically_and_reached() -> None:
    from etsearch.robot.arms import load_arm_pinocchio
    from etsearch.robot.serial_chain import SerialChain

    scenario = load_scenario("ur5_cell", [FOUR])
    nodes = scenario.nodes()
    counts = nodes.poses_per_orientation()
    down = load_scenario("ur5_cell").nodes()
    assert counts["down"] == down.nodes_realistic and min(counts.values()) > 0
    q = scenario.configurations(nodes)
    chain = SerialChain.from_pinocchio(load_arm_pinocchio("ur5"))
    _, _, end, end_rot = chain.joint_origins(q)
    assert np.allclose(end, nodes.realistic_positions, atol=1e-3)
    assert np.allclose(end_rot, nodes.realistic_rotations, atol=1e-3)
    lower, upper = chain.lower - 1e-9, chain.upper + 1e-9
    assert np.all((q >= lower) & (q <= upper))


def test_bench_views_measures_every_orientation_against_down(capsys) -> None:
    import json

    from etsearch.cli import main

    small = ["--set", "robot.resolution=[672, 376]", "--set", "noise.precision_repeats=2"]
    small += ["--set", COARSE]
    with pytest.raises(SystemExit) as exc:
        main(["-q", "bench", "views", "paper_pose", "--positions", "2", *small, "--json"])
    assert exc.value.code in (0, None)
    report = json.loads(capsys.readouterr().out)
    assert report["positions"] == 2 and report["repeats"] == 2
    rows = {r["orientation"]: r for r in report["orientations"]}
    assert list(rows) == ["down", "tilt_10", "tilt_20", "look_at"]
    assert rows["down"]["sigma_ratio_mean"] == 1.0
    for name in ("tilt_10", "tilt_20", "look_at"):
        # the field's noise is the position's: the frame's σ̂ hardly depends on the view
        assert rows[name]["sigma_ratio_mean"] == pytest.approx(1.0, abs=0.02)
        assert rows[name]["predicted"]["1"] == pytest.approx(1.0)
        assert rows[name]["predicted"]["0"] < 1.0 < rows[name]["predicted"]["2"]


def test_energy_rows_and_the_chunked_matrix_cover_every_pose(tmp_path) -> None:
    from etsearch.experiments.energy_matrix import compute_matrix
    from etsearch.search.setup import setup_search

    scenario = load_scenario("paper", [FOUR, "space.grid_resolution=0.09", "backend=analytic"])
    setup = setup_search(scenario, cache_dir=tmp_path)
    n = setup.positions.shape[0]
    report = compute_matrix(setup.rows, tmp_path, chunk_rows=max(1, n // 3))
    assert report.complete and report.matrix is not None and report.matrix.shape == (n, n)
    fresh = setup_search(scenario)  # no cache: every row priced again
    for node in (0, n // 2, n - 1):
        np.testing.assert_allclose(fresh.rows.row(node), report.matrix[node], rtol=1e-12)
    assert np.all(np.diag(report.matrix) == 0.0)
    # turning on the spot costs energy: the same position in another orientation
    names = setup.nodes.realistic_orientation_names()
    same = [
        (i, j)
        for i in range(n)
        for j in range(n)
        if names[i] == "down"
        and names[j] != "down"
        and np.allclose(setup.positions[i], setup.positions[j])
    ]
    assert same and all(report.matrix[i, j] > 0.0 for i, j in same)


def test_precision_n_is_whole_frames_or_the_unrounded_ratio() -> None:
    from etsearch.search.seeded import scenario_field
    from etsearch.search.setup import setup_search
    from etsearch.sim.world import MujocoWorld

    small = [COARSE, "robot.resolution=[672, 376]", "noise.precision_repeats=4"]
    out = {}
    for whole in (True, False):
        scenario = load_scenario("paper_pose", [*small, f"noise.precision_whole_frames={whole}"])
        setup = setup_search(scenario)
        world = MujocoWorld(
            scenario, setup.positions, setup.configurations, setup.rows, scenario_field(scenario)
        )
        try:
            world.begin(0)
            out[whole] = world.measure(0, np.random.default_rng(0))
        finally:
            world.close()
    target = 0.002
    p = out[False].summary.precision_m
    assert p is not None and p == out[True].summary.precision_m  # the same captures
    ratio, whole = out[False].N, out[True].N
    assert ratio == pytest.approx((p / target) ** 2)
    assert whole == max(1, math.ceil((p / target) ** 2 - 1e-9))
