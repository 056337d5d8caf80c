"""Consistency checks of a drive train against the arm it drives (docs/energy.md).

A motor preset is only physical if its motors can move and hold the arm. For each joint this
module checks

(a) speed: the motor speed at the axis speed limit, r · q̇_max, against the rated and the maximum
    motor speed;
(b) torque: the worst static gravity torque over the joint range, with a point payload at the
    flange, against the peak and the rated joint torque T · r;
(c) current: the static holding current at that worst pose against the rated current;
(d) inertia: the reflected rotor inertia r² J_m against the link inertia about the axis at a
    typical pose (an order-of-magnitude comparison, no pass or fail).

Gravity comes from Pinocchio on the camera arm (``models/irb4600.xml`` with the Zed-2-like camera)
plus a point mass ``payload_kg`` on the tool axis, :data:`PAYLOAD_OFFSET_M` beyond the flange. A
limit of inf means "no rating" (Table A4 gives none): its check passes trivially and reports so.
Joint torques are taken through an ideal gear (no gear efficiency).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from etsearch.assets import load_pinocchio_arm
from etsearch.errors import ScenarioError
from etsearch.robot.kinematics import IRB4600
from etsearch.robot.motors import MotorParameters

if TYPE_CHECKING:
    import pinocchio as pin

__all__ = [
    "GRID_STEP",
    "PAYLOAD_OFFSET_M",
    "TYPICAL_POSE",
    "WRIST_Q5",
    "DriveTrainCheck",
    "GravityLoad",
    "arm_with_payload",
    "check_drive_train",
    "check_holding",
    "holds_the_arm",
    "worst_gravity",
]

FloatArray = NDArray[np.float64]

#: Where the point payload sits: this far beyond the flange point P on the tool axis, in [m]
#: (an estimate; ABB's load diagram was not retrieved).
PAYLOAD_OFFSET_M = 0.1

#: Step of the q2, q3 grid the worst gravity torque is searched on, in [rad] (2.5°).
GRID_STEP = math.radians(2.5)

#: Wrist angles q5 searched at every (q2, q3), in [rad] (0°, ±45°, ±90°).
WRIST_Q5 = tuple(math.radians(a) for a in (-90.0, -45.0, 0.0, 45.0, 90.0))

#: The pose at which link inertias are compared with the reflected rotor inertia, in [rad]: the
#: zero pose (upper arm up, forearm forward, flange forward).
TYPICAL_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

#: The arm whose limits the checks use by default (Table A2).
_ARM = IRB4600()

#: Below this gravity torque a joint carries no load, in [N·m].
_NO_LOAD = 1e-6


def arm_with_payload(payload_kg: float) -> pin.Model:
    """The camera arm with a point mass on the tool axis, :data:`PAYLOAD_OFFSET_M` past the flange.

    Args:
        payload_kg: Point payload, in [kg], >= 0 (0: the camera arm as the scenarios use it).

    Returns:
        A Pinocchio model; the payload is added to the inertia of joint 6's body.
    """
    import pinocchio as pin  # imported on first use (0.12 s of CPU)

    model = load_pinocchio_arm("camera")
    if payload_kg > 0.0:
        flange = model.frames[model.getFrameId("link6")]
        point = flange.placement.act(np.array([PAYLOAD_OFFSET_M, 0.0, 0.0]))
        j6 = model.njoints - 1
        model.inertias[j6] = model.inertias[j6] + pin.Inertia(
            float(payload_kg), point, np.zeros((3, 3))
        )
    return model


def _gravity(model: pin.Model, q: FloatArray) -> FloatArray:
    """Static gravity torques g(q) for a batch, shape (N, n_joints), in [N·m]."""
    qT = np.asfortranarray(q.T)
    zeros = np.zeros_like(qT, order="F")
    tau = np.empty_like(qT, order="F")
    import pinocchio as pin

    pin.rneaInParallel(1, pin.ModelPool(model, 1), qT, zeros, zeros, tau)
    return np.asarray(tau.T)


def _joint_grid(lower: float, upper: float, must: tuple[float, ...] = ()) -> FloatArray:
    """GRID_STEP points from lower to upper, both ends and the ``must`` angles included."""
    n = max(2, math.ceil((upper - lower) / GRID_STEP) + 1)
    points = np.concatenate(
        [np.linspace(lower, upper, n), [m for m in must if lower <= m <= upper]]
    )
    return np.unique(points)


def _read_only(arr: NDArray[Any]) -> NDArray[Any]:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class GravityLoad:
    """The worst static gravity torque on each joint over the searched poses.

    Attributes:
        payload_kg: Point payload at the flange, in [kg].
        torque: Largest |g_j(q)| per joint, shape (n,) (n joints: 6, or 7 for the Panda), in
            [N·m], joint side.
        pose: The pose at which each joint's maximum occurs, shape (n, n), row j for joint j,
            in [rad].
        poses_searched: How many poses the grid held.
    """

    payload_kg: float
    torque: FloatArray
    pose: FloatArray
    poses_searched: int


@lru_cache(maxsize=8)
def worst_gravity(payload_kg: float = 0.0, robot: IRB4600 = _ARM) -> GravityLoad:
    """Search q2, q3 (a GRID_STEP grid over the joint limits) and q5 (:data:`WRIST_Q5`).

    q1 does not matter (axis 1 is vertical), q4 = q6 = 0 (the wrist pitches in the arm's plane,
    the worst case for axis 5). The grid holds full horizontal reach, q2 = 90°, q3 = −90°.

    Args:
        payload_kg: Point payload at the flange (:func:`arm_with_payload`), in [kg], >= 0.
        robot: Joint limits (Table A2).

    Returns:
        The worst torque per joint and where it occurs (cached per payload and robot).
    """
    if not payload_kg >= 0.0 or not math.isfinite(payload_kg):
        raise ScenarioError(f"payload_kg = {payload_kg}: must be finite and >= 0")
    lo, hi = robot.lower, robot.upper
    q2 = _joint_grid(lo[1], hi[1], (math.pi / 2,))
    q3 = _joint_grid(lo[2], hi[2], (-math.pi / 2,))
    q5 = np.array([a for a in WRIST_Q5 if lo[4] <= a <= hi[4]])
    g2, g3, g5 = np.meshgrid(q2, q3, q5, indexing="ij")
    q = np.zeros((g2.size, 6))
    q[:, 1], q[:, 2], q[:, 4] = g2.ravel(), g3.ravel(), g5.ravel()
    tau = np.abs(_gravity(arm_with_payload(payload_kg), q))
    worst = np.argmax(tau, axis=0)
    return GravityLoad(
        payload_kg=float(payload_kg),
        torque=_read_only(tau[worst, np.arange(6)].copy()),
        pose=_read_only(q[worst].copy()),
        poses_searched=int(q.shape[0]),
    )


def _ratio(demand: FloatArray, limit: FloatArray) -> FloatArray:
    """The ratio demand / limit, 0 where the limit is inf (no rating)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(np.isinf(limit), 0.0, demand / limit)
    return _read_only(np.asarray(out, dtype=float))


