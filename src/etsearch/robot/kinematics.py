"""Closed-form kinematics of the ABB IRB 4600-45/2.05 (Appendix B of the paper).

Conventions (the same as ``models/irb4600.xml``):

* Lengths in [m], angles in [rad]. The base frame has z up; in the zero configuration the upper
  arm is vertical, the forearm points along +x and every link frame is parallel to the base.
* Joint axes are z, y, y, x, y, x. Positive q2 tilts the upper arm forward, positive q3 tilts
  the forearm down (ABB's signs).
* The *flange frame* sits at the flange point P (joint 6, Table A1: (1.270, 0, 1.570) m at zero).
  Its x axis is the approach axis of joint 6. Its rotation matrix ``R`` has the flange axes as
  columns, exactly as MuJoCo's ``site_xmat`` and Pinocchio's ``oMf`` report them.
* The paper's directional vectors are the columns of ``[n s a] = [-R[:, 2], R[:, 1], R[:, 0]]``
  (:func:`nsa_from_rotation`).

The typos of (B1)–(B12) that the corrected equations below fix are listed in ``docs/kinematics.md``
and checked in ``tests/test_kinematics.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import ArgumentError, UnreachableError

__all__ = [
    "IRB4600",
    "IKSolutions",
    "Pose",
    "fk",
    "fk_nsad",
    "ik",
    "ik_batch",
    "nsa_from_rotation",
    "rotation_from_nsa",
]

FloatArray = NDArray[np.float64]

_DEG = np.pi / 180.0


@dataclass(frozen=True)
class IRB4600:
    """Dimensions (Table A1) and limits (Table A2) of the IRB 4600-45/2.05.

    Attributes:
        L1: Height of joint 2 above the base, in [m].
        L2: Upper-arm length, joint 2 to joint 3, in [m].
        L3: Elbow offset, joint 3 to the forearm axis, in [m].
        L4: Forearm length, elbow to the wrist centre H, in [m].
        a1: Forward offset of joint 2 from axis 1, in [m].
        Lt: Spherical-wrist length, wrist centre H to flange point P, in [m].
        lower: Lower joint limits, shape (6,), in [rad].
        upper: Upper joint limits, shape (6,), in [rad].
        max_speed: Joint speed limits, shape (6,), in [rad/s] (175, 175, 175, 250, 250, 360 °/s).
        max_accel: Joint acceleration limits of the ``smooth`` reference, shape (6,), in
            [rad/s²]. ABB does not publish them; 12 rad/s² on axes 1-3 and 35 rad/s² on the
            wrist are estimates (docs/energy.md); the drive's torque and current limits are
            checked as well, pose by pose.
    """

    L1: float = 0.495
    L2: float = 0.900
    L3: float = 0.175
    L4: float = 0.960
    a1: float = 0.175
    Lt: float = 0.135
    lower: tuple[float, ...] = field(
        default=tuple(_DEG * np.array([-180.0, -90.0, -180.0, -400.0, -125.0, -400.0]))
    )
    upper: tuple[float, ...] = field(
        default=tuple(_DEG * np.array([180.0, 150.0, 75.0, 400.0, 120.0, 400.0]))
    )
    max_speed: tuple[float, ...] = field(
        default=tuple(_DEG * np.array([175.0, 175.0, 175.0, 250.0, 250.0, 360.0]))
    )
    max_accel: tuple[float, ...] = (12.0, 12.0, 12.0, 35.0, 35.0, 35.0)

    @property
    def L34(self) -> float:
        """Distance from joint 3 to the wrist centre, sqrt(L3² + L4²), in [m]."""
        return float(np.hypot(self.L3, self.L4))

    @property
    def gamma(self) -> float:
        """Angle of the joint-3-to-wrist line above the forearm axis, atan2(L3, L4), in [rad]."""
        return float(np.arctan2(self.L3, self.L4))

    def within_limits(self, q: ArrayLike, tol: float = 1e-12) -> NDArray[np.bool_]:
        """Whether joint vectors lie inside Table A2's limits.

        Args:
            q: Joint angles, shape (..., 6), in [rad].
            tol: Slack on each bound, in [rad].

        Returns:
            Boolean array of shape (...).
        """
        q = np.asarray(q, dtype=float)
        lo = np.asarray(self.lower) - tol
        hi = np.asarray(self.upper) + tol
        inside: NDArray[np.bool_] = np.all((q >= lo) & (q <= hi), axis=-1)
        return inside


@dataclass(frozen=True)
class Pose:
    """A rigid pose of the flange frame in the base frame.

    Attributes:
        position: Flange point P, shape (3,) or (n, 3), in [m].
        rotation: Flange axes as columns, shape (3, 3) or (n, 3, 3).
    """

    position: FloatArray
    rotation: FloatArray


@dataclass(frozen=True)
class IKSolutions:
    """Every inverse-kinematics branch for a batch of poses.

    Branch ``b`` is ``4 * shoulder + 2 * elbow + wrist`` with shoulder 0 = front (wrist centre on
    the side of axis 1 that joint 2 faces), elbow 0 = up, wrist 0 = q5 ≥ 0. With ``all_turns``,
    each branch is followed by its copies with q4 and q6 shifted by multiples of 2π (±400° ranges).

    Attributes:
        q: Joint angles, shape (n, b, 6), in [rad]; NaN where a branch does not exist.
        valid: Branch exists and lies inside the joint limits, shape (n, b).
    """

    q: FloatArray
    valid: NDArray[np.bool_]

    @property
    def any_valid(self) -> NDArray[np.bool_]:
        """Whether each pose has at least one solution inside the limits, shape (n,)."""
        valid: NDArray[np.bool_] = np.any(self.valid, axis=1)
        return valid


def _rot_z(t: FloatArray) -> FloatArray:
    c, s = np.cos(t), np.sin(t)
    z, o = np.zeros_like(t), np.ones_like(t)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def _rot_y(t: FloatArray) -> FloatArray:
    c, s = np.cos(t), np.sin(t)
    z, o = np.zeros_like(t), np.ones_like(t)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def _rot_x(t: FloatArray) -> FloatArray:
    c, s = np.cos(t), np.sin(t)
    z, o = np.zeros_like(t), np.ones_like(t)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


def _wrap(angle: FloatArray) -> FloatArray:
    """Wrap angles to (-π, π]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def fk(q: ArrayLike, robot: IRB4600 | None = None) -> Pose:
    """Forward kinematics of the flange frame, (B1)–(B5) in matrix form.

    R = Rz(q1) · Ry(q2 + q3) · Rx(q4) · Ry(q5) · Rx(q6), and P = H + Lt · R[:, 0] with the wrist
    centre H = (c1 ρ, s1 ρ, L1 + L2 c2 + L3 c23 − L4 s23), ρ = a1 + L2 s2 + L3 s23 + L4 c23.

    Args:
        q: Joint angles, shape (6,) or (n, 6), in [rad].
        robot: Dimensions; the IRB 4600-45/2.05 by default.

    Returns:
        The flange pose, with shapes (3,), (3, 3) or (n, 3), (n, 3, 3).
    """
    robot = robot or IRB4600()
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    q1, q2, q3, q4, q5, q6 = q.T
    q23 = q2 + q3
    rot = _rot_z(q1) @ _rot_y(q23) @ _rot_x(q4) @ _rot_y(q5) @ _rot_x(q6)
    rho = robot.a1 + robot.L2 * np.sin(q2) + robot.L3 * np.sin(q23) + robot.L4 * np.cos(q23)
    height = robot.L1 + robot.L2 * np.cos(q2) + robot.L3 * np.cos(q23) - robot.L4 * np.sin(q23)
    wrist = np.stack([np.cos(q1) * rho, np.sin(q1) * rho, height], axis=-1)
    pos = wrist + robot.Lt * rot[:, :, 0]
    if single:
        return Pose(position=pos[0], rotation=rot[0])
    return Pose(position=pos, rotation=rot)


