"""The camera operational space of section 5 of the paper, and its node grid.

Every length is in [m] and expressed in the *visual-system frame* Ō_V X̄_V Ȳ_V Z̄_V: the origin
is the camera arm's base on the floor (axis 1), X̄_V points towards the marker M = (L_M, 0, 0)
and the tool arm, Z̄_V is up. The camera looks straight down with its baseline along X̄_V
(section 5.3).

Two numeric chains are offered (erratum 11):

* ``"paper"`` reproduces the printed numbers: it starts from the printed radii r_V = 1.716 m and
  r_T = 1.606 m (eqs. 54–55), r_Vr = 2.044 m, r_Tr = 2.138 m (58–59), tan(α/2) = 0.934,
  tan(β/2) = 0.524 (section 5.3) and n = 367 px/mm (64), and derives everything else.
* ``"table_a1"`` derives the radii from Table A1 (r_V = 1.7238 m, r_T = 1.6138 m) and the angles
  of view from Table A3 (α = 86.09°, β = 55.35°).

The node grid is the cubic lattice {h·(i, j, k)} of spacing h anchored at Ō_V, clipped to the
ideal space: inside the dexterous sphere (80), inside the view cone (81), and between the Z̄_V
bounds of (77)–(79). That is the point set of the three steps of section 5.5, taken on one
lattice so that every node has regular neighbours. The realistic reduction (section 5.6) keeps
the nodes where the camera arm, facing down, has an IK solution inside Table A2's limits.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Annotated, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import ConfigDict, Field, InstanceOf, field_validator

from etsearch.choices import CameraRoll, Chain, ConfigurationRule
from etsearch.errors import ScenarioError
from etsearch.robot.camera import StereoCamera
from etsearch.robot.configurations import choose_configurations, wrist_flipped
from etsearch.robot.kinematics import IRB4600, ik_batch
from etsearch.robot.node_grid import NodeGrid
from etsearch.robot.orientations import (
    DOWN,
    ORIENTATIONS_SCHEMA,
    checked_orientations,
    orientation_names,
)
from etsearch.settings import Settings

__all__ = [
    "CAMERA_DOWN_ROTATION",
    "Chain",
    "NodeGrid",
    "SpaceGeometry",
    "SpaceParameters",
    "SpaceSettings",
    "build_nodes",
    "camera_configurations",
    "camera_flange_pose",
    "compute_geometry",
    "flipped_nodes",
    "lattice_bounds",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Flange rotation that points the camera straight down (flange x = −Z̄_V) with its baseline
#: (flange y) along +X̄_V; columns are the flange axes in the visual-system frame.
CAMERA_DOWN_ROTATION: FloatArray = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])

_PRINTED = {
    "r_V": 1.716,
    "r_T": 1.606,
    "r_Vr": 2.044,
    "r_Tr": 2.138,
    "tan_half_alpha": 0.934,
    "tan_half_beta": 0.524,
    "px_per_mm": 367.0,
}


class SpaceSettings(Settings):
    """The settings of the camera operational space (section 5): a scenario's ``space`` section.

    Attributes:
        chain: ``"paper"`` reproduces the printed numbers, ``"table_a1"`` derives them from the
            specification tables (erratum 11).
        L_M: Distance from Ō_V to the marker along X̄_V, in [m] (eq. 74: 2.83); must satisfy
            eq. (73).
        L_VT: Distance between the two arms' shoulder centres O_V and O_T, in [m]; ``None``
            takes the smallest interference-free value r_Vr + r_Tr (eq. 60).
        grid_resolution: Node spacing h of :func:`build_nodes`, in [m], in (0, 1].
        marker_diameter: Diameter D_H of the fiducial marker, in [m] (eq. 66: 12 mm).
        min_marker_pixels: Smallest imaged marker diameter N_H, in [px] (eq. 63: 5).
        configuration: How each node's IK branch is chosen (closed-form IRB 4600 cell):
            ``"continuous"`` (the default) keeps the wrist in one family wherever a node has a
            solution in it; ``"paper"`` is the rule of the earlier releases, under which a
            flipped wrist spreads to neighbours (:mod:`etsearch.robot.configurations`).
        orientations: The orientations a node may take (:mod:`etsearch.robot.orientations`):
            ``down`` (the paper's, the default), ``look_at``, ``tilt_<deg>`` or a tilt in
            [deg]. More than ``down`` makes every node a pose.
        marker_margin_px: Smallest distance of the marker's image from the frame's edge in
            both eyes, in [px] at ``robot.resolution``. The frame check applies to every pose
            when any orientation other than ``down`` is listed or this is above 0; the paper's
            grid (``down`` alone, 0) keeps section 5's view cone only.
        roll: How a tilted camera turns about its optical axis: ``marker_plane`` (the baseline
            in the vertical plane through the marker, image columns level) or
            ``level_baseline`` (the baseline horizontal).
        angle_weight: w of the pose distance d² = ‖ΔC‖² + w² ‖Δa‖², in [m/rad]; ``None``
            takes the median distance from the realistic positions to the marker (turning by
            Δθ moves the marker's image as far as a sideways step of w·Δθ).
    """

    chain: Annotated[Chain, Field(strict=False)] = Chain.PAPER
    L_M: Annotated[float, Field(gt=0.0)] = 2.83
    L_VT: Annotated[float, Field(gt=0.0)] | None = None
    grid_resolution: Annotated[float, Field(gt=0.0, le=1.0)] = 0.018
    marker_diameter: Annotated[float, Field(gt=0.0)] = 0.012
    min_marker_pixels: Annotated[float, Field(gt=0.0)] = 5.0
    configuration: Annotated[ConfigurationRule, Field(strict=False)] = ConfigurationRule.CONTINUOUS
    orientations: Annotated[
        tuple[str | float, ...], Field(min_length=1, json_schema_extra=ORIENTATIONS_SCHEMA)
    ] = (DOWN,)
    marker_margin_px: Annotated[float, Field(ge=0.0, le=1000.0)] = 0.0
    roll: Annotated[CameraRoll, Field(strict=False)] = CameraRoll.MARKER_PLANE
    angle_weight: Annotated[float, Field(gt=0.0, le=100.0)] | None = None

    _known_orientations = field_validator("orientations", mode="after")(checked_orientations)

    @property
    def has_poses(self) -> bool:
        """Whether the nodes are poses: an orientation other than ``down`` is listed."""
        return orientation_names(self.orientations) != (DOWN,)

    @property
    def frame_check(self) -> bool:
        """Whether the marker must image inside the frame (poses, or a margin above 0)."""
        return self.has_poses or self.marker_margin_px > 0.0


class SpaceParameters(SpaceSettings):
    """Inputs of section 5: the space settings, the arms and the camera.

    Attributes:
        tool_length: Length PJ_tool of the screwdriver, in [m] (Table A1: 127 mm).
        robot: Dimensions and limits of both arms.
        camera: The stereo camera.
    """

    model_config = ConfigDict(arbitrary_types_allowed=True)

    tool_length: float = 0.127
    robot: InstanceOf[IRB4600] = Field(default_factory=IRB4600)
    camera: InstanceOf[StereoCamera] = Field(default_factory=StereoCamera)


@dataclass(frozen=True)
class SpaceGeometry:
    """Every derived quantity of section 5, in [m] unless named otherwise.

    Attributes:
        chain: Which numeric chain produced these values.
        r_V, r_T: Dexterous radii of the camera's optical centre and the tool tip (54)–(55).
        r_Vr, r_Tr: Reachable radii of the two arms (58)–(59).
        theta1_deg, theta2_deg: Angles at which the two spheres meet the floor (56)–(57).
        L_VT_min: Smallest interference-free distance between the arms (60).
        L_VT: The distance used.
        L_M: The marker distance used (74).
        L_M_min: Lower bound of L_M (61) for ``L_VT``.
        L_M_max: Upper bound of L_M (72); L_M must be below it.
        tan_half_alpha, tan_half_beta: Opening of the view cone (section 5.3).
        d: Offset of the stereo cone's vertex from the baseline (62).
        px_per_mm: Pixel density n (64), in [px/mm].
        d_H_mm: Smallest imaged marker diameter d_H (65), in [mm].
        Z_max: Depth limit for detecting the marker (67).
        Z_C_max: Highest optical-centre position L1 + r_V (68).
        quadratic: Coefficients (A, B, C) of A Z² − B Z + C = 0, eq. (77)–(78).
        Z_min_op, Z_max_op: Z̄_V bounds of the operational space (79).
        a1, L1: Shoulder offsets of the arm, for the sphere centre (a1, 0, L1).
        tool_base_x: X̄_V of the tool arm's base, facing the camera arm, a1 + L_VT + a1.
        table_a1: The radii computed from Table A1, reported beside the printed chain.
    """

    chain: str
    r_V: float
    r_T: float
    r_Vr: float
    r_Tr: float
    theta1_deg: float
    theta2_deg: float
    L_VT_min: float
    L_VT: float
    L_M: float
    L_M_min: float
    L_M_max: float
    tan_half_alpha: float
    tan_half_beta: float
    d: float
    px_per_mm: float
    d_H_mm: float
    Z_max: float
    Z_C_max: float
    quadratic: tuple[float, float, float]
    Z_min_op: float
    Z_max_op: float
    a1: float
    L1: float
    tool_base_x: float
    table_a1: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view of every field."""
        out = asdict(self)
        out["quadratic"] = list(self.quadratic)
        return out

    # --- cross-sections ----------------------------------------------------------------------

    def sphere_radius_at(self, z: ArrayLike) -> FloatArray:
        """Radius of the sphere's cross-section at height z (right side of eq. 80); NaN outside."""
        z = np.asarray(z, dtype=float)
        r2 = self.r_V**2 - (z - self.L1) ** 2
        return np.where(r2 >= 0.0, np.sqrt(np.maximum(r2, 0.0)), np.nan)

    def cone_semi_axes_at(self, z: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Semi-axes (along X̄_V, along Ȳ_V) of the view cone's cross-section at z, eq. (69)."""
        depth = np.maximum(np.asarray(z, dtype=float) - self.d, 0.0)
        return depth * self.tan_half_alpha, depth * self.tan_half_beta

    def contains(self, points: ArrayLike, tol: float = 1e-12) -> NDArray[np.bool_]:
        """Whether optical-centre positions lie in the ideal operational space.

        Args:
            points: Positions, shape (n, 3), in [m], visual-system frame.
            tol: Slack on each inequality, in [m²].

        Returns:
            Boolean array, shape (n,).
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        in_sphere = (x - self.a1) ** 2 + y**2 + (z - self.L1) ** 2 <= self.r_V**2 + tol
        depth = z - self.d
        in_cone = (depth >= 0.0) & (
            (x - self.L_M) ** 2 / self.tan_half_alpha**2 + y**2 / self.tan_half_beta**2
            <= depth**2 + tol
        )
        in_z = (z >= self.Z_min_op - 1e-12) & (z <= self.Z_max_op + 1e-12) & (z <= self.Z_max)
        inside: BoolArray = in_sphere & in_cone & in_z
        return inside

    def boundary_intersection_y(self, z: ArrayLike) -> FloatArray:
        """Largest Ȳ_V where the circle (82) and the ellipse (83) meet at height z, in [m].

        This is the quantity eq. (84) approximates in closed form. NaN where they do not meet.

        Args:
            z: Heights Z_C^V, shape (m,), in [m].
        """
        z = np.atleast_1d(np.asarray(z, dtype=float))
        rho = self.sphere_radius_at(z)
        ax, by = self.cone_semi_axes_at(z)
        # Substitute Y² = rho² − (X − a1)² into the ellipse: a X² + b X + c = 0.
        qa = 1.0 / ax**2 - 1.0 / by**2
        qb = -2.0 * self.L_M / ax**2 + 2.0 * self.a1 / by**2
        qc = self.L_M**2 / ax**2 + (rho**2 - self.a1**2) / by**2 - 1.0
        disc = qb**2 - 4.0 * qa * qc
        best = np.full(z.shape, np.nan)
        for sign in (-1.0, 1.0):
            with np.errstate(invalid="ignore"):
                # Numerically stable roots of the quadratic.
                qq = -0.5 * (qb + np.sign(qb) * np.sqrt(disc))
                root = qq / qa if sign < 0 else qc / qq
                y2 = rho**2 - (root - self.a1) ** 2
            ok = (disc >= 0.0) & (y2 >= 0.0)
            y = np.where(ok, np.sqrt(np.where(ok, y2, 0.0)), np.nan)
            best = np.fmax(best, y)
        return best

    def y_bounds(self, z: ArrayLike) -> FloatArray:
        """Half-width max |Ȳ_V| of the operational space's cross-section at height z, in [m].

        Computed numerically from (82)–(83): the largest |Y| of the disk ∩ ellipse region, which
        is either a boundary intersection point or the top of the disk or the ellipse when that
        point lies inside the other shape. NaN where the cross-section is empty.

        Args:
            z: Heights, shape (m,), in [m].
        """
        z = np.atleast_1d(np.asarray(z, dtype=float))
        rho = self.sphere_radius_at(z)
        ax, by = self.cone_semi_axes_at(z)
        cands = [self.boundary_intersection_y(z)]
        disk_top_in_ellipse = (self.a1 - self.L_M) ** 2 / ax**2 + rho**2 / by**2 <= 1.0
        cands.append(np.where(disk_top_in_ellipse, rho, np.nan))
        ellipse_top_in_disk = (self.L_M - self.a1) ** 2 + by**2 <= rho**2
        cands.append(np.where(ellipse_top_in_disk, by, np.nan))
        with np.errstate(all="ignore"):
            out = np.fmax(np.fmax(cands[0], cands[1]), cands[2])
        inside_z = (z >= self.Z_min_op) & (z <= self.Z_max_op)
        return np.where(inside_z, out, np.nan)

    def x_bounds(self, y: ArrayLike, z: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(X̄_V min, X̄_V max) of the operational space at (y, z), eqs. (86) and (85), in [m].

        Each bound also honours the far side of the other shape, which (85)–(86) leave out.
        NaN where the line is outside the space.
        """
        y = np.asarray(y, dtype=float)
        z = np.asarray(z, dtype=float)
        rho = self.sphere_radius_at(z)
        ax, by = self.cone_semi_axes_at(z)
        with np.errstate(invalid="ignore"):
            half_circle = np.sqrt(rho**2 - y**2)
            half_ellipse = ax * np.sqrt(1.0 - y**2 / by**2)
        x_max = np.fmin(half_circle + self.a1, self.L_M + half_ellipse)  # (85)
        x_min = np.fmax(self.L_M - half_ellipse, self.a1 - half_circle)  # (86)
        empty = ~(x_min <= x_max)
        return np.where(empty, np.nan, x_min), np.where(empty, np.nan, x_max)


def _radii(params: SpaceParameters) -> dict[str, float]:
    rob, cam = params.robot, params.camera
    reach = rob.L2 + rob.L34
    return {
        "r_V": reach - rob.Lt - cam.optical_centre,
        "r_T": reach - rob.Lt - params.tool_length,
        "r_Vr": reach + rob.Lt + cam.depth,
        "r_Tr": reach + rob.Lt + params.tool_length,
    }


def compute_geometry(params: SpaceParameters | None = None) -> SpaceGeometry:
    """Compute eqs. (51)–(79) from the specification tables.

    Args:
        params: Inputs; the paper's setup (printed chain, L_M = 2.83 m) by default.

    Returns:
        The derived geometry.

    Raises:
        ScenarioError: L_VT below (60), or L_M outside (73) (``field`` ``"L_VT"`` or ``"L_M"``).
    """
    params = params or SpaceParameters()
    rob, cam = params.robot, params.camera
    table = _radii(params)
    chain = str(params.chain)
    if params.chain == Chain.PAPER:
        r = {k: _PRINTED[k] for k in ("r_V", "r_T", "r_Vr", "r_Tr")}
        t_a, t_b = _PRINTED["tan_half_alpha"], _PRINTED["tan_half_beta"]
        px_per_mm = _PRINTED["px_per_mm"]
    else:
        r = dict(table)
        t_a = math.tan(math.radians(cam.fov_width_deg) / 2.0)
        t_b = math.tan(math.radians(cam.fov_height_deg) / 2.0)
        px_per_mm = cam.pixels_per_metre / 1000.0
    L1, a1 = rob.L1, rob.a1
    theta1 = math.degrees(math.asin(L1 / r["r_V"]))  # (56)
    theta2 = math.degrees(math.asin(L1 / r["r_T"]))  # (57)
    L_VT_min = r["r_Vr"] + r["r_Tr"]  # (60)
    L_VT = L_VT_min if params.L_VT is None else params.L_VT
    if L_VT_min - 1e-12 > L_VT:
        raise ScenarioError(
            f"L_VT = {L_VT} m lets the arms interfere; eq. (60) needs "
            f"L_VT >= r_Vr + r_Tr = {L_VT_min:.4f} m",
            field="L_VT",
        )
    d = (cam.baseline / 2.0) / t_a  # (62)
    d_H_mm = params.min_marker_pixels / px_per_mm  # (65)
    Z_max = cam.focal_length * (params.marker_diameter * 1000.0) / d_H_mm  # (67), f in m
    Z_C_max = L1 + r["r_V"]  # (68)
    L_M_min = a1 + L_VT - r["r_T"] * math.cos(math.radians(theta2))  # (61)
    cos_half_alpha = 1.0 / math.sqrt(1.0 + t_a**2)
    L_M_max = r["r_V"] / cos_half_alpha + (L1 - d) * t_a + a1  # (72)
    L_M = params.L_M
    if not (L_M_min - 1e-12 <= L_M < L_M_max):
        raise ScenarioError(
            f"L_M = {L_M} m is outside eq. (73): need {L_M_min:.4f} <= L_M < "
            f"{L_M_max:.4f} m (chain {chain!r}, L_VT = {L_VT:.4f} m)",
            field="L_M",
        )
    # (77): (1 + t²) Z² − 2 (t² d + t (L_M − a1) + L1) Z + t² d² + 2 t (L_M − a1) d
    #       + (L_M − a1)² − r_V² + L1² = 0
    u = L_M - a1
    qa = 1.0 + t_a**2
    qb = 2.0 * (t_a**2 * d + t_a * u + L1)
    qc = t_a**2 * d**2 + 2.0 * t_a * u * d + u**2 - r["r_V"] ** 2 + L1**2
    disc = qb**2 - 4.0 * qa * qc
    if disc < 0.0:
        raise ScenarioError(
            f"L_M = {L_M} m leaves no overlap between the view cone and the sphere",
            field="L_M",
        )
    z_hi = (qb + math.sqrt(disc)) / (2.0 * qa)
    z_lo = (qb - math.sqrt(disc)) / (2.0 * qa)
    return SpaceGeometry(
        chain=chain,
        r_V=r["r_V"],
        r_T=r["r_T"],
        r_Vr=r["r_Vr"],
        r_Tr=r["r_Tr"],
        theta1_deg=theta1,
        theta2_deg=theta2,
        L_VT_min=L_VT_min,
        L_VT=L_VT,
        L_M=L_M,
        L_M_min=L_M_min,
        L_M_max=L_M_max,
        tan_half_alpha=t_a,
        tan_half_beta=t_b,
        d=d,
        px_per_mm=px_per_mm,
        d_H_mm=d_H_mm,
        Z_max=Z_max,
        Z_C_max=Z_C_max,
        quadratic=(qa, qb, qc),
        Z_min_op=z_lo,
        Z_max_op=z_hi,
        a1=a1,
        L1=L1,
        tool_base_x=2.0 * a1 + L_VT,
        table_a1=table,
    )


def camera_flange_pose(
    optical_centres: ArrayLike,
    camera: StereoCamera | None = None,
    rotations: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Flange poses that put the optical centre at given points, camera facing down or as given.

    Args:
        optical_centres: Optical-centre positions C, shape (n, 3), in [m], visual-system frame.
        camera: The camera (for PC); the Zed 2 by default.
        rotations: Flange rotations, shape (n, 3, 3) (a pose grid's); None: facing down.

    Returns:
        ``(positions, rotations)``: flange points P = C − PC·a (a the optical axis, the
        rotation's first column), shape (n, 3), and the rotations, shape (n, 3, 3)
        (:data:`CAMERA_DOWN_ROTATION` repeated by default).
    """
    camera = camera or StereoCamera()
    c = np.atleast_2d(np.asarray(optical_centres, dtype=float))
    if rotations is None:
        rot = np.broadcast_to(CAMERA_DOWN_ROTATION, (c.shape[0], 3, 3)).copy()
    else:
        rot = np.array(rotations, dtype=float).reshape(c.shape[0], 3, 3)
    p = c - camera.optical_centre * rot[:, :, 0]
    return p, rot


def lattice_bounds(
    geometry: SpaceGeometry, resolution: float, *, max_nodes: int = 2_000_000
) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    """The integer lattice ranges (k: Z̄_V, j: Ȳ_V, i: X̄_V) :func:`build_nodes` tests, checked.

    Only arithmetic: nothing of the lattice's size is allocated, so a grid far too fine is
    refused at once (a scenario's validation calls this).

    Args:
        geometry: Output of :func:`compute_geometry`.
        resolution: Lattice spacing h, in [m].
        max_nodes: Most lattice points the bounding box may hold.

    Returns:
        ``((k_lo, k_hi), (j_lo, j_hi), (i_lo, i_hi))``, inclusive.

    Raises:
        ScenarioError: ``resolution`` is not a positive finite number, or the bounding box holds
            more than ``max_nodes`` lattice points.
    """
    if not (math.isfinite(resolution) and resolution > 0.0):
        raise ScenarioError(
            f"grid_resolution = {resolution} m must be a positive number",
            field="grid_resolution",
        )
    g = geometry
    y_half = float(np.nanmax(g.y_bounds(np.linspace(g.Z_min_op, g.Z_max_op, 257))))
    x_lo = g.L_M - g.tan_half_alpha * (g.Z_max_op - g.d)
    x_hi = g.a1 + g.r_V
    ks = (math.floor(g.Z_min_op / resolution), math.ceil(g.Z_max_op / resolution))
    jy = math.ceil(1.01 * y_half / resolution)
    i_s = (math.floor(x_lo / resolution), math.ceil(x_hi / resolution))
    total = (ks[1] - ks[0] + 1) * (2 * jy + 1) * (i_s[1] - i_s[0] + 1)
    if total > max_nodes:
        raise ScenarioError(
            f"grid_resolution = {resolution} m gives {total} lattice points to test, "
            f"more than {max_nodes}; use a coarser grid",
            field="grid_resolution",
        )
    return ks, (-jy, jy), i_s


def build_nodes(
    geometry: SpaceGeometry,
    resolution: float,
    robot: IRB4600 | None = None,
    camera: StereoCamera | None = None,
    *,
    max_nodes: int = 2_000_000,
) -> NodeGrid:
    """Grid the ideal operational space and apply the realistic reduction.

    Args:
        geometry: Output of :func:`compute_geometry`.
        resolution: Lattice spacing h, in [m], > 0.
        robot: Arm dimensions and limits for the IK check; the IRB 4600 by default.
        camera: Camera (for PC); the Zed 2 by default.
        max_nodes: Refuse grids whose bounding box would hold more lattice points than this.

    Returns:
        The node grid, ordered by (k, j, i): Z̄_V first, then Ȳ_V, then X̄_V.

    Raises:
        ScenarioError: ``resolution`` is not a positive finite number, or the grid is too big.
    """
    g = geometry
    (k0, k1), (j0, j1), (i0, i1) = lattice_bounds(g, resolution, max_nodes=max_nodes)
    ks, js, i_s = np.arange(k0, k1 + 1), np.arange(j0, j1 + 1), np.arange(i0, i1 + 1)
    kk, jj, ii = np.meshgrid(ks, js, i_s, indexing="ij")
    lattice = np.stack([ii.ravel(), jj.ravel(), kk.ravel()], axis=-1).astype(np.int64)
    positions = (lattice * resolution).astype(np.float64)
    keep = g.contains(positions)
    lattice, positions = lattice[keep], positions[keep]
    p, rot = camera_flange_pose(positions, camera)
    sols = ik_batch(p, rot, robot)
    counts = sols.valid.sum(axis=1).astype(np.int64)
    return NodeGrid(
        resolution=float(resolution),
        lattice=lattice,
        positions=positions,
        realistic=counts > 0,
        joint_solutions=counts,
    )


def camera_configurations(
    optical_centres: ArrayLike,
    robot: IRB4600 | None = None,
    camera: StereoCamera | None = None,
    reference: ArrayLike | None = None,
    rule: ConfigurationRule | str = ConfigurationRule.CONTINUOUS,
    rotations: ArrayLike | None = None,
    coordinates: ArrayLike | None = None,
) -> FloatArray:
    """One joint configuration per node: the deterministic IK choice used for every move.

    Every node's solutions inside the limits (the eight branches and the ±2π copies of q4 and
    q6) go to :func:`etsearch.robot.configurations.choose_configurations`: the node nearest the
    centroid first (its first valid branch, or the valid solution nearest ``reference``), then
    the others in order of distance from it, each nearest, in time at full joint speed
    (max_j |Δq_j| / q̇_max,j), to its nearest placed node's configuration. Under ``rule``
    ``continuous`` (the default) a node keeps the first node's wrist family wherever it has a
    solution in it, so the wrist turns over (q4 ≈ ±180°) only where Table A2's q5 ≤ 120° leaves
    no other solution; ``paper`` lets the flipped family spread to neighbours.

    Args:
        optical_centres: Node positions, shape (n, 3), in [m], visual-system frame.
        robot: Arm limits; the IRB 4600 by default.
        camera: Camera (for PC); the Zed 2 by default.
        reference: Configuration the first node's choice is nearest to, shape (6,), in [rad].
        rule: ``space.configuration`` (:class:`~etsearch.choices.ConfigurationRule`).
        rotations: Each node's flange rotation, shape (n, 3, 3) (a pose grid's); None: down.
        coordinates: What "nearest node" measures, shape (n, d) (a pose grid's
            :meth:`~etsearch.robot.node_grid.NodeGrid.coordinates`); the positions by default.

    Returns:
        Joint angles, shape (n, 6), in [rad]; NaN rows where a node is unreachable.
    """
    robot = robot or IRB4600()
    c = np.atleast_2d(np.asarray(optical_centres, dtype=float))
    p, rot = camera_flange_pose(c, camera, rotations)
    sols = ik_batch(p, rot, robot, all_turns=True)
    near = c if coordinates is None else np.asarray(coordinates, dtype=float)
    return choose_configurations(
        near, sols.q, sols.valid, np.asarray(robot.max_speed), rule=rule, reference=reference
    )


def flipped_nodes(
    optical_centres: ArrayLike,
    configurations: ArrayLike,
    robot: IRB4600 | None = None,
    camera: StereoCamera | None = None,
    rotations: ArrayLike | None = None,
) -> NDArray[np.bool_]:
    """Nodes whose wrist is turned over although an unturned solution exists, shape (n,).

    See :func:`etsearch.robot.configurations.wrist_flipped`; ``rotations`` as in
    :func:`camera_configurations`.
    """
    robot = robot or IRB4600()
    c = np.atleast_2d(np.asarray(optical_centres, dtype=float))
    p, rot = camera_flange_pose(c, camera, rotations)
    sols = ik_batch(p, rot, robot, all_turns=True)
    return wrist_flipped(c, configurations, sols.q, sols.valid)
