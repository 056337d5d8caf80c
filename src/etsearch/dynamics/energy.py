"""Motor energy of a camera move, E(P_a, P_b) of eq. (22), from the arm's dynamics.

A move takes every joint from q_a to q_b along the closed-loop response of the corrected Youla
controller to the delayed reference (45) (:mod:`etsearch.dynamics.trajectory`). Along it, the
joint torque is inverse dynamics, u = M(q) v + H(q, q̇) = ``pinocchio.rnea(q, q̇, q̈)`` (eq. 31,
erratum 6), evaluated in batches with ``pinocchio.rneaInParallel`` on the same MJCF model as MuJoCo.

Two motor models turn u into electrical power V·I (see ``docs/energy.md``):

``physical`` (default, used for budgets)
    A current-controlled drive. The motor shaft turns at ω = r q̇ and must deliver
    τ_m = J_m r q̈ + B_m r q̇ + u / r (its own inertia and damping on the motor side, the load
    through an ideal gear), so I = τ_m / K_m and V = R I + L dI/dt + K_b ω (erratum 7). The
    inductive term's energy telescopes to ½ L I² on any grid, so no ODE is stepped.
``paper``
    Eqs. (27)–(30) exactly as printed: V = (r R / K_m) u and (L s + R) I = V − (K_b / r) s q.
    The current ODE is solved exactly for a piecewise-linear input on the sample grid
    (exponential integrator), starting from the steady state, not by explicit Euler across
    L/R = 3.3 ms. Its magnitudes are not physical (erratum 7); it is kept for comparison.

By default only drawn power counts (P > 0, joint by joint); ``regeneration=True`` integrates the
signed power. ``gravity="balanced"`` removes the static gravity load from u (a balancer carries
it), ``"full"`` keeps it. A move's energy is integrated over [0, t_s], t_s the settling time in
the settling band (3 % by default), because that is when the move is over.

Moves whose reference exceeds the joint speed limits are reported; ``speed_limit`` chooses
whether they are kept as they are (``"ignore"``), refused (``"infeasible"``, energy = inf) or
slowed down (``"time_scale"``: the smallest τ_delay on a 5 % geometric ladder above the
requested one that keeps every joint within its limit).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from etsearch.assets import load_pinocchio_arm
from etsearch.choices import Gravity, MotorModel, Reference, SpeedLimit
from etsearch.dynamics.reference import (
    SMOOTH_PEAK_ACCEL,
    SMOOTH_PEAK_SPEED,
    SmoothResponse,
    smooth_response,
)
from etsearch.dynamics.trajectory import (
    DEFAULT_SETTLING_BAND,
    DEFAULT_TAU_DELAY,
    DEFAULT_TAU_IN,
    joint_response,
    move_duration,
    settling_time,
    time_grid,
)
from etsearch.errors import ArgumentError, ScenarioError
from etsearch.robot.arms import load_arm_pinocchio
from etsearch.robot.kinematics import IRB4600
from etsearch.robot.motors import MotorParameters, irb4600
from etsearch.settings import Settings

if TYPE_CHECKING:
    import pinocchio as pin

__all__ = [
    "EnergyBatch",
    "EnergyModel",
    "EnergySettings",
    "MoveEnergy",
    "MoveProfile",
]

FloatArray = NDArray[np.float64]

#: Ratio between consecutive τ_delay values (delayed step) or durations T (smooth) tried when
#: a move is time-scaled.
TIME_SCALE_LADDER = 1.05

#: Shortest duration T of a ``smooth`` reference, in [s]; the ladder of durations starts here.
SMOOTH_MIN_DURATION = 0.1

#: Longest duration T of a ``smooth`` reference, in [s]; a move that needs more is refused.
SMOOTH_MAX_DURATION = 60.0

#: Motor speed that smooths the sign of the Coulomb friction, tanh(ω/ω_c), in [rad/s].
COULOMB_SMOOTHING_RAD_S = 1.0

# Samples (time × moves) processed together: small enough that the temporaries stay in cache.
_CHUNK_SAMPLES = 16_384


class EnergySettings(Settings):
    """How moves are executed and costed (the ``energy`` section of a scenario embeds these).

    Attributes:
        tau_in: Controller time constant τ_in of G_c, in [s], > 0 (10 ms reproduces Table 1's
            t_s column).
        tau_delay: Time constant τ_delay of the delayed reference (eq. 45), in [s], >= 0.
        settling_band: Settling band as a fraction of the step, in (0, 1) (3 %, erratum 5); a
            move ends when it is settled.
        motor_model: ``"physical"`` (dimensionally consistent, the default) or ``"paper"``
            (eqs. 27–28 as printed, erratum 7).
        gravity: ``"full"`` (the motors hold the arm up) or ``"balanced"`` (static gravity is
            carried by a balancer).
        regeneration: Count regenerated (negative) electrical power as returned energy.
        reference: ``"delayed_step"`` (eq. 45, the paper's) or ``"smooth"`` (a minimum-jerk
            move, as short as the joint speed and acceleration limits allow;
            :mod:`etsearch.dynamics.reference`). ``tau_delay`` applies to the delayed step only.
        speed_limit: What to do with a move over a limit: ``"time_scale"`` (slow it down),
            ``"infeasible"`` (refuse it) or ``"ignore"``. For the delayed step the limits are
            the joint speeds; for the smooth reference they are the drive's motor torque,
            current, voltage and speed (its speed and acceleration limits always hold).
        samples: Time samples per move of the energy integral, in [8, 100 000] (accuracy: see
            ``bench energy``).
    """

    tau_in: Annotated[float, Field(gt=0.0)] = DEFAULT_TAU_IN
    tau_delay: Annotated[float, Field(ge=0.0)] = DEFAULT_TAU_DELAY
    settling_band: Annotated[float, Field(gt=0.0, lt=1.0)] = DEFAULT_SETTLING_BAND
    motor_model: Annotated[MotorModel, Field(strict=False)] = MotorModel.PHYSICAL
    gravity: Annotated[Gravity, Field(strict=False)] = Gravity.FULL
    regeneration: bool = False
    reference: Annotated[Reference, Field(strict=False)] = Reference.SMOOTH
    speed_limit: Annotated[SpeedLimit, Field(strict=False)] = SpeedLimit.TIME_SCALE
    samples: Annotated[int, Field(ge=8, le=100_000)] = 64


@dataclass(frozen=True)
class MoveProfile:
    """The unit response of one time scale on its sample grid, shared by all moves.

    Attributes:
        reference: Which reference the response follows.
        scale_s: Its time scale, in [s]: τ_delay for the delayed step, the duration T for the
            smooth reference.
        t: Sample times from 0 to ``end_s``, shape (n,), in [s].
        q, qd, qdd: Unit response (Δq = 1) and its derivatives, shape (n,).
        settling_s: Settling time in the band, in [s].
        end_s: When the move is over and its energy integral ends, in [s]: the settling time
            for the delayed step (the paper's convention), T + 8 τ_in for the smooth reference.
        peak_speed: max_t |q̇(t)| for a unit move, in [1/s].
        peak_accel: max_t |q̈(t)| for a unit move, in [1/s²].
        smooth: The smooth reference's dense response (None for the delayed step).
    """

    reference: Reference
    scale_s: float
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    settling_s: float
    end_s: float
    peak_speed: float
    peak_accel: float
    smooth: SmoothResponse | None = None

    @property
    def tau_delay(self) -> float:
        """τ_delay of a delayed-step profile, in [s] (the time scale; kept for older callers)."""
        return self.scale_s


@dataclass(frozen=True)
class EnergyBatch:
    """Energies of many moves.

    Attributes:
        energy_J: Energy of each move, shape (m,), in [J]; inf where refused.
        scale_s: Time scale each move was executed with, shape (m,), in [s]: τ_delay (delayed
            step) or the reference duration T (smooth).
        settling_s: Settling time of each move, shape (m,), in [s] (0 for a move of no length).
        duration_s: How long each move takes, the span of its energy integral, shape (m,), in
            [s] (0 for a move of no length).
        peak_speed: Peak joint speed of the requested reference, shape (m, 6), in [rad/s].
        exceeds_speed_limit: Whether the requested move exceeds a limit, shape (m,): a joint
            speed (delayed step) or a drive limit at the shortest duration (smooth).
        feasible: Whether the move is allowed, shape (m,).
        limit_ratio: Largest ratio of a drive quantity to its limit in the executed move, over
            joints and time (motor current, torque, voltage and speed), shape (m,); <= 1 when
            the move is within the limits, 0 where the preset has no ratings.
        current_ratio: The same for the motor current alone (max |I| / I_peak), shape (m,).
    """

    energy_J: FloatArray
    scale_s: FloatArray
    settling_s: FloatArray
    duration_s: FloatArray
    peak_speed: FloatArray
    exceeds_speed_limit: NDArray[np.bool_]
    feasible: NDArray[np.bool_]
    limit_ratio: FloatArray
    current_ratio: FloatArray

    @property
    def tau_delay_s(self) -> FloatArray:
        """The time scale of each move, shape (m,), in [s] (τ_delay for the delayed step)."""
        return self.scale_s


@dataclass(frozen=True)
class MoveEnergy:
    """One move, costed in detail.

    Attributes:
        energy_J: Energy drawn (or net, with regeneration), in [J].
        net_J: Signed integral of the electrical power, in [J].
        per_joint_J: Energy of each joint's drive, shape (6,), in [J].
        breakdown_J: Where the energy goes, in [J]; the terms add up to ``energy_J`` (see
            :meth:`EnergyModel.move` and ``docs/energy.md``).
        regenerated_J: Energy the drives returned (negative electrical power), in [J]; burned
            in the braking resistor without regeneration, credited with it.
        settling_s: Settling time, in [s].
        duration_s: How long the move takes (the span of its energy integral), in [s].
        reference: The reference the move followed.
        tau_delay_s: τ_delay the move was executed with, in [s] (delayed step; None for the
            smooth reference).
        reference_duration_s: The smooth reference's duration T, in [s] (None for the delayed
            step).
        q_initial, q_final: Joint angles, shape (6,), in [rad].
        peak_speed: Peak joint speeds of the requested move (before any time scaling of the
            delayed step), shape (6,), in [rad/s].
        speed_limit: Joint speed limits, shape (6,), in [rad/s].
        exceeds_speed_limit: Whether the requested move exceeds a limit (see
            :class:`EnergyBatch`).
        time_scaled: Whether the move was slowed down to respect the limits.
        feasible: Whether the move is allowed.
        peak_current_A: Largest |I| of each joint's motor, shape (6,), in [A].
        current_limit_A: Peak current of each motor, shape (6,), in [A] (inf: no rating).
        peak_torque_Nm: Largest |r τ_m| of each joint's drive at the joint, shape (6,), in
            [N·m] (link torque plus rotor inertia and friction, through the gear).
        torque_limit_Nm: r · T_peak of each joint, shape (6,), in [N·m] (inf: no rating).
        peak_voltage_V: Largest |V| over joints and time, in [V].
        limit_ratio: Largest ratio of a drive quantity to its limit (see :class:`EnergyBatch`).
    """

    energy_J: float
    net_J: float
    per_joint_J: FloatArray
    breakdown_J: dict[str, float]
    regenerated_J: float
    settling_s: float
    duration_s: float
    reference: Reference
    tau_delay_s: float | None
    reference_duration_s: float | None
    q_initial: FloatArray
    q_final: FloatArray
    peak_speed: FloatArray
    speed_limit: FloatArray
    exceeds_speed_limit: bool
    time_scaled: bool
    feasible: bool
    peak_current_A: FloatArray
    current_limit_A: FloatArray
    peak_torque_Nm: FloatArray
    torque_limit_Nm: FloatArray
    peak_voltage_V: float
    limit_ratio: float

    @property
    def mean_power_W(self) -> float:
        """Energy over duration, in [W] (0 for a move of no length)."""
        return self.energy_J / self.duration_s if self.duration_s > 0.0 else 0.0

    def to_dict(self) -> dict[str, object]:
        """Plain-JSON view (limits with no rating are written as null)."""
        return {
            "energy_J": self.energy_J,
            "net_J": self.net_J,
            "per_joint_J": self.per_joint_J.tolist(),
            "breakdown_J": dict(self.breakdown_J),
            "regenerated_J": self.regenerated_J,
            "settling_s": self.settling_s,
            "duration_s": self.duration_s,
            "mean_power_W": self.mean_power_W,
            "reference": str(self.reference),
            "tau_delay_s": self.tau_delay_s,
            "reference_duration_s": self.reference_duration_s,
            "q_initial": self.q_initial.tolist(),
            "q_final": self.q_final.tolist(),
            "peak_speed_rad_s": self.peak_speed.tolist(),
            "speed_limit_rad_s": self.speed_limit.tolist(),
            "exceeds_speed_limit": self.exceeds_speed_limit,
            "time_scaled": self.time_scaled,
            "feasible": self.feasible,
            "peak_current_A": self.peak_current_A.tolist(),
            "current_limit_A": _finite_or_none(self.current_limit_A),
            "peak_torque_Nm": self.peak_torque_Nm.tolist(),
            "torque_limit_Nm": _finite_or_none(self.torque_limit_Nm),
            "peak_voltage_V": self.peak_voltage_V,
            "limit_ratio": self.limit_ratio,
        }


#: The extra payload of ``simulation.mismatch.payload_kg``: a sphere of this radius [m] at this
#: position [m] in the camera body's frame (as ``etsearch.sim.cell.build_cell`` adds it).
EXTRA_PAYLOAD_RADIUS_M = 0.02
EXTRA_PAYLOAD_POS_M = (0.017, 0.0, 0.0)


def _altered_arm(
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


def _finite_or_none(values: FloatArray) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in values]


def _positive_part_trapezoid(p: FloatArray, dt: FloatArray) -> FloatArray:
    """∫ max(p, 0) dt over axis 0 for p linear between samples; dt has shape (n-1,)."""
    p0, p1 = p[:-1], p[1:]
    shape = (-1,) + (1,) * (p.ndim - 1)
    h = dt.reshape(shape)
    both = h * 0.5 * (np.maximum(p0, 0.0) + np.maximum(p1, 0.0))
    cross = (p0 > 0.0) != (p1 > 0.0)
    if np.any(cross):
        pos = np.where(p0 > 0.0, p0, p1)
        with np.errstate(divide="ignore", invalid="ignore"):
            part = h * 0.5 * pos * pos / np.abs(p1 - p0)
        both = np.where(cross, part, both)
    return both.sum(axis=0)


def _trapezoid(p: FloatArray, dt: FloatArray) -> FloatArray:
    shape = (-1,) + (1,) * (p.ndim - 1)
    return (dt.reshape(shape) * 0.5 * (p[:-1] + p[1:])).sum(axis=0)


@dataclass(frozen=True)
class _Drive:
    """The drive quantities of a batch of moves on a time grid, arrays of shape (n, ..., 6)."""

    omega: FloatArray  # motor speed, [rad/s]
    torque: FloatArray  # motor torque τ_m, [N·m]
    current: FloatArray  # [A]
    voltage: FloatArray  # [V]


@dataclass
class EnergyModel:
    """E(q_a, q_b) for the camera arm: trajectories, inverse dynamics and motors.

    Args:
        settings: Controller, reference, motor model, gravity, regeneration and limit policy.
        motors: Per-joint motor and gear parameters; the ``irb4600`` preset by default.
        robot: Joint speed and acceleration limits (and dimensions) of the arm.
        payload: What the arm carries (its mass enters the dynamics).
        threads: Threads for ``rneaInParallel``; all cores by default.
        extra_payload_kg: A point mass added where the simulated cell adds
            ``simulation.mismatch.payload_kg`` (a 20 mm sphere 17 mm along the camera body's x
            axis), in [kg], >= 0. 0 for the planner; used to price moves for the arm as a
            mismatched plant really is (the validation of docs/cell.md).
        link_mass_scale: Factor on the links' masses and inertias (the payload's unchanged),
            > 0; 1 for the planner, like ``extra_payload_kg``.
        arm: The ``robot.model`` whose dynamics are used (:mod:`etsearch.robot.arms`); any arm
            other than ``irb4600`` carries the camera (``payload`` must be ``"camera"``), and
            ``robot`` then supplies its speed and acceleration limits. The mismatch fields
            above apply to the IRB 4600 only.
    """

    settings: EnergySettings = field(default_factory=EnergySettings)
    motors: MotorParameters = field(default_factory=irb4600)
    robot: IRB4600 = field(default_factory=IRB4600)
    payload: Literal["none", "camera", "tool"] = "camera"
    threads: int | None = None
    extra_payload_kg: float = 0.0
    link_mass_scale: float = 1.0
    arm: str = "irb4600"

    def __post_init__(self) -> None:
        if self.arm == "irb4600":
            self._model = _altered_arm(self.payload, self.extra_payload_kg, self.link_mass_scale)
        elif self.payload != "camera":
            raise ArgumentError(f"payload = {self.payload!r}: arm {self.arm!r} carries the camera")
        elif self.extra_payload_kg != 0.0 or self.link_mass_scale != 1.0:
            raise ArgumentError(
                f"arm = {self.arm!r}: extra_payload_kg and link_mass_scale apply to the irb4600"
            )
        else:
            self._model = load_arm_pinocchio(self.arm)
        self._nq = int(self._model.nq)
        if self.motors.joints != self._nq:
            raise ArgumentError(
                f"motors: {self.motors.joints} joint drives, but arm {self.arm!r} has "
                f"{self._nq} joints"
            )
        if len(self.robot.max_speed) != self._nq or len(self.robot.max_accel) != self._nq:
            raise ArgumentError(
                f"robot: speed and acceleration limits for {len(self.robot.max_speed)} joints, "
                f"but arm {self.arm!r} has {self._nq} joints"
            )
        if self.settings.gravity == "balanced":
            self._model.gravity.linear = np.zeros(3)
        self._threads = max(1, self.threads or os.cpu_count() or 1)
        import pinocchio as pin  # imported on first use: it costs 0.12 s of CPU

        self._pool = pin.ModelPool(self._model, self._threads)
        self._profiles: dict[tuple[float, int], MoveProfile] = {}
        self._speed_limit = np.asarray(self.robot.max_speed, dtype=float)
        self._accel_limit = np.asarray(self.robot.max_accel, dtype=float)
        m = self.motors
        self._limits = (m.I_peak, m.T_peak, m.V_bus, m.n_max)
        self._rated = bool(np.isfinite(np.concatenate(self._limits)).any())

    def __reduce__(self) -> tuple[type[EnergyModel], tuple[object, ...]]:
        """Pickle the fields only; the Pinocchio model and its thread pool are built again.

        So a model can be sent to a worker process or a Ray task (a chunk of the energy matrix,
        :mod:`etsearch.experiments.energy_matrix`); the copy gives the same energies.
        """
        return (
            EnergyModel,
            (
                self.settings,
                self.motors,
                self.robot,
                self.payload,
                self.threads,
                self.extra_payload_kg,
                self.link_mass_scale,
                self.arm,
            ),
        )

    @property
    def joints(self) -> int:
        """Number of joints of the arm, nq (6; 7 for the Panda)."""
        return self._nq

    @property
    def threads_used(self) -> int:
        """Threads that ``rneaInParallel`` runs with."""
        return self._threads

    @property
    def smooth(self) -> bool:
        """Whether moves follow the smooth (minimum-jerk) reference."""
        return self.settings.reference == Reference.SMOOTH

    # --- profiles -----------------------------------------------------------------------------

    def profile(self, scale: float | None = None, samples: int | None = None) -> MoveProfile:
        """The shared unit response for a time scale (cached).

        Args:
            scale: τ_delay (delayed step; the settings' one by default) or the duration T
                (smooth reference; :data:`SMOOTH_MIN_DURATION` by default), in [s].
            samples: Points of the time grid; the settings' ``samples`` by default.
        """
        s = self.settings
        n = s.samples if samples is None else int(samples)
        if self.smooth:
            scale_s = SMOOTH_MIN_DURATION if scale is None else float(scale)
        else:
            scale_s = s.tau_delay if scale is None else float(scale)
        key = (scale_s, n)
        cached = self._profiles.get(key)
        if cached is not None:
            return cached
        prof = (
            self._smooth_profile(scale_s, n) if self.smooth else self._delayed_profile(scale_s, n)
        )
        self._profiles[key] = prof
        return prof

    def _delayed_profile(self, tau: float, n: int) -> MoveProfile:
        s = self.settings
        t = time_grid(s.tau_in, tau, n=n, rtol=s.settling_band)
        resp = joint_response(t, 1.0, s.tau_in, tau)
        dense_t = np.linspace(0.0, move_duration(s.tau_in, tau), 20001)
        dense = joint_response(dense_t, 1.0, s.tau_in, tau)
        settle = settling_time(s.tau_in, tau, s.settling_band)
        return MoveProfile(
            reference=Reference.DELAYED_STEP,
            scale_s=tau,
            t=t,
            q=resp.q,
            qd=resp.qd,
            qdd=resp.qdd,
            settling_s=settle,
            end_s=settle,
            peak_speed=float(np.abs(dense.qd).max()),
            peak_accel=float(np.abs(dense.qdd).max()),
        )

    def _smooth_profile(self, duration: float, n: int) -> MoveProfile:
        s = self.settings
        resp = smooth_response(duration, s.tau_in, samples=n, band=s.settling_band)
        return MoveProfile(
            reference=Reference.SMOOTH,
            scale_s=duration,
            t=resp.t,
            q=resp.q,
            qd=resp.qd,
            qdd=resp.qdd,
            settling_s=resp.settling_s,
            end_s=resp.end_s,
            peak_speed=resp.peak_speed,
            peak_accel=resp.peak_accel,
            smooth=resp,
        )

    @cached_property
    def _ladder_start(self) -> float:
        s = self.settings
        return s.tau_delay if s.tau_delay > 0.0 else s.tau_in

    def _scaled_tau(self, ratio: float) -> float:
        """Smallest ladder τ_delay whose unit peak speed × ``ratio`` is within 1."""
        tau = self._ladder_start
        for _ in range(2000):
            if self.profile(tau).peak_speed * ratio <= 1.0:
                return tau
            tau *= TIME_SCALE_LADDER
        raise ScenarioError("a move needs an absurd time scaling; check the joint speed limits")

    @staticmethod
    def smooth_duration(step: int) -> float:
        """Duration T of rung ``step`` of the smooth reference's ladder, in [s]."""
        return SMOOTH_MIN_DURATION * TIME_SCALE_LADDER**step

    @cached_property
    def _max_step(self) -> int:
        return math.ceil(math.log(SMOOTH_MAX_DURATION / SMOOTH_MIN_DURATION, TIME_SCALE_LADDER))

    def _kinematic_step(self, dq: FloatArray) -> NDArray[np.int64]:
        """Shortest ladder rung within the joint speed and acceleration limits, per move.

        Args:
            dq: Joint steps, shape (m, 6), in [rad].

        Returns:
            Ladder rungs, shape (m,).
        """
        speed = (np.abs(dq) / self._speed_limit).max(axis=1)
        accel = (np.abs(dq) / self._accel_limit).max(axis=1)
        # T from the quintic's own peaks; then checked against the loop's (a little higher).
        need = np.maximum(SMOOTH_PEAK_SPEED * speed, np.sqrt(SMOOTH_PEAK_ACCEL * accel))
        with np.errstate(divide="ignore"):
            steps = np.ceil(
                np.log(np.maximum(need, 1e-300) / SMOOTH_MIN_DURATION) / math.log(TIME_SCALE_LADDER)
            )
        steps = np.clip(steps, 0, self._max_step).astype(np.int64)
        for i in range(steps.size):
            while steps[i] < self._max_step:
                prof = self.profile(self.smooth_duration(int(steps[i])))
                if speed[i] * prof.peak_speed <= 1.0 + 1e-12 and (
                    accel[i] * prof.peak_accel <= 1.0 + 1e-12
                ):
                    break
                steps[i] += 1
        return steps

    # --- dynamics -----------------------------------------------------------------------------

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

        pin.rneaInParallel(self._threads, self._pool, qT, vT, aT, tau)
        return tau.T

    def gravity_torques(self, q: FloatArray) -> FloatArray:
        """Static gravity torques g(q), shape (N, 6), in [N·m]; zero when balanced."""
        zeros = np.zeros_like(q)
        return self.torques(q, zeros, zeros)

    # --- electrical side ----------------------------------------------------------------------

    def _coulomb(self, omega: FloatArray) -> FloatArray:
        """Coulomb friction on the motor shaft, τ_c tanh(ω/ω_c), in [N·m]."""
        return self.motors.tau_c * np.tanh(omega / COULOMB_SMOOTHING_RAD_S)

    def _drive(self, t: FloatArray, qd: FloatArray, qdd: FloatArray, u: FloatArray) -> _Drive:
        """Motor speed, torque, current and voltage on the grid; arrays of shape (n, ..., 6)."""
        m = self.motors
        if self.settings.motor_model == "physical":
            omega = m.r * qd
            torque = m.J_m * m.r * qdd + m.B_m * omega + u / m.r
            if np.any(m.tau_c):
                torque = torque + self._coulomb(omega)
            current = torque / m.K_m
            di = np.gradient(current, t, axis=0, edge_order=2)
            voltage = m.R * current + m.L * di + m.K_b * omega
            return _Drive(omega, torque, current, voltage)
        voltage = (m.r * m.R / m.K_m) * u  # eq. (27) as printed
        drive = (voltage - (m.K_b / m.r) * qd) / m.L  # eq. (28): L dI/dt = V - K_b/r q' - R I
        a = m.R / m.L
        h = np.diff(t)
        shape = (-1,) + (1,) * (u.ndim - 2) + (self._nq,)
        ah = np.multiply.outer(h, a).reshape(shape)
        decay = np.exp(-ah)
        phi1 = -np.expm1(-ah) / a
        phi2 = (h.reshape((-1,) + (1,) * (u.ndim - 1)) - phi1) / a
        current = np.empty_like(voltage)
        current[0] = voltage[0] / m.R  # at rest in steady state before the move
        for k in range(len(h)):
            slope = (drive[k + 1] - drive[k]) / h[k]
            current[k + 1] = decay[k] * current[k] + drive[k] * phi1[k] + slope * phi2[k]
        return _Drive(m.r * qd, current * m.K_m, current, voltage)

    def _electrical(
        self, t: FloatArray, qd: FloatArray, qdd: FloatArray, u: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Current and voltage on the grid; arrays of shape (n, ..., 6)."""
        d = self._drive(t, qd, qdd, u)
        return d.current, d.voltage

    def _limit_ratio(self, d: _Drive) -> tuple[FloatArray, FloatArray]:
        """Largest |x|/limit over time and joints of current, torque, voltage and motor speed.

        Returns:
            The largest ratio of any of them, and of the current alone; one per move, shape
            ``d.current.shape[1:-1]``.
        """
        i_peak, t_peak, v_bus, n_max = self._limits

        def ratio(x: FloatArray, lim: FloatArray) -> FloatArray:
            if not np.isfinite(lim).any():
                return np.zeros(x.shape[1:-1])
            return (np.abs(x).max(axis=0) / lim).max(axis=-1)

        current = ratio(d.current, i_peak)
        worst = np.maximum.reduce(
            [current, ratio(d.torque, t_peak), ratio(d.voltage, v_bus), ratio(d.omega, n_max)]
        )
        return worst, current

    def _integrate(self, power: FloatArray, t: FloatArray) -> FloatArray:
        dt = np.diff(t)
        if self.settings.regeneration:
            return _trapezoid(power, dt)
        return _positive_part_trapezoid(power, dt)

    # --- moves --------------------------------------------------------------------------------

    def _batch(
        self, q_a: FloatArray, dq: FloatArray, prof: MoveProfile
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Energies, limit ratios and current ratios of moves that share one profile.

        The moves are processed in chunks whose temporaries stay in cache.
        """
        n, m = prof.t.size, q_a.shape[0]
        out = np.empty(m)
        ratio = np.zeros(m)
        current = np.zeros(m)
        chunk = max(1, _CHUNK_SAMPLES // n)
        for start in range(0, m, chunk):
            sl = slice(start, min(m, start + chunk))
            d = dq[sl]
            q = q_a[None, sl, :] + prof.q[:, None, None] * d
            qd = prof.qd[:, None, None] * d
            qdd = prof.qdd[:, None, None] * d
            k = d.shape[0]
            nq = self._nq
            u = self.torques(q.reshape(-1, nq), qd.reshape(-1, nq), qdd.reshape(-1, nq))
            drive = self._drive(prof.t, qd, qdd, u.reshape(n, k, nq))
            out[sl] = self._integrate(drive.voltage * drive.current, prof.t).sum(axis=-1)
            if self._rated:
                ratio[sl], current[sl] = self._limit_ratio(drive)
        return out, ratio, current

    def _batch_energy(self, q_a: FloatArray, dq: FloatArray, prof: MoveProfile) -> FloatArray:
        """Energies of moves that share one profile, in [J], shape (m,)."""
        return self._batch(q_a, dq, prof)[0]

    def energies(self, q_a: ArrayLike, q_b: ArrayLike) -> EnergyBatch:
        """Energies of many moves at once.

        Args:
            q_a: Start configurations, shape (m, 6) or (6,) (broadcast), in [rad].
            q_b: End configurations, shape (m, 6), in [rad].

        Returns:
            One entry per move.
        """
        qb = np.atleast_2d(np.asarray(q_b, dtype=float))
        qa = np.broadcast_to(np.asarray(q_a, dtype=float), qb.shape)
        if self.smooth:
            return self._smooth_energies(qa, qb)
        return self._delayed_energies(qa, qb)

    def _delayed_energies(self, qa: FloatArray, qb: FloatArray) -> EnergyBatch:
        dq = qb - qa
        m = qb.shape[0]
        prof = self.profile()
        peak = np.abs(dq) * prof.peak_speed
        ratio = (np.abs(dq) / self._speed_limit).max(axis=1) if m else np.zeros(0)
        exceeds = ratio * prof.peak_speed > 1.0 + 1e-12
        energy = np.zeros(m)
        tau = np.full(m, prof.scale_s)
        settle = np.full(m, prof.settling_s)
        limit = np.zeros(m)
        current = np.zeros(m)
        feasible = np.ones(m, dtype=bool)
        policy = self.settings.speed_limit
        groups: dict[float, list[int]] = {prof.scale_s: list(np.flatnonzero(~exceeds))}
        if policy == "ignore":
            groups[prof.scale_s] = list(range(m))
        elif policy == "infeasible":
            energy[exceeds] = np.inf
            feasible[exceeds] = False
        else:
            for i in np.flatnonzero(exceeds):
                groups.setdefault(self._scaled_tau(float(ratio[i])), []).append(int(i))
        still = ~np.any(dq != 0.0, axis=1)  # no move at all: no energy, no time
        for tau_g, idx_list in groups.items():
            idx = np.asarray(idx_list, dtype=int)
            idx = idx[~still[idx]]
            if idx.size == 0:
                continue
            p = self.profile(tau_g)
            energy[idx], limit[idx], current[idx] = self._batch(qa[idx], dq[idx], p)
            tau[idx] = tau_g
            settle[idx] = p.settling_s
        settle[still] = 0.0
        return EnergyBatch(
            energy_J=energy,
            scale_s=tau,
            settling_s=settle,
            duration_s=settle.copy(),
            peak_speed=peak,
            exceeds_speed_limit=exceeds,
            feasible=feasible,
            limit_ratio=limit,
            current_ratio=current,
        )

    def _smooth_energies(self, qa: FloatArray, qb: FloatArray) -> EnergyBatch:
        """Each move at the shortest ladder duration within every limit (or as the policy says)."""
        dq = qb - qa
        m = qb.shape[0]
        energy = np.zeros(m)
        scale = np.zeros(m)
        settle = np.zeros(m)
        duration = np.zeros(m)
        peak = np.zeros((m, self._nq))
        limit = np.zeros(m)
        current = np.zeros(m)
        exceeds = np.zeros(m, dtype=bool)
        feasible = np.ones(m, dtype=bool)
        moving = np.flatnonzero(np.any(dq != 0.0, axis=1))
        if moving.size == 0:
            return EnergyBatch(
                energy, scale, settle, duration, peak, exceeds, feasible, limit, current
            )
        steps = self._kinematic_step(dq[moving])
        first = np.ones(moving.size, dtype=bool)
        pending = np.arange(moving.size)
        policy = self.settings.speed_limit
        while pending.size:
            again: list[int] = []
            for step in np.unique(steps[pending]):
                local = pending[steps[pending] == step]
                idx = moving[local]
                prof = self.profile(self.smooth_duration(int(step)))
                e, r, c = self._batch(qa[idx], dq[idx], prof)
                over = r > 1.0 + 1e-9
                exceeds[idx] |= over & first[local]
                first[local] = False
                if policy == "time_scale" and step < self._max_step:
                    # The inertial part of torque and current falls as 1/T²: jump that far.
                    jump = np.ceil(0.5 * np.log(np.maximum(r, 1.0)) / math.log(TIME_SCALE_LADDER))
                    steps[local[over]] = np.minimum(
                        self._max_step, step + np.maximum(1, jump[over]).astype(np.int64)
                    )
                    again.extend(local[over].tolist())
                    done = ~over
                else:
                    done = np.ones(local.size, dtype=bool)
                    if policy != "ignore":
                        feasible[idx[over]] = False
                sel = idx[done]
                energy[sel] = np.where(feasible[sel], e[done], np.inf)
                scale[sel] = prof.scale_s
                settle[sel] = prof.settling_s
                duration[sel] = prof.end_s
                peak[sel] = np.abs(dq[sel]) * prof.peak_speed
                limit[sel] = r[done]
                current[sel] = c[done]
            pending = np.asarray(again, dtype=int)
        return EnergyBatch(energy, scale, settle, duration, peak, exceeds, feasible, limit, current)

    def energies_at(self, q_a: ArrayLike, q_b: ArrayLike, scale_s: float) -> FloatArray:
        """Energies of moves that all follow the reference of one time scale, in [J].

        No limit is checked and no time scaling happens: this prices the moves exactly as
        executed at ``scale_s`` (for example with another model's chosen duration).

        Args:
            q_a: Start configurations, shape (m, 6) or (6,) (broadcast), in [rad].
            q_b: End configurations, shape (m, 6), in [rad].
            scale_s: τ_delay (delayed step) or the duration T (smooth reference), in [s], > 0.

        Returns:
            Energies, shape (m,), in [J] (0 for a move of no length).
        """
        qb = np.atleast_2d(np.asarray(q_b, dtype=float))
        qa = np.broadcast_to(np.asarray(q_a, dtype=float), qb.shape)
        dq = qb - qa
        out = np.zeros(qb.shape[0])
        moving = np.flatnonzero(np.any(dq != 0.0, axis=1))
        if moving.size:
            prof = self.profile(float(scale_s))
            out[moving] = self._batch_energy(qa[moving], dq[moving], prof)
        return out

    def energy_reference(self, q_a: ArrayLike, q_b: ArrayLike, rate_hz: float = 10_000.0) -> float:
        """Energy of one move on a dense uniform grid (accuracy reference), in [J].

        The time scale is the one :meth:`energies` chose; the response is recomputed at
        ``rate_hz`` (the closed form for the delayed step, a finer ``lsim`` for the smooth
        reference), independently of the shared profile.

        Args:
            q_a: Start configuration, shape (6,), in [rad].
            q_b: End configuration, shape (6,), in [rad].
            rate_hz: Sample rate of the uniform grid, in [Hz] (>= 10 kHz for the benchmark).
        """
        batch = self.energies(q_a, q_b)
        scale = float(batch.scale_s[0])
        if not batch.feasible[0]:
            return math.inf
        s = self.settings
        qa = np.asarray(q_a, dtype=float)[None, :]
        dq = np.asarray(q_b, dtype=float)[None, :] - qa
        if self.smooth:
            end = float(batch.duration_s[0])
            prof = self._smooth_profile(scale, max(3, math.ceil(end * rate_hz) + 1))
        else:
            t_s = settling_time(s.tau_in, scale, s.settling_band)
            t = np.linspace(0.0, t_s, max(3, math.ceil(t_s * rate_hz) + 1))
            r = joint_response(t, 1.0, s.tau_in, scale)
            prof = MoveProfile(
                Reference.DELAYED_STEP, scale, t, r.q, r.qd, r.qdd, t_s, t_s, math.nan, math.nan
            )
        return float(self._batch_energy(qa, dq, prof)[0])

    def move(self, q_a: ArrayLike, q_b: ArrayLike) -> MoveEnergy:
        """Cost one move in detail, with the breakdown of where its energy goes.

        Physical motor model: per joint the electrical power V·I is, at every instant, the sum

        * ``copper``: R I², the winding's loss;
        * ``friction``: viscous and Coulomb friction on the motor shaft, B_m ω² + τ_c ω sgn ω;
        * ``rotor_gear_inertia``: power into the rotor and gear inertia, J_m ω ω̇ (only the
          intervals where it is positive: the energy put into spinning them up);
        * ``link_kinetic``: power into the links' motion, q̇ (u − g) (positive part likewise);
        * ``regenerated``: the negative parts of the two above, ≤ 0: energy the moving masses
          give back as they slow down;
        * ``gravity``: q̇ g, the net work against gravity (negative when the arm comes down);
        * ``inductance``: L I İ, the net change of ½ L I².

        Mechanical terms carry K_b/K_m (1 for a consistent motor). Their sum is the net energy;
        without regeneration the drive cannot return energy, so what the joints gave back
        beyond their own losses at that instant is burned (``braking``, ≥ 0, 0 with
        regeneration). The terms add up to ``energy_J``. Paper motor model: ``copper``,
        ``inductance`` and ``back_emf`` (eqs. 27–28), and ``braking`` likewise.
        """
        qa = np.asarray(q_a, dtype=float).reshape(self._nq)
        qb = np.asarray(q_b, dtype=float).reshape(self._nq)
        batch = self.energies(qa, qb)
        scale = float(batch.scale_s[0])
        prof = self.profile(scale if scale > 0.0 or not self.smooth else None)
        dq = qb - qa
        q = qa + np.outer(prof.q, dq)
        qd = np.outer(prof.qd, dq)
        qdd = np.outer(prof.qdd, dq)
        u = self.torques(q, qd, qdd)
        d = self._drive(prof.t, qd, qdd, u)
        power = d.voltage * d.current
        dt = np.diff(prof.t)
        per_joint = self._integrate(power, prof.t)
        net = float(_trapezoid(power, dt).sum())
        returned = float(_positive_part_trapezoid(-power, dt).sum())
        breakdown = self._breakdown(prof.t, q, qd, qdd, u, d)
        breakdown["braking"] = 0.0 if self.settings.regeneration else returned
        energy = float(batch.energy_J[0]) if batch.feasible[0] else math.inf
        m = self.motors
        still = not np.any(dq != 0.0)
        return MoveEnergy(
            energy_J=energy,
            net_J=net if not still else 0.0,
            per_joint_J=per_joint if not still else np.zeros(self._nq),
            breakdown_J=breakdown if not still else dict.fromkeys(breakdown, 0.0),
            regenerated_J=returned if not still else 0.0,
            settling_s=float(batch.settling_s[0]),
            duration_s=float(batch.duration_s[0]),
            reference=self.settings.reference,
            tau_delay_s=None if self.smooth else scale,
            reference_duration_s=scale if self.smooth else None,
            q_initial=qa,
            q_final=qb,
            peak_speed=batch.peak_speed[0],
            speed_limit=self._speed_limit.copy(),
            exceeds_speed_limit=bool(batch.exceeds_speed_limit[0]),
            time_scaled=(
                scale != self.smooth_duration(int(self._kinematic_step(dq[None, :])[0]))
                if self.smooth
                else scale != self.settings.tau_delay
            ),
            feasible=bool(batch.feasible[0]),
            peak_current_A=np.abs(d.current).max(axis=0),
            current_limit_A=m.I_peak.copy(),
            peak_torque_Nm=np.abs(m.r * d.torque).max(axis=0),
            torque_limit_Nm=m.r * m.T_peak,
            peak_voltage_V=float(np.abs(d.voltage).max()),
            limit_ratio=float(batch.limit_ratio[0]),
        )

    def _breakdown(
        self,
        t: FloatArray,
        q: FloatArray,
        qd: FloatArray,
        qdd: FloatArray,
        u: FloatArray,
        d: _Drive,
    ) -> dict[str, float]:
        """The terms of :meth:`move`'s breakdown but ``braking``, in [J] (summed over joints)."""
        m = self.motors
        dt = np.diff(t)
        di = np.gradient(d.current, t, axis=0, edge_order=2)

        def net(p: FloatArray) -> float:
            return float(_trapezoid(p, dt).sum())

        def pos(p: FloatArray) -> float:
            return float(_positive_part_trapezoid(p, dt).sum())

        if self.settings.motor_model != "physical":
            return {
                "copper": net(m.R * d.current**2),
                "inductance": net(m.L * d.current * di),
                "back_emf": net((m.K_b / m.r) * qd * d.current),
            }
        kappa = m.K_b / m.K_m
        g = self.gravity_torques(q)
        rotor = kappa * d.omega * m.J_m * m.r * qdd
        links = kappa * qd * (u - g)
        friction = (
            kappa
            * d.omega
            * (m.B_m * d.omega + (self._coulomb(d.omega) if np.any(m.tau_c) else 0.0))
        )
        return {
            "copper": net(m.R * d.current**2),
            "friction": net(friction),
            "rotor_gear_inertia": pos(rotor),
            "link_kinetic": pos(links),
            "regenerated": -(pos(-rotor) + pos(-links)),
            "gravity": net(kappa * qd * g),
            "inductance": net(m.L * d.current * di),
        }