def _margin(capacity: FloatArray, load: FloatArray) -> FloatArray:
    """The ratio capacity / load, inf where there is no load or no rating."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where((load <= _NO_LOAD) | np.isinf(capacity), np.inf, capacity / load)
    return _read_only(np.asarray(out, dtype=float))


@dataclass(frozen=True, eq=False)
class DriveTrainCheck:
    """The consistency checks of one drive train, all arrays one value per joint.

    Shape (n,): 6 on the IRB 4600 and the URs, 7 on the Panda.

    Attributes:
        motors: The checked parameters.
        payload_kg: Point payload at the flange the torque and current checks carry, in [kg].
        motor_speed: Motor speed at the axis speed limit, r · q̇_max, in [rad/s].
        speed_over_rated: motor_speed / n_rated (0: no rating); above 1 is normal for robot axes,
            which reach top speed only briefly.
        speed_over_max: motor_speed / n_max (0: no rating); must not exceed 1.
        gravity: Worst static gravity torque over the searched poses, in [N·m], joint side.
        gravity_pose: Where each joint's worst gravity occurs, shape (n, n), in [rad] (any pose
            for a joint without load; ``to_dict`` writes null there).
        peak_joint_torque: T_peak · r, in [N·m] (inf: no rating).
        rated_joint_torque: T_rated · r, in [N·m] (inf: no rating).
        peak_margin: T_peak · r / gravity (inf: no load or no rating); must be >= 1.
        rated_margin: T_rated · r / gravity (inf: no load or no rating).
        holding_current: Static holding current at the worst pose, gravity / (r K_m), in [A].
        holding_over_rated: holding_current / I_rated (0: no rating); must be <= 1 to hold
            the arm continuously.
        reflected_inertia: r² J_m, in [kg·m²].
        link_inertia: Diagonal of the joint-space inertia matrix at :data:`TYPICAL_POSE`, with
            the payload, in [kg·m²].
        inertia_ratio: reflected_inertia / link_inertia (order of magnitude; no verdict).
        holds: Whether the peak torque and the peak current hold the arm at the worst pose.
    """

    motors: MotorParameters = field(repr=False)
    payload_kg: float
    motor_speed: FloatArray
    speed_over_rated: FloatArray
    speed_over_max: FloatArray
    gravity: FloatArray
    gravity_pose: FloatArray
    peak_joint_torque: FloatArray
    rated_joint_torque: FloatArray
    peak_margin: FloatArray
    rated_margin: FloatArray
    holding_current: FloatArray
    holding_over_rated: FloatArray
    reflected_inertia: FloatArray
    link_inertia: FloatArray
    inertia_ratio: FloatArray
    holds: NDArray[np.bool_]

    @property
    def speed_ok(self) -> NDArray[np.bool_]:
        """Whether r · q̇_max stays within n_max, per joint."""
        return self.speed_over_max <= 1.0

    @property
    def holding_ok(self) -> NDArray[np.bool_]:
        """Whether the static holding current stays within the rated current, per joint."""
        return self.holding_over_rated <= 1.0

    @property
    def cannot_hold(self) -> tuple[int, ...]:
        """Joint numbers (from 1) whose peak torque or current cannot hold the arm."""
        return tuple(int(j) + 1 for j in np.flatnonzero(~self.holds))

    @property
    def passed(self) -> bool:
        """Every joint passes (a), (b) and (c)."""
        return bool(self.speed_ok.all() and self.holds.all() and self.holding_ok.all())

    def verdicts(self) -> dict[str, list[str]]:
        """Per check, one word per joint: ``ok``, ``fails``, ``no rating`` or ``no load``."""
        m = self.motors
        loaded = self.gravity > _NO_LOAD

        def words(ok: NDArray[np.bool_], rated: NDArray[np.bool_], load: bool) -> list[str]:
            out = []
            for j in range(m.joints):
                if load and not loaded[j]:
                    out.append("no load")
                elif not rated[j]:
                    out.append("no rating")
                else:
                    out.append("ok" if ok[j] else "fails")
            return out

        return {
            "speed": words(self.speed_ok, np.isfinite(m.n_max), load=False),
            "peak_torque": words(self.holds, np.isfinite(m.T_peak), load=True),
            "holding_current": words(self.holding_ok, np.isfinite(m.T_rated), load=True),
        }

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON (strict: inf is written as null), SI units in the key names."""

        def values(arr: NDArray[Any]) -> list[Any]:
            return [float(x) if math.isfinite(x) else None for x in np.asarray(arr, dtype=float)]

        m = self.motors
        return {
            "payload_kg": self.payload_kg,
            "passed": self.passed,
            "cannot_hold": list(self.cannot_hold),
            "verdicts": self.verdicts(),
            "speed": {
                "motor_speed_rad_s": values(self.motor_speed),
                "n_rated_rad_s": values(m.n_rated),
                "n_max_rad_s": values(m.n_max),
                "over_rated": values(self.speed_over_rated),
                "over_max": values(self.speed_over_max),
            },
            "torque": {
                "gravity_Nm": values(self.gravity),
                "gravity_pose_rad": [
                    values(row) if g > _NO_LOAD else None
                    for row, g in zip(self.gravity_pose, self.gravity, strict=True)
                ],
                "peak_joint_torque_Nm": values(self.peak_joint_torque),
                "rated_joint_torque_Nm": values(self.rated_joint_torque),
                "peak_margin": values(self.peak_margin),
                "rated_margin": values(self.rated_margin),
            },
            "current": {
                "holding_A": values(self.holding_current),
                "rated_A": values(m.I_rated),
                "peak_A": values(m.I_peak),
                "holding_over_rated": values(self.holding_over_rated),
            },
            "inertia": {
                "reflected_kg_m2": values(self.reflected_inertia),
                "link_kg_m2": values(self.link_inertia),
                "ratio": values(self.inertia_ratio),
            },
        }


