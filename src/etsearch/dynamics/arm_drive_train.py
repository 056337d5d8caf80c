"""The drive-train checks of :mod:`etsearch.dynamics.drive_train` for any camera arm.

:func:`check_arm_drive_train` runs checks (a)–(d) of that module (speed, holding torque, holding
current, reflected inertia) on an arm of :data:`etsearch.robot.arms.ARMS`, with the arm's own
model (its URDF, through Pinocchio, with the camera), its own speed limits (the URDF's velocity
limits) and a point payload :data:`~etsearch.dynamics.drive_train.PAYLOAD_OFFSET_M` beyond the
flange on the tool axis. The worst gravity torque is searched on a grid of the joints that
gravity loads (:data:`GRAVITY_GRID`): the pitch joints on a 10° grid over their limits (within
±180°), the roll joints between them at {0, ±90°} (where their limits allow); joint 1 (vertical on
every arm here) and the last joint stay at 0. On the six-joint arms these are joints 2–4 on the
grid and joint 5 at {0, ±90°}; on the Panda (seven joints) joints 2, 4 and 6 on the grid, 3 and
5 at {0, ±90°}. For the IRB 4600 use :func:`~etsearch.dynamics.drive_train.check_drive_train`,
whose finer grid follows its Table A2 limits.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pinocchio as pin

from etsearch.dynamics.drive_train import (
    PAYLOAD_OFFSET_M,
    DriveTrainCheck,
    GravityLoad,
    _read_only,
    assemble_check,
    check_holding,
)
from etsearch.errors import ArgumentError, ScenarioError
from etsearch.robot.arms import arm_spec, load_arm_pinocchio
from etsearch.robot.motors import MotorParameters

__all__ = [
    "ARM_GRID_STEP",
    "GRAVITY_GRID",
    "arm_with_payload_model",
    "arm_worst_gravity",
    "check_arm_drive_train",
    "check_arm_holding",
]

#: Step of the pitch joints' grid, in [rad] (10°).
ARM_GRID_STEP = math.radians(10.0)
#: Roll angles tried on the roll joints between the pitch joints, in [rad].
ROLL_ANGLES = (0.0, math.pi / 2, -math.pi / 2)
#: Joint count -> (0-based joints on the 10° grid, joints at :data:`ROLL_ANGLES`).
GRAVITY_GRID: dict[int, tuple[tuple[int, ...], tuple[int, ...]]] = {
    6: ((1, 2, 3), (4,)),
    7: ((1, 3, 5), (2, 4)),
}


def arm_with_payload_model(robot: str, payload_kg: float) -> pin.Model:
    """The camera arm ``robot`` with a point mass on the tool axis beyond the flange.

    Args:
        robot: A ``robot.model`` with a URDF (not ``irb4600``).
        payload_kg: Point payload, in [kg], >= 0, :data:`PAYLOAD_OFFSET_M` beyond the flange.
    """
    if arm_spec(robot).urdf is None:
        raise ArgumentError(
            f"robot = {robot!r}: use etsearch.dynamics.drive_train.check_drive_train"
        )
    model = load_arm_pinocchio(robot)
    if payload_kg > 0.0:
        flange = model.frames[model.getFrameId("zed2")]  # the flange frame, x on the tool axis
        point = flange.placement.act(np.array([PAYLOAD_OFFSET_M, 0.0, 0.0]))
        last = flange.parentJoint
        model.inertias[last] = model.inertias[last] + pin.Inertia(
            float(payload_kg), point, np.zeros((3, 3))
        )
    return model


@lru_cache(maxsize=16)
def arm_worst_gravity(robot: str, payload_kg: float = 0.0) -> GravityLoad:
    """Largest |g_j(q)| per joint over the grid of the module docstring, in [N·m].

    Raises:
        ArgumentError: A negative or non-finite payload, or an arm whose joint count has no
            grid in :data:`GRAVITY_GRID`.
    """
    if not (math.isfinite(payload_kg) and payload_kg >= 0.0):
        raise ArgumentError(f"payload_kg = {payload_kg}: must be finite and >= 0")
    model = arm_with_payload_model(robot, payload_kg)
    nq = int(model.nq)
    if nq not in GRAVITY_GRID:
        counts = ", ".join(str(k) for k in GRAVITY_GRID)
        raise ArgumentError(f"robot = {robot!r} has {nq} joints; the checks know arms of {counts}")
    pitch, roll = GRAVITY_GRID[nq]
    lo = np.maximum(model.lowerPositionLimit, -math.pi)
    hi = np.minimum(model.upperPositionLimit, math.pi)
    axes = [
        np.unique(np.concatenate([np.arange(lo[j], hi[j] + 1e-9, ARM_GRID_STEP), [hi[j]]]))
        for j in pitch
    ]
    for j in roll:
        inside = [a for a in ROLL_ANGLES if lo[j] <= a <= hi[j]]
        axes.append(np.array(inside or [float(np.clip(0.0, lo[j], hi[j]))]))
    grids = np.meshgrid(*axes, indexing="ij")
    q = np.zeros((grids[0].size, nq))
    for j, grid in zip((*pitch, *roll), grids, strict=True):
        q[:, j] = grid.ravel()
    for j in (0, nq - 1):  # joint 1 and the last joint at 0, or the nearest limit
        q[:, j] = float(np.clip(0.0, lo[j], hi[j]))
    q_t = np.asfortranarray(q.T)
    zeros = np.zeros_like(q_t, order="F")
    tau = np.empty_like(q_t, order="F")
    pin.rneaInParallel(1, pin.ModelPool(model, 1), q_t, zeros, zeros, tau)
    tau_abs = np.abs(tau.T)
    worst = np.argmax(tau_abs, axis=0)
    return GravityLoad(
        payload_kg=float(payload_kg),
        torque=_read_only(tau_abs[worst, np.arange(nq)].copy()),
        pose=_read_only(q[worst].copy()),
        poses_searched=int(q.shape[0]),
    )


def check_arm_holding(robot: str, motors: MotorParameters) -> None:
    """Raise when the peak torque or current cannot hold the camera arm ``robot`` up.

    :func:`~etsearch.dynamics.drive_train.check_holding` with the arm's own worst gravity
    (camera, no payload).

    Raises:
        ScenarioError: As ``check_holding`` (``field`` is ``T_peak`` or ``I_peak``), or a drive
            train with another joint count than the arm (``field`` ``r``).
    """
    nq = int(load_arm_pinocchio(robot).nq)
    if motors.joints != nq:
        raise ScenarioError(
            f"r = {motors.r.tolist()}: {motors.joints} joint drives, but robot.model "
            f"{robot!r} has {nq} joints",
            field="r",
        )
    check_holding(motors, gravity=arm_worst_gravity(robot, 0.0).torque)


def check_arm_drive_train(
    robot: str, motors: MotorParameters, *, payload_kg: float | None = None
) -> DriveTrainCheck:
    """Checks (a)–(d) of :mod:`etsearch.dynamics.drive_train` on the arm ``robot``.

    Args:
        robot: A ``robot.model`` with a URDF.
        motors: The drive train to check.
        payload_kg: Point payload, in [kg]; the arm's rated payload by default.
    """
    payload = arm_spec(robot).payload_kg if payload_kg is None else float(payload_kg)
    load = arm_worst_gravity(robot, payload)
    model = arm_with_payload_model(robot, payload)
    motor_speed = motors.r * np.asarray(model.velocityLimit, dtype=float)
    inertia = pin.crba(model, model.createData(), np.zeros(model.nq))
    return assemble_check(motors, payload, motor_speed, load, np.diag(inertia))