def fk_nsad(q: ArrayLike, robot: IRB4600 | None = None) -> tuple[FloatArray, ...]:
    """The corrected scalar equations (B1)–(B4): the paper's n, s, a and d vectors.

    Written term by term like the paper so that each correction is visible:

    * (B2): the printed ``c4 c5 c6`` in s_x, s_y, s_z and ``s4 c5 c6`` in s_y read ``c4 c5 s6``
      and ``s4 c5 s6``;
    * (B3): a_z is ``−c23 c4 s5 − s23 c5`` (the printed ``+c23 c4 s5`` has the wrong sign);
    * (B4): the forearm length L4 is missing; the position is the wrist centre plus Lt · a.

    Args:
        q: Joint angles, shape (6,) or (n, 6), in [rad].
        robot: Dimensions; the IRB 4600-45/2.05 by default.

    Returns:
        ``(n, s, a, d)``, each of shape (3,) or (n, 3); d is the flange point P in [m].
    """
    robot = robot or IRB4600()
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    c1, c2, c4, c5, c6 = (np.cos(q[:, i]) for i in (0, 1, 3, 4, 5))
    s1, s2, s4, s5, s6 = (np.sin(q[:, i]) for i in (0, 1, 3, 4, 5))
    c23, s23 = np.cos(q[:, 1] + q[:, 2]), np.sin(q[:, 1] + q[:, 2])
    n = np.stack(
        [
            c1 * s23 * (s4 * s6 - c4 * c5 * c6)
            - s1 * (s4 * c5 * c6 + c4 * s6)
            - c1 * c23 * s5 * c6,
            s1 * s23 * (s4 * s6 - c4 * c5 * c6)
            + c1 * (s4 * c5 * c6 + c4 * s6)
            - s1 * c23 * s5 * c6,
            c23 * (s4 * s6 - c4 * c5 * c6) + s23 * s5 * c6,
        ],
        axis=-1,
    )
    s = np.stack(
        [
            c1 * s23 * (s4 * c6 + c4 * c5 * s6)
            + s1 * (s4 * c5 * s6 - c4 * c6)
            + c1 * c23 * s5 * s6,
            s1 * s23 * (s4 * c6 + c4 * c5 * s6)
            - c1 * (s4 * c5 * s6 - c4 * c6)
            + s1 * c23 * s5 * s6,
            c23 * (s4 * c6 + c4 * c5 * s6) - s23 * s5 * s6,
        ],
        axis=-1,
    )
    a = np.stack(
        [
            -c1 * s23 * c4 * s5 - s1 * s4 * s5 + c1 * c23 * c5,
            -s1 * s23 * c4 * s5 + c1 * s4 * s5 + s1 * c23 * c5,
            -c23 * c4 * s5 - s23 * c5,
        ],
        axis=-1,
    )
    reach = robot.L3 * s23 + robot.L4 * c23 + robot.L2 * s2 + robot.a1
    d = np.stack(
        [
            robot.Lt * a[:, 0] + c1 * reach,
            robot.Lt * a[:, 1] + s1 * reach,
            robot.Lt * a[:, 2] + robot.L3 * c23 - robot.L4 * s23 + robot.L2 * c2 + robot.L1,
        ],
        axis=-1,
    )
    if single:
        return n[0], s[0], a[0], d[0]
    return n, s, a, d


