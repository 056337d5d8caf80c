"""Moves of the camera arm simulated in MuJoCo: a plant of its own, the nominal controller.

A move from the arm's current configuration to q_b follows the reference the energy model planned
it with: the delayed reference (45), or the minimum-jerk ``smooth`` reference of the planned
duration (:mod:`etsearch.dynamics.reference`).

**The plant** is MuJoCo's camera arm with the *plant's* parameters: link masses (times
``simulation.mismatch.link_mass_scale``), the payload, rotor and gear inertia as joint armature
r² J_m (J_m times ``simulation.mismatch.J_m_scale``), viscous friction as joint damping r² B_m
(integrated implicitly by MuJoCo), Coulomb friction as an applied torque −r τ_c tanh(r q̇/ω_c),
extra dry friction ``simulation.mismatch.friction_Nm`` as MuJoCo's joint ``frictionloss``; and
the six drives of :mod:`etsearch.sim.plant`: a current loop that sets the winding voltage
(clipped to ±V_bus, the reference to ±I_peak) and the winding ODE L di/dt + R i + K_b ω = v,
integrated exactly over each step. The joint receives r K_m ī, ī the step's mean current.

**The controller** knows only the nominal model, the one the planner prices moves with: the
paper's feedback linearisation (31) with the Youla controller, the corrected
G_c(s) = (3τs + 1)/(τ³s + 3τ²) = (3/τ²)(s + 1/(3τ))/(s + 3/τ) (erratum 1), its lead state
integrated exactly over each step (zero-order hold on the error), gives the virtual input v and the
joint torque demand

    u = M̂(q) v + Ĥ(q, q̇) + r² Ĵ_m v + r² B̂_m q̇ + r τ̂_c tanh(r q̇/ω_c)   (one Pinocchio rnea),

and the current reference i* = u / (r K̂_m) for the drives (hats: nominal values).

**Measured energy** is the integral of the simulated v·i, with the back-emf counted at the speed
MuJoCo's step actually moves the joint with. The winding ODE freezes ω at the step's start, so the
step's exact v ī dt holds the back-emf part K_b r q̇_start ī dt; MuJoCo's semi-implicit step moves
the joint with its end-of-step velocity, so the motor torque r K_m ī does r K_m ī q̇_end dt of
work. The measured power of a step and joint is therefore

    p = v ī + K_b r ī (q̇_end − q̇_start),

so that electrical energy and MuJoCo's mechanical work agree. Counted at the start speed (plain
v ī; ``emf_at_end_speed=False``, for ablations) the energy falls short of that work by a term
first order in the step: 0.5 % of a move at the default 0.5 ms (docs/cell.md). Drawn power only
unless regeneration is on: the positive part of the power summed over the joints each step on a
shared bus (one DC link), of each joint's per axis. Nothing is recomputed from the
commanded torque. The move ends when every joint has stayed within the settling band (a fraction
of the move's largest joint step) for ``hold_s``, when the arm has come to rest outside it (a
mismatched plant's steady-state error), or at ``timeout_s``; its energy is integrated up to the
settling time (for the smooth reference: up to T + 8 τ_in, if that is later), as the model's is.
Then the arm dwells (the camera takes its frame) under the same controller until it is at rest;
the dwell's energy is reported separately (``dwell_energy_J``), not counted as part of the move,
because the model does not price it either.

Speed: the controller and the drives are small matrix products on stacked state vectors, the
step works on views into MjData made once and on preallocated logs, the reference and the
measured power (from the logged voltages, mean currents and speeds) are computed for the whole
move at once, settling is checked every :data:`CHECK_STEPS` steps on the logged
angles, and the cell's contacts are off (nothing in the scene can touch the camera arm's path;
the simulator never checks collisions).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from etsearch.choices import EnergyBus
from etsearch.dynamics.reference import SmoothResponse, min_jerk
from etsearch.dynamics.trajectory import joint_response
from etsearch.robot.motors import MotorParameters
from etsearch.sim.cell import Cell
from etsearch.sim.move_control import (
    NominalController,
    SettleDetector,
    StepLog,
    contiguous_slice,
)
from etsearch.sim.plant import DriveLoop, PlantGear

__all__ = ["CHECK_STEPS", "CellSimulator", "SimMove", "SimTiming"]

#: Steps between two checks of settling and rest (5 ms at the default 0.5 ms step): the
#: settling time is found exactly on the logged angles; only the end of the dwell waits for
#: the next check.
CHECK_STEPS = 10

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SimMove:
    """One simulated move.

    Attributes:
        energy_measured_J: Electrical energy ∫ v·i dt of the simulated drives over the move, in
            [J], the back-emf at the speed MuJoCo's step moves with (drawn power only unless
            regeneration is on).
        settling_s: Time until every moving joint stays in the band, in [s] (the timeout if not).
        settled: Whether the move settled in the band before the timeout.
        tracking_error_rad: Largest |q_sim − q_designed| over the move and the joints, in [rad],
            where q_designed is the closed-loop response T(s) of the design.
        final_error_rad: Largest |q − q_b| at the end, in [rad].
        saturated: Fraction of steps in which a drive hit its current or voltage limit.
        sim_time_s: Simulated time of the move, dwell included, in [s].
        optical_centre: Where the camera's optical centre ended, shape (3,), in [m].
        dwell_s: Simulated time after the move while the arm finished converging, in [s].
        dwell_energy_J: Energy drawn during that dwell, in [J] (reported, not part of the move).
        trajectory_t: Times of a decimated log of the move, dwell included, shape (k,), in [s]
            since the move began (about ``trajectory_hz`` samples a second, first and last step
            included; empty when the simulator's ``trajectory_hz`` is 0).
        trajectory_q: Camera-arm joint angles at those times, shape (k, n_joints), in [rad].
        per_joint_J: Measured energy of each joint's drive over the move, shape (6,), in [J]
            (signed on a shared bus or with regeneration: the bus nets them).
        peak_current_A: Largest |i| of each winding over the move, shape (6,), in [A].
        peak_voltage_V: Largest |v| over the move and the joints, in [V].
        saturated_s: Simulated time of the move (dwell included) with a drive at its current or
            voltage limit, in [s].
        stalled: Whether the arm came to rest outside the band (a mismatched plant's
            steady-state error; ``settling_s`` is then when it came to rest).
    """

    energy_measured_J: float
    settling_s: float
    settled: bool
    tracking_error_rad: float
    final_error_rad: float
    saturated: float
    sim_time_s: float
    optical_centre: FloatArray
    dwell_s: float = 0.0
    dwell_energy_J: float = 0.0
    trajectory_t: FloatArray = field(default_factory=lambda: np.zeros(0))
    trajectory_q: FloatArray = field(default_factory=lambda: np.zeros((0, 6)))
    per_joint_J: FloatArray = field(default_factory=lambda: np.zeros(6))
    peak_current_A: FloatArray = field(default_factory=lambda: np.zeros(6))
    peak_voltage_V: float = 0.0
    saturated_s: float = 0.0
    stalled: bool = False


@dataclass
class SimTiming:
    """Wall time the simulator spent, summed over its moves (for ``bench sim``).

    Attributes:
        steps: Physics steps taken.
        loop_s: Wall time of the step loops, in [s].
        mj_step_s: Wall time inside ``mujoco.mj_step``, in [s]; the rest of ``loop_s`` is the
            controller's and the drives' Python step.
    """

    steps: int = 0
    loop_s: float = 0.0
    mj_step_s: float = 0.0

    @property
    def python_step_s(self) -> float:
        """Wall time of the Python step (controller, drives, logs), in [s]."""
        return self.loop_s - self.mj_step_s


class CellSimulator:
    """Drives the camera arm of a :class:`~etsearch.sim.cell.Cell` move by move.

    Args:
        cell: The compiled cell (built with the plant's motor parameters).
        pin_model: The nominal camera-arm model (``load_pinocchio_arm("camera")``); its gravity
            is zeroed when ``gravity_balanced``.
        motors: Nominal motor and gear parameters (as in the energy model; the controller's).
        tau_in: Controller time constant, in [s].
        settling_band: Settling band, a fraction of the move's largest joint step.
        regeneration: Count negative electrical power.
        bus: ``shared`` (the drives' powers are summed each step before the positive part is
            taken, one DC link) or ``per_axis`` (each joint's positive part), as the energy
            model's ``energy.bus``.
        gear_losses: The gears pass the fraction ``eta`` of the power (the plant's gears, as
            :class:`~etsearch.sim.plant.PlantGear`; the controller's nominal model likewise), as
            the energy model's ``energy.gear_losses``.
        hold_s: How long the joints must stay in the band, in [s].
        timeout_s: Longest move, in [s].
        gravity_balanced: Static gravity is carried by a balancer (as in the energy model).
        trajectory_hz: Rate of the decimated joint log kept with each move
            (:attr:`SimMove.trajectory_t`), in [Hz]; 0 keeps none.
        plant: The plant's motor parameters (:func:`etsearch.sim.plant.plant_motors`); the
            nominal ones by default. The cell must have been built with the same.
        emf_at_end_speed: Count the back-emf part of the measured power at the speed MuJoCo's
            step moves the joint with (its end-of-step velocity; the default, see "Measured
            energy" above). False counts it at the step's start speed, as the winding ODE
            does: the plain v ī, whose energy falls short of MuJoCo's mechanical work by a
            first-order term in the step (0.5 % of a move at 0.5 ms); for ablations only.

    Attributes:
        timing: Wall time spent in the step loops and in ``mj_step`` so far.
    """

    def __init__(
        self,
        cell: Cell,
        pin_model: pin.Model,
        motors: MotorParameters,
        *,
        tau_in: float,
        settling_band: float,
        regeneration: bool = False,
        bus: EnergyBus = EnergyBus.PER_AXIS,
        gear_losses: bool = False,
        hold_s: float = 0.05,
        timeout_s: float = 30.0,
        gravity_balanced: bool = False,
        trajectory_hz: float = 50.0,
        plant: MotorParameters | None = None,
        emf_at_end_speed: bool = True,
    ) -> None:
        self.cell = cell
        self.model = cell.model
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.data = mujoco.MjData(self.model)
        self.pin_model = pin_model.copy() if hasattr(pin_model, "copy") else pin_model
        if gravity_balanced:
            self.pin_model.gravity.linear = np.zeros(3)
        self.pin_data = self.pin_model.createData()
        self.motors = motors
        self.plant = motors if plant is None else plant
        self.tau_in = float(tau_in)
        self.band = float(settling_band)
        self.regeneration = bool(regeneration)
        self.bus = EnergyBus(bus)
        self.gear_losses = bool(gear_losses)
        lossy = self.gear_losses and bool(np.any(self.plant.eta < 1.0))
        self._gear = PlantGear(self.plant) if lossy else None
        self.hold_s = float(hold_s)
        self.timeout_s = float(timeout_s)
        self.trajectory_hz = float(trajectory_hz)
        #: The last simulated move (read by observers such as the Rerun recorder).
        self.last_move: SimMove | None = None
        self.timing = SimTiming()
        self._site = self.model.site("cam_optical_center").id
        self._qs = contiguous_slice(cell.cam_qpos)
        self._vs = contiguous_slice(cell.cam_dof)
        self._us = contiguous_slice(cell.actuators)
        current_limit = np.minimum(motors.I_peak, cell.motor_torque_limit / motors.K_m)
        self.drives = DriveLoop(motors, self.plant, self.model.opt.timestep, current_limit)
        self.emf_at_end_speed = bool(emf_at_end_speed)
        self._emf_gain = self.plant.K_b * self.plant.r if emf_at_end_speed else None

    @property
    def q(self) -> FloatArray:
        """The camera arm's joint angles now, shape (6,), in [rad]."""
        return np.array(self.data.qpos[self._qs])

    def reset(self, q: ArrayLike) -> None:
        """Put the camera arm at rest at ``q`` (and forget the last move)."""
        self.cell.reset(self.data, np.asarray(q, dtype=float))
        self.drives.reset(self._holding_current())
        self.last_move = None

    def snapshot(self) -> dict[str, object]:
        """The state a later move starts from: MuJoCo's integration state and the drives'.

        ``mj_getState`` with ``mjSTATE_INTEGRATION`` (time, positions, velocities, actuator
        states, the solver's warm start, controls and applied forces: everything the next
        ``mj_step`` reads) and :meth:`DriveLoop.snapshot`. :meth:`restore` continues a run from
        it exactly as if it had not stopped.
        """
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, physics, spec)
        return {"physics": physics, "drives": self.drives.snapshot()}

    def restore(self, snapshot: dict[str, object]) -> None:
        """Put back a :meth:`snapshot` of this simulator's model."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.asarray(snapshot["physics"], dtype=float)
        if physics.shape != (mujoco.mj_stateSize(self.model, spec),):
            raise ValueError(f"a snapshot of {physics.shape} values does not fit this model")
        mujoco.mj_setState(self.model, self.data, physics, spec)
        mujoco.mj_forward(self.model, self.data)
        self.drives.restore(snapshot["drives"])  # type: ignore[arg-type]
        self.last_move = None

    def _holding_current(self) -> FloatArray:
        """The plant's winding currents that hold the arm at rest where it is, shape (6,), [A].

        The arm starts at rest on its node, as the energy model assumes, with its windings
        already carrying the current that holds it against gravity (the plant's own gravity
        load, so a heavier plant starts with more current).
        """
        d, m, p = self.data, self.model, self.plant
        mujoco.mj_forward(m, d)
        return np.asarray(d.qfrc_bias[self._vs]) / (p.r * p.K_m)

    def optical_centre(self) -> FloatArray:
        """Position of the camera's optical centre, shape (3,), in [m]."""
        return np.array(self.data.site_xpos[self._site])

    def _reference(
        self, q_a: FloatArray, dq: FloatArray, tau_delay: float, smooth: SmoothResponse | None
    ) -> FloatArray:
        """The reference at every step until it is (numerically) at q_b, shape (k, n_joints), [rad].

        Row k is the reference at t = k dt; after the last row the reference is q_b.
        """
        dt = self.model.opt.timestep
        if smooth is not None:
            t = np.arange(math.ceil(smooth.duration / dt) + 1) * dt
            s = min_jerk(t, smooth.duration)[0]
        elif tau_delay > 0.0:
            t = np.arange(math.ceil(40.0 * tau_delay / dt) + 1) * dt
            s = -np.expm1(-t / tau_delay)
        else:
            s = np.ones(1)
        return q_a + np.multiply.outer(s, dq)

    def move(
        self, q_b: ArrayLike, tau_delay: float = 0.0, *, smooth: SmoothResponse | None = None
    ) -> SimMove:
        """Simulate one move from the current state to ``q_b``.

        Args:
            q_b: Target joint angles, shape (6,), in [rad].
            tau_delay: Delay constant of the delayed reference (45), in [s].
            smooth: The smooth reference's unit response (its duration T); when given, the move
                follows it instead of the delayed reference.
        """
        dt = self.model.opt.timestep
        q_b = np.asarray(q_b, dtype=float)
        q_a = self.q
        dq = q_b - q_a
        controller = NominalController(
            self.pin_model,
            self.pin_data,
            self.motors,
            self.tau_in,
            dt,
            self.drives.ref,
            gear_losses=self.gear_losses,
        )
        detector = SettleDetector(
            q_b, dq, self.band, self.hold_s, self.timeout_s, 0.0 if smooth is None else smooth.end_s
        )
        # After the move settles, the controller keeps tracking until the arm is at rest at q_b
        # (the dwell, while the camera takes its frame), so the next move starts where the
        # model assumes: at rest on the node.
        if smooth is None:
            dwell_max, end_min = 1.0 + 10.0 * tau_delay, 0.0
        else:
            dwell_max, end_min = 1.0 + smooth.duration, smooth.end_s
        n_steps = math.ceil(self.timeout_s / dt) + math.ceil(dwell_max / dt)
        refs = self._reference(q_a, dq, tau_delay, smooth)
        log = StepLog(n_steps, q_a, self.drives.current, self.data.qvel[self._vs])
        k = self._run(refs, q_b, controller, detector, log, n_steps, dwell_max, end_min)
        self.last_move = self._result(log, k, q_a, dq, q_b, tau_delay, smooth, detector, end_min)
        return self.last_move

    def _run(
        self,
        refs: FloatArray,
        q_b: FloatArray,
        controller: NominalController,
        detector: SettleDetector,
        log: StepLog,
        n_steps: int,
        dwell_max: float,
        end_min: float,
    ) -> int:
        """Step the plant under the controller until the move is over; the steps taken.

        The settling and rest checks run every :data:`CHECK_STEPS` steps on the logged angles
        (the settling time itself is exact to the step); the steps between are the controller,
        the drives and MuJoCo only.
        """
        m, d, drives = self.model, self.data, self.drives
        dt = m.opt.timestep
        q, qd = d.qpos[self._qs], d.qvel[self._vs]  # views into MjData, valid for its life
        ctrl, applied = d.ctrl[self._us], d.qfrc_applied[self._vs]
        coulomb_t = -self.plant.r * self.plant.tau_c if np.any(self.plant.tau_c) else None
        gear, qacc = self._gear, d.qacc[self._vs]
        if gear is not None and coulomb_t is None:
            coulomb_t = np.zeros(self.plant.joints)
        n_ref = refs.shape[0]
        mj_step, clock = mujoco.mj_step, time.perf_counter
        step_ctrl, advance = controller.step, drives.advance
        torque, voltage, mean_current, current, ref = (
            drives.torque,
            drives.voltage,
            drives.mean_current,
            drives.current,
            drives.ref,
        )
        sign = controller.sign
        mean_log, v_log, i_log, ref_log = log.mean_current, log.voltage, log.current, log.ref
        q_log, qd_log = log.q, log.qd
        multiply = np.multiply
        mj_time = 0.0
        t0 = clock()
        k = checked = 0
        while k < n_steps:
            for k in range(k, min(n_steps, k + CHECK_STEPS)):  # noqa: B020
                step_ctrl(refs[k] if k < n_ref else q_b, q, qd)  # writes i* into drives.ref
                advance(qd)
                ctrl[:] = torque
                if coulomb_t is not None:
                    multiply(coulomb_t, sign, out=applied)
                if gear is not None:
                    gear.add(torque, qd, qacc, sign, applied)
                mean_log[k] = mean_current
                v_log[k] = voltage
                ref_log[k] = ref
                s0 = clock()
                mj_step(m, d)
                mj_time += clock() - s0
                q_log[k + 1] = q
                qd_log[k + 1] = qd
                i_log[k + 1] = current
            k += 1
            t = k * dt
            if not detector.settled:
                timed_out = detector.scan(q_log[checked : k + 1], checked + 1, dt)
                checked = k
                if timed_out:
                    break
                if not detector.settled:
                    continue
            if t >= end_min and (detector.at_rest(q, qd) or t - detector.t_settle >= dwell_max):
                break
        timing = self.timing
        timing.steps += k
        timing.loop_s += clock() - t0
        timing.mj_step_s += mj_time
        return k

    def _result(
        self,
        log: StepLog,
        k: int,
        q_a: FloatArray,
        dq: FloatArray,
        q_b: FloatArray,
        tau_delay: float,
        smooth: SmoothResponse | None,
        detector: SettleDetector,
        end_min: float,
    ) -> SimMove:
        """The figures of a move that took ``k`` steps."""
        dt = self.model.opt.timestep
        tt = np.arange(k + 1) * dt
        q_arr = log.q[: k + 1]
        t_settle = detector.t_settle
        if smooth is None:
            designed = q_a + joint_response(tt, dq, self.tau_in, tau_delay).q
            t_end = t_settle
        else:
            designed = q_a + np.multiply.outer(smooth.designed(tt), dq)
            t_end = max(t_settle, end_min)
        power = log.measure(k, self._emf_gain)
        end = min(k, max(1, round(t_end / dt)))  # steps [0, end) make up the move
        if self.bus == EnergyBus.SHARED or self.regeneration:
            per_joint = power[:end].sum(axis=0) * dt  # signed: the bus nets the joints
            total = power.sum(axis=1)
            drawn = total if self.regeneration else np.maximum(total, 0.0)
            energy = float(drawn[:end].sum() * dt)
            dwell_energy = float(drawn[end:].sum() * dt)
        else:
            power = np.maximum(power, 0.0)
            per_joint = power[:end].sum(axis=0) * dt
            energy = float(per_joint.sum())
            dwell_energy = float(power[end:].sum() * dt)
        saturated = self.drives.clipped(log.ref[:k], log.voltage[:k])
        traj_t, traj_q = self._trajectory(tt, q_arr, dt)
        return SimMove(
            energy_measured_J=energy,
            settling_s=float(t_settle),
            settled=detector.settled,
            tracking_error_rad=float(np.abs(q_arr - designed).max()),
            final_error_rad=float(np.abs(self.q - q_b).max()),
            saturated=float(saturated.mean()) if k else 0.0,
            sim_time_s=float(k * dt),
            optical_centre=self.optical_centre(),
            dwell_s=float(k * dt - t_settle),
            dwell_energy_J=dwell_energy,
            trajectory_t=traj_t,
            trajectory_q=traj_q,
            per_joint_J=per_joint,
            peak_current_A=np.abs(log.current[: k + 1]).max(axis=0),
            peak_voltage_V=float(np.abs(log.voltage[:k]).max()) if k else 0.0,
            saturated_s=float(saturated.sum() * dt),
            stalled=detector.stalled,
        )

    def _trajectory(
        self, tt: FloatArray, q_arr: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """The decimated joint log: times, shape (k,), [s]; angles, shape (k, n_joints), [rad]."""
        if self.trajectory_hz <= 0.0:
            return np.zeros(0), np.zeros((0, q_arr.shape[1]))
        step = max(1, round(1.0 / (self.trajectory_hz * dt)))
        keep = np.unique(np.append(np.arange(0, tt.size, step), tt.size - 1))
        return tt[keep], q_arr[keep]
