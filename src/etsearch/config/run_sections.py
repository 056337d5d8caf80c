"""The ``policy``, ``simulation`` and ``scene`` sections: the search and the MuJoCo backend."""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import AfterValidator, Field, field_validator

from etsearch.choices import Evaluation, LightRig, PolicyName, ReturnReserve
from etsearch.config.section import Point, Section
from etsearch.errors import ScenarioError
from etsearch.plugins import check_policy_name

__all__ = ["MismatchConfig", "PolicyConfig", "SceneConfig", "SimulationConfig", "StartConfig"]


#: A policy's name: built in (:class:`PolicyName`), an installed entry point of the group
#: ``etsearch.policies``, or ``module:attribute`` (:mod:`etsearch.plugins`).
PolicyRef = Annotated[PolicyName | str, AfterValidator(check_policy_name)]

#: An energy per frame in [J]: > 0, ``.inf`` allowed (the stop rule off).
FrameValue = Annotated[float, Field(gt=0.0, allow_inf_nan=True)]


class StartConfig(Section):
    """Where the camera starts: a node drawn from the seed, anywhere or within a ball.

    Attributes:
        center: Centre (x, y, z) of the ball, in [m]; ``null`` draws from every node.
        radius: Radius of the ball, in [m]; the nearest node is used if none lies inside.
    """

    center: Point | None = None
    radius: Annotated[float, Field(gt=0.0, le=100.0)] = 0.1

    def check_within(self, positions: NDArray[np.float64]) -> None:
        """Refuse a centre outside the box of the nodes, widened by the radius.

        Inside it the nearest node stands in for an empty ball, as documented; outside, the
        centre names no place of this cell (171 m away silently became the nearest node).

        Args:
            positions: The realistic nodes, shape (n, 3), in [m].

        Raises:
            ScenarioError: The centre lies outside that box.
        """
        if self.center is None:
            return
        c = np.asarray(self.center, dtype=float)
        low, high = positions.min(axis=0) - self.radius, positions.max(axis=0) + self.radius
        if ((c >= low) & (c <= high)).all():
            return
        nearest = float(np.min(np.linalg.norm(positions - c, axis=1)))
        span = ", ".join(
            f"{axis} in [{a:.3f}, {b:.3f}]"
            for axis, a, b in zip("xyz", positions.min(axis=0), positions.max(axis=0), strict=True)
        )
        raise ScenarioError(
            f"policy.start.center {c.tolist()} m lies outside the operational space (its nodes "
            f"span {span} m; the nearest is {nearest:.3g} m away): give a centre inside it, or "
            "null to draw from every node",
            field="policy.start.center",
        )


