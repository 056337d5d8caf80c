"""A numerical camera operational space for any arm (section 5 without the closed form).

Section 5 builds the operational space from the IRB 4600's geometry: a dexterous sphere (80), the
view cone (81), the Z̄_V bounds (77)–(79), then the joint-limit reduction of section 5.6 with the
closed-form IK. This module computes the same set for any serial arm, numerically:

1. **Candidates.** The cubic lattice h·(i, j, k) inside the view cone (81), at heights
   d ≤ Z̄_V ≤ Z_max (the minimum marker size, eq. 67), and no farther from the circle that the
   shoulder (joint 2) sweeps about axis 1 than the longest shoulder-to-optical-centre distance
   sampled over the joint space (a necessary condition for reach).
2. **Dexterity** (the numerical eq. 80). A node is *dexterous* when the optical centre C can be
   put on it with the optical axis along each of 15 directions: the 14 face and corner
   directions of a cube and the direction from C towards the shoulder (the hardest one for reach:
   the wrist is then farthest out). As in eq. (54), joint limits do not enter.
   It is tested only on the candidates that pass step 3's looking-down IK, since no other can be
   realistic (the closed form's ideal set is therefore not reproduced, only its realistic one).
3. **Realistic reduction** (section 5.6). An ideal node is *realistic* when the camera can look
   straight down with its baseline along X̄_V (:data:`~etsearch.robot.space.CAMERA_DOWN_ROTATION`)
   inside the joint limits, without self-collision (MuJoCo's collision detection on the arm's
   geoms, every pair not filtered as parent and child) and with every joint origin and the far
   end of the camera outside the tool arm's reach sphere (the numerical eq. 60).

Every inverse-kinematics problem is solved by batched damped least squares (Levenberg–Marquardt
steps q ← q + Jᵀ(JJᵀ + λ²I)⁻¹e with the step clipped and, where limits apply, q projected onto
them) from several deterministic seeds: random configurations from the seeded generator, then the
solution of the nearest solved node. FK and the geometric Jacobian are evaluated for all problems
at once from Pinocchio's joint placements (:class:`SerialChain`, checked against Pinocchio).

The chain is :mod:`etsearch.robot.serial_chain`, the IK :mod:`etsearch.robot.dls_ik` (both
re-exported here); this module holds the bounds and the node set.

Lengths in [m], angles in [rad], positions in the visual-system frame (the camera arm's base).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import UnreachableError
from etsearch.robot.arms import arm_spec, check_can_carry, load_arm_mujoco, load_arm_pinocchio
from etsearch.robot.camera import StereoCamera
from etsearch.robot.dls_ik import IKSettings, solve_ik, solve_with_seeds
from etsearch.robot.serial_chain import SerialChain
from etsearch.robot.space import CAMERA_DOWN_ROTATION, SpaceGeometry

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "IKSettings",
    "NodeCounts",
    "NumericalNodeGrid",
    "SerialChain",
    "ToolArmEnvelope",
    "ViewCone",
    "agreement",
    "build_numerical_nodes",
    "solve_ik",
    "solve_with_seeds",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class ViewCone:
    """The camera-side bounds of section 5: the view cone (81) and the marker-size depth (67).

    Attributes:
        L_M: Marker position along X̄_V, in [m]; the marker is at (L_M, 0, 0).
        tan_half_alpha, tan_half_beta: Opening of the view cone across X̄_V and Ȳ_V.
        d: Height of the stereo cone's vertex above the marker (62), in [m].
        Z_max: Largest height at which the marker is still N_H pixels wide (67), in [m].
    """

    L_M: float
    tan_half_alpha: float
    tan_half_beta: float
    d: float
    Z_max: float

    @classmethod
    def from_geometry(cls, geometry: SpaceGeometry) -> ViewCone:
        """The cone and depth limit of a closed-form geometry (either chain)."""
        return cls(
            geometry.L_M,
            geometry.tan_half_alpha,
            geometry.tan_half_beta,
            geometry.d,
            geometry.Z_max,
        )

    @classmethod
    def from_camera(
        cls,
        L_M: float,
        camera: StereoCamera | None = None,
        *,
        marker_diameter: float = 0.012,
        min_marker_pixels: float = 5.0,
    ) -> ViewCone:
        """Eqs. (62)–(67) from the camera's Table A3 optics (the ``table_a1`` chain's way)."""
        cam = camera or StereoCamera()
        t_a = math.tan(math.radians(cam.fov_width_deg) / 2.0)
        t_b = math.tan(math.radians(cam.fov_height_deg) / 2.0)
        d = (cam.baseline / 2.0) / t_a
        d_h = min_marker_pixels / cam.pixels_per_metre  # [m]
        return cls(L_M, t_a, t_b, d, cam.focal_length * marker_diameter / d_h)

    def contains(self, points: ArrayLike) -> BoolArray:
        """Whether positions, shape (n, 3), in [m], see the marker: (81) and d ≤ Z ≤ Z_max."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        depth = p[:, 2] - self.d
        inside = (p[:, 0] - self.L_M) ** 2 / self.tan_half_alpha**2 + p[
            :, 1
        ] ** 2 / self.tan_half_beta**2
        return (depth >= 0.0) & (inside <= depth**2 + 1e-12) & (p[:, 2] <= self.Z_max)


