"""Closed-form FK (B1)-(B5) and IK (B6)-(B13), corrected, against each other and the paper."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from etsearch import IRB4600, UnreachableError, fk, fk_nsad, ik, ik_batch
from etsearch.robot.kinematics import nsa_from_rotation, rotation_from_nsa


def _wrapped_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def test_zero_configuration(robot: IRB4600) -> None:
    pose = fk(np.zeros(6))
    np.testing.assert_allclose(pose.position, [1.270, 0.0, 1.570], atol=1e-15)
    np.testing.assert_allclose(pose.rotation, np.eye(3), atol=1e-15)


def test_scalar_equations_equal_matrix_form(rng, robot: IRB4600) -> None:
    q = rng.uniform(robot.lower, robot.upper, size=(2000, 6))
    pose = fk(q)
    n, s, a, d = fk_nsad(q)
    nsa = np.stack([n, s, a], axis=-1)
    np.testing.assert_allclose(nsa, nsa_from_rotation(pose.rotation), atol=1e-14)
    np.testing.assert_allclose(d, pose.position, atol=1e-14)
    np.testing.assert_allclose(rotation_from_nsa(nsa), pose.rotation, atol=1e-14)
    # [n s a] is a proper rotation.
    np.testing.assert_allclose(
        nsa @ np.swapaxes(nsa, -1, -2), np.broadcast_to(np.eye(3), nsa.shape), atol=1e-13
    )
    np.testing.assert_allclose(np.linalg.det(nsa), 1.0, atol=1e-13)


def _printed_b2_s(q: np.ndarray) -> np.ndarray:
    """(B2) exactly as printed in the paper."""
    c1, c4, c5, c6 = np.cos(q[0]), np.cos(q[3]), np.cos(q[4]), np.cos(q[5])
    s1, s4, s5, s6 = np.sin(q[0]), np.sin(q[3]), np.sin(q[4]), np.sin(q[5])
    c23, s23 = np.cos(q[1] + q[2]), np.sin(q[1] + q[2])
    return np.array(
        [
            c1 * s23 * (s4 * c6 + c4 * c5 * c6)
            + s1 * (s4 * c5 * s6 - c4 * c6)
            + c1 * c23 * s5 * s6,
            s1 * s23 * (s4 * c6 + c4 * c5 * c6)
            - c1 * (s4 * c5 * c6 - c4 * c6)
            + s1 * c23 * s5 * s6,
            c23 * (s4 * c6 + c4 * c5 * c6) - s23 * s5 * s6,
        ]
    )


def test_printed_equations_have_the_documented_typos(rng) -> None:
    q = np.array([0.3, 0.4, -0.2, 0.7, 0.9, 0.5])
    _, s, a, _ = fk_nsad(q)
    # (B2) as printed is not a unit vector in general; the corrected s is.
    assert abs(np.linalg.norm(_printed_b2_s(q)) - 1.0) > 1e-3
    assert np.linalg.norm(s) == pytest.approx(1.0, abs=1e-14)
    # (B3) as printed: a_z = c23 c4 s5 - s23 c5 (sign of the first term is wrong).
    c23, s23 = np.cos(q[1] + q[2]), np.sin(q[1] + q[2])
    printed_az = c23 * np.cos(q[3]) * np.sin(q[4]) - s23 * np.cos(q[4])
    assert abs(printed_az - a[2]) > 1e-2
    # (B4) as printed leaves out L4: at q = 0 it puts the flange at x = a1 + Lt = 0.31 m.
    robot = IRB4600()
    printed_dx_zero = robot.Lt + robot.a1
    assert fk(np.zeros(6)).position[0] - printed_dx_zero == pytest.approx(robot.L4)


def test_fk_ik_round_trip_ten_thousand_poses(rng, robot: IRB4600) -> None:
    q = rng.uniform(robot.lower, robot.upper, size=(10_000, 6))
    pose = fk(q)
    sols = ik_batch(pose.position, pose.rotation)
    assert sols.q.shape == (10_000, 8, 6)
    assert sols.any_valid.all()
    flat = sols.q.reshape(-1, 6)
    exists = np.isfinite(flat).all(axis=1)
    back = fk(flat[exists])
    target_p = np.repeat(pose.position, 8, axis=0)[exists]
    target_r = np.repeat(pose.rotation, 8, axis=0)[exists]
    assert np.linalg.norm(back.position - target_p, axis=1).max() < 1e-9
    assert np.abs(back.rotation - target_r).max() < 1e-9
    # The configuration that made each pose is one of the branches (q4, q6 modulo 2π).
    diff = _wrapped_diff(sols.q, q[:, None, :])
    diff[~np.isfinite(diff)] = np.inf
    recovered = (diff.max(axis=-1) < 1e-6).any(axis=1)
    assert recovered.all()


def test_valid_branches_respect_the_limits(rng, robot: IRB4600) -> None:
    q = rng.uniform(robot.lower, robot.upper, size=(2000, 6))
    pose = fk(q)
    sols = ik_batch(pose.position, pose.rotation)
    valid_q = sols.q[sols.valid]
    assert robot.within_limits(valid_q).all()
    invalid_existing = ~sols.valid & np.isfinite(sols.q).all(axis=-1)
    assert not robot.within_limits(sols.q[invalid_existing]).any()


def test_all_eight_branches_are_distinct_for_a_generic_pose(robot: IRB4600) -> None:
    pose = fk(np.array([0.2, -0.2, -1.0, 0.5, 0.6, 0.7]))  # wrist centre near axis 1
    sols = ik_batch(pose.position, pose.rotation)
    q = sols.q[0]
    assert np.isfinite(q).all()
    for i in range(8):
        for j in range(i + 1, 8):
            assert _wrapped_diff(q[i], q[j]).max() > 1e-3
    # Shoulder flips differ by π in q1, wrist flips negate q5.
    assert _wrapped_diff(q[0, 0], q[4, 0] - np.pi) < 1e-12
    assert q[0, 4] == pytest.approx(-q[1, 4])


def test_all_turns_adds_the_400_degree_copies(robot: IRB4600) -> None:
    pose = fk(np.array([0.1, 0.2, -0.3, 0.4, 0.5, 0.6]))
    one = ik(pose.position, pose.rotation)
    many = ik(pose.position, pose.rotation, all_turns=True)
    assert many.shape[0] > one.shape[0]
    assert robot.within_limits(many).all()
    back = fk(many)
    assert np.abs(back.position - pose.position).max() < 1e-9
    # q4 and q6 each reach 2π further in one direction and stay within ±400°.
    assert np.abs(many[:, 3]).max() > np.pi


def test_wrist_singularity_is_handled(robot: IRB4600) -> None:
    q = np.array([0.1, 0.2, -0.3, 0.4, 0.0, 0.6])
    pose = fk(q)
    sols = ik(pose.position, pose.rotation)
    back = fk(sols)
    assert np.abs(back.position - pose.position).max() < 1e-9
    assert np.abs(back.rotation - pose.rotation).max() < 1e-9
    # Only q4 + q6 is defined there.
    assert np.any(np.abs(_wrapped_diff(sols[:, 3] + sols[:, 5], np.array(q[3] + q[5]))) < 1e-9)


def test_out_of_reach_raises(robot: IRB4600) -> None:
    with pytest.raises(UnreachableError, match="outside the arm's reach"):
        ik([3.0, 0.0, 1.0], np.eye(3))


def test_outside_joint_limits_raises() -> None:
    # Made by a configuration outside Table A2 (q2 = -122.6°, q3 = +106.6°): the pose exists
    # geometrically, but no branch of it lies inside the limits.
    pose = fk(np.array([0.0, -2.14, 1.86, 0.0, -1.84, 0.0]))
    sols = ik_batch(pose.position, pose.rotation)
    assert np.isfinite(sols.q).all(axis=-1).any()
    with pytest.raises(UnreachableError, match="joint limits"):
        ik(pose.position, pose.rotation)


def test_bad_shapes_raise() -> None:
    with pytest.raises(ValueError, match="shape"):
        ik_batch(np.zeros((2, 3)), np.broadcast_to(np.eye(3), (3, 3, 3)))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=6, max_size=6),
)
def test_round_trip_property(u: list[float]) -> None:
    robot = IRB4600()
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    q = lo + (np.asarray(u) + 1.0) / 2.0 * (hi - lo)
    pose = fk(q)
    sols = ik(pose.position, pose.rotation)
    back = fk(sols)
    assert np.abs(back.position - pose.position).max() < 1e-9
    assert np.abs(back.rotation - pose.rotation).max() < 1e-9


def test_b8_needs_the_corrected_denominator_and_b9_holds(rng, robot: IRB4600) -> None:
    q = rng.uniform(robot.lower, robot.upper, size=(500, 6))
    pose = fk(q)
    sols = ik_batch(pose.position, pose.rotation)
    front_up = sols.q[:, 0, :]  # shoulder front, elbow up: the branch (B7)-(B9) print
    ok = np.isfinite(front_up).all(axis=1)
    wrist = pose.position - robot.Lt * pose.rotation[:, :, 0]  # (B6)
    r = np.hypot(wrist[:, 0], wrist[:, 1]) - robot.a1
    h = wrist[:, 2] - robot.L1
    D = np.hypot(r, h)
    L34 = robot.L34
    num = robot.L2**2 + r**2 + h**2 - robot.L3**2 - robot.L4**2
    b8 = np.pi / 2 - np.arccos(num / (2 * robot.L2 * D)) - np.arctan2(h, r)
    np.testing.assert_allclose(_wrapped_diff(b8[ok], front_up[ok, 1]), 0.0, atol=1e-7)
    with np.errstate(invalid="ignore"):
        printed = np.pi / 2 - np.arccos(num / (2 * robot.L2 * L34)) - np.arctan2(h, r)
    assert np.nanmax(_wrapped_diff(printed[ok], front_up[ok, 1])) > 0.1
    b9_arg = (robot.L2**2 + L34**2 - r**2 - h**2) / (2 * robot.L2 * L34)
    b9 = np.pi - np.arccos(b9_arg) - np.arctan(robot.L4 / robot.L3)
    np.testing.assert_allclose(_wrapped_diff(b9[ok], front_up[ok, 2]), 0.0, atol=1e-7)


def test_b10_to_b12_hold_modulo_pi(rng, robot: IRB4600) -> None:
    q = rng.uniform(robot.lower, robot.upper, size=(500, 6))
    n, s, a, _ = fk_nsad(q)
    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    c23, s23 = np.cos(q[:, 1] + q[:, 2]), np.sin(q[:, 1] + q[:, 2])
    b10 = np.arccos(np.clip(c1 * c23 * a[:, 0] + s1 * c23 * a[:, 1] - s23 * a[:, 2], -1, 1))
    np.testing.assert_allclose(b10, np.abs(q[:, 4]), atol=1e-7)
    b11 = np.arctan(
        (s1 * a[:, 0] - c1 * a[:, 1]) / (c1 * s23 * a[:, 0] + s1 * s23 * a[:, 1] + c23 * a[:, 2])
    )
    b12 = -np.arctan(
        (c1 * c23 * s[:, 0] + s1 * c23 * s[:, 1] - s23 * s[:, 2])
        / (c1 * c23 * n[:, 0] + s1 * c23 * n[:, 1] - s23 * n[:, 2])
    )
    mod_pi = lambda x, y: np.abs((x - y + np.pi / 2) % np.pi - np.pi / 2)  # noqa: E731
    assert mod_pi(b11, q[:, 3]).max() < 1e-6
    assert mod_pi(b12, q[:, 5]).max() < 1e-6


def test_a_configuration_on_a_minus_pi_limit_is_found() -> None:
    """Axis 3's lower limit is −180°: the closed form's +π is the same angle and must count."""
    robot = IRB4600()
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    q = lo + (np.array([0.0, 1.0, -1.0, 0.0, -1.0, 0.0]) + 1.0) / 2.0 * (hi - lo)
    assert q[2] == pytest.approx(-np.pi)
    pose = fk(q)
    sols = ik(pose.position, pose.rotation)
    assert np.abs(fk(sols).position - pose.position).max() < 1e-9
    assert robot.within_limits(sols).all()