class PolicyConfig(Section):
    """The search policy (sections 4.1–4.3).

    Attributes:
        name: ``"paper"`` (the paper's algorithm, default), ``"paper_adaptive"`` (K_est and
            K_sd re-chosen from the measurements, :mod:`etsearch.search.adaptive`),
            ``"paper_confirm"`` (the paper's, with a new best node measured again in place
            until it is the best with confidence, :mod:`etsearch.search.confirm`) or a
            baseline: ``"greedy"`` (the paper's with K_sd = 0), ``"random"``,
            ``"brute_force"``, ``"gp_ei"``, ``"safe_bo"`` (see
            :mod:`etsearch.search.baselines`); or a policy of one's own: the name of an
            installed entry point of the group ``etsearch.policies``, or
            ``"module:attribute"`` (:mod:`etsearch.plugins`, docs/extending.md).
        k_est: Exponent K_est [-] of the inverse-distance weights, eq. (4); > 0.
        k_sd: Spread K_sd of the distance-driven uncertainty, eq. (16), in [1/m]; >= 0.
        evaluation: ``"expected"`` (closed form of eq. 19, erratum 9, ranked by its log
            expected improvement, exact where N̂ rounds to the cap), ``"expected_direct"`` (the
            same, ranked by N̂ in double precision: the rule before, which stops early) or
            ``"sampled"``.
        perpendicular_tolerance: Largest |cos| [-] between the two initial node pairs' lines.
        max_iterations: Safety cap on the number of search moves [-] (the run then moves home).
        return_reserve: ``"always"`` (default): no move, at any energy level, from which the
            best node measured so far is out of reach; ``"below_threshold"``: the paper's rule,
            the reserve only at or below E_T (eqs. 10–13), which the paper's experiments use.
        start: Where the camera starts (drawn from the seed).
        frame_value_J: The energy a user would pay to save one frame of the final node's
            average, in [J] (> 0), for the stop rule (:mod:`etsearch.search.stop_rule`): the
            search stops once no explorable node is expected to save frames worth the energy
            of its detour. ``null`` (default) or ``.inf``: off, the paper's "spend until
            nothing is affordable"; ``"auto"``: the energy one frame costs at the best node
            (holding still for a frame, about 6.4 J at 1080p and 30 fps on the IRB 4600), which
            values frames for their energy alone.
        remeasure: Whether a revisit measures again (a fresh frame in MuJoCo, a fresh draw of
            the estimator noise in the analytic world), combined with the earlier measurements
            (:meth:`~etsearch.search.policy.BasePolicy.remeasured`); ``false``: a revisit
            keeps the first measurement, the rule the paper's tables here were measured with.
            A measurement a policy asks for in place (``paper_confirm``) is always fresh.
    """

    name: PolicyRef = PolicyName.PAPER
    k_est: Annotated[float, Field(gt=0.0)] = 5.0
    k_sd: Annotated[float, Field(ge=0.0)] = 50.0
    evaluation: Evaluation = Evaluation.EXPECTED
    perpendicular_tolerance: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.05
    max_iterations: Annotated[int, Field(ge=1, le=1_000_000)] = 5000
    return_reserve: ReturnReserve = ReturnReserve.ALWAYS
    start: StartConfig = StartConfig()
    frame_value_J: FrameValue | Literal["auto"] | None = None
    remeasure: bool = True


#: Largest factor of a plant parameter that ``simulation.mismatch`` may set.
MAX_MISMATCH_FACTOR = 10.0


def _factor_bounds(schema: dict[str, Any]) -> None:
    """Every number of a factor field's JSON Schema in (0, :data:`MAX_MISMATCH_FACTOR`]."""
    for option in schema.get("anyOf", [schema]):
        node = option.get("items", option)
        if node.get("type") == "number":
            node["exclusiveMinimum"] = 0.0
            node["maximum"] = MAX_MISMATCH_FACTOR


class MismatchConfig(Section):
    """Differences between the simulated arm (the plant) and the nominal model.

    The nominal model is what the controller and the planner use.

    Each is applied to MuJoCo's plant only (:mod:`etsearch.sim.plant`); the planner's energy
    model and the controller keep the nominal values.

    Attributes:
        payload_kg: Extra mass on the camera, in [kg], >= 0.
        friction_Nm: Extra joint-side dry friction on every camera-arm joint, in [N·m], >= 0.
        friction_scale: Factor [-] on the drives' viscous and Coulomb friction (B_m, tau_c), > 0.
        K_m_scale: Factor [-] on the torque and back-emf constants (weaker magnets), > 0.
        R_scale: Factor [-] on the winding resistance (a warm motor: 1.3 is 77 K warmer), > 0.
        J_m_scale: Factor [-] on the rotor and gear inertia J_a + J_g (the joint armature r² J_m),
            one number for every joint or a list of one per joint (six; seven for the Panda),
            each in (0, 10]; ``[2, 2, 2, 1, 1, 1]`` doubles it on joints 1–3.
        link_mass_scale: Factor [-] on the mass and inertia of the camera arm's links, > 0.
    """

    payload_kg: Annotated[float, Field(ge=0.0)] = 0.0
    friction_Nm: Annotated[float, Field(ge=0.0)] = 0.0
    friction_scale: Annotated[float, Field(gt=0.0, le=100.0)] = 1.0
    K_m_scale: Annotated[float, Field(gt=0.0, le=10.0)] = 1.0
    R_scale: Annotated[float, Field(gt=0.0, le=10.0)] = 1.0
    J_m_scale: Annotated[float | tuple[float, ...], Field(json_schema_extra=_factor_bounds)] = 1.0
    link_mass_scale: Annotated[float, Field(gt=0.0, le=10.0)] = 1.0

    @field_validator("J_m_scale")
    @classmethod
    def _joint_factors(cls, value: float | tuple[float, ...]) -> float | tuple[float, ...]:
        factors = value if isinstance(value, tuple) else (value,)
        if isinstance(value, tuple) and len(value) not in (6, 7):
            raise ValueError(f"must be one number or one per joint (6 or 7), got {len(value)}")
        bad = [f for f in factors if not 0.0 < f <= MAX_MISMATCH_FACTOR]
        if bad:
            raise ValueError(
                f"every factor must be in (0, {MAX_MISMATCH_FACTOR:g}], not {bad[0]!r}"
            )
        return value