@dataclass(frozen=True)
class ToolArmEnvelope:
    """The tool arm as the sphere its tool can sweep (the numerical eq. 60).

    Attributes:
        centre: Centre of the sphere (the tool arm's shoulder), shape (3,), in [m].
        radius: Its radius r_Tr, in [m].
    """

    centre: tuple[float, float, float]
    radius: float

    @classmethod
    def from_geometry(cls, geometry: SpaceGeometry) -> ToolArmEnvelope:
        """The IRB 4600 tool arm facing the camera arm: shoulder at (a1 + L_VT, 0, L1), r_Tr."""
        return cls((geometry.a1 + geometry.L_VT, 0.0, geometry.L1), geometry.r_Tr)


@dataclass(frozen=True)
class NumericalNodeGrid:
    """Nodes of a numerical operational space, with the outcome of every check.

    Attributes:
        robot: The ``robot.model``.
        resolution: Lattice spacing h, in [m].
        lattice: Integer indices (i, j, k) of the candidates, shape (n, 3).
        positions: Candidate optical-centre positions, shape (n, 3), in [m].
        dexterous: Reached with the optical axis along every test direction, shape (n,); tested
            only where ``reachable`` (False elsewhere), since only those can be realistic.
        reachable: Reached looking down inside the joint limits, shape (n,).
        collision_free: No self-collision at that configuration, shape (n,).
        clear_of_tool: The arm stays out of the tool arm's envelope, shape (n,).
        q: The looking-down configuration, shape (n, nq), in [rad]; NaN where none was found.
    """

    robot: str
    resolution: float
    lattice: NDArray[np.int64]
    positions: FloatArray
    dexterous: BoolArray
    reachable: BoolArray
    collision_free: BoolArray
    clear_of_tool: BoolArray
    q: FloatArray = field(repr=False)

    @property
    def realistic(self) -> BoolArray:
        """Ideal nodes that pass every check of section 5.6, shape (n,)."""
        return self.dexterous & self.reachable & self.collision_free & self.clear_of_tool

    @property
    def nodes_realistic(self) -> int:
        """Number of realistic nodes."""
        return int(np.count_nonzero(self.realistic))

    @property
    def counts(self) -> NodeCounts:
        """How many candidates pass (or fail) each check."""
        ideal = self.dexterous & self.reachable
        return NodeCounts(
            candidates=int(self.positions.shape[0]),
            dexterous=int(np.count_nonzero(self.dexterous)),
            reachable_looking_down=int(np.count_nonzero(self.reachable)),
            self_collision=int(np.count_nonzero(ideal & ~self.collision_free)),
            tool_interference=int(np.count_nonzero(ideal & ~self.clear_of_tool)),
            nodes_realistic=self.nodes_realistic,
        )

    def to_dict(self) -> dict[str, Any]:
        """The counts of every check, as JSON."""
        c = self.counts
        return {
            "robot": self.robot,
            "grid_resolution": self.resolution,
            "candidates": c.candidates,
            "dexterous": c.dexterous,
            "reachable_looking_down": c.reachable_looking_down,
            "self_collision": c.self_collision,
            "tool_interference": c.tool_interference,
            "nodes_realistic": c.nodes_realistic,
        }


