"""DC motors and gears of the joints: Table A4, a physical IRB 4600 preset and the cobots' presets.

Every parameter is per joint (shape (n,): six joints, seven for the Panda). Table A4 gives one
value for all joints, which is the ``table_a4`` preset; it is not physical (reflected through
r = 200 the rotor inertia swamps the arm and copper loss is 99 % of every move, erratum 7c).
``irb4600`` is a plausible per-joint drive train built from public datasheets of comparable
parts (docs/energy.md, "The irb4600 drive train"). Units are SI throughout: Table A4's back-emf
constant of 7 mV/rpm is 0.0668 V·s/rad (erratum 8), its "damping ratio" B_m is read as a viscous
damping coefficient on the motor shaft in N·m·s/rad, and J_a, J_g are motor-side inertias in
kg·m². Motor speeds are in rad/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.choices import MotorPreset
from etsearch.errors import ScenarioError

__all__ = [
    "DC_EQUIVALENT_VOLTAGE",
    "MOTOR_PRESETS",
    "PANDA_SPEED_MAX",
    "PANDA_TORQUE_MAX",
    "PHYSICAL_RANGES",
    "RPM",
    "UR_BUS_V",
    "UR_GEAR_RATIO",
    "MotorParameters",
    "irb4600",
    "panda",
    "table_a4",
    "ur5",
    "ur10",
]

#: One revolution per minute, in [rad/s].
RPM = 2.0 * math.pi / 60.0

FloatArray = NDArray[np.float64]


#: The rule each parameter obeys: finite and > 0, finite and >= 0, or > 0 with inf allowed.
_POSITIVE, _NON_NEGATIVE, _LIMIT = "> 0", ">= 0", "> 0 (inf: no rating)"
#: The rule of an efficiency: in (0, 1].
_FRACTION = "in (0, 1]"

#: The DC-equivalent winding voltage a three-phase inverter can apply, over the DC-link voltage:
#: √1.5. A sine-commutated PMSM with DC link V_dc reaches a phase-to-phase amplitude of V_dc
#: (space-vector modulation); the DC-equivalent machine of this module (R and L three times the
#: phase values, K_b = K_m in SI) sees √1.5 times that amplitude (power-invariant mapping,
#: docs/notes/irb4600-drive-train.md §3), so its voltage limit is √1.5 · V_bus.
DC_EQUIVALENT_VOLTAGE = math.sqrt(1.5)


#: The range a real joint drive's parameter lies in (finite values; a rating may also be inf):
#: a decade or more around every preset's values on each side, so any real motor fits, while
#: values that make the model meaningless are refused (K_m = 1e300 made every move free).
#: Units as in :class:`MotorParameters`.
PHYSICAL_RANGES: dict[str, tuple[float, float]] = {
    "R": (1.0e-4, 1.0e3),
    "L": (0.0, 10.0),
    "K_b": (1.0e-3, 100.0),
    "K_m": (1.0e-3, 100.0),
    "J_a": (0.0, 10.0),
    "J_g": (0.0, 10.0),
    "B_m": (0.0, 100.0),
    "r": (0.1, 1.0e4),
    "tau_c": (0.0, 1.0e3),
    "T_rated": (0.0, 1.0e4),
    "T_peak": (0.0, 1.0e4),
    "I_peak": (0.0, 1.0e4),
    "n_rated": (0.0, 1.0e5),
    "n_max": (0.0, 1.0e5),
    "V_bus": (0.0, 1.0e5),
    "eta": (0.0, 1.0),
    "P_standby": (0.0, 1.0e5),
    "P_brake": (0.0, 1.0e5),
}


def _joint_array(name: str, value: ArrayLike, *, rule: str, joints: int = 6) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(joints, float(arr))
    if arr.shape != (joints,):
        raise ScenarioError(
            f"{name} must be one number or a list of {joints} (one per joint); "
            f"got shape {arr.shape}",
            field=name,
        )
    if rule == _LIMIT:
        bad = np.isnan(arr) | (arr <= 0.0)
        allowed = "> 0 (inf for no rating)"
    elif rule == _FRACTION:
        bad = ~np.isfinite(arr) | (arr <= 0.0) | (arr > 1.0)
        allowed = "in (0, 1]"
    else:
        bad = ~np.isfinite(arr) | ((arr <= 0.0) if rule == _POSITIVE else (arr < 0.0))
        allowed = f"finite and {rule}"
    if bad.any():
        raise ScenarioError(f"{name} = {arr.tolist()}: every value must be {allowed}", field=name)
    low, high = PHYSICAL_RANGES[name]
    finite = arr[np.isfinite(arr)]
    if ((finite < low) | (finite > high)).any():
        raise ScenarioError(
            f"{name} = {arr.tolist()}: every value must lie in [{low:g}, {high:g}], the range a "
            "real joint drive has",
            field=name,
        )
    arr.setflags(write=False)
    return arr


def _not_below(name: str, value: FloatArray, floor_name: str, floor: FloatArray) -> None:
    """Raise when a limit lies below the limit it must cover (T_peak below T_rated, say)."""
    low = np.flatnonzero(value < floor)
    if low.size:
        j = int(low[0])
        raise ScenarioError(
            f"{name} = {value.tolist()}: every value must be >= {floor_name} "
            f"(joint {j + 1}: {value[j]:.4g} < {floor[j]:.4g})",
            field=name,
        )


_RULES = {
    "R": _POSITIVE,
    "L": _NON_NEGATIVE,
    "K_b": _POSITIVE,
    "K_m": _POSITIVE,
    "J_a": _NON_NEGATIVE,
    "J_g": _NON_NEGATIVE,
    "B_m": _NON_NEGATIVE,
    "r": _POSITIVE,
    "tau_c": _NON_NEGATIVE,
    "T_rated": _LIMIT,
    "T_peak": _LIMIT,
    "I_peak": _LIMIT,
    "n_rated": _LIMIT,
    "n_max": _LIMIT,
    "V_bus": _LIMIT,
    "eta": _FRACTION,
    "P_standby": _NON_NEGATIVE,
    "P_brake": _NON_NEGATIVE,
}


@dataclass(frozen=True, eq=False)
class MotorParameters:
    """Armature circuit, rotor and gear of each joint's drive.

    Every field holds one value per joint, shape (n,) with n the arm's joint count (6 for the
    IRB 4600 and the URs, 7 for the Panda; the shapes below say (6,) for the six-joint arms). The
    count is that of the fields given as lists (all of them the same length; 6 when every field
    is one number); a single number is repeated on every joint.

    Attributes:
        R: Armature resistance, shape (6,), in [Ω].
        L: Armature inductance, shape (6,), in [H].
        K_b: Back-emf constant, shape (6,), in [V·s/rad].
        K_m: Torque constant, shape (6,), in [N·m/A].
        J_a: Armature (rotor) inertia on the motor shaft, shape (6,), in [kg·m²].
        J_g: Gear inertia on the motor shaft, shape (6,), in [kg·m²].
        B_m: Viscous damping on the motor shaft, shape (6,), in [N·m·s/rad].
        r: Gear ratio (motor turns per joint turn), shape (6,), dimensionless [-].
        tau_c: Coulomb friction torque on the motor shaft, shape (6,), in [N·m], >= 0.
        T_rated: Rated (continuous) motor torque, shape (6,), in [N·m], > 0 (inf: no rating).
        T_peak: Peak motor torque, shape (6,), in [N·m], > 0 and >= T_rated (inf: no rating).
        I_peak: Peak motor current, shape (6,), in [A], > 0 (inf: no rating).
        n_rated: Rated motor speed, shape (6,), in [rad/s], > 0 (inf: no rating).
        n_max: Maximum motor speed, shape (6,), in [rad/s], > 0 and >= n_rated (inf: no rating).
        V_bus: DC bus voltage of the drive, shape (6,), in [V], > 0 (inf: no rating). The
            DC-equivalent winding may reach ±√1.5 · V_bus (:attr:`V_limit`).
        eta: Gear efficiency [-], shape (6,), in (0, 1]: the fraction of the power through the gear
            that comes out of it, driving (motor to link) and back-driven (link to motor) alike
            (:func:`etsearch.dynamics.motor_power.gear_torque`); 1 is an ideal gear.
        P_standby: The drive's standby power while its axis is servo-on, shape (6,), in [W],
            >= 0: the inverter's and its control board's own draw, paid at every instant,
            standing or moving.
        P_brake: The holding brake's coil power, shape (6,), in [W], >= 0: a spring-applied
            brake is released by its coil while the axis is servo-on.

    The eight fields up to ``r`` are the paper's (eqs. 23–24, Table A4); the limits default to
    inf (no rating), ``tau_c``, ``P_standby`` and ``P_brake`` to 0 and ``eta`` to 1, so
    ``MotorParameters(R=..., ..., r=...)`` still works.
    """

    R: FloatArray
    L: FloatArray
    K_b: FloatArray
    K_m: FloatArray
    J_a: FloatArray
    J_g: FloatArray
    B_m: FloatArray
    r: FloatArray
    tau_c: FloatArray = field(default_factory=lambda: np.asarray(0.0))
    T_rated: FloatArray = field(default_factory=lambda: np.asarray(np.inf))
    T_peak: FloatArray = field(default_factory=lambda: np.asarray(np.inf))
    I_peak: FloatArray = field(default_factory=lambda: np.asarray(np.inf))
    n_rated: FloatArray = field(default_factory=lambda: np.asarray(np.inf))
    n_max: FloatArray = field(default_factory=lambda: np.asarray(np.inf))
    V_bus: FloatArray = field(default_factory=lambda: np.asarray(np.inf))
    eta: FloatArray = field(default_factory=lambda: np.asarray(1.0))
    P_standby: FloatArray = field(default_factory=lambda: np.asarray(0.0))
    P_brake: FloatArray = field(default_factory=lambda: np.asarray(0.0))

    def __post_init__(self) -> None:
        lengths = {
            f.name: int(np.size(getattr(self, f.name)))
            for f in fields(self)
            if np.ndim(getattr(self, f.name)) > 0
        }
        counts = sorted(set(lengths.values()))
        if len(counts) > 1:
            listed = ", ".join(f"{k}: {v}" for k, v in lengths.items())
            raise ScenarioError(
                f"every motor parameter must have one value per joint, the same count for all; "
                f"got {listed}",
                field=next(iter(lengths)),
            )
        joints = counts[0] if counts else 6
        for f in fields(self):
            object.__setattr__(
                self,
                f.name,
                _joint_array(f.name, getattr(self, f.name), rule=_RULES[f.name], joints=joints),
            )
        _not_below("T_peak", self.T_peak, "T_rated", self.T_rated)
        _not_below("n_max", self.n_max, "n_rated", self.n_rated)

    @property
    def joints(self) -> int:
        """Number of joint drives, n."""
        return int(self.R.shape[0])

    @property
    def I_rated(self) -> FloatArray:
        """Rated (continuous) current T_rated / K_m, shape (6,), in [A] (inf: no rating)."""
        return self.T_rated / self.K_m

    @property
    def J_m(self) -> FloatArray:
        """Motor-side inertia J_a + J_g, eq. (24), shape (6,), in [kg·m²]."""
        return self.J_a + self.J_g

    @property
    def B(self) -> FloatArray:
        """Effective damping B_m + K_b K_m / R of eq. (24), shape (6,), in [N·m·s/rad]."""
        return self.B_m + self.K_b * self.K_m / self.R

    @property
    def reflected_inertia(self) -> FloatArray:
        """Motor-side inertia seen at the joint, r² J_m, shape (6,), in [kg·m²]."""
        return self.r**2 * self.J_m

    @property
    def V_limit(self) -> FloatArray:
        """Largest DC-equivalent winding voltage, √1.5 · V_bus, shape (6,), in [V] (inf: none)."""
        return DC_EQUIVALENT_VOLTAGE * self.V_bus

    @property
    def P_idle(self) -> FloatArray:
        """Power each axis draws servo-on whatever it does, P_standby + P_brake, (6,), in [W]."""
        return self.P_standby + self.P_brake

    @property
    def electrical_time_constant(self) -> FloatArray:
        """L / R, shape (6,), in [s] (3.3 ms for Table A4)."""
        return self.L / self.R

    def with_overrides(self, **values: Any) -> MotorParameters:
        """A copy with some parameters replaced (each a number or one number per joint)."""
        unknown = sorted(set(values) - {f.name for f in fields(self)})
        if unknown:
            allowed = ", ".join(f.name for f in fields(self))
            raise ScenarioError(
                f"unknown motor parameter(s) {', '.join(unknown)}; allowed: {allowed}"
            )
        given = {k: v for k, v in values.items() if v is not None}
        # one number is repeated on every joint of this drive train; a list has one per joint
        n = self.joints
        given = {k: _joint_array(k, v, rule=_RULES[k], joints=n) for k, v in given.items()}
        return replace(self, **given)

    def to_dict(self) -> dict[str, list[float]]:
        """Plain-JSON view, one list of n (one value per joint) per parameter."""
        return {f.name: getattr(self, f.name).tolist() for f in fields(self)}


def _same_on_every_joint(value: float) -> FloatArray:
    """One value for each of the six joints, shape (6,)."""
    return np.full(6, value)


def table_a4() -> MotorParameters:
    """Table A4 of the paper, the same motor and gear on every joint.

    R = 0.03 Ω, L = 0.1 mH, K_b = 7 mV/rpm, K_m = 0.0674 N·m/A, J_a = 0.09847 kg·m²,
    J_g = 0.05 kg·m², B_m = 0.06 N·m·s/rad, r = 200. The paper gives no Coulomb friction
    (tau_c = 0) and no ratings (every limit inf). Not physical: r² J_m = 5 939 kg·m² per joint
    swamps the arm and copper loss is about 99 % of every move (erratum 7c, docs/energy.md).
    """
    joints = _same_on_every_joint
    return MotorParameters(
        R=joints(0.03),
        L=joints(0.1e-3),
        K_b=joints(7e-3 / RPM),
        K_m=joints(0.0674),
        J_a=joints(0.09847),
        J_g=joints(0.05),
        B_m=joints(0.06),
        r=joints(200.0),
    )


def irb4600() -> MotorParameters:
    """A plausible drive train of the IRB 4600-45/2.05, per joint (not ABB's data).

    ABB publishes no motor, gear or friction data for the IRB 4600. These values are a coherent
    design from public datasheets of comparable parts (Yaskawa SGM7A/SGMSH servo motors re-wound
    for a 560 V bus, Nabtesco RV gear ratios); docs/energy.md, "The irb4600 drive train", gives the
    source or derivation of each value and the consistency checks (axis speed, holding torque and
    current, reflected inertia). K_b = K_m in SI (ideal machine, DC-equivalent of a PMSM with R and
    L three times the phase values).

    ========  ======================================  ==========  ==========================
    field     J1 .. J6                                unit        status
    ========  ======================================  ==========  ==========================
    R         0.895 0.389 1.279 6.61 6.61 6.61        Ω           derived (τ_m K_m² / J)
    L         12.6 5.71 16.6 46.9 46.9 46.9 (·1e-3)   H           derived (R · datasheet L/R)
    K_b       = K_m                                   V·s/rad     derived
    K_m       1.15 0.90 1.10 1.15 1.15 1.15           N·m/A       derived (winding for 560 V)
    J_a       1.18 1.45 0.92 0.199 0.199 0.199 (e-3)  kg·m²       datasheet (J4–J6 estimate)
    J_g       0.295 0.362 0.230 0.03 0.03 0.03 (e-3)  kg·m²       estimate (25 % / 15 % of J_a)
    B_m       9.67 9.51 7.13 2.33 2.33 2.31 (e-4)     N·m·s/rad   estimate (4 % rule)
    r         145 185 153 100 100 70                  –           estimate (RV ratios)
    tau_c     0.321 0.403 0.250 0.0763 (J4–J6)        N·m         estimate (3 % rule)
    T_rated   12.6 15.8 9.8 3.18 3.18 3.18            N·m         datasheet
    T_peak    37.8 47.6 29.4 9.54 9.54 9.54           N·m         datasheet
    I_peak    32.9 52.9 26.7 8.3 8.3 8.3              A           derived (T_peak / K_m)
    n_rated   3000 rpm on every joint                 rad/s       datasheet
    n_max     6000 6000 6000 5000 5000 5000 rpm       rad/s       datasheet
    V_bus     560                                     V           estimate (400 V AC mains)
    eta       0.80 0.80 0.80 0.75 0.75 0.75           –           estimate (RV) / catalogue
    P_standby 20 on every axis                        W           catalogue (servo amplifier)
    P_brake   10 on every axis                        W           datasheet (J4–J6 estimate)
    ========  ======================================  ==========  ==========================

    R is the datasheets' own: the motor constant k_m² = K_m² / R of a frame is J / τ_m, its
    rotor inertia over its mechanical ("inertia") time constant, whatever the winding
    (Yaskawa SGMSH-40/50/30/10: τ_m = 0.65 / 0.59 / 0.74 / 0.87 ms with J = 9.60 / 12.3 / 7.00
    / 1.74·10⁻⁴ kg·m²), so R = τ_m K_m² / J for the 560 V winding; L = R τ_e with the same
    frames' inductive time constants 14.1 / 14.7 / 13.0 / 7.1 ms.
    docs/notes/irb4600-drive-train.md has the sources.
    """
    return MotorParameters(
        R=np.array([0.895, 0.389, 1.279, 6.61, 6.61, 6.61]),
        L=np.array([12.6e-3, 5.71e-3, 16.6e-3, 46.9e-3, 46.9e-3, 46.9e-3]),
        K_b=np.array([1.15, 0.90, 1.10, 1.15, 1.15, 1.15]),
        K_m=np.array([1.15, 0.90, 1.10, 1.15, 1.15, 1.15]),
        J_a=np.array([1.18e-3, 1.45e-3, 0.92e-3, 1.99e-4, 1.99e-4, 1.99e-4]),
        J_g=np.array([2.95e-4, 3.62e-4, 2.30e-4, 3.0e-5, 3.0e-5, 3.0e-5]),
        B_m=np.array([9.67e-4, 9.51e-4, 7.13e-4, 2.33e-4, 2.33e-4, 2.31e-4]),
        r=np.array([145.0, 185.0, 153.0, 100.0, 100.0, 70.0]),
        tau_c=np.array([0.321, 0.403, 0.250, 0.0763, 0.0763, 0.0763]),
        T_rated=np.array([12.6, 15.8, 9.8, 3.18, 3.18, 3.18]),
        T_peak=np.array([37.8, 47.6, 29.4, 9.54, 9.54, 9.54]),
        I_peak=np.array([32.9, 52.9, 26.7, 8.3, 8.3, 8.3]),
        n_rated=np.full(6, 3000.0 * RPM),
        n_max=np.array([6000.0, 6000.0, 6000.0, 5000.0, 5000.0, 5000.0]) * RPM,
        V_bus=np.full(6, 560.0),
        eta=np.array([0.80, 0.80, 0.80, 0.75, 0.75, 0.75]),
        P_standby=np.full(6, 20.0),
        P_brake=np.full(6, 10.0),
    )


#: Bus voltage of the UR arms' joint drives, in [V] (the CB-series controller feeds the arm
#: 48 V DC).
UR_BUS_V = 48.0
#: Gear ratio of a UR joint, a strain-wave gear (an estimate: the catalogue ratio 100).
UR_GEAR_RATIO = 100.0


def _strain_wave_drive(
    effort: ArrayLike, velocity: ArrayLike, K_m: ArrayLike, *, r: float = UR_GEAR_RATIO
) -> MotorParameters:
    """A 48 V cobot drive train designed from the URDF's joint ratings (docs/energy.md).

    Args:
        effort: The rated joint torque T_rated · r, shape (n,), in [N·m] (the UR URDFs' effort
            limits, the Panda's published torque limits).
        velocity: The URDF's joint speed limits q̇_max, shape (n,), in [rad/s].
        K_m: Torque constant, wound so that the peak line-to-line back-emf at q̇_max,
            (√6/3) K_m r q̇_max, stays below 0.8 V_bus; shape (n,), in [N·m/A].
        r: Gear ratio.

    The rest follows the rules of the irb4600 preset: T_peak = 2 T_rated, J_a from the power law
    J_a = 1.99e-4 (T_rated / 3.18)^1.29 kg·m² through the two Yaskawa rows of the irb4600 preset,
    J_g = 10 % of J_a (a wave generator), R = K_m² / k_m² with k_m² = T_rated^1.4 / 40,
    L = R · 2 ms, B_m = 4 % and tau_c = 3 % of the rated joint torque (at q̇_max for B_m),
    moved to the motor side.
    """
    effort = np.asarray(effort, dtype=float)
    velocity = np.asarray(velocity, dtype=float)
    k_m = np.asarray(K_m, dtype=float)
    t_rated = effort / r
    resistance = k_m**2 / (t_rated**1.4 / 40.0)
    j_a = 1.99e-4 * (t_rated / 3.18) ** 1.29
    return MotorParameters(
        R=resistance,
        L=resistance * 2e-3,
        K_b=k_m,
        K_m=k_m,
        J_a=j_a,
        J_g=0.10 * j_a,
        B_m=0.04 * effort / velocity / r**2,
        r=np.full(effort.size, r),
        tau_c=0.03 * effort / r,
        T_rated=t_rated,
        T_peak=2.0 * t_rated,
        I_peak=2.0 * t_rated / k_m,
        n_rated=np.full(effort.size, 3000.0 * RPM),
        n_max=np.full(effort.size, 5000.0 * RPM),
        V_bus=np.full(effort.size, UR_BUS_V),
    )


def ur5() -> MotorParameters:
    """A plausible drive train of the UR5 (CB series), per joint (not Universal Robots' data).

    Joint ratings from example-robot-data's ``ur5_robot.urdf`` (efforts 150, 150, 150, 28, 28,
    28 N·m; speeds 3.15, 3.15, 3.15, 3.2, 3.2, 3.2 rad/s), K_m = 0.13 N·m/A on every joint (the
    48 V winding rule), the rest by :func:`_strain_wave_drive`. docs/energy.md has the checks.
    """
    return _strain_wave_drive(
        effort=[150.0, 150.0, 150.0, 28.0, 28.0, 28.0],
        velocity=[3.15, 3.15, 3.15, 3.2, 3.2, 3.2],
        K_m=np.full(6, 0.13),
    )


def ur10() -> MotorParameters:
    """A plausible drive train of the UR10 (CB series), per joint (not Universal Robots' data).

    Joint ratings from example-robot-data's ``ur10_robot.urdf`` (efforts 330, 330, 150, 54, 54,
    54 N·m; speeds 2.16, 2.16, 3.15, 3.2, 3.2, 3.2 rad/s), K_m = 0.19 N·m/A on joints 1–2 and
    0.13 N·m/A on the others (the 48 V winding rule), the rest by :func:`_strain_wave_drive`.
    """
    return _strain_wave_drive(
        effort=[330.0, 330.0, 150.0, 54.0, 54.0, 54.0],
        velocity=[2.16, 2.16, 3.15, 3.2, 3.2, 3.2],
        K_m=[0.19, 0.19, 0.13, 0.13, 0.13, 0.13],
    )


#: The Panda's published joint torque limits τ_max, in [N·m] (Franka's "Robot and interface
#: specifications", FCI documentation; also the ``effort`` of example-robot-data's panda.urdf).
PANDA_TORQUE_MAX = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
#: The Panda's published joint speed limits q̇_max, in [rad/s] (same sources).
PANDA_SPEED_MAX = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)


def panda() -> MotorParameters:
    """A plausible drive train of the Franka Emika Panda, seven joints (not Franka's data).

    Franka publishes the joint torque limits τ_max (87 N·m on joints 1–4, 12 N·m on 5–7), the
    speed limits (2.175 and 2.61 rad/s), the acceleration limits and a 48 V DC supply of the arm,
    but no motor or gear data. τ_max is read as the rated (continuous) joint torque r · T_rated,
    as the UR URDFs' efforts are: the arm holds its rated 3 kg in every pose, which needs 79 N·m
    on joint 2 (check (c); reading τ_max as the peak, with half of it rated, gives 1.8 × the
    rated current there, docs/arms.md). K_m = 0.19 N·m/A on joints 1–4 and 0.14 N·m/A on 5–7
    (the 48 V winding rule, and K_b r q̇_max + R I_rated within √1.5 · 48 V); the gear ratio is
    an estimate (strain-wave gear, 100). The rest by :func:`_strain_wave_drive`.
    """
    return _strain_wave_drive(
        effort=list(PANDA_TORQUE_MAX),
        velocity=list(PANDA_SPEED_MAX),
        K_m=[0.19, 0.19, 0.19, 0.19, 0.14, 0.14, 0.14],
    )


#: Named motor presets a scenario can start from (``energy.motors.preset``).
MOTOR_PRESETS: dict[MotorPreset, Callable[[], MotorParameters]] = {
    MotorPreset.TABLE_A4: table_a4,
    MotorPreset.IRB4600: irb4600,
    MotorPreset.UR5: ur5,
    MotorPreset.UR10: ur10,
    MotorPreset.PANDA: panda,
}
