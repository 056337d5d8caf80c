"""Section 5: the derived quantities against the printed ones, and the node grid."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from etsearch import (
    CAMERA_DOWN_ROTATION,
    ScenarioError,
    SpaceParameters,
    arm_xml,
    build_nodes,
    camera_flange_pose,
    compute_geometry,
    ik,
)
from etsearch.robot.camera import StereoCamera


@pytest.fixture(scope="module")
def paper():
    return compute_geometry()


@pytest.fixture(scope="module")
def tables():
    return compute_geometry(SpaceParameters(chain="table_a1"))


@pytest.fixture(scope="module")
def grid(paper):
    return build_nodes(paper, 0.03)


# One unit of the last printed digit, unless noted.
PRINTED = [
    ("r_V", 1.716, 1e-3),  # (54)
    ("r_T", 1.606, 1e-3),  # (55)
    ("theta1_deg", 16.77, 1e-2),  # (56)
    ("theta2_deg", 17.95, 1e-2),  # (57)
    ("r_Vr", 2.044, 1e-3),  # (58)
    ("r_Tr", 2.138, 1e-3),  # (59)
    ("L_VT_min", 4.182, 1e-3),  # (60)
    ("L_M_min", 2.829, 1e-3),  # (61)
    ("d", 0.064, 1e-3),  # (62)
    ("px_per_mm", 367.0, 1.0),  # (64)
    ("d_H_mm", 0.0136, 1e-4),  # (65)
    ("Z_max", 2.47, 1e-2),  # (67)
    ("Z_C_max", 2.211, 1e-3),  # (68)
    ("L_M_max", 2.925, 1e-3),  # (72)
    ("tan_half_alpha", 0.934, 1e-3),  # section 5.3
    ("tan_half_beta", 0.524, 1e-3),
    ("Z_max_op", 1.972, 1e-3),  # (79)
    ("Z_min_op", 1.265, 1e-3),
]


@pytest.mark.parametrize(("key", "printed", "tol"), PRINTED)
def test_printed_chain_reproduces_the_paper(paper, key: str, printed: float, tol: float) -> None:
    assert getattr(paper, key) == pytest.approx(printed, abs=tol)


def test_quadratic_78(paper) -> None:
    a, b, c = paper.quadratic
    assert a == pytest.approx(1.872, abs=1e-3)
    assert b == pytest.approx(6.061, abs=1e-3)
    # The printed 4.670 follows from d rounded to 0.064 m before (77); the full-precision
    # d = 0.06424 m gives 4.6716, and it is that d that reproduces the printed roots (79).
    assert c == pytest.approx(4.670, abs=2e-3)
    for root in (paper.Z_min_op, paper.Z_max_op):
        assert a * root**2 - b * root + c == pytest.approx(0.0, abs=1e-12)


def test_table_a1_radii_beside_the_printed_ones(paper, tables) -> None:
    # Erratum 11: Table A1 gives 1.7238 and 1.6138 m, where (54)-(55) print 1.716 and 1.606 m.
    assert paper.table_a1["r_V"] == pytest.approx(1.7238, abs=1e-4)
    assert paper.table_a1["r_T"] == pytest.approx(1.6138, abs=1e-4)
    assert paper.table_a1["r_Vr"] == pytest.approx(2.0448, abs=1e-4)
    assert paper.table_a1["r_Tr"] == pytest.approx(2.1378, abs=1e-4)
    assert tables.r_V == pytest.approx(paper.table_a1["r_V"])
    assert tables.tan_half_alpha == pytest.approx(math.tan(math.radians(86.09 / 2)))
    assert tables.L_M_min < 2.83 < tables.L_M_max


def test_marker_bound_61_is_where_the_tool_sphere_meets_the_floor(paper) -> None:
    # The tool arm's shoulder centre O_T is L_VT beyond O_V = (a1, 0, L1); its dexterous sphere
    # of radius r_T meets the floor at horizontal distance sqrt(r_T² - L1²) before O_T.
    o_t = paper.a1 + paper.L_VT
    assert paper.L_M_min == pytest.approx(o_t - math.sqrt(paper.r_T**2 - paper.L1**2), abs=1e-12)
    assert paper.tool_base_x == pytest.approx(o_t + paper.a1)


def test_y_bounds_match_eq_84_in_the_interior(paper) -> None:
    z = np.linspace(paper.Z_min_op + 0.05, paper.Z_max_op - 0.03, 200)
    closed = 0.5 * np.sqrt(
        3.44 * z**2 - 2.0241 * z - 29.802 + 2.451 * np.sqrt(-29.475 * z**2 + 23.707 * z + 137.28)
    )
    numeric = paper.boundary_intersection_y(z)
    assert np.abs(numeric - closed).max() < 3.5e-3
    np.testing.assert_allclose(paper.y_bounds(z), numeric, atol=1e-12)


def test_y_bound_points_lie_on_both_boundaries(paper) -> None:
    z = np.linspace(paper.Z_min_op + 0.01, paper.Z_max_op - 0.01, 50)
    y = paper.y_bounds(z)
    x_min, x_max = paper.x_bounds(y * (1 - 1e-9), z)
    # At the widest Y the region pinches to one X: (85) and (86) meet.
    np.testing.assert_allclose(x_min, x_max, atol=2e-4)
    rho = paper.sphere_radius_at(z)
    np.testing.assert_allclose((x_max - paper.a1) ** 2 + y**2, rho**2, rtol=1e-6)


def test_x_bounds_are_eqs_85_and_86(paper) -> None:
    z, y = 1.6, 0.1
    x_min, x_max = paper.x_bounds(y, z)
    eq85 = math.sqrt(paper.r_V**2 - (z - paper.L1) ** 2 - y**2) + paper.a1
    t_a, t_b = paper.tan_half_alpha, paper.tan_half_beta
    eq86 = paper.L_M - math.sqrt((z - paper.d) ** 2 * t_a**2 - y**2 * t_a**2 / t_b**2)
    assert x_max == pytest.approx(eq85, abs=1e-12)
    assert x_min == pytest.approx(eq86, abs=1e-12)
    assert paper.contains([[0.5 * (x_min + x_max), y, z]]).all()
    assert not paper.contains([[x_max + 1e-3, y, z]]).any()
    assert not paper.contains([[x_min - 1e-3, y, z]]).any()


def test_grid_is_the_lattice_inside_the_space(paper, grid) -> None:
    h = grid.resolution
    np.testing.assert_allclose(grid.positions, grid.lattice * h, atol=1e-12)
    assert paper.contains(grid.positions).all()
    # Brute force over a box around the space: nothing inside is missed.
    i = np.arange(0, 80)
    j = np.arange(-12, 13)
    k = np.arange(35, 75)
    lat = np.stack(np.meshgrid(i, j, k, indexing="ij"), -1).reshape(-1, 3)
    pts = lat * h
    x, y, z = pts.T
    inside = (
        ((x - paper.a1) ** 2 + y**2 + (z - paper.L1) ** 2 <= paper.r_V**2)
        & (
            (x - paper.L_M) ** 2 / paper.tan_half_alpha**2 + y**2 / paper.tan_half_beta**2
            <= (z - paper.d) ** 2
        )
        & (z >= paper.d)
    )
    assert inside.sum() == grid.nodes_ideal
    assert {tuple(v) for v in lat[inside]} == {tuple(v) for v in grid.lattice}
    # Symmetric about the marker line.
    mirrored = {(a, -b, c) for a, b, c in map(tuple, grid.lattice)}
    assert mirrored == {tuple(v) for v in grid.lattice}


def test_realistic_nodes_are_reached_facing_down(grid) -> None:
    assert 0 < grid.nodes_realistic <= grid.nodes_ideal
    model = mujoco.MjModel.from_xml_string(arm_xml("camera"))
    data = mujoco.MjData(model)
    positions, rotations = camera_flange_pose(grid.realistic_positions)
    rng = np.random.default_rng(3)
    for idx in rng.choice(grid.nodes_realistic, size=40, replace=False):
        q = ik(positions[idx], rotations[idx])[0]
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        site = data.site("optical_center")
        np.testing.assert_allclose(site.xpos, grid.realistic_positions[idx], atol=1e-9)
        xmat = site.xmat.reshape(3, 3)
        np.testing.assert_allclose(xmat[:, 0], [0, 0, -1], atol=1e-9)  # optical axis down
        np.testing.assert_allclose(xmat[:, 1], [1, 0, 0], atol=1e-9)  # baseline along X̄_V
    np.testing.assert_allclose(rotations[0], CAMERA_DOWN_ROTATION)


def test_dropped_nodes_have_no_solution_inside_the_limits(grid) -> None:
    dropped = grid.positions[~grid.realistic]
    assert (grid.joint_solutions[~grid.realistic] == 0).all()
    assert (grid.joint_solutions[grid.realistic] > 0).all()
    positions, rotations = camera_flange_pose(dropped)
    for p, r in zip(positions[:10], rotations[:10], strict=True):
        with pytest.raises(Exception, match="no IK solution"):
            ik(p, r)


def test_paper_grid_has_enough_nodes_for_the_later_benchmarks(paper) -> None:
    nodes = build_nodes(paper, 0.018)
    assert nodes.nodes_realistic >= 2000


@pytest.mark.parametrize("bad", [0.0, -0.01, float("nan"), float("inf")])
def test_bad_resolution(paper, bad: float) -> None:
    with pytest.raises(ScenarioError, match="grid_resolution"):
        build_nodes(paper, bad)


def test_too_fine_grid_is_refused(paper) -> None:
    with pytest.raises(ScenarioError, match="coarser"):
        build_nodes(paper, 1e-4)


@pytest.mark.parametrize("L_M", [2.5, 2.8, 2.93, 3.5])
def test_marker_outside_73_is_refused(L_M: float) -> None:
    with pytest.raises(ScenarioError, match=r"^L_M .*eq\. \(73\)"):
        compute_geometry(SpaceParameters(L_M=L_M))


def test_arms_too_close_are_refused() -> None:
    with pytest.raises(ScenarioError, match=r"^L_VT .*eq\. \(60\)"):
        compute_geometry(SpaceParameters(L_VT=4.0))


def test_farther_tool_arm_moves_the_lower_bound() -> None:
    g = compute_geometry(SpaceParameters(L_VT=4.25, L_M=2.9))
    assert g.L_M_min == pytest.approx(2.829 + 0.068, abs=1.5e-3)


def test_the_camera_angles_of_view_are_section_5_3s() -> None:
    # section 5.3 prints tan(α/2) = 0.934 and tan(β/2) = 0.524 (β = 55.35°: 0.5245); the
    # sensor's width and height over twice the focal length give 0.934 and 0.525
    camera = StereoCamera()
    assert camera.tan_half_fov_width == pytest.approx(0.934, abs=1e-3)
    assert camera.tan_half_fov_height == pytest.approx(0.524, abs=1.5e-3)
    assert camera.tan_half_fov_height == pytest.approx(math.tan(math.radians(55.35 / 2)), abs=1e-3)
