"""The pose grid: every position of the operational space with every orientation listed.

:func:`pose_grid` turns the paper's grid of positions (:func:`etsearch.robot.space.build_nodes`)
into poses (:mod:`etsearch.robot.node_grid`). A pose is realistic where

* the arm reaches it inside its joint limits (the IRB 4600's closed-form IK here; a URDF arm's
  numerical IK in :mod:`etsearch.robot.arm_cell`),
* the marker images at least ``space.marker_margin_px`` inside the frame in both eyes
  (:func:`~etsearch.robot.orientations.marker_in_frame`), and
* the two arms keep their clearance: for the IRB 4600 section 5 keeps the two reach spheres
  apart (L_VT >= r_Vr + r_Tr, eq. 60) whatever the wrist does, so every reachable pose is clear.

The positions are the ideal space's (section 5.5: reach sphere, view cone, Z̄_V bounds); a pose
grid adds no position the paper's grid lacks. Lengths in [m], angles in [rad].
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.robot.camera import StereoCamera
from etsearch.robot.kinematics import IRB4600, ik_batch
from etsearch.robot.node_grid import NodeGrid
from etsearch.robot.orientations import marker_in_frame, parse_orientations, rotations_for
from etsearch.robot.space import SpaceSettings, camera_flange_pose

__all__ = ["default_angle_weight", "frame_checked", "pose_grid"]

FloatArray = NDArray[np.float64]


def default_angle_weight(positions: ArrayLike, marker: ArrayLike) -> float:
    """The pose distance's default w: the median distance from ``positions`` to the marker [m].

    Turning the camera by Δθ moves the marker's image as far as a sideways step of w·Δθ at
    that distance, so w makes one radian of turn and w metres of travel comparable.

    Args:
        positions: Optical centres, shape (n, 3), in [m], n >= 1.
        marker: M, shape (3,), in [m].
    """
    p = np.atleast_2d(np.asarray(positions, dtype=float))
    return float(np.median(np.linalg.norm(p - np.asarray(marker, dtype=float), axis=1)))


def frame_checked(
    grid: NodeGrid, space: SpaceSettings, marker: ArrayLike, camera: StereoCamera
) -> NodeGrid:
    """The paper's ``down`` grid with the frame check of ``space.marker_margin_px`` applied.

    Args:
        grid: A grid of positions (no poses).
        space: The ``space`` settings.
        marker: M, shape (3,), in [m].
        camera: The camera at the scenario's resolution.
    """
    _, rot = camera_flange_pose(grid.positions, camera)
    inside = marker_in_frame(grid.positions, rot, marker, camera, space.marker_margin_px)
    return dataclasses.replace(grid, realistic=grid.realistic & inside)


def pose_grid(
    grid: NodeGrid,
    space: SpaceSettings,
    marker: ArrayLike,
    camera: StereoCamera,
    robot: IRB4600 | None = None,
) -> NodeGrid:
    """Every ideal position of ``grid`` with each orientation of ``space.orientations``.

    Args:
        grid: The paper's grid of positions (its ideal nodes are the candidates).
        space: The ``space`` settings (orientations, margin, roll, angle weight).
        marker: M, shape (3,), in [m].
        camera: The camera at the scenario's resolution.
        robot: The IRB 4600's dimensions and limits (Table A2 by default).

    Returns:
        The pose grid, orientation by orientation in the listed order (module docstring).
    """
    robot = robot or IRB4600()
    orientations = parse_orientations(space.orientations)
    c = grid.positions
    n = c.shape[0]
    rotations, realistic, counts = [], [], []
    for o in orientations:
        rot = rotations_for(o, c, marker, space.roll)
        p, _ = camera_flange_pose(c, camera, rot)
        count = ik_batch(p, rot, robot).valid.sum(axis=1).astype(np.int64)
        inside = marker_in_frame(c, rot, marker, camera, space.marker_margin_px)
        rotations.append(rot)
        realistic.append((count > 0) & inside)
        counts.append(count)
    k = len(orientations)
    real = np.concatenate(realistic)
    weight = space.angle_weight
    if weight is None:
        pts = np.tile(c, (k, 1))[real]
        weight = default_angle_weight(pts if pts.size else c, marker)
    return NodeGrid(
        resolution=grid.resolution,
        lattice=np.tile(grid.lattice, (k, 1)),
        positions=np.tile(c, (k, 1)),
        realistic=real,
        joint_solutions=np.concatenate(counts),
        orientations=tuple(o.name for o in orientations),
        orientation=np.repeat(np.arange(k, dtype=np.int64), n),
        rotations=np.concatenate(rotations),
        angle_weight_m=float(weight),
    )
