"""Batched forward kinematics and geometric Jacobian of a serial chain of revolute joints.

:class:`SerialChain` is built from a Pinocchio model's joint placements and evaluates FK and the
Jacobian of one frame (the camera's optical centre by default) for many configurations at once,
checked against Pinocchio (``tests/test_numerical_space.py``).

Lengths in [m], angles in [rad], positions in the arm's base frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import ModelError
from etsearch.robot.arms import OPTICAL_CENTRE

if TYPE_CHECKING:
    import pinocchio

__all__ = ["SerialChain"]

FloatArray = NDArray[np.float64]

_AXES = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}


def _rodrigues(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rotations about one unit axis (3,) by angles (n,), shape (n, 3, 3)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    rotations: FloatArray = np.eye(3) + s * k + (1.0 - c) * (k @ k)
    return rotations


@dataclass(frozen=True)
class SerialChain:
    """Batched forward kinematics of a serial chain of revolute joints, up to one frame.

    Built from a Pinocchio model: joint placements (parent frame → joint frame at q = 0), joint
    axes in their own frame and the frame's placement in its joint. Every method takes many
    configurations at once.

    Attributes:
        placements_R: Joint placement rotations, shape (nq, 3, 3).
        placements_p: Joint placement translations, shape (nq, 3), in [m].
        axes: Joint axes in their joint frames, shape (nq, 3).
        frame_R: Rotation of the end frame in the last joint's frame, shape (3, 3).
        frame_p: Its translation, shape (3,), in [m].
        lower, upper: Joint limits, shape (nq,), in [rad].
    """

    placements_R: FloatArray
    placements_p: FloatArray
    axes: FloatArray
    frame_R: FloatArray
    frame_p: FloatArray
    lower: FloatArray
    upper: FloatArray

    @classmethod
    def from_pinocchio(cls, model: pinocchio.Model, frame: str = OPTICAL_CENTRE) -> SerialChain:
        """The chain from the base to ``frame`` of a Pinocchio model of revolute joints.

        Raises:
            ModelError: The model is not one serial chain of revolute joints ending at ``frame``.
        """
        if not model.existFrame(frame):
            raise ModelError(f"the arm model has no frame {frame!r}")
        f = model.frames[model.getFrameId(frame)]
        if f.parentJoint != model.njoints - 1 or list(model.parents) != [
            0,
            *range(model.njoints - 1),
        ]:
            raise ModelError("the arm model is not one serial chain ending at the camera")
        axes: list[tuple[float, ...]] = []
        for joint in model.joints[1:]:
            kind = joint.shortname()
            if kind in _AXES:
                axes.append(_AXES[kind])
            elif kind == "JointModelRevoluteUnaligned":
                axes.append(tuple(float(v) for v in joint.extract().axis))
            else:
                raise ModelError(f"joint type {kind} is not supported; only revolute joints are")
        placements = list(model.jointPlacements)[1:]
        return cls(
            placements_R=np.array([m.rotation for m in placements]),
            placements_p=np.array([m.translation for m in placements]),
            axes=np.array(axes, dtype=float),
            frame_R=np.array(f.placement.rotation),
            frame_p=np.array(f.placement.translation),
            lower=np.array(model.lowerPositionLimit, dtype=float),
            upper=np.array(model.upperPositionLimit, dtype=float),
        )

    @property
    def nq(self) -> int:
        """Number of joints."""
        return int(self.axes.shape[0])

    def joint_origins(self, q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Joint origins and axes and the end frame, for configurations ``q``.

        Args:
            q: Joint angles, shape (n, nq), in [rad].

        Returns:
            ``(origins, axes, position, rotation)``: joint origins, shape (n, nq, 3), in [m];
            joint axes in the base frame, shape (n, nq, 3); end-frame position, shape (n, 3),
            in [m]; its rotation (axes as columns), shape (n, 3, 3).
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[0]
        rot = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        pos = np.zeros((n, 3))
        origins = np.empty((n, self.nq, 3))
        axes = np.empty((n, self.nq, 3))
        for j in range(self.nq):
            pos = pos + rot @ self.placements_p[j]
            rot = rot @ self.placements_R[j]
            origins[:, j] = pos
            axes[:, j] = rot @ self.axes[j]
            rot = rot @ _rodrigues(self.axes[j], q[:, j])
        end = pos + rot @ self.frame_p
        return origins, axes, end, rot @ self.frame_R

    def fk(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """End-frame positions, shape (n, 3), in [m], and rotations, shape (n, 3, 3)."""
        _, _, pos, rot = self.joint_origins(q)
        return pos, rot

    def jacobian(self, q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """End-frame pose and geometric Jacobian in the base frame.

        Returns:
            ``(position, rotation, J)`` with J of shape (n, 6, nq): rows 0–2 the linear velocity
            of the frame's origin, rows 3–5 the angular velocity.
        """
        origins, axes, pos, rot = self.joint_origins(q)
        linear = np.cross(axes, pos[:, None, :] - origins)
        jac = np.concatenate([linear, axes], axis=2).transpose(0, 2, 1)
        return pos, rot, jac