def holds_the_arm(
    motors: MotorParameters, gravity: FloatArray
) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
    """Whether peak torque and peak current hold a gravity load, per joint.

    Args:
        motors: The drive train.
        gravity: Joint-side gravity torque to hold, shape (n,), in [N·m].

    Returns:
        ``(holds, torque_needed, current_needed)``: shape (n,) each; the motor torque
        gravity / r in [N·m] and the current gravity / (r K_m) in [A] holding needs.
    """
    torque_needed = gravity / motors.r
    current_needed = torque_needed / motors.K_m
    holds = (motors.T_peak >= torque_needed) & (motors.I_peak >= current_needed)
    return holds, torque_needed, current_needed


def check_drive_train(
    motors: MotorParameters, *, robot: IRB4600 = _ARM, payload_kg: float = 45.0
) -> DriveTrainCheck:
    """Run checks (a)–(d) of the module docstring.

    Args:
        motors: The drive train to check.
        robot: Axis speed limits ``max_speed`` [rad/s] and joint limits.
        payload_kg: Point payload at the flange, in [kg] (45: the IRB 4600-45's rating; 0: the
            camera arm alone).

    Returns:
        Per-joint figures and verdicts.
    """
    load = worst_gravity(float(payload_kg), robot)
    motor_speed = motors.r * np.asarray(robot.max_speed, dtype=float)
    model = arm_with_payload(float(payload_kg))
    import pinocchio as pin

    inertia = pin.crba(model, model.createData(), np.asarray(TYPICAL_POSE, dtype=float))
    return assemble_check(motors, float(payload_kg), motor_speed, load, np.diag(inertia))


