"""The pose grid: every position of the operational space with every orientation listed.

:func:`pose_grid` turns the paper's grid of positions (:func:`etsearch.robot.space.build_nodes`)
into poses (:mod:`etsearch.robot.node_grid`). A pose is realistic where

* the arm reaches it inside its joint limits (the IRB 4600's closed-form IK, :func:`pose_grid`;
  a URDF arm's damped-least-squares IK, :func:`arm_pose_grid`),
* the marker images at least ``space.marker_margin_px`` inside the frame in both eyes
  (:func:`~etsearch.robot.orientations.marker_in_frame`), and
* the two arms keep their clearance: for the IRB 4600 section 5 keeps the two reach spheres
  apart (L_VT >= r_Vr + r_Tr, eq. 60) whatever the wrist does, so every reachable pose is clear;
  a URDF arm's pose is checked against the tool arm's sphere and for self-collision.

The positions are the ideal space's (section 5.5: reach sphere, view cone, Z̄_V bounds); a pose
grid adds no position the paper's grid lacks. Lengths in [m], angles in [rad].
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.robot.camera import StereoCamera
from etsearch.robot.dls_ik import IKSettings
from etsearch.robot.kinematics import IRB4600, ik_batch
from etsearch.robot.node_grid import NodeGrid
from etsearch.robot.orientations import (
    DOWN,
    Orientation,
    marker_in_frame,
    parse_orientations,
    rotations_for,
)
from etsearch.robot.space import SpaceSettings, camera_flange_pose

if TYPE_CHECKING:
    from etsearch.robot.arm_cell import ArmNodes

__all__ = ["arm_pose_grid", "default_angle_weight", "frame_checked", "pose_grid"]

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
    rotations, realistic, counts = [], [], []
    for o in orientations:
        rot = rotations_for(o, c, marker, space.roll)
        p, _ = camera_flange_pose(c, camera, rot)
        count = ik_batch(p, rot, robot).valid.sum(axis=1).astype(np.int64)
        inside = marker_in_frame(c, rot, marker, camera, space.marker_margin_px)
        rotations.append(rot)
        realistic.append((count > 0) & inside)
        counts.append(count)
    return _stacked(
        grid.resolution,
        grid.lattice,
        c,
        orientations,
        rotations,
        realistic,
        np.concatenate(counts),
        space,
        marker,
    )


def arm_pose_grid(
    robot: str,
    arm: ArmNodes,
    space: SpaceSettings,
    camera: StereoCamera,
    settings: IKSettings | None = None,
) -> tuple[NodeGrid, FloatArray]:
    """The pose grid of a URDF camera arm, and one configuration per realistic pose.

    The positions are the arm's realistic looking-down nodes (:mod:`etsearch.robot.arm_cell`).
    Each other orientation's pose is solved by damped-least-squares IK inside the joint limits,
    seeded with the same position's looking-down configuration (so each block follows the arm
    as continuously as the looking-down one), and kept where it reaches, has no self-collision,
    keeps every joint and the camera out of the tool arm's sphere, and images the marker inside
    the frame.

    Args:
        robot: The ``robot.model``.
        arm: Its cell, nodes and configurations.
        space: The ``space`` settings.
        camera: The camera at the scenario's resolution.
        settings: IK settings.

    Returns:
        ``(grid, configurations)``: the pose grid and the realistic poses' joint angles, shape
        (m, nq), in [rad].
    """
    from etsearch.robot.arms import load_arm_mujoco, load_arm_pinocchio
    from etsearch.robot.dls_ik import solve_ik
    from etsearch.robot.numerical_space import _clear_of_tool, _self_collision
    from etsearch.robot.serial_chain import SerialChain

    s = settings or IKSettings()
    base = np.flatnonzero(arm.grid.realistic)
    c, lattice = arm.grid.positions[base], arm.grid.lattice[base]
    marker = np.array([arm.cell.L_M, 0.0, 0.0])
    chain = SerialChain.from_pinocchio(load_arm_pinocchio(robot))
    orientations = parse_orientations(space.orientations)
    rotations, realistic, configurations = [], [], []
    for o in orientations:
        rot = rotations_for(o, c, marker, space.roll)
        if o.name == DOWN:
            q, ok = np.array(arm.configurations, copy=True), np.ones(c.shape[0], dtype=bool)
        else:
            q, ok = solve_ik(
                chain, c, rotations=rot, seeds=arm.configurations, limits=True, settings=s
            )
            idx = np.flatnonzero(ok)
            ok[idx] = ~_self_collision(load_arm_mujoco(robot), q[idx], 1e-3)
            ok &= _clear_of_tool(chain, q, arm.cell.envelope)
        ok &= marker_in_frame(c, rot, marker, camera, space.marker_margin_px)
        rotations.append(rot)
        realistic.append(ok)
        configurations.append(q[ok])
    real = np.concatenate(realistic)
    grid = _stacked(
        arm.grid.resolution,
        lattice,
        c,
        orientations,
        rotations,
        realistic,
        real.astype(np.int64),
        space,
        marker,
    )
    return grid, np.concatenate(configurations)


def _stacked(
    resolution: float,
    lattice: NDArray[np.int64],
    positions: FloatArray,
    orientations: tuple[Orientation, ...],
    rotations: list[FloatArray],
    realistic: list[NDArray[np.bool_]],
    joint_solutions: NDArray[np.int64],
    space: SpaceSettings,
    marker: ArrayLike,
) -> NodeGrid:
    """The pose grid of one block per orientation over the same positions (n, 3) [m]."""
    k = len(orientations)
    real = np.concatenate(realistic)
    weight = space.angle_weight
    if weight is None:
        kept = np.tile(positions, (k, 1))[real]
        weight = default_angle_weight(kept if kept.size else positions, marker)
    return NodeGrid(
        resolution=resolution,
        lattice=np.tile(lattice, (k, 1)),
        positions=np.tile(positions, (k, 1)),
        realistic=real,
        joint_solutions=joint_solutions,
        orientations=tuple(o.name for o in orientations),
        orientation=np.repeat(np.arange(k, dtype=np.int64), positions.shape[0]),
        rotations=np.concatenate(rotations),
        angle_weight_m=float(weight),
    )
