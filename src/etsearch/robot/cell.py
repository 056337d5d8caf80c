"""The camera cell: one interface over the IRB 4600's closed form and any URDF arm's numbers.

A scenario's cell is the camera arm, the tool arm facing it, the marker and the node set the
camera may visit. :class:`CameraCell` is what the rest of etsearch needs of it: where the arms
stand (:meth:`~CameraCell.layout`, what the MuJoCo cell is composed from), the node grid, one
joint configuration per node, the joints for any optical centre, the joint limits the energy
model uses and the figures ``etsearch space`` reports. Two cells implement it:

* :class:`ClosedFormCell`, the IRB 4600 of section 5: the geometry of
  :func:`~etsearch.robot.space.compute_geometry`, the nodes of
  :func:`~etsearch.robot.space.build_nodes` and the closed-form IK of
  :mod:`etsearch.robot.kinematics`.
* :class:`NumericalCell`, every arm with a URDF: the numerical cell of
  :mod:`etsearch.robot.arm_cell` (SciPy and Pinocchio, imported on first use).

:func:`camera_cell` picks one for a ``robot.model``; it is the one place that asks which kind an
arm is. Errors about a field are :class:`~etsearch.errors.ScenarioError` naming its YAML path
(``space.L_M``, ``robot.model``).

Lengths in [m], angles in [rad], positions in the visual-system frame (the camera arm's base).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import ModelError, ScenarioError
from etsearch.robot.arms import arm_spec, check_can_carry
from etsearch.robot.camera import StereoCamera
from etsearch.robot.kinematics import IRB4600
from etsearch.robot.space import (
    NodeGrid,
    SpaceGeometry,
    SpaceParameters,
    SpaceSettings,
    build_nodes,
    camera_configurations,
    compute_geometry,
    lattice_bounds,
)
from etsearch.settings import in_section

if TYPE_CHECKING:
    from etsearch.robot.arm_cell import ArmCell, ArmNodes

__all__ = [
    "SPACE_KEYS",
    "CameraCell",
    "ClosedFormCell",
    "NumericalCell",
    "SpaceFigures",
    "camera_cell",
]

FloatArray = NDArray[np.float64]

#: The figures of the operational space other tools read (``etsearch space --json``'s first
#: keys); keep the names.
SPACE_KEYS: tuple[str, ...] = (
    "r_V",
    "r_T",
    "r_Vr",
    "r_Tr",
    "theta1_deg",
    "theta2_deg",
    "L_VT_min",
    "L_M_min",
    "L_M_max",
    "d",
    "Z_max",
    "Z_min_op",
    "Z_max_op",
    "nodes_ideal",
    "nodes_realistic",
)


@dataclass(frozen=True)
class SpaceFigures:
    """The numbers of a cell's operational space, for ``etsearch space``.

    Attributes:
        headline: The figures of :data:`SPACE_KEYS` the cell has (a numerical cell: also
            ``robot``), in the order they are reported; lengths in [m].
        details: Every figure of the cell, headline ones included (JSON-ready).
    """

    headline: dict[str, Any]
    details: dict[str, Any]


class CameraCell(Protocol):
    """What etsearch needs of a camera cell, whichever arm it is (module docstring)."""

    @property
    def robot(self) -> str:
        """The ``robot.model`` of the camera arm."""
        ...

    def check(self) -> None:
        """Refuse a cell that cannot exist, before any node is built (ScenarioError)."""
        ...

    def geometry(self) -> SpaceGeometry | None:
        """Section 5's closed-form geometry; None for a cell without one."""
        ...

    def layout(self) -> SpaceGeometry | ArmCell:
        """Where the arms and the marker stand (:func:`etsearch.sim.cell.build_cell` takes it)."""
        ...

    def nodes(self) -> NodeGrid:
        """The node grid, ideal and realistic."""
        ...

    def configurations(self, nodes: NodeGrid) -> FloatArray:
        """One joint configuration per realistic node of ``nodes``, shape (n, nq), in [rad]."""
        ...

    def looking_down(self, points: ArrayLike) -> FloatArray:
        """Joints that put the optical centre at each point (n, 3) [m], camera facing down.

        Returns:
            Joint angles, shape (n, nq), in [rad]; NaN rows where no solution was found.
        """
        ...

    def joint_limits(self) -> IRB4600:
        """The camera arm's joint limits and speeds, for the energy model."""
        ...

    def space_figures(self) -> SpaceFigures:
        """The operational space's numbers (``etsearch space``)."""
        ...

    def summary(self, nodes: NodeGrid) -> str:
        """One line about the cell and its ``nodes`` (``etsearch validate``)."""
        ...


