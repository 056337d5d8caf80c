"""The node set a search moves over: :class:`NodeGrid`, positions or poses.

A node is an optical-centre position of the operational space (sections 5.5–5.6); with
``space.orientations`` listing more than the paper's ``down``, a node is a *pose*: a position
with one orientation (:mod:`etsearch.robot.orientations`). A pose grid holds the ideal positions
once per orientation, orientation by orientation in the order listed, each block in the
positions' (k, j, i) order; ``realistic`` then also asks that the marker lies inside the frame.

Lengths in [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from etsearch.robot.orientations import pose_coordinates

__all__ = ["NodeGrid"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class NodeGrid:
    """Nodes of the operational space (sections 5.5–5.6), one per position or per pose.

    Attributes:
        resolution: Lattice spacing h, in [m].
        lattice: Integer lattice indices (i, j, k) of the ideal nodes, shape (n, 3).
        positions: Optical-centre positions of the ideal nodes, shape (n, 3), in [m].
        realistic: Which ideal nodes the arm reaches inside its joint limits (a pose grid:
            also with the marker inside the frame), shape (n,).
        joint_solutions: Number of IK branches inside the limits at each node, shape (n,).
        orientations: The orientations' names (``space.orientations``); ``("down",)`` for the
            paper's grid.
        orientation: Index into ``orientations`` of each ideal node, shape (n,); None: all
            ``down``.
        rotations: Flange rotation of each ideal node, shape (n, 3, 3); None: all the paper's
            (:data:`etsearch.robot.space.CAMERA_DOWN_ROTATION`).
        angle_weight_m: w of the pose distance, in [m/rad] (:meth:`coordinates`); 0 without
            poses.
    """

    resolution: float
    lattice: NDArray[np.int64]
    positions: FloatArray
    realistic: NDArray[np.bool_]
    joint_solutions: NDArray[np.int64]
    orientations: tuple[str, ...] = ("down",)
    orientation: NDArray[np.int64] | None = None
    rotations: FloatArray | None = None
    angle_weight_m: float = 0.0

    @property
    def nodes_ideal(self) -> int:
        """Number of nodes in the ideal space (section 5.5)."""
        return int(self.positions.shape[0])

    @property
    def nodes_realistic(self) -> int:
        """Number of nodes left after the joint-limit reduction (section 5.6)."""
        return int(np.count_nonzero(self.realistic))

    @property
    def realistic_positions(self) -> FloatArray:
        """Positions of the realistic nodes, shape (m, 3), in [m] (a pose grid repeats them)."""
        return self.positions[self.realistic]

    @property
    def has_poses(self) -> bool:
        """Whether the nodes carry their own orientations (a pose grid)."""
        return self.rotations is not None

    @property
    def realistic_rotations(self) -> FloatArray | None:
        """Flange rotations of the realistic nodes, shape (m, 3, 3); None without poses."""
        return None if self.rotations is None else self.rotations[self.realistic]

    @property
    def realistic_orientation(self) -> NDArray[np.int64]:
        """Index into :attr:`orientations` of each realistic node, shape (m,)."""
        if self.orientation is None:
            return np.zeros(self.nodes_realistic, dtype=np.int64)
        return self.orientation[self.realistic]

    def realistic_orientation_names(self) -> tuple[str, ...]:
        """The orientation's name of each realistic node, length m."""
        return tuple(self.orientations[i] for i in self.realistic_orientation)

    def coordinates(self) -> FloatArray:
        """The realistic nodes' pose coordinates, shape (m, 3) or (m, 6), in [m].

        :func:`~etsearch.robot.orientations.pose_coordinates`: the positions alone without
        poses, else (C, w · optical axis), whose Euclidean distance is the pose distance.
        """
        return pose_coordinates(
            self.realistic_positions, self.realistic_rotations, self.angle_weight_m
        )

    def positions_ideal(self) -> int:
        """Distinct ideal positions (the ideal node count without poses)."""
        return self.nodes_ideal // len(self.orientations)

    def positions_realistic(self) -> int:
        """Ideal positions at which at least one pose is realistic."""
        k = len(self.orientations)
        return int(np.count_nonzero(self.realistic.reshape(k, -1).any(axis=0)))

    def poses_per_orientation(self) -> dict[str, int]:
        """Realistic nodes of each orientation, in the order listed."""
        counts = np.bincount(self.realistic_orientation, minlength=len(self.orientations))
        return {name: int(counts[i]) for i, name in enumerate(self.orientations)}
