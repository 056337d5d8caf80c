"""The simulated drives: a current loop commanding motor voltage, and the motor windings.

The camera arm in MuJoCo is the plant: its own link masses, payload, rotor and gear inertia
(joint armature r² J_m), viscous friction (joint damping r² B_m) and Coulomb friction (an applied
torque r τ_c tanh(r q̇/ω_c)), all from the *plant's* motor parameters, which a scenario may make
differ from the nominal ones (``simulation.mismatch``; :func:`plant_motors`). This module adds
what turns a torque demand into current: each joint's drive is a digital current loop that, once
per physics step, sets the winding voltage v (a zero-order hold, as a PWM inverter's average), and
the winding obeys

    L di/dt + R i + K_b ω = v        (ω = r q̇ the motor speed),

whose electromagnetic torque K_m i drives the joint through the gear. The ODE is linear with
constant coefficients over a step (v held, ω frozen at the step's start, an error of order
ω̇ dt² which is far below the loop's own lag), so it is integrated *exactly*: with
x = R dt / L, a = e^(−x) and i_∞ = (v − K_b ω) / R,

    i(t_k+1) = i_∞ + (i_k − i_∞) a,        ī_k = i_∞ + (i_k − i_∞) (1 − a)/x,

ī_k the mean current over the step. Exact for any ratio of dt to L/R (14 ms for the irb4600's
joint 1, 3.3 ms for Table A4, 0.5 ms the default step), so there is nothing to sub-step and no
stability limit; explicit Euler would need dt ≪ L/R and would still be biased. The mean current
is what acts on the mechanics over the step (actuator ctrl = K_m ī, through gear r), and the
electrical energy of the step is exactly v ī dt, because v is constant over it. The simulator's
measured energy counts its back-emf part K_b ω ī at the speed MuJoCo's step moves the joint with
instead of the start speed (:mod:`etsearch.sim.moves`, "Measured energy"), so that it matches
MuJoCo's mechanical work; drawn power only (positive part per joint and step) unless
regeneration is on.

The current loop knows only the nominal R, L and K_b. It is a deadbeat controller on the
nominal winding: the voltage that brings the nominal winding's current to the reference i* at the
end of the step, v = K̂_b ω + R̂ (i* − â i_k)/(1 − â), with i* clipped to ±I_peak (and to the
cell's motor torque limit over K̂_m) and v clipped to ±√1.5 V_bus (the DC-equivalent winding's
limit). A real servo drive closes its loop at 8–16 kHz with a bandwidth of 1–2 kHz; at the 2 kHz
physics step this deadbeat loop is about as fast. Like a real drive's PI loop it has integral
action: a disturbance observer compares each step's measured current with what the nominal
winding would have reached under the same voltage, and the voltage that explains the
difference, δ = R̂ (i − î)/(1 − â), is filtered into the estimate d̂ ← (1 − g) d̂ + g δ
(g = :data:`OBSERVER_GAIN`) and taken off the next step's voltage (not updated on a joint while
its voltage is clipped). On the nominal winding the difference is
zero; with a mismatched winding (weaker magnets, a warmer or different winding) the loop still
reaches its reference, where a plain deadbeat loop would leave a current error of the mismatched
back-emf's size every step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from etsearch.errors import ScenarioError
from etsearch.robot.motors import MotorParameters

__all__ = ["OBSERVER_GAIN", "DriveLoop", "PlantGear", "plant_motors"]

FloatArray = NDArray[np.float64]

#: Gain of the current loop's disturbance observer, in (0, 1]: the weight of the newest step's
#: voltage error in the estimate (1 takes it whole; 0.5 averages over a few steps).
OBSERVER_GAIN = 0.5


def plant_motors(
    nominal: MotorParameters,
    *,
    friction_scale: float = 1.0,
    K_m_scale: float = 1.0,
    R_scale: float = 1.0,
    J_m_scale: float | Sequence[float] = 1.0,
) -> MotorParameters:
    """The drives as the simulated plant has them: the nominal ones, changed by a mismatch.

    Args:
        nominal: The nominal parameters (what the planner and the controller know).
        friction_scale: Factor on the viscous (B_m) and Coulomb (τ_c) friction, > 0.
        K_m_scale: Factor on the torque constant, > 0. The back-emf constant takes the same
            factor: both are the magnet's flux (K_b = K_m in SI for an ideal machine), so weaker
            magnets (a hot rotor: NdFeB loses about 0.1 %/K) lower both.
        R_scale: Factor on the winding resistance, > 0 (a warm winding: copper gains
            0.39 %/K, so 1.3 is about 77 K above the nominal temperature).
        J_m_scale: Factor on the rotor and gear inertia J_a + J_g (both scaled, so the joint
            armature r² J_m takes it), one number or one per joint, each > 0.

    Returns:
        The plant's parameters (limits unchanged).

    Raises:
        ScenarioError: A factor is not finite and positive, or ``J_m_scale`` has neither one
            number nor one per joint.
    """
    for name, value in (
        ("friction_scale", friction_scale),
        ("K_m_scale", K_m_scale),
        ("R_scale", R_scale),
    ):
        if not (math.isfinite(value) and value > 0.0):
            raise ScenarioError(
                f"{name} = {value!r}: must be finite and > 0", field=f"simulation.mismatch.{name}"
            )
    inertia = _joint_factors("J_m_scale", J_m_scale, nominal.joints)
    return nominal.with_overrides(
        J_a=nominal.J_a * inertia,
        J_g=nominal.J_g * inertia,
        B_m=nominal.B_m * friction_scale,
        tau_c=nominal.tau_c * friction_scale,
        K_m=nominal.K_m * K_m_scale,
        K_b=nominal.K_b * K_m_scale,
        R=nominal.R * R_scale,
    )


def _joint_factors(name: str, value: float | Sequence[float], joints: int) -> FloatArray:
    """One positive factor per joint, shape (joints,), from one number or one per joint.

    Raises:
        ScenarioError: Not one number or ``joints`` of them, or one not finite and > 0.
    """
    field = f"simulation.mismatch.{name}"
    factors = np.asarray(value, dtype=float)
    if factors.ndim == 0:
        factors = np.full(joints, float(factors))
    if factors.shape != (joints,):
        raise ScenarioError(
            f"{name} = {value!r}: needs one number or one per joint ({joints})", field=field
        )
    if not (np.all(np.isfinite(factors)) and np.all(factors > 0.0)):
        raise ScenarioError(f"{name} = {value!r}: every factor must be finite and > 0", field=field)
    return factors


def _winding(m: MotorParameters, dt: float) -> tuple[FloatArray, FloatArray]:
    """Decay a = e^(−R dt/L) and mean factor (1 − a)/(R dt/L), shape (6,) each (0, 0 if L = 0)."""
    with np.errstate(divide="ignore"):
        x = np.where(m.L > 0.0, m.R * dt / np.where(m.L > 0.0, m.L, 1.0), np.inf)
    a = np.exp(-x)
    with np.errstate(invalid="ignore"):
        mean = np.where(np.isfinite(x), -np.expm1(-x) / x, 0.0)
    return a, mean


class DriveLoop:
    """The six drives of the camera arm: nominal deadbeat current loop, plant windings.

    The step is linear between its two clips, so it is written as two small matrix products on
    one state vector s = [q̇, i, i*, v] (shape (24,)): v = K_v s[:18] (the deadbeat law), then
    [ī, i(t + dt), K_m ī] = K_o s (the exact winding update). A caller may hand in ``state``, a
    view into a larger buffer, and write i* into :attr:`ref` itself (the simulator's controller
    does, see :mod:`etsearch.sim.moves`).

    Args:
        nominal: Nominal motor parameters (the current loop's model).
        plant: The plant's motor parameters (:func:`plant_motors`; the same gear ratios).
        dt: Step of the loop and of the physics, in [s], > 0.
        current_limit: Largest current reference, shape (6,) or scalar, in [A] (inf: none).
        state: Where to keep s, a float64 array of shape (24,) (a view is kept, not copied).

    Attributes:
        current: Winding currents now, shape (6,), in [A] (a view into the state).
        ref: The current reference of the step, shape (6,), in [A] (a view into the state).
        voltage: Voltage applied over the last step, shape (6,), in [V] (a view).
        mean_current: Mean current over the last step, shape (6,), in [A].
        torque: Mean electromagnetic motor torque K_m ī over the last step, shape (6,), [N·m].
        power: Mean electrical power v ī over the last step, shape (6,), in [W].
    """

    def __init__(
        self,
        nominal: MotorParameters,
        plant: MotorParameters,
        dt: float,
        current_limit: FloatArray | float,
        state: FloatArray | None = None,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt = {dt!r}: must be finite and > 0")
        if not np.array_equal(nominal.r, plant.r):
            raise ValueError("the plant's gear ratios must be the nominal ones")
        a_n, _ = _winding(nominal, dt)
        gain = nominal.R / (1.0 - a_n)  # [V/A]
        a_t, mean_t = _winding(plant, dt)
        n = nominal.joints
        eye = np.eye(n)
        # v = K̂_b r q̇ + G (i* − â i)
        self.K_v = np.hstack([eye * nominal.K_b * nominal.r, -eye * gain * a_n, eye * gain])
        # i∞ = (v − K_b r q̇)/R;  ī = m i + (1 − m) i∞;  i' = a i + (1 − a) i∞;  τ = K_m ī
        to_inf = np.hstack([-eye * plant.K_b * plant.r / plant.R, eye * 0.0, eye * 0.0])
        to_inf = np.hstack([to_inf, eye / plant.R])  # columns: q̇, i, i*, v

        def mix(keep: FloatArray) -> FloatArray:
            rows = (1.0 - keep)[:, None] * to_inf
            rows[:, n : 2 * n] += eye * keep
            return rows

        mean_rows = mix(mean_t)
        self.K_o = np.vstack([mean_rows, mix(a_t), plant.K_m[:, None] * mean_rows])
        # the nominal winding's end-of-step current for the applied v: î = â i + (1 − â) i∞
        nominal_inf = np.hstack(
            [-eye * nominal.K_b * nominal.r / nominal.R, eye * 0.0, eye * 0.0, eye / nominal.R]
        )
        self.K_p = (1.0 - a_n)[:, None] * nominal_inf
        self.K_p[:, n : 2 * n] += eye * a_n
        self._observer_gain = OBSERVER_GAIN * gain  # [V/A]
        self.disturbance = np.zeros(n)  # d̂, the voltage the nominal winding misses, [V]
        self._predicted = np.zeros(n)
        self.current_limit = np.broadcast_to(np.asarray(current_limit, dtype=float), (n,)).copy()
        self.voltage_limit = plant.V_limit.copy()  # the DC-equivalent winding: √1.5 V_bus
        self.limits_current = bool(np.isfinite(self.current_limit).any())
        self.limits_voltage = bool(np.isfinite(self.voltage_limit).any())
        self.joints = n
        self.state = np.zeros(4 * n) if state is None else state
        if self.state.shape != (4 * n,) or self.state.dtype != np.float64:
            raise ValueError(f"state must be a float64 array of shape ({4 * n},)")
        s = self.state
        self.speed, self.current = s[0:n], s[n : 2 * n]
        self.ref, self.voltage = s[2 * n : 3 * n], s[3 * n : 4 * n]
        self.out = np.zeros(3 * n)
        self.mean_current, self._next = self.out[0:n], self.out[n : 2 * n]
        self.torque = self.out[2 * n : 3 * n]
        self.power = np.zeros(n)

    #: The arrays that carry the loop's state from one step to the next (:meth:`snapshot`).
    _STATE = ("state", "disturbance", "_predicted", "out", "power")

    def snapshot(self) -> dict[str, FloatArray]:
        """Copies of the arrays the next step reads, by name (for :meth:`restore`)."""
        return {name: np.array(getattr(self, name)) for name in self._STATE}

    def restore(self, snapshot: dict[str, FloatArray]) -> None:
        """Put back a :meth:`snapshot` (in place: the views into the state stay valid)."""
        for name in self._STATE:
            getattr(self, name)[:] = snapshot[name]

    def reset(self, current: FloatArray | None = None) -> None:
        """Set the winding currents (zeros by default), in [A]; the observer starts from 0 V."""
        self.current[:] = 0.0 if current is None else current
        self.disturbance[:] = 0.0

    def advance(self, qd: FloatArray) -> None:
        """One step with the reference already in :attr:`ref` (it is clipped here).

        Args:
            qd: Joint speeds at the step's start, shape (6,), in [rad/s] (ω = r q̇).
        """
        s, ref, v = self.state, self.ref, self.voltage
        self.speed[:] = qd
        if self.limits_current:
            np.minimum(ref, self.current_limit, out=ref)
            np.maximum(ref, -self.current_limit, out=ref)
        np.dot(self.K_v, s[0 : 3 * self.joints], out=v)
        v -= self.disturbance
        free = None
        if self.limits_voltage:
            free = np.abs(v) < self.voltage_limit
            np.minimum(v, self.voltage_limit, out=v)
            np.maximum(v, -self.voltage_limit, out=v)
        np.dot(self.K_o, s, out=self.out)
        predicted = self._predicted
        np.dot(self.K_p, s, out=predicted)
        np.subtract(self._next, predicted, out=predicted)
        predicted *= self._observer_gain  # g δ
        d = self.disturbance
        if free is None:
            d *= 1.0 - OBSERVER_GAIN
            d += predicted
        else:  # not updated on a clipped joint
            np.copyto(d, (1.0 - OBSERVER_GAIN) * d + predicted, where=free)
        self.current[:] = self._next

    def step(self, i_ref: FloatArray, qd: FloatArray) -> bool:
        """One step: set the voltage for the reference, advance the windings exactly.

        Args:
            i_ref: Current reference, shape (6,), in [A] (clipped to the current limit).
            qd: Joint speeds at the step's start, shape (6,), in [rad/s].

        Returns:
            Whether the current limit or the bus voltage clipped a joint in this step.
        """
        self.ref[:] = i_ref
        self.advance(qd)
        np.multiply(self.voltage, self.mean_current, out=self.power)
        return bool(self.clipped(self.ref[None, :], self.voltage[None, :])[0])

    def clipped(self, ref: FloatArray, voltage: FloatArray) -> NDArray[np.bool_]:
        """Which logged steps a limit clipped: |i*| or |v| at its limit, shape (k,).

        Args:
            ref: Clipped current references of k steps, shape (k, n_joints), in [A].
            voltage: Voltages of the same steps, shape (k, n_joints), in [V].
        """
        at_i = np.abs(ref) >= self.current_limit * (1.0 - 1e-12)
        at_v = np.abs(voltage) >= self.voltage_limit * (1.0 - 1e-12)
        return np.asarray((at_i | at_v).any(axis=1))


class PlantGear:
    """The plant's gear losses, an applied joint torque added to what MuJoCo's actuator gives.

    MuJoCo's joint receives r K_m ī through an ideal gear, with the rotor's inertia and friction
    as joint armature, damping and an applied Coulomb torque. A real gear passes the fraction
    η of the power through it (:func:`etsearch.dynamics.motor_power.gear_torque`): the link
    receives r τ_g η^σ, σ = sgn(τ_g) tanh(r q̇/ω_c), τ_g the motor torque left after the
    rotor's own inertia and friction. So the extra joint torque is r τ_g (η^σ − 1), with
    r τ_g = r K_m ī − r² J_m q̈ − r² B_m q̇ − r τ_c tanh(r q̇/ω_c); q̈ is the previous step's
    (MuJoCo's ``qacc``, one step behind).

    Args:
        plant: The plant's motor parameters (``eta``, ``r``, ``J_m``, ``B_m``, ``tau_c``).
    """

    def __init__(self, plant: MotorParameters) -> None:
        self.r = plant.r.copy()
        self.armature = plant.r**2 * plant.J_m
        self.damping = plant.r**2 * plant.B_m
        self.coulomb = plant.r * plant.tau_c
        self.log_eta = np.log(plant.eta)
        self._rtg = np.zeros(plant.joints)
        self._factor = np.zeros(plant.joints)

    def add(
        self,
        motor_torque: FloatArray,
        qd: FloatArray,
        qacc: FloatArray,
        sign: FloatArray,
        out: FloatArray,
    ) -> None:
        """Add the gear's loss torque to ``out`` (the joints' applied torque), in [N·m].

        Args:
            motor_torque: K_m ī of the step, shape (n,), in [N·m] (motor side).
            qd: Joint speeds, shape (n,), in [rad/s].
            qacc: Joint accelerations of the previous step, shape (n,), in [rad/s²].
            sign: tanh(r q̇/ω_c), shape (n,).
            out: Applied joint torques, shape (n,), in [N·m], updated in place.
        """
        rtg, factor = self._rtg, self._factor
        np.multiply(self.r, motor_torque, out=rtg)
        rtg -= self.armature * qacc
        rtg -= self.damping * qd
        rtg -= self.coulomb * sign
        np.sign(rtg, out=factor)
        factor *= sign
        factor *= self.log_eta
        np.expm1(factor, out=factor)
        factor *= rtg
        out += factor
