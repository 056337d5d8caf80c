"""The cell of a URDF camera arm: the tool arm facing it, limits, node set and configurations.

The IRB 4600 cell of section 5 is closed form (:mod:`etsearch.robot.space`). For every other arm
of :data:`etsearch.robot.arms.ARMS` the cell follows the same construction with the numbers taken
from the arm's model instead of Table A1:

* **The tool arm** is an arm of the same model, its base at (L_VT, 0, 0) turned by 180° about Z̄_V
  to face the camera arm (section 5.1), holding a screwdriver of ``tool_length`` (Table A1:
  127 mm) with its tip :data:`TOOL_TIP_CLEARANCE` above the marker, tip down. Its envelope (the
  numerical eq. 60) is the sphere about its axis 1 at the height of its shoulder (joint 2) that
  holds every joint origin and the tool tip over 4 096 seeded configurations (radius r_Tr, 1 %
  added for the samples' shortfall).
* **The camera arm's envelope** r_Vr is the same sphere for the camera arm with the camera's far
  end; L_VT defaults to r_Vr + r_Tr (eq. 60: the two envelopes do not intersect) and may not be
  smaller. Here L_VT is the distance between the two arms' axes 1 (the IRB 4600's a1 offset has
  no counterpart on arms whose shoulder sits on axis 1).
* **The marker** at (L_M, 0, 0) must be reachable by the tool arm (numerical IK of the tool tip,
  tip down, inside the joint limits).
* **The nodes** are :func:`etsearch.robot.numerical_space.build_numerical_nodes` with the view
  cone of the scenario's camera (eqs. 62–67, 81) and the tool arm's envelope.
* **The configurations** follow the arm continuously through the node set, as the IRB 4600's
  (:func:`etsearch.robot.space.camera_configurations`): the node nearest the centroid keeps its
  IK solution, every other node, in order of distance from it, is solved again from the
  configuration of its nearest already placed node.

The arm's joint speed limits are its URDF's velocity limits; its acceleration limits are its
maker's where published (:data:`ARM_MAX_ACCEL`, the Panda), else an estimate of
:data:`ACCEL_PER_SPEED` times the speed limit per second.

Lengths in [m], angles in [rad], positions in the visual-system frame (the camera arm's base).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.choices import RobotModel
from etsearch.errors import ScenarioError
from etsearch.robot.arms import arm_spec, check_can_carry, load_arm_pinocchio
from etsearch.robot.camera import StereoCamera
from etsearch.robot.dls_ik import solve_with_seeds
from etsearch.robot.kinematics import IRB4600
from etsearch.robot.numerical_space import (
    IKSettings,
    NumericalNodeGrid,
    SerialChain,
    ToolArmEnvelope,
    ViewCone,
    build_numerical_nodes,
    solve_ik,
)
from etsearch.robot.space import CAMERA_DOWN_ROTATION, NodeGrid

__all__ = [
    "ACCEL_PER_SPEED",
    "ARM_MAX_ACCEL",
    "TOOL_TIP_CLEARANCE",
    "ArmCell",
    "ArmNodes",
    "arm_cell",
    "arm_joint_limits",
    "arm_nodes",
    "continuous_configurations",
    "looking_down_configurations",
]

FloatArray = NDArray[np.float64]

#: Height of the screwdriver tip above the marker, in [m] (as in the IRB 4600 cell).
TOOL_TIP_CLEARANCE = 0.05
#: Acceleration limit per unit speed limit where the maker publishes none, in [1/s] (estimate:
#: full speed in 0.1 s).
ACCEL_PER_SPEED = 10.0
#: Joint acceleration limits the makers publish, in [rad/s²]: Franka's "Robot and interface
#: specifications" (FCI documentation) for the Panda.
ARM_MAX_ACCEL: dict[RobotModel, tuple[float, ...]] = {
    RobotModel.PANDA: (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
}
#: Configurations sampled for the envelopes.
_ENVELOPE_SAMPLES = 4096


def arm_joint_limits(robot: str) -> IRB4600:
    """Joint limits of ``robot`` for the energy model (only the limit fields are the arm's).

    Returns:
        An :class:`~etsearch.robot.kinematics.IRB4600` record whose ``lower``, ``upper`` and
        ``max_speed`` (the URDF's, shape (nq,), in [rad] and [rad/s]) and ``max_accel`` (in
        [rad/s²]) are those of ``robot``; the IRB 4600's own for ``irb4600``.
    """
    spec = arm_spec(robot)
    if spec.urdf is None:
        return IRB4600()
    model = load_arm_pinocchio(robot)
    speed = tuple(float(v) for v in model.velocityLimit)
    accel = ARM_MAX_ACCEL.get(spec.name, tuple(ACCEL_PER_SPEED * v for v in speed))
    return replace(
        IRB4600(),
        lower=tuple(float(v) for v in model.lowerPositionLimit),
        upper=tuple(float(v) for v in model.upperPositionLimit),
        max_speed=speed,
        max_accel=accel,
    )


@dataclass(frozen=True)
class ArmCell:
    """Where the arms and the marker stand in the cell of a URDF camera arm (module docstring).

    Attributes:
        robot: The ``robot.model`` of both arms.
        L_M: Marker position along X̄_V, in [m].
        L_VT: Distance between the two arms' axes 1, in [m].
        shoulder_height: Height of joint 2's origin above the base, in [m].
        r_Vr: Radius of the camera arm's envelope, in [m].
        r_Tr: Radius of the tool arm's envelope, in [m].
        tool_length: Screwdriver length, in [m].
        tool_home: Tool-arm joints holding the tip above the marker, shape (nq,), in [rad].
        cone: The camera's view cone and depth limit at the marker.
    """

    robot: str
    L_M: float
    L_VT: float
    shoulder_height: float
    r_Vr: float
    r_Tr: float
    tool_length: float
    tool_home: FloatArray
    cone: ViewCone

    @property
    def tool_base_x(self) -> float:
        """X̄_V of the tool arm's base, in [m] (its axis 1)."""
        return self.L_VT

    @property
    def envelope(self) -> ToolArmEnvelope:
        """The tool arm's envelope, the sphere of radius r_Tr about its shoulder centre."""
        return ToolArmEnvelope((self.L_VT, 0.0, self.shoulder_height), self.r_Tr)

    def to_dict(self) -> dict[str, Any]:
        """The cell's numbers, as JSON."""
        return {
            "robot": self.robot,
            "L_M": self.L_M,
            "L_VT": self.L_VT,
            "L_VT_disjoint": self.r_Vr + self.r_Tr,
            "shoulder_height": self.shoulder_height,
            "r_Vr": self.r_Vr,
            "r_Tr": self.r_Tr,
            "tool_length": self.tool_length,
            "tool_home": self.tool_home.tolist(),
            "d": self.cone.d,
            "Z_max": self.cone.Z_max,
        }


def _tip_chain(robot: str, offset: float) -> SerialChain:
    """The arm as a chain to a point ``offset`` along the flange's approach axis (x)."""
    chain = SerialChain.from_pinocchio(load_arm_pinocchio(robot), frame="zed2")
    return replace(chain, frame_p=chain.frame_p + chain.frame_R @ np.array([offset, 0.0, 0.0]))


@lru_cache(maxsize=16)
def _envelope(robot: str, offset: float) -> tuple[float, float]:
    """Shoulder height and envelope radius of the arm with a point ``offset`` beyond the flange.

    Returns:
        ``(h, r)``: joint 2's height, in [m], and the largest distance from (0, 0, h) of every
        joint origin and the point over the sampled configurations, plus 1 %, in [m].
    """
    chain = _tip_chain(robot, offset)
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(chain.lower, -math.pi), np.minimum(chain.upper, math.pi)
    q = rng.uniform(lo, hi, (_ENVELOPE_SAMPLES, chain.nq))
    origins, _, end, _ = chain.joint_origins(q)
    zero, _, _, _ = chain.joint_origins(np.zeros((1, chain.nq)))
    h = float(zero[0, 1, 2])
    points = np.concatenate([origins, end[:, None]], axis=1) - np.array([0.0, 0.0, h])
    return h, 1.01 * float(np.max(np.linalg.norm(points, axis=2)))


def _tool_home(robot: str, L_M: float, L_VT: float, tool_length: float) -> FloatArray | None:
    """Tool-arm joints that hold the tip above the marker, tip down; ``None`` if out of reach."""
    chain = _tip_chain(robot, tool_length)
    tip = np.array([[L_VT - L_M, 0.0, TOOL_TIP_CLEARANCE]])  # tool base turned 180° about z
    rot = CAMERA_DOWN_ROTATION[None]
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(chain.lower, -math.pi), np.minimum(chain.upper, math.pi)
    for seed in rng.uniform(lo, hi, (32, chain.nq)):
        q, ok = solve_ik(chain, tip, rotations=rot, seeds=seed[None], limits=True)
        if ok[0]:
            return np.asarray(q[0], dtype=float)
    return None


def arm_cell(
    robot: str,
    L_M: float,
    L_VT: float | None = None,
    *,
    camera: StereoCamera | None = None,
    marker_diameter: float = 0.012,
    min_marker_pixels: float = 5.0,
    tool_length: float = 0.127,
) -> ArmCell:
    """The cell of the URDF arm ``robot`` (module docstring).

    Args:
        robot: A ``robot.model`` other than ``irb4600``.
        L_M: Marker position along X̄_V, in [m], > 0.
        L_VT: Distance between the two arms' axes 1, in [m]; ``None``: r_Vr + r_Tr.
        camera: The camera (the Zed 2 by default).
        marker_diameter: D_H, in [m].
        min_marker_pixels: N_H, in [px].
        tool_length: Screwdriver length, in [m].

    Raises:
        ModelError: The arm cannot carry the camera, or is the bundled IRB 4600.
        ScenarioError: A marker the tool arm cannot reach
            (``space.L_M``, with the reachable range along X̄_V).
    """
    spec = arm_spec(robot)
    if spec.urdf is None:
        raise ScenarioError(
            f"robot.model {robot!r} has the closed-form cell of section 5, not a numerical one",
            field="robot.model",
        )
    camera = camera or StereoCamera()
    check_can_carry(robot, camera)
    h, r_v = _envelope(robot, camera.depth)
    _, r_t = _envelope(robot, tool_length)
    vt = r_v + r_t if L_VT is None else float(L_VT)
    home = _tool_home(robot, L_M, vt, tool_length)
    if home is None:
        raise ScenarioError(
            f"space.L_M = {L_M} m: the tool arm ({robot}, axis 1 at X = space.L_VT = {vt:.4f} "
            f"m, {vt - L_M:.4f} m from the marker) cannot hold its tip {TOOL_TIP_CLEARANCE} m "
            "above the marker, tip down; bring the marker and the tool arm closer",
            field="space.L_M",
        )
    cone = ViewCone.from_camera(
        L_M, camera, marker_diameter=marker_diameter, min_marker_pixels=min_marker_pixels
    )
    return ArmCell(
        robot=str(spec.name),
        L_M=float(L_M),
        L_VT=vt,
        shoulder_height=h,
        r_Vr=r_v,
        r_Tr=r_t,
        tool_length=float(tool_length),
        tool_home=home,
        cone=cone,
    )


def continuous_configurations(
    chain: SerialChain,
    positions: FloatArray,
    q: FloatArray,
    settings: IKSettings | None = None,
) -> FloatArray:
    """One configuration per node, following the arm continuously (module docstring).

    Args:
        chain: The camera arm to its optical centre.
        positions: Node positions, shape (n, 3), in [m].
        q: A looking-down solution of each node, shape (n, nq), in [rad] (no NaN).
        settings: IK settings.

    Returns:
        Joint angles, shape (n, nq), in [rad]: a node keeps ``q`` where the IK from its
        neighbour's configuration fails.
    """
    n = positions.shape[0]
    out = np.array(q, dtype=float, copy=True)
    if n == 0:
        return out
    first = int(np.argmin(np.linalg.norm(positions - positions.mean(axis=0), axis=1)))
    order = np.argsort(np.linalg.norm(positions - positions[first], axis=1), kind="stable")
    placed = [first]
    rot = CAMERA_DOWN_ROTATION[None]
    for node in order:
        if node == first:
            continue
        anchor = placed[int(np.argmin(np.linalg.norm(positions[placed] - positions[node], axis=1)))]
        qn, ok = solve_ik(
            chain,
            positions[node : node + 1],
            rotations=rot,
            seeds=out[anchor][None],
            limits=True,
            settings=settings,
        )
        if ok[0]:
            out[node] = qn[0]
        placed.append(int(node))
    return out


def looking_down_configurations(
    robot: str, positions: ArrayLike, settings: IKSettings | None = None
) -> FloatArray:
    """Joint angles that put the optical centre at each position, camera straight down.

    The IK of :func:`~etsearch.robot.numerical_space.build_numerical_nodes` (seeded random
    starts, then neighbours), then :func:`continuous_configurations` over the solved ones.

    Args:
        robot: A ``robot.model`` with a URDF.
        positions: Optical-centre positions, shape (n, 3), in [m].
        settings: IK settings.

    Returns:
        Joint angles, shape (n, nq), in [rad]; NaN rows where no solution inside the limits was
        found.
    """
    s = settings or IKSettings()
    chain = SerialChain.from_pinocchio(load_arm_pinocchio(robot))
    p = np.atleast_2d(np.asarray(positions, dtype=float))
    rot = np.broadcast_to(CAMERA_DOWN_ROTATION, (p.shape[0], 3, 3)).copy()
    q, ok = solve_with_seeds(
        chain, p, rotations=rot, limits=True, settings=s, rng=np.random.default_rng(s.seed)
    )
    if ok.any():
        q[ok] = continuous_configurations(chain, p[ok], q[ok], s)
    return q


@dataclass(frozen=True)
class ArmNodes:
    """The node set of a URDF camera arm's cell and one configuration per realistic node.

    Attributes:
        cell: The cell.
        grid: The numerical space with every check's outcome.
        configurations: Joint angles of the realistic nodes, in the order of
            ``grid.positions[grid.realistic]``, shape (m, nq), in [rad].
    """

    cell: ArmCell
    grid: NumericalNodeGrid
    configurations: FloatArray

    def node_grid(self) -> NodeGrid:
        """The candidates as a :class:`~etsearch.robot.space.NodeGrid` (one solution per node)."""
        realistic = self.grid.realistic
        return NodeGrid(
            resolution=self.grid.resolution,
            lattice=self.grid.lattice,
            positions=self.grid.positions,
            realistic=realistic,
            joint_solutions=realistic.astype(np.int64),
        )


@lru_cache(maxsize=8)
def _cached_nodes(robot: str, cell_key: tuple[float, ...], resolution: float) -> ArmNodes:
    L_M, L_VT, width, height, diameter, pixels, tool = cell_key
    cell = arm_cell(
        robot,
        L_M,
        None if L_VT < 0.0 else L_VT,
        camera=StereoCamera(resolution=(int(width), int(height))),
        marker_diameter=diameter,
        min_marker_pixels=pixels,
        tool_length=tool,
    )
    grid = build_numerical_nodes(robot, cell.cone, resolution, tool_arm=cell.envelope)
    chain = SerialChain.from_pinocchio(load_arm_pinocchio(robot))
    realistic = grid.realistic
    q = continuous_configurations(chain, grid.positions[realistic], grid.q[realistic])
    q.setflags(write=False)
    return ArmNodes(cell=cell, grid=grid, configurations=q)


def arm_nodes(
    robot: str,
    L_M: float,
    resolution: float,
    L_VT: float | None = None,
    *,
    camera: StereoCamera | None = None,
    marker_diameter: float = 0.012,
    min_marker_pixels: float = 5.0,
    tool_length: float = 0.127,
) -> ArmNodes:
    """The cell, node set and configurations of a URDF camera arm (cached per process).

    Args:
        robot: A ``robot.model`` other than ``irb4600``.
        L_M: Marker position along X̄_V, in [m].
        resolution: Lattice spacing h, in [m].
        L_VT: Distance between the two arms' axes 1, in [m]; ``None``: r_Vr + r_Tr.
        camera: The camera (the Zed 2 by default).
        marker_diameter: D_H, in [m].
        min_marker_pixels: N_H, in [px].
        tool_length: Screwdriver length, in [m].

    Raises:
        ModelError: The arm cannot carry the camera.
        ScenarioError: As :func:`arm_cell`.
        UnreachableError: No node is realistic (the message says which check emptied the set).
    """
    cam = camera or StereoCamera()
    key = (
        float(L_M),
        -1.0 if L_VT is None else float(L_VT),  # -1: the smallest L_VT
        float(cam.resolution[0]),
        float(cam.resolution[1]),
        float(marker_diameter),
        float(min_marker_pixels),
        float(tool_length),
    )
    return _cached_nodes(str(robot), key, float(resolution))
