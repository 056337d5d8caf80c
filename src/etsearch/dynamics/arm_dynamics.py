"""Inverse dynamics of the camera arm: u = rnea(q, q̇, q̈) over Pinocchio, in batches.

The joint torque along a move is u = M(q) v + H(q, q̇) = ``pinocchio.rnea(q, q̇, q̈)`` (eq. 31,
erratum 6), evaluated with ``pinocchio.rneaInParallel`` on the same MJCF model as MuJoCo. The
model can be altered as a mismatched plant is (heavier links, an extra payload) and the static
gravity load removed (a balancer carries it).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from etsearch.assets import load_pinocchio_arm
from etsearch.choices import RobotModel
from etsearch.errors import ArgumentError
from etsearch.robot.arms import load_arm_pinocchio
from etsearch.threads import library_threads

if TYPE_CHECKING:
    import pinocchio as pin

__all__ = [
    "EXTRA_PAYLOAD_POS_M",
    "EXTRA_PAYLOAD_RADIUS_M",
    "InverseDynamics",
    "altered_arm",
    "load_arm_dynamics",
]

FloatArray = NDArray[np.float64]


#: The extra payload of ``simulation.mismatch.payload_kg``: a sphere of this radius [m] at this
#: position [m] in the camera body's frame (as ``etsearch.sim.cell.build_cell`` adds it).
EXTRA_PAYLOAD_RADIUS_M = 0.02
EXTRA_PAYLOAD_POS_M = (0.017, 0.0, 0.0)


def altered_arm(
    payload: Literal["none", "camera", "tool"], extra_kg: float, link_scale: float
) -> pin.Model:
    """The Pinocchio arm with its links' inertias scaled and a point payload added.

    Raises:
        ArgumentError: ``extra_kg`` is negative or ``link_scale`` not positive (or not finite).
    """
    if not (math.isfinite(extra_kg) and extra_kg >= 0.0):
        raise ArgumentError(f"extra_payload_kg = {extra_kg!r}: must be finite and >= 0")
    if not (math.isfinite(link_scale) and link_scale > 0.0):
        raise ArgumentError(f"link_mass_scale = {link_scale!r}: must be finite and > 0")
    import pinocchio as pin  # imported on first use (0.12 s of CPU)

    model = load_pinocchio_arm(payload)
    if link_scale != 1.0:
        bare = load_pinocchio_arm("none")
        for j in range(1, model.njoints):
            link = bare.inertias[j]
            carried = model.inertias[j] - link  # what the payload adds on this joint
            scaled = pin.Inertia(link.mass * link_scale, link.lever, link.inertia * link_scale)
            model.inertias[j] = scaled + carried
    if extra_kg > 0.0 and payload == "camera":
        frame = model.frames[model.getFrameId("zed2")]
        r = EXTRA_PAYLOAD_RADIUS_M
        sphere = pin.Inertia(
            extra_kg, np.asarray(EXTRA_PAYLOAD_POS_M), np.eye(3) * 0.4 * extra_kg * r * r
        )
        model.inertias[frame.parentJoint] += frame.placement.act(sphere)
    elif extra_kg > 0.0:
        raise ArgumentError(f"extra_payload_kg needs payload 'camera', not {payload!r}")
    return model


def load_arm_dynamics(
    arm: str,
    payload: Literal["none", "camera", "tool"],
    extra_payload_kg: float,
    link_mass_scale: float,
) -> pin.Model:
    """The Pinocchio model of ``arm`` carrying ``payload`` (the fields of ``EnergyModel``).

    Raises:
        ArgumentError: A payload other than the camera, or a mismatch, on an arm other than the
            ``irb4600``, or a mismatch out of range (:func:`altered_arm`).
    """
    if arm == RobotModel.IRB4600:
        return altered_arm(payload, extra_payload_kg, link_mass_scale)
    if payload != "camera":
        raise ArgumentError(f"payload = {payload!r}: arm {arm!r} carries the camera")
    if extra_payload_kg != 0.0 or link_mass_scale != 1.0:
        raise ArgumentError(
            f"arm = {arm!r}: extra_payload_kg and link_mass_scale apply to the irb4600"
        )
    return load_arm_pinocchio(arm)


class InverseDynamics:
    """Batched inverse dynamics of one Pinocchio model on a pool of threads.

    Args:
        model: The arm's Pinocchio model (its gravity already set).
        threads: Threads for ``rneaInParallel``, >= 1; ``ETSEARCH_THREADS`` (one) by default
            (:func:`etsearch.threads.library_threads`).
    """

    def __init__(self, model: pin.Model, threads: int | None = None) -> None:
        import pinocchio as pin  # imported on first use: it costs 0.12 s of CPU

        self.model = model
        self.threads = library_threads() if threads is None else max(1, threads)
        self._pool = pin.ModelPool(model, self.threads)

    def torques(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        """Inverse dynamics u = rnea(q, q̇, q̈) for a batch.

        Args:
            q: Joint angles, shape (N, 6), in [rad].
            qd: Joint speeds, shape (N, 6), in [rad/s].
            qdd: Joint accelerations, shape (N, 6), in [rad/s²].

        Returns:
            Joint torques, shape (N, 6), in [N·m].
        """
        qT = np.asfortranarray(q.T)
        vT = np.asfortranarray(qd.T)
        aT = np.asfortranarray(qdd.T)
        tau = np.empty_like(qT, order="F")
        import pinocchio as pin

        pin.rneaInParallel(self.threads, self._pool, qT, vT, aT, tau)
        return tau.T

    def gravity_torques(self, q: FloatArray) -> FloatArray:
        """Static gravity torques g(q), shape (N, 6), in [N·m]; zero when balanced."""
        zeros = np.zeros_like(q)
        return self.torques(q, zeros, zeros)