def nsa_from_rotation(rotation: ArrayLike) -> FloatArray:
    """The paper's ``[n s a]`` matrix from a flange rotation: ``[-R[:, 2], R[:, 1], R[:, 0]]``."""
    r = np.asarray(rotation, dtype=float)
    return np.stack([-r[..., :, 2], r[..., :, 1], r[..., :, 0]], axis=-1)


def rotation_from_nsa(nsa: ArrayLike) -> FloatArray:
    """Inverse of :func:`nsa_from_rotation`: ``R = [a, s, -n]``."""
    m = np.asarray(nsa, dtype=float)
    return np.stack([m[..., :, 2], m[..., :, 1], -m[..., :, 0]], axis=-1)


def ik_batch(
    position: ArrayLike,
    rotation: ArrayLike,
    robot: IRB4600 | None = None,
    *,
    all_turns: bool = False,
) -> IKSolutions:
    """Closed-form inverse kinematics, (B6)–(B13) corrected, for a batch of flange poses.

    Steps: the wrist centre H = P − Lt · a (B6); q1 from atan2 (B7), plus the shoulder flip
    q1 + π; q3 and q2 from the planar two-link problem (B8)–(B9), both elbow branches; q4, q5, q6
    from ``(Rz(q1) Ry(q2 + q3))ᵀ R = Rx(q4) Ry(q5) Rx(q6)`` (B10)–(B12), both wrist branches. At
    the wrist singularity (q5 = 0) only q4 + q6 is defined; q4 = 0 (or π in the flipped branch).

    Args:
        position: Flange points P, shape (3,) or (n, 3), in [m].
        rotation: Flange rotations, shape (3, 3) or (n, 3, 3).
        robot: Dimensions and limits; the IRB 4600-45/2.05 by default.
        all_turns: Also return the copies of each branch with q4 and q6 shifted by ±2π that stay
            inside the ±400° limits (9 per branch instead of 1).

    Returns:
        All branches, shape (n, 8, 6) or (n, 72, 6) with ``valid`` flags.
    """
    robot = robot or IRB4600()
    p = np.atleast_2d(np.asarray(position, dtype=float))
    r = np.asarray(rotation, dtype=float)
    if r.ndim == 2:
        r = r[None]
    if p.shape[-1] != 3 or r.shape[-2:] != (3, 3) or p.shape[0] != r.shape[0]:
        raise ValueError(
            f"position must have shape (n, 3) and rotation (n, 3, 3); got {p.shape}, {r.shape}"
        )
    n = p.shape[0]
    wrist = p - robot.Lt * r[:, :, 0]
    rho_abs = np.hypot(wrist[:, 0], wrist[:, 1])
    h = wrist[:, 2] - robot.L1
    base_q1 = np.arctan2(wrist[:, 1], wrist[:, 0])
    L2, L34, gamma = robot.L2, robot.L34, robot.gamma
    out = np.full((n, 8, 6), np.nan)
    for shoulder in (0, 1):
        q1 = base_q1 if shoulder == 0 else _wrap(base_q1 + np.pi)
        x = rho_abs - robot.a1 if shoulder == 0 else -rho_abs - robot.a1
        k = (x * x + h * h - L2 * L2 - L34 * L34) / (2.0 * L2 * L34)
        reachable = np.abs(k) <= 1.0 + 1e-12
        kc = np.clip(k, -1.0, 1.0)
        root = np.sqrt(np.maximum((1.0 - kc) * (1.0 + kc), 0.0))
        for elbow in (0, 1):
            # sin(gamma - q3) = k; elbow up: gamma - q3 = atan2(k, +root), down: pi - that.
            q3 = gamma - np.arctan2(kc, root) if elbow == 0 else gamma - np.arctan2(kc, -root)
            q3 = _wrap(q3)
            phi = q3 - gamma
            A = L2 - L34 * np.sin(phi)
            B = L34 * np.cos(phi)
            q2 = np.arctan2(A * x - B * h, B * x + A * h)
            base = _rot_z(q1) @ _rot_y(q2 + q3)
            m = np.swapaxes(base, -1, -2) @ r
            s5 = np.hypot(m[:, 1, 0], m[:, 2, 0])
            singular = s5 < 1e-10
            q5 = np.arctan2(s5, m[:, 0, 0])
            q4 = np.where(singular, 0.0, np.arctan2(m[:, 1, 0], -m[:, 2, 0]))
            q6 = np.where(
                singular,
                np.arctan2(m[:, 2, 1], m[:, 1, 1]),
                np.arctan2(m[:, 0, 1], m[:, 0, 2]),
            )
            for wrist_flip in (0, 1):
                if wrist_flip == 0:
                    w4, w5, w6 = q4, q5, q6
                else:
                    w4, w5, w6 = _wrap(q4 + np.pi), -q5, _wrap(q6 + np.pi)
                b = 4 * shoulder + 2 * elbow + wrist_flip
                sol = np.stack([q1, q2, q3, w4, w5, w6], axis=-1)
                out[:, b, :] = np.where(reachable[:, None], sol, np.nan)
    if all_turns:
        shifts = np.array([-2.0 * np.pi, 0.0, 2.0 * np.pi])
        d4, d6 = np.meshgrid(shifts, shifts, indexing="ij")
        offsets = np.zeros((9, 6))
        offsets[:, 3] = d4.ravel()
        offsets[:, 5] = d6.ravel()
        # Put the unshifted copy first within each branch.
        order = np.argsort(np.abs(offsets[:, 3]) + np.abs(offsets[:, 5]), kind="stable")
        offsets = offsets[order]
        out = (out[:, :, None, :] + offsets[None, None, :, :]).reshape(n, 72, 6)
    out = _into_limits(out, robot)
    valid = np.isfinite(out).all(axis=-1) & robot.within_limits(np.nan_to_num(out, nan=1e9))
    return IKSolutions(q=out, valid=valid)