@dataclass(frozen=True)
class NodeCounts:
    """The outcome of each check of a :class:`NumericalNodeGrid`, as counts of candidates.

    Attributes:
        candidates: Lattice points in the view cone and within the shoulder's reach.
        dexterous: Candidates dexterous (tested only on those reachable looking down).
        reachable_looking_down: Candidates reached looking down inside the joint limits.
        self_collision: Ideal candidates (dexterous and reachable) in self-collision.
        tool_interference: Ideal candidates where the arm enters the tool arm's envelope.
        nodes_realistic: Candidates that pass every check.
    """

    candidates: int
    dexterous: int
    reachable_looking_down: int
    self_collision: int
    tool_interference: int
    nodes_realistic: int


def _test_directions() -> FloatArray:
    faces = np.vstack([np.eye(3), -np.eye(3)])
    corners = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
    return np.vstack([faces, corners / math.sqrt(3.0)])


def _shoulder_reach(
    chain: SerialChain, rng: np.random.Generator, samples: int = 4096
) -> tuple[float, float]:
    """Longest distances from joint 2's origin to the end frame and to the last joint's origin.

    Over sampled configurations, in [m], with 1 % added for the samples' shortfall.
    """
    lo, hi = np.maximum(chain.lower, -math.pi), np.minimum(chain.upper, math.pi)
    q = rng.uniform(lo, hi, (samples, chain.nq))
    origins, _, pos, _ = chain.joint_origins(q)
    end = np.max(np.linalg.norm(pos - origins[:, 1], axis=1))
    last = np.max(np.linalg.norm(origins[:, -1] - origins[:, 1], axis=1))
    return 1.01 * float(end), 1.01 * float(last)


def _last_joint_offset(chain: SerialChain) -> FloatArray:
    """Position of the last joint's origin in the end frame, shape (3,), in [m].

    It is constant: the last joint turns about an axis through its own origin.
    """
    origins, _, pos, rot = chain.joint_origins(np.zeros((1, chain.nq)))
    offset: FloatArray = rot[0].T @ (origins[0, -1] - pos[0])
    return offset


def _shoulder_points(chain: SerialChain, positions: FloatArray) -> FloatArray:
    """The point of the circle joint 2's origin sweeps about axis 1 nearest each position.

    Args:
        chain: The arm.
        positions: Positions, shape (n, 3), in [m].

    Returns:
        The circle's points, shape (n, 3), in [m].
    """
    origins, _, _, _ = chain.joint_origins(np.zeros((1, chain.nq)))
    shoulder = origins[0, 1]
    rho = math.hypot(shoulder[0], shoulder[1])
    azimuth = np.arctan2(positions[:, 1], positions[:, 0])
    height = np.full(positions.shape[0], shoulder[2])
    return np.stack([rho * np.cos(azimuth), rho * np.sin(azimuth), height], axis=1)


def _self_collision(model: mujoco.MjModel, q: FloatArray, margin: float) -> BoolArray:
    """Whether each configuration, shape (n, nq), has a contact deeper than ``margin`` [m]."""
    import mujoco

    test = model  # a fresh model from load_arm_mujoco: changing it changes no one else's
    test.geom_contype[:] = 1
    test.geom_conaffinity[:] = 1
    data = mujoco.MjData(test)
    hits = np.zeros(q.shape[0], dtype=bool)
    for i, qi in enumerate(q):
        if not np.all(np.isfinite(qi)):
            continue
        data.qpos[:] = qi
        mujoco.mj_kinematics(test, data)
        mujoco.mj_collision(test, data)
        depths = np.array([data.contact[c].dist for c in range(data.ncon)])
        hits[i] = bool(depths.size and depths.min() < -margin)
    return hits


