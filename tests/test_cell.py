"""The MuJoCo cell: composition, dynamics against Pinocchio, stereo rendering, simulated moves."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from etsearch import ZED2_RESOLUTIONS, ModelError, load_pinocchio_arm, load_scenario, scenario_path
from etsearch.robot.space import camera_configurations
from etsearch.search.loop import run_search, setup_search
from etsearch.sim.cell import build_cell
from etsearch.sim.moves import CellSimulator
from etsearch.sim.render import make_canvas, make_renderer, render_camera
from helpers import full_mass_matrix


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(scenario_path("paper_fig22"))


@pytest.fixture(scope="module")
def nodes(scenario):
    positions = scenario.nodes().realistic_positions
    return positions, camera_configurations(positions)


@pytest.fixture(scope="module")
def cell(scenario):
    return build_cell(scenario.geometry(), scenario.energy.motors.parameters(), timestep=0.0005)


def test_cell_composes_both_arms_and_steps(cell, scenario) -> None:
    m = cell.model
    assert m.nq == 12 and m.nu == 6 and m.ncam >= 3
    d = mujoco.MjData(m)
    cell.reset(d, np.array([0.0, 0.35, -0.8, 0.0, 1.6, 1.57]))
    geometry = scenario.geometry()
    np.testing.assert_allclose(d.site("marker").xpos, [geometry.L_M, 0, 0], atol=1e-12)
    np.testing.assert_allclose(d.site("tool_tool_tip").xpos, [geometry.L_M, 0, 0.05], atol=1e-9)
    base = d.body("tool_base").xpos
    assert base[0] == pytest.approx(geometry.tool_base_x)
    assert geometry.tool_base_x - 0.175 - 0.175 >= geometry.r_Vr + geometry.r_Tr - 1e-9  # eq. (60)
    for _ in range(200):
        mujoco.mj_step(m, d)
    assert np.isfinite(d.qpos).all()
    # The tool arm is gravity-compensated and stays put.
    np.testing.assert_allclose(d.qpos[cell.tool_qpos], cell.tool_home, atol=1e-6)


def test_lights_and_offscreen_size(cell) -> None:
    m = cell.model
    assert m.nlight >= 4
    assert m.light_type[0] == mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    assert m.light_castshadow.all()
    assert m.vis.global_.offwidth >= 2208 and m.vis.global_.offheight >= 1242
    assert m.vis.headlight.diffuse.max() <= 0.2


@pytest.mark.parametrize("resolution", ZED2_RESOLUTIONS)
def test_every_zed2_resolution_can_be_chosen(scenario, resolution) -> None:
    c = build_cell(scenario.geometry(), scenario.energy.motors.parameters(), resolution=resolution)
    for cam in ("cam_zed2_left", "cam_zed2_right"):
        assert tuple(c.model.cam_resolution[c.model.camera(cam).id]) == resolution
        assert c.model.camera(cam).fovy[0] == pytest.approx(55.399, abs=1e-3)


def test_stereo_eyes_are_120_mm_apart_and_face_the_marker_plane(cell, nodes) -> None:
    d = mujoco.MjData(cell.model)
    cell.reset(d, nodes[1][100])
    left, right = d.cam("cam_zed2_left"), d.cam("cam_zed2_right")
    assert np.linalg.norm(left.xpos - right.xpos) == pytest.approx(0.120, abs=1e-12)
    for cam in (left, right):
        xmat = cam.xmat.reshape(3, 3)
        np.testing.assert_allclose(-xmat[:, 2], [0, 0, -1], atol=1e-9)  # looks straight down
        np.testing.assert_allclose(xmat[:, 0], [1, 0, 0], atol=1e-9)  # baseline along X_V
    np.testing.assert_allclose(0.5 * (left.xpos + right.xpos), nodes[0][100], atol=1e-9)


@pytest.mark.slow
def test_both_eyes_see_the_marker(cell, nodes) -> None:
    m = cell.model
    d = mujoco.MjData(m)
    renderer = make_renderer(m, 1920, 1080)
    rng = np.random.default_rng(5)
    for idx in rng.choice(len(nodes[1]), size=3, replace=False):
        cell.reset(d, nodes[1][idx])
        for cam in ("cam_zed2_left", "cam_zed2_right"):
            img = render_camera(renderer, d, cam)
            assert img.shape == (1080, 1920, 3)
            red = (img[..., 0] > 150) & (img[..., 1] < 70) & (img[..., 2] < 70)
            assert red.sum() >= 5, f"marker not visible from {cam} at node {idx}"
    renderer.close()


def test_a_canvas_draws_every_size_as_its_own_renderer_would(cell, nodes) -> None:
    """One GL context draws a whole frame, a window and a smaller frame; each has the pixels of
    a renderer made for its size, and a frame larger than the offscreen buffer is refused."""
    m = cell.model
    d = mujoco.MjData(m)
    cell.reset(d, nodes[1][0])
    canvas = make_canvas(m, samples=4)
    try:
        assert (canvas.width, canvas.height) == (m.vis.global_.offwidth, m.vis.global_.offheight)
        for width, height in ((672, 376), (181, 181), (320, 180), (672, 376)):
            own = make_renderer(m, width, height, samples=4)
            try:
                want = render_camera(own, d, "cam_zed2_left")
            finally:
                own.close()
            got = render_camera(canvas.resize(width, height), d, "cam_zed2_left")
            assert got.shape == (height, width, 3)
            np.testing.assert_array_equal(got, want)
        # the check can fail: the canvas left at another size gives another frame
        other = render_camera(canvas.resize(320, 180), d, "cam_zed2_left")
        assert other.shape != want.shape
        with pytest.raises(ValueError, match="offscreen buffer"):
            canvas.resize(m.vis.global_.offwidth + 1, 10)
        with pytest.raises(ValueError, match="offscreen buffer"):
            canvas.resize(0, 10)
    finally:
        canvas.close()


def test_camera_arm_dynamics_match_pinocchio(cell, rng) -> None:
    m = cell.model
    d = mujoco.MjData(m)
    pm = load_pinocchio_arm("camera")
    pd = pm.createData()
    armature = m.dof_armature[cell.cam_dof]
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, 6)
        v = rng.uniform(-1.0, 1.0, 6)
        cell.reset(d, q)
        d.qvel[cell.cam_dof] = v
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        full_mass_matrix(m, d, full)
        mass = full[np.ix_(cell.cam_dof, cell.cam_dof)] - np.diag(armature)
        pmass = pin.crba(pm, pd, q)
        pmass = np.triu(pmass) + np.triu(pmass, 1).T
        np.testing.assert_allclose(mass, pmass, rtol=1e-8, atol=1e-8 * np.abs(pmass).max())
        bias = pin.nonLinearEffects(pm, pd, q, v)
        np.testing.assert_allclose(
            d.qfrc_bias[cell.cam_dof], bias, rtol=1e-8, atol=1e-8 * np.abs(bias).max()
        )


def test_unknown_light_rig(scenario) -> None:
    with pytest.raises(ModelError, match="choose one of workshop"):
        build_cell(scenario.geometry(), scenario.energy.motors.parameters(), light_rig="disco")


def _simulator(cell, scenario, **kw):
    e = scenario.energy
    return CellSimulator(
        cell,
        load_pinocchio_arm("camera"),
        e.motors.parameters(),
        tau_in=e.tau_in,
        settling_band=e.settling_band,
        bus=e.bus,
        gear_losses=e.gear_losses,
        **kw,
    )


def _planned_move(sim, model, qa, qb):
    """Simulate the move the model planned: its smooth reference or its delayed step."""
    planned = model.energies(qa, qb)
    scale = float(planned.scale_s[0])
    if model.smooth:
        return planned, sim.move(qb, smooth=model.profile(scale).smooth)
    return planned, sim.move(qb, scale)


@pytest.mark.parametrize("name", ["paper_fig22", "paper_fig22_table_a4"])
def test_simulated_moves_cost_what_the_model_says(name, nodes) -> None:
    # The default (irb4600, smooth reference) and the paper's form (Table A4, delayed step).
    scenario = load_scenario(scenario_path(name))
    cell = build_cell(scenario.geometry(), scenario.energy.motors.parameters(), timestep=0.0005)
    model = scenario.energy_model()
    sim = _simulator(cell, scenario)
    q = nodes[1]
    rng = np.random.default_rng(11)
    pairs = rng.choice(len(q), size=(4, 2), replace=False)
    for a, b in pairs:
        sim.reset(q[a])
        planned, move = _planned_move(sim, model, q[a], q[b])
        assert move.settled
        # Table A4's delayed step is 99.9 % copper loss at kilo-ampere currents: the current
        # loop's one-step lag costs it more (docs/cell.md, "Measured energy").
        rel = 0.05 if name == "paper_fig22" else 0.10
        assert move.energy_measured_J == pytest.approx(planned.drive_J[0], rel=rel)
        assert move.settling_s == pytest.approx(planned.settling_s[0], abs=5e-3)
        assert move.tracking_error_rad < 5e-3
        assert move.final_error_rad < 1e-3
        np.testing.assert_allclose(move.optical_centre, nodes[0][b], atol=1e-3)


def test_model_mismatch_widens_the_gap(scenario, nodes) -> None:
    q = nodes[1]
    model = scenario.energy_model()
    planned = model.energies(q[10], q[400])
    ratios = []
    for payload in (0.0, 150.0):
        c = build_cell(
            scenario.geometry(),
            scenario.energy.motors.parameters(),
            timestep=0.0005,
            payload_kg=payload,
        )
        sim = _simulator(c, scenario)
        sim.reset(q[10])
        move = _planned_move(sim, model, q[10], q[400])[1]
        ratios.append(move.energy_measured_J / planned.drive_J[0])
    assert abs(ratios[0] - 1.0) < 0.05
    assert abs(ratios[1] - 1.0) > abs(ratios[0] - 1.0) + 0.005


@pytest.mark.slow
def test_mujoco_backed_search(scenario) -> None:
    from etsearch.search.loop import analytic_world
    from etsearch.sim.world import MujocoWorld

    s = load_scenario(
        scenario_path("paper_fig22"),
        ["space.grid_resolution=0.05", "energy.e_bound=6e6", "policy.max_iterations=8"],
    )
    setup = setup_search(s)
    world = MujocoWorld(
        s, setup.positions, setup.configurations, setup.rows, analytic_world(s, setup).field
    )
    result = run_search(s, setup=setup, world=world).to_dict()
    moves = result["path"][1:]
    assert moves
    for rec in moves:
        # debited: the measured energy, with the model's standby and standstill terms
        assert rec["move_energy_J"] > rec["energy_measured_J"] > 0.0
        assert rec["move_energy_J"] == pytest.approx(rec["energy_model_J"], rel=0.05)
        assert rec["settling_s"] > 0 and rec["tracking_error_rad"] >= 0
    spent = sum(r["move_energy_J"] for r in moves) + result["final_observation_J"]
    assert result["energy_used_J"] == pytest.approx(spent)


@pytest.mark.slow
def test_run_cli_with_the_mujoco_backend(tmp_path) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "etsearch",
            "run",
            str(scenario_path("paper_fig22")),
            "--backend",
            "mujoco",
            "--out",
            str(tmp_path),
            "--no-plot",
            "--json",
            "--set",
            "space.grid_resolution=0.05",
            "--set",
            "energy.e_bound=4e6",
            "--set",
            "policy.max_iterations=8",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["backend"] == "mujoco"
    assert 0.95 < report["energy_ratio"]["median"] < 1.05
    for rec in report["path"][1:]:
        assert {
            "energy_model_J",
            "energy_measured_J",
            "settling_s",
            "tracking_error_rad",
            "peak_current_A",
            "saturated_s",
            "energy_model_error",
        } <= set(rec)
        # the planner's price of the drives' part: its standby and standstill terms left out
        extra = rec["move_energy_J"] - rec["energy_measured_J"]
        assert rec["energy_model_error"] == pytest.approx(
            (rec["energy_model_J"] - extra) / rec["energy_measured_J"] - 1.0, abs=1e-9
        )
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "etsearch",
            "run",
            str(scenario_path("paper_fig22")),
            "--backend",
            "gazebo",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 2


def test_bench_sim_prints_its_figures() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "etsearch", "--progress", "bench", "sim", "--json", "--moves", "3"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    figures = json.loads(out.stdout)
    assert figures["sim_move_s"] > 0 and figures["realtime_factor"] > 0
    assert 0.95 < figures["energy_ratio_median"] < 1.05
    assert "moves" in out.stderr and "ETA" in out.stderr  # --progress
    assert re.search(r"(?<!\d)(\d+)/\1(?!\d)", out.stderr)  # the bar reached its total
    assert figures["cpu_s"] > 0 and figures["mj_step_us"] > 0
    # the controller's and drives' Python step against mj_step, measured in the same loop
    # (about 2 on an idle machine; a wall-time ratio, so the benchmark reports it and no test
    # bounds it: a concurrent job on this 2-core machine pushed it to 5.3)
    assert 0 < figures["python_step_ratio"] < float("inf")
