"""DC motors and gears of the six joints: Table A4 of the paper and a physical IRB 4600 preset.

Every parameter is per joint (shape (6,)). Table A4 gives one value for all joints, which is the
``table_a4`` preset; it is not physical (reflected through r = 200 the rotor inertia swamps the
arm and copper loss is 99 % of every move, erratum 7c). ``irb4600`` is a plausible per-joint drive
train built from public datasheets of comparable parts (docs/energy.md, "The irb4600 drive
train"). Units are SI throughout: Table A4's back-emf constant of 7 mV/rpm is 0.0668 V·s/rad
(erratum 8), its "damping ratio" B_m is read as a viscous damping coefficient on the motor shaft
in N·m·s/rad, and J_a, J_g are motor-side inertias in kg·m². Motor speeds are in rad/s.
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
    "MOTOR_PRESETS",
    "RPM",
    "UR_BUS_V",
    "UR_GEAR_RATIO",
    "MotorParameters",
    "irb4600",
    "table_a4",
    "ur5",
    "ur10",
]

#: One revolution per minute, in [rad/s].
RPM = 2.0 * math.pi / 60.0

FloatArray = NDArray[np.float64]


#: The rule each parameter obeys: finite and > 0, finite and >= 0, or > 0 with inf allowed.
_POSITIVE, _NON_NEGATIVE, _LIMIT = "> 0", ">= 0", "> 0 (inf: no rating)"


def _joint_array(name: str, value: ArrayLike, *, rule: str) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(6, float(arr))
    if arr.shape != (6,):
        raise ScenarioError(
            f"{name} must be one number or a list of 6 (one per joint); got shape {arr.shape}",
            field=name,
        )
    if rule == _LIMIT:
        bad = np.isnan(arr) | (arr <= 0.0)
        allowed = "> 0 (inf for no rating)"
    else:
        bad = ~np.isfinite(arr) | ((arr <= 0.0) if rule == _POSITIVE else (arr < 0.0))
        allowed = f"finite and {rule}"
    if bad.any():
        raise ScenarioError(f"{name} = {arr.tolist()}: every value must be {allowed}", field=name)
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
}


@dataclass(frozen=True, eq=False)
class MotorParameters:
    """Armature circuit, rotor and gear of each joint's drive.

    Attributes:
        R: Armature resistance, shape (6,), in [Ω].
        L: Armature inductance, shape (6,), in [H].
        K_b: Back-emf constant, shape (6,), in [V·s/rad].
        K_m: Torque constant, shape (6,), in [N·m/A].
        J_a: Armature (rotor) inertia on the motor shaft, shape (6,), in [kg·m²].
        J_g: Gear inertia on the motor shaft, shape (6,), in [kg·m²].
        B_m: Viscous damping on the motor shaft, shape (6,), in [N·m·s/rad].
        r: Gear ratio (motor turns per joint turn), shape (6,), dimensionless.
        tau_c: Coulomb friction torque on the motor shaft, shape (6,), in [N·m], >= 0.
        T_rated: Rated (continuous) motor torque, shape (6,), in [N·m], > 0 (inf: no rating).
        T_peak: Peak motor torque, shape (6,), in [N·m], > 0 and >= T_rated (inf: no rating).
        I_peak: Peak motor current, shape (6,), in [A], > 0 (inf: no rating).
        n_rated: Rated motor speed, shape (6,), in [rad/s], > 0 (inf: no rating).
        n_max: Maximum motor speed, shape (6,), in [rad/s], > 0 and >= n_rated (inf: no rating).
        V_bus: DC bus voltage of the drive, shape (6,), in [V], > 0 (inf: no rating).

    The eight fields up to ``r`` are the paper's (eqs. 23–24, Table A4); the limits default to
    inf (no rating) and ``tau_c`` to 0, so ``MotorParameters(R=..., ..., r=...)`` still works.
    """

    R: FloatArray
    L: FloatArray
    K_b: FloatArray
    K_m: FloatArray
    J_a: FloatArray
    J_g: FloatArray
    B_m: FloatArray
    r: FloatArray
    tau_c: FloatArray = field(default_factory=lambda: np.zeros(6))
    T_rated: FloatArray = field(default_factory=lambda: np.full(6, np.inf))
    T_peak: FloatArray = field(default_factory=lambda: np.full(6, np.inf))
    I_peak: FloatArray = field(default_factory=lambda: np.full(6, np.inf))
    n_rated: FloatArray = field(default_factory=lambda: np.full(6, np.inf))
    n_max: FloatArray = field(default_factory=lambda: np.full(6, np.inf))
    V_bus: FloatArray = field(default_factory=lambda: np.full(6, np.inf))

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(
                self, f.name, _joint_array(f.name, getattr(self, f.name), rule=_RULES[f.name])
            )
        _not_below("T_peak", self.T_peak, "T_rated", self.T_rated)
        _not_below("n_max", self.n_max, "n_rated", self.n_rated)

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
    def electrical_time_constant(self) -> FloatArray:
        """L / R, shape (6,), in [s] (3.3 ms for Table A4)."""
        return self.L / self.R

    def with_overrides(self, **values: Any) -> MotorParameters:
        """A copy with some parameters replaced (each a number or 6 numbers)."""
        unknown = sorted(set(values) - {f.name for f in fields(self)})
        if unknown:
            allowed = ", ".join(f.name for f in fields(self))
            raise ScenarioError(
                f"unknown motor parameter(s) {', '.join(unknown)}; allowed: {allowed}"
            )
        return replace(self, **{k: v for k, v in values.items() if v is not None})

    def to_dict(self) -> dict[str, list[float]]:
        """Plain-JSON view, one list of 6 per parameter."""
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
    R         1.524 0.680 1.982 10.47 10.47 10.47     Ω           estimate (K_m² / k_m²)
    L         21.5 10.0 25.8 74.4 74.4 74.4 (·1e-3)   H           derived (R · datasheet L/R)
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
    ========  ======================================  ==========  ==========================
    """
    return MotorParameters(
        R=np.array([1.524, 0.680, 1.982, 10.47, 10.47, 10.47]),
        L=np.array([21.5e-3, 10.0e-3, 25.8e-3, 74.4e-3, 74.4e-3, 74.4e-3]),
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
        effort: The URDF's joint effort limits, taken as the rated joint torque T_rated · r,
            shape (6,), in [N·m].
        velocity: The URDF's joint speed limits q̇_max, shape (6,), in [rad/s].
        K_m: Torque constant, wound so that the peak line-to-line back-emf at q̇_max,
            (√6/3) K_m r q̇_max, stays below 0.8 V_bus; shape (6,), in [N·m/A].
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
        r=np.full(6, r),
        tau_c=0.03 * effort / r,
        T_rated=t_rated,
        T_peak=2.0 * t_rated,
        I_peak=2.0 * t_rated / k_m,
        n_rated=np.full(6, 3000.0 * RPM),
        n_max=np.full(6, 5000.0 * RPM),
        V_bus=np.full(6, UR_BUS_V),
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


#: Named motor presets a scenario can start from (``energy.motors.preset``).
MOTOR_PRESETS: dict[MotorPreset, Callable[[], MotorParameters]] = {
    MotorPreset.TABLE_A4: table_a4,
    MotorPreset.IRB4600: irb4600,
    MotorPreset.UR5: ur5,
    MotorPreset.UR10: ur10,
}