def _lattice(
    cone: ViewCone, centre_reach: float, shoulder: tuple[float, float], h: float
) -> NDArray[np.int64]:
    """Integer lattice points in the cone's bounding box (the cone is cut at Z_max)."""
    z_hi = cone.Z_max
    ax = cone.tan_half_alpha * (z_hi - cone.d)
    by = cone.tan_half_beta * (z_hi - cone.d)
    reach = centre_reach + shoulder[0]
    x_lo, x_hi = max(cone.L_M - ax, -reach), min(cone.L_M + ax, reach)
    y_hi = min(by, reach)
    z_top = min(z_hi, shoulder[1] + centre_reach)
    ks = np.arange(math.ceil(cone.d / h), math.floor(z_top / h) + 1)
    js = np.arange(-math.floor(y_hi / h), math.floor(y_hi / h) + 1)
    i_s = np.arange(math.ceil(x_lo / h), math.floor(x_hi / h) + 1)
    if ks.size * js.size * i_s.size > 5_000_000:
        raise UnreachableError(
            f"grid_resolution = {h} m gives too many lattice points; use a coarser grid"
        )
    kk, jj, ii = np.meshgrid(ks, js, i_s, indexing="ij")
    return np.stack([ii.ravel(), jj.ravel(), kk.ravel()], axis=-1).astype(np.int64)


def build_numerical_nodes(
    robot: str,
    cone: ViewCone,
    resolution: float,
    *,
    tool_arm: ToolArmEnvelope | None = None,
    settings: IKSettings | None = None,
    self_collision: bool = True,
    collision_margin: float = 1e-3,
) -> NumericalNodeGrid:
    """The numerical operational space of ``robot`` (module docstring).

    Args:
        robot: A ``robot.model``.
        cone: View cone and depth limit (the marker's place and the camera's optics).
        resolution: Lattice spacing h, in [m].
        tool_arm: The tool arm's envelope; ``None`` skips the interference check.
        settings: IK settings (seeds, iterations, tolerances).
        self_collision: Check self-collision in MuJoCo.
        collision_margin: Contact depth below which a contact counts, in [m].

    Returns:
        The candidates with every check's outcome.

    Raises:
        ModelError: The arm cannot carry the camera.
        UnreachableError: No node is realistic: the message says which check emptied the set.
    """
    check_can_carry(robot)
    arm_spec(robot)
    s = settings or IKSettings()
    rng = np.random.default_rng(s.seed)
    chain = SerialChain.from_pinocchio(load_arm_pinocchio(robot))
    lattice, positions, shoulders = _candidates(chain, cone, resolution, rng)
    n = positions.shape[0]
    rot = np.broadcast_to(CAMERA_DOWN_ROTATION, (n, 3, 3)).copy()
    q, reachable = solve_with_seeds(
        chain, positions, rotations=rot, limits=True, settings=s, rng=rng
    )
    dexterous = _dexterous(chain, positions, shoulders, reachable, s, rng)
    collision_free = np.ones(n, dtype=bool)
    if self_collision:
        idx = np.flatnonzero(dexterous & reachable)
        collision_free[idx] = ~_self_collision(load_arm_mujoco(robot), q[idx], collision_margin)
    clear = np.ones(n, dtype=bool) if tool_arm is None else _clear_of_tool(chain, q, tool_arm)
    grid = NumericalNodeGrid(
        robot=robot,
        resolution=float(resolution),
        lattice=lattice,
        positions=positions,
        dexterous=dexterous,
        reachable=reachable,
        collision_free=collision_free,
        clear_of_tool=clear,
        q=q,
    )
    if grid.nodes_realistic == 0:
        raise _no_realistic_node(grid, cone)
    return grid