def assemble_check(
    motors: MotorParameters,
    payload_kg: float,
    motor_speed: FloatArray,
    load: GravityLoad,
    link_inertia: FloatArray,
) -> DriveTrainCheck:
    """The figures and verdicts of checks (a)–(d), from what an arm's checker measured.

    Args:
        motors: The drive train.
        payload_kg: The payload the loads were computed with, in [kg].
        motor_speed: Motor speed at each axis' top speed, shape (n,), in [rad/s].
        load: The worst static gravity load and its pose.
        link_inertia: The link side's inertia about each axis at the typical pose, shape (n,),
            in [kg·m²] (the diagonal of M(q)).
    """
    holds, _, current = holds_the_arm(motors, load.torque)
    link = _read_only(np.asarray(link_inertia, dtype=float).copy())
    speed = _read_only(np.asarray(motor_speed, dtype=float))
    return DriveTrainCheck(
        motors=motors,
        payload_kg=float(payload_kg),
        motor_speed=speed,
        speed_over_rated=_ratio(speed, motors.n_rated),
        speed_over_max=_ratio(speed, motors.n_max),
        gravity=load.torque,
        gravity_pose=load.pose,
        peak_joint_torque=_read_only(motors.T_peak * motors.r),
        rated_joint_torque=_read_only(motors.T_rated * motors.r),
        peak_margin=_margin(motors.T_peak * motors.r, load.torque),
        rated_margin=_margin(motors.T_rated * motors.r, load.torque),
        holding_current=_read_only(current),
        holding_over_rated=_ratio(current, motors.I_rated),
        reflected_inertia=_read_only(motors.reflected_inertia.copy()),
        link_inertia=link,
        inertia_ratio=_read_only(motors.reflected_inertia / link),
        holds=_read_only(holds),
    )


def _grouped(value: float) -> str:
    """A number with a thin space between thousands: 2 280."""
    return f"{value:,.0f}".replace(",", " ") if abs(value) >= 100 else f"{value:.3g}"


def check_holding(
    motors: MotorParameters,
    *,
    robot: IRB4600 = _ARM,
    payload_kg: float = 0.0,
    gravity: FloatArray | None = None,
) -> None:
    """Raise when the peak torque or the peak current cannot hold the arm up in some pose.

    Without ratings (every T_peak and I_peak inf, as Table A4) nothing is computed.

    Args:
        motors: The drive train.
        robot: Joint limits searched for the worst pose.
        payload_kg: Point payload at the flange, in [kg] (0: the camera arm, as scenarios use it).
        gravity: The worst joint-side gravity torque to hold, shape (n,), in [N·m]; ``None``:
            the IRB 4600's (:func:`worst_gravity` with ``robot`` and ``payload_kg``). Other arms
            pass their own (:func:`etsearch.dynamics.arm_drive_train.arm_worst_gravity`).

    Raises:
        ScenarioError: ``T_peak = [...]: joint 2 needs at least 7.69 N·m at the motor to hold the
            arm (gravity 1 422 N·m / r = 185)``, or the same for ``I_peak``; ``field`` names it.
    """
    if np.isinf(motors.T_peak).all() and np.isinf(motors.I_peak).all():
        return
    if gravity is None:
        gravity = worst_gravity(float(payload_kg), robot).torque
    holds, torque, current = holds_the_arm(motors, gravity)
    if holds.all():
        return
    short_t = np.flatnonzero(motors.T_peak < torque)
    if short_t.size:
        needs = "; ".join(
            f"joint {j + 1} needs at least {torque[j]:.3g} N·m at the motor to hold the arm "
            f"(gravity {_grouped(gravity[j])} N·m / r = {motors.r[j]:.4g})"
            for j in short_t
        )
        raise ScenarioError(f"T_peak = {motors.T_peak.tolist()}: {needs}", field="T_peak")
    short_i = np.flatnonzero(motors.I_peak < current)
    needs = "; ".join(
        f"joint {j + 1} needs at least {current[j]:.3g} A to hold the arm "
        f"(gravity {_grouped(gravity[j])} N·m / (r = {motors.r[j]:.4g} · "
        f"K_m = {motors.K_m[j]:.4g} N·m/A))"
        for j in short_i
    )
    raise ScenarioError(f"I_peak = {motors.I_peak.tolist()}: {needs}", field="I_peak")