def _into_limits(q: FloatArray, robot: IRB4600, tol: float = 1e-12) -> FloatArray:
    """Replace an angle outside its joint's limits by its 2π copy where that copy is inside.

    The closed form returns angles in (−π, π]; a joint whose limit is at −π (axis 3's −180°)
    would otherwise lose the solution that sits exactly on the limit (+π there is the same
    rotation). Shape (..., 6) in and out, in [rad].
    """
    lo = np.asarray(robot.lower) - tol
    hi = np.asarray(robot.upper) + tol
    two_pi = 2.0 * np.pi
    with np.errstate(invalid="ignore"):
        down = (q > hi) & (q - two_pi >= lo)
        up = (q < lo) & (q + two_pi <= hi)
    return np.where(down, q - two_pi, np.where(up, q + two_pi, q))


def ik(
    position: ArrayLike,
    rotation: ArrayLike,
    robot: IRB4600 | None = None,
    *,
    all_turns: bool = False,
) -> FloatArray:
    """Every joint solution inside the limits for one flange pose.

    Args:
        position: Flange point P, shape (3,), in [m].
        rotation: Flange rotation, shape (3, 3).
        robot: Dimensions and limits; the IRB 4600-45/2.05 by default.
        all_turns: Include the ±2π copies of q4 and q6 (see :func:`ik_batch`).

    Returns:
        Joint angles, shape (k, 6), in [rad], in branch order (see :class:`IKSolutions`).

    Raises:
        ArgumentError: The position or the rotation holds NaN or an infinity.
        UnreachableError: No branch exists inside the joint limits.
    """
    pos = np.asarray(position, dtype=float).reshape(3)
    rot = np.asarray(rotation, dtype=float).reshape(3, 3)
    if not (np.isfinite(pos).all() and np.isfinite(rot).all()):
        raise ArgumentError(
            f"ik: position {pos.tolist()} m and rotation must be finite numbers (NaN is not a "
            "pose, and not an unreachable one)"
        )
    sols = ik_batch(pos, rot, robot, all_turns=all_turns)
    q: FloatArray = sols.q[0][sols.valid[0]]
    if q.shape[0] == 0:
        exists = np.isfinite(sols.q[0]).all(axis=-1).any()
        why = "outside the joint limits of Table A2" if exists else "outside the arm's reach"
        raise UnreachableError(
            f"flange pose at position {np.round(pos, 6).tolist()} m is {why}: no IK solution"
        )
    return q