def _candidates(
    chain: SerialChain, cone: ViewCone, resolution: float, rng: np.random.Generator
) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    """Step 1: the lattice points in the view cone within the shoulder's reach.

    Returns:
        ``(lattice, positions, shoulders)``: integer indices, shape (n, 3); positions, shape
        (n, 3), in [m]; the nearest point of the shoulder's circle to each, shape (n, 3), in [m].
    """
    reach, reach_last = _shoulder_reach(chain, rng)
    origins, _, _, _ = chain.joint_origins(np.zeros((1, chain.nq)))
    sh = origins[0, 1]
    lattice = _lattice(cone, reach, (float(np.hypot(sh[0], sh[1])), float(sh[2])), resolution)
    positions = (lattice * resolution).astype(np.float64)
    keep = cone.contains(positions)
    shoulders = _shoulder_points(chain, positions)
    keep &= np.linalg.norm(positions - shoulders, axis=1) <= reach
    # Looking down, the last joint's origin sits at a fixed offset from C: it must be in reach too.
    last = positions + CAMERA_DOWN_ROTATION @ _last_joint_offset(chain)
    keep &= np.linalg.norm(last - _shoulder_points(chain, last), axis=1) <= reach_last
    return lattice[keep], positions[keep], shoulders[keep]


def _dexterous(
    chain: SerialChain,
    positions: FloatArray,
    shoulders: FloatArray,
    reachable: BoolArray,
    s: IKSettings,
    rng: np.random.Generator,
) -> BoolArray:
    """Step 2: which reachable candidates take the optical axis along every test direction."""
    dexterous = reachable.copy()
    toward = shoulders - positions
    toward /= np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-12)
    for direction in [None, *_test_directions()]:
        idx = np.flatnonzero(dexterous)
        if idx.size == 0:
            break
        dirs = toward[idx] if direction is None else np.broadcast_to(direction, (idx.size, 3))
        _, ok = solve_with_seeds(
            chain,
            positions[idx],
            directions=np.ascontiguousarray(dirs),
            limits=False,
            settings=s,
            rng=rng,
        )
        dexterous[idx[~ok]] = False
    return dexterous


def _clear_of_tool(chain: SerialChain, q: FloatArray, tool_arm: ToolArmEnvelope) -> BoolArray:
    """Whether every joint origin and the camera's far end stay out of the tool arm's sphere."""
    origins, _, end, end_rot = chain.joint_origins(np.nan_to_num(q))
    far = end + end_rot[:, :, 0] * (StereoCamera().depth - StereoCamera().optical_centre)
    pts = np.concatenate([origins, end[:, None], far[:, None]], axis=1)
    gap = np.linalg.norm(pts - np.asarray(tool_arm.centre), axis=2)
    clear: BoolArray = np.all(gap > tool_arm.radius, axis=1)
    return clear


def _no_realistic_node(grid: NumericalNodeGrid, cone: ViewCone) -> UnreachableError:
    """The error for a set with no realistic node, naming the check that emptied it."""
    c = grid.counts
    return UnreachableError(
        f"robot.model {grid.robot!r} has no realistic node for the marker at L_M = {cone.L_M} m: "
        f"{c.candidates} candidates in the view cone, "
        f"{c.reachable_looking_down} reachable looking down, "
        f"{c.dexterous} of them dexterous, "
        f"{c.self_collision} in self-collision, {c.tool_interference} "
        "interfering with the tool arm"
    )


def agreement(a: ArrayLike, b: ArrayLike) -> float:
    """Jaccard agreement |A ∩ B| / |A ∪ B| of two node sets given by lattice indices.

    Args:
        a: Integer lattice indices of one set, shape (n, 3).
        b: Those of the other, shape (m, 3).

    Returns:
        The agreement in [0, 1] (1 for two empty sets).
    """
    sa = {tuple(int(v) for v in row) for row in np.atleast_2d(np.asarray(a))}
    sb = {tuple(int(v) for v in row) for row in np.atleast_2d(np.asarray(b))}
    union = sa | sb
    return 1.0 if not union else len(sa & sb) / len(union)
