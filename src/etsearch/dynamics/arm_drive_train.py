"""The drive-train checks of :mod:`etsearch.dynamics.drive_train` for any camera arm.

:func:`check_arm_drive_train` runs checks (a)–(d) of that module (speed, holding torque, holding
current, reflected inertia) on an arm of :data:`etsearch.robot.arms.ARMS`, with the arm's own
model (its URDF, through Pinocchio, with the camera), its own speed limits (the URDF's velocity
limits) and a point payload :data:`~etsearch.dynamics.drive_train.PAYLOAD_OFFSET_M` beyond the
flange on the tool axis. The worst gravity torque is searched on a 10° grid of joints 2, 3 and 4
over their limits (within ±180°) and joint 5 ∈ {0, ±90°}; joints 1 and 6 stay at 0 (axis 1 is
vertical on every arm here). For the IRB 4600 use :func:`~etsearch.dynamics.drive_train.
check_drive_train`, whose finer grid follows its Table A2 limits.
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
)
from etsearch.errors import ArgumentError
from etsearch.robot.arms import arm_spec, load_arm_pinocchio
from etsearch.robot.motors import MotorParameters

__all__ = ["ARM_GRID_STEP", "arm_with_payload_model", "arm_worst_gravity", "check_arm_drive_train"]

#: Step of the joint 2–4 grid, in [rad] (10°).
ARM_GRID_STEP = math.radians(10.0)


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
        ArgumentError: A negative or non-finite payload, or an arm that is not 6-DoF.
    """
    if not (math.isfinite(payload_kg) and payload_kg >= 0.0):
        raise ArgumentError(f"payload_kg = {payload_kg}: must be finite and >= 0")
    model = arm_with_payload_model(robot, payload_kg)
    if model.nq != 6:
        raise ArgumentError(f"robot = {robot!r} has {model.nq} joints; the checks need 6")
    lo = np.maximum(model.lowerPositionLimit, -math.pi)
    hi = np.minimum(model.upperPositionLimit, math.pi)
    axes = [
        np.unique(np.concatenate([np.arange(lo[j], hi[j] + 1e-9, ARM_GRID_STEP), [hi[j]]]))
        for j in (1, 2, 3)
    ]
    wrist = np.array([a for a in (0.0, math.pi / 2, -math.pi / 2) if lo[4] <= a <= hi[4]])
    g2, g3, g4, g5 = np.meshgrid(*axes, wrist, indexing="ij")
    q = np.zeros((g2.size, 6))
    q[:, 1], q[:, 2], q[:, 3], q[:, 4] = g2.ravel(), g3.ravel(), g4.ravel(), g5.ravel()
    q_t = np.asfortranarray(q.T)
    zeros = np.zeros_like(q_t, order="F")
    tau = np.empty_like(q_t, order="F")
    pin.rneaInParallel(1, pin.ModelPool(model, 1), q_t, zeros, zeros, tau)
    tau_abs = np.abs(tau.T)
    worst = np.argmax(tau_abs, axis=0)
    return GravityLoad(
        payload_kg=float(payload_kg),
        torque=_read_only(tau_abs[worst, np.arange(6)].copy()),
        pose=_read_only(q[worst].copy()),
        poses_searched=int(q.shape[0]),
    )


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