class SimulationConfig(Section):
    """The MuJoCo backend (``etsearch run --backend mujoco``).

    Attributes:
        timestep: Physics and control time step, in [s] (at 0.5 ms the measured energy of a
            move is within 0.1 % of the model's, median over ``bench plant``'s 100 moves; 1 ms
            and 0.25 ms give the same median with a wider and a narrower spread).
        timeout_s: Longest simulated move, in [s].
        hold_s: How long the joints must stay in the settling band to end a move, in [s].
        motor_torque_limit_Nm: Motor-side torque limit of each actuator, in [N·m].
        mismatch: Model mismatch added to MuJoCo only.
    """

    timestep: Annotated[float, Field(gt=0.0, le=0.01)] = 0.0005
    timeout_s: Annotated[float, Field(gt=0.0)] = 30.0
    hold_s: Annotated[float, Field(ge=0.0)] = 0.05
    motor_torque_limit_Nm: Annotated[float, Field(gt=0.0)] = 20000.0
    mismatch: MismatchConfig = MismatchConfig()


class SceneConfig(Section):
    """The cell's lights (so that lighting varies across the space).

    Attributes:
        light_rig: ``"workshop"`` (default), ``"uniform"``, ``"dim"`` or ``"shaded"`` (a work
            lamp behind the camera arm throws its shadow on the marker from some nodes).
        light_scale: Multiplier [-] on every light's intensity, > 0.
        headlight: MuJoCo's headlight intensity [-], in [0, 1] (dimmed by default).
        shadow_size: Side of each light's shadow map, in [px] (a power of two, 256–8192).
            512 (the default) costs 0.92 of 1024's measurement CPU and ranks the truth map's
            nodes the same (ρ 1.0, σ_true within 0.1 %); 2048 costs 1.27 of it
            (``etsearch bench render``, docs/frames.md).
        msaa_samples: Multisample anti-aliasing samples [-] of the frames the marker is found in
            (the whole frames and the marker's windows; the estimator's reduced-resolution frame
            is drawn without it), 0: off. 4, the default: without it the 3–5 px disk aliases
            and the clean triangulated marker is 3.8 mm from the truth (median over
            ``cell_lighting``'s nodes at 720p), with it 1.1 mm (docs/precision.md). Mesa's
            software rasteriser offers 4 samples only, so 2 and 8 give 4 there.
        render_headroom: The cell is rendered with every light (and the headlight) divided by
            this factor [-], and the sensor multiplies the rendered values back, so that the 8-bit
            render clips no radiance before the sensor model sees it (``noise.source: sensor``
            only), >= 1. 2, the default: ``cell_lighting``'s brightest pixels reach 1.74 of the
            render's full scale, so 1 clips 10 % of its pixels and 2 none (docs/frames.md).
        floor_reflectance: The floor's mirror reflectance [-] in MuJoCo's renderer, in [0, 1]
            (MuJoCo draws the scene once more, mirrored, when it is above 0).
    """

    light_rig: LightRig = LightRig.WORKSHOP
    light_scale: Annotated[float, Field(gt=0.0, le=10.0)] = 1.0
    headlight: Annotated[float, Field(ge=0.0, le=1.0)] = 0.1
    shadow_size: Literal[256, 512, 1024, 2048, 4096, 8192] = 512
    msaa_samples: Literal[0, 2, 4, 8] = 4
    render_headroom: Annotated[float, Field(ge=1.0, le=16.0)] = 2.0
    floor_reflectance: Annotated[float, Field(ge=0.0, le=1.0)] = 0.05