@dataclass(frozen=True)
class ClosedFormCell:
    """The IRB 4600 cell of section 5, in closed form.

    Attributes:
        parameters: Section 5's inputs: the ``space`` settings and the camera.
        robot: ``"irb4600"``.
    """

    parameters: SpaceParameters
    robot: str = "irb4600"

    def check(self) -> None:
        """Section 5's bounds (eqs. 60, 73) and the size of the lattice.

        Raises:
            ScenarioError: ``space.L_VT``, ``space.L_M`` or ``space.grid_resolution``.
        """
        geometry = self.geometry()
        try:
            lattice_bounds(geometry, self.parameters.grid_resolution)
        except ScenarioError as exc:
            raise in_section("space", exc) from exc

    def geometry(self) -> SpaceGeometry:
        """The derived geometry of section 5 (:func:`~etsearch.robot.space.compute_geometry`).

        Raises:
            ScenarioError: ``space.L_VT`` below eq. (60) or ``space.L_M`` outside eq. (73).
        """
        try:
            return compute_geometry(self.parameters)
        except ScenarioError as exc:
            raise in_section("space", exc) from exc

    def layout(self) -> SpaceGeometry:
        """Section 5's geometry."""
        return self.geometry()

    def marker(self) -> FloatArray:
        """The marker's position M = (L_M, 0, 0), in [m]."""
        return np.array([self.geometry().L_M, 0.0, 0.0])

    def nodes(self) -> NodeGrid:
        """The lattice at ``space.grid_resolution`` in the ideal space, with the IK reduction.

        With ``space.orientations`` beyond ``down``, the poses of
        :func:`~etsearch.robot.poses.pose_grid`; with a ``space.marker_margin_px`` above 0,
        the frame check as well.
        """
        from etsearch.robot.poses import frame_checked, pose_grid

        geometry = self.geometry()
        params = self.parameters
        try:
            grid = build_nodes(geometry, params.grid_resolution, camera=params.camera)
        except ScenarioError as exc:
            raise in_section("space", exc) from exc
        if params.has_poses:
            return pose_grid(grid, params, self.marker(), params.camera)
        if params.frame_check:
            return frame_checked(grid, params, self.marker(), params.camera)
        return grid

    def configurations(self, nodes: NodeGrid) -> FloatArray:
        """The deterministic closed-form choice (:meth:`looking_down` of the realistic nodes).

        A pose grid's nodes take their own rotations, and "nearest" is the pose distance.
        """
        if not nodes.has_poses:
            return self.looking_down(nodes.realistic_positions)
        return camera_configurations(
            nodes.realistic_positions,
            camera=self.parameters.camera,
            rule=self.parameters.configuration,
            rotations=nodes.realistic_rotations,
            coordinates=nodes.coordinates(),
        )

    def looking_down(self, points: ArrayLike) -> FloatArray:
        """:func:`~etsearch.robot.space.camera_configurations` of the points, shape (n, 6)."""
        return camera_configurations(
            points, camera=self.parameters.camera, rule=self.parameters.configuration
        )

    def joint_limits(self) -> IRB4600:
        """Table A2's limits of the IRB 4600."""
        return IRB4600()

    def space_figures(self) -> SpaceFigures:
        """Section 5's quantities (:meth:`~etsearch.robot.space.SpaceGeometry.to_dict`)."""
        full = self.geometry().to_dict()
        return SpaceFigures({key: full[key] for key in SPACE_KEYS if key in full}, full)

    def summary(self, nodes: NodeGrid) -> str:
        """The node count and L_M within eq. (73)'s range."""
        g = self.geometry()
        return (
            f"{nodes.nodes_realistic} nodes, L_M {g.L_M} m in [{g.L_M_min:.4f}, {g.L_M_max:.4f}) m"
        )


@dataclass(frozen=True)
class NumericalCell:
    """The cell of a URDF camera arm, numerically (:mod:`etsearch.robot.arm_cell`).

    Attributes:
        robot: The ``robot.model`` of both arms (not ``irb4600``).
        space: The ``space`` settings (L_M, L_VT, grid, marker).
        camera: The camera.
    """

    robot: str
    space: SpaceSettings
    camera: StereoCamera

    def check(self) -> None:
        """Refuse a camera arm that cannot carry the camera (``robot.model``, one line)."""
        try:
            check_can_carry(self.robot, self.camera)
        except ModelError as exc:
            raise ScenarioError(str(exc), field="robot.model") from exc

    def arm_nodes(self) -> ArmNodes:
        """The numerical cell, nodes and configurations (cached per process).

        Raises:
            ScenarioError: The arm cannot carry the camera (``robot.model``) or the tool arm
                cannot reach the marker (``space.L_M``).
            UnreachableError: No realistic node; the message says which check emptied the set.
        """
        from etsearch.robot.arm_cell import arm_nodes  # scipy, on first use

        self.check()
        s = self.space
        return arm_nodes(
            self.robot,
            s.L_M,
            s.grid_resolution,
            s.L_VT,
            camera=self.camera,
            marker_diameter=s.marker_diameter,
            min_marker_pixels=s.min_marker_pixels,
        )

    def geometry(self) -> None:
        """None: a URDF arm has no closed form."""
        return None

    def layout(self) -> ArmCell:
        """The numerical cell (:class:`~etsearch.robot.arm_cell.ArmCell`)."""
        return self.arm_nodes().cell

    def poses(self) -> tuple[NodeGrid, FloatArray]:
        """The pose grid and its configurations (:func:`~etsearch.robot.poses.arm_pose_grid`)."""
        return _arm_poses(self.robot, self.space, self.camera)

    def nodes(self) -> NodeGrid:
        """The candidates in the view cone, with every check's outcome as ``realistic``.

        With ``space.orientations`` beyond ``down`` (or a frame margin), the pose grid over the
        realistic looking-down positions (:meth:`poses`).
        """
        if self.space.frame_check:
            return self.poses()[0]
        return self.arm_nodes().node_grid()

    def configurations(self, nodes: NodeGrid) -> FloatArray:
        """The continuous configurations of :func:`~etsearch.robot.arm_cell.arm_nodes`.

        Raises:
            ScenarioError: ``nodes`` is not this cell's node grid (``space``).
        """
        if self.space.frame_check:
            grid, q = self.poses()
            if not np.array_equal(grid.realistic, nodes.realistic):
                raise ScenarioError("nodes: not this scenario's pose grid", field="space")
            return np.array(q, copy=True)
        arm = self.arm_nodes()
        if not np.array_equal(arm.grid.positions[arm.grid.realistic], nodes.realistic_positions):
            raise ScenarioError("nodes: not this scenario's node grid", field="space")
        return np.array(arm.configurations, copy=True)

    def looking_down(self, points: ArrayLike) -> FloatArray:
        """:func:`~etsearch.robot.arm_cell.looking_down_configurations` of the points."""
        from etsearch.robot.arm_cell import looking_down_configurations

        return looking_down_configurations(self.robot, points)

    def joint_limits(self) -> IRB4600:
        """The URDF's limits (:func:`~etsearch.robot.arm_cell.arm_joint_limits`)."""
        from etsearch.robot.arm_cell import arm_joint_limits

        return arm_joint_limits(self.robot)

    def space_figures(self) -> SpaceFigures:
        """The cell's figures and the counts of every check of its node set."""
        arm = self.arm_nodes()
        cell = arm.cell.to_dict()
        headline = {k: v for k, v in cell.items() if k in SPACE_KEYS or k == "robot"}
        details: dict[str, Any] = {"chain": "numerical"}
        for key, value in {**cell, **arm.grid.to_dict()}.items():
            details.setdefault(key, value)
        return SpaceFigures(headline, details)

    def summary(self, nodes: NodeGrid) -> str:
        """The arm, the node count, L_M and where the tool arm stands."""
        cell = self.arm_nodes().cell
        return (
            f"robot.model {cell.robot}, {nodes.nodes_realistic} nodes, L_M {cell.L_M} m, "
            f"tool arm at L_VT {cell.L_VT} m"
        )


@lru_cache(maxsize=4)
def _arm_poses(
    robot: str, space: SpaceSettings, camera: StereoCamera
) -> tuple[NodeGrid, FloatArray]:
    from etsearch.robot.poses import arm_pose_grid

    arm = NumericalCell(robot, space, camera).arm_nodes()
    grid, q = arm_pose_grid(robot, arm, space, camera)
    q.setflags(write=False)
    return grid, q


def camera_cell(robot: str, space: SpaceSettings, camera: StereoCamera) -> CameraCell:
    """The cell of the camera arm ``robot``: closed form for the IRB 4600, else numerical.

    Args:
        robot: A ``robot.model`` (:data:`etsearch.robot.arms.ARMS`).
        space: The ``space`` settings.
        camera: The camera.
    """
    if arm_spec(robot).urdf is None:
        return ClosedFormCell(SpaceParameters(**dict(space), camera=camera), robot=str(robot))
    return NumericalCell(str(robot), space, camera)
