"""The ``robot``, ``space`` and ``energy`` sections: the arms, the camera and the energy budget."""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import ConfigDict, Field, field_validator

from etsearch.choices import MotorPreset, RobotModel
from etsearch.config.section import Section, in_section
from etsearch.dynamics.drive_train import DriveTrainCheck, check_drive_train, check_holding
from etsearch.dynamics.energy import EnergySettings
from etsearch.errors import ScenarioError
from etsearch.robot.arms import arm_spec
from etsearch.robot.camera import ZED2_RESOLUTIONS
from etsearch.robot.motors import MOTOR_PRESETS, PHYSICAL_RANGES, MotorParameters
from etsearch.robot.space import SpaceSettings
from etsearch.settings import describe_fields

__all__ = [
    "EnergyBudget",
    "EnergyConfig",
    "JointValues",
    "MotorsConfig",
    "RobotConfig",
    "SpaceConfig",
    "check_arm_drives",
]


class RobotConfig(Section):
    """The arms and the camera.

    Attributes:
        model: The camera arm (and the tool arm of its cell): ``"irb4600"`` (ABB IRB
            4600-45/2.05, the paper's, with section 5's closed form), ``"ur5"``, ``"ur10"``
            (Universal Robots) or ``"panda"`` (Franka Emika), from example-robot-data with the
            numerical operational space (:mod:`etsearch.robot.arm_cell`; ``etsearch robots``).
        camera: Camera model; only ``"zed2"`` exists.
        resolution: Image size (width, height) in [px]; one of the Zed 2's modes.
    """

    model: Annotated[RobotModel, Field(strict=False)] = RobotModel.IRB4600
    camera: Literal["zed2"] = "zed2"
    resolution: Annotated[
        tuple[int, int],
        Field(json_schema_extra={"enum": [list(mode) for mode in ZED2_RESOLUTIONS]}),
    ] = (1920, 1080)

    @field_validator("resolution")
    @classmethod
    def _known_resolution(cls, value: tuple[int, int]) -> tuple[int, int]:
        if tuple(value) not in ZED2_RESOLUTIONS:
            modes = ", ".join(f"[{w}, {h}]" for w, h in ZED2_RESOLUTIONS)
            raise ValueError(f"must be one of the Zed 2 modes {modes}")
        return value


#: The ``space`` section: the domain's own settings (:class:`etsearch.robot.space.SpaceSettings`).
SpaceConfig = SpaceSettings


#: One number for every joint, or one per joint (6, or 7 for the Panda).
JointValues = (
    float
    | tuple[float, float, float, float, float, float]
    | tuple[float, float, float, float, float, float, float]
)


def check_arm_drives(
    robot: RobotModel, motors: MotorParameters, payload_kg: float | None = None
) -> DriveTrainCheck:
    """Checks (a)–(d) of :mod:`etsearch.dynamics.drive_train` on the camera arm ``robot``.

    The IRB 4600's are :func:`~etsearch.dynamics.drive_train.check_drive_train`'s, every
    other arm's :func:`~etsearch.dynamics.arm_drive_train.check_arm_drive_train`'s (Pinocchio,
    imported on use), as for the holding check of :meth:`MotorsConfig.parameters`.

    Args:
        robot: A ``robot.model``.
        motors: Its drive train.
        payload_kg: Point payload at the flange, in [kg]; the arm's rated payload by default.
    """
    name = str(robot)  # the plain name the robot and dynamics packages take
    payload = arm_spec(name).payload_kg if payload_kg is None else float(payload_kg)
    if arm_spec(name).urdf is None:
        return check_drive_train(motors, payload_kg=payload)
    from etsearch.dynamics.arm_drive_train import check_arm_drive_train

    return check_arm_drive_train(name, motors, payload_kg=payload)


#: The motor parameters that may be ``.inf`` (no rating): their range has no upper bound in the
#: JSON Schema, which cannot express an infinity.
_RATINGS = frozenset({"T_rated", "T_peak", "I_peak", "n_rated", "n_max", "V_bus"})


def _motor_ranges(schema: dict[str, Any], cls: type) -> None:
    """The motor fields' descriptions, units and physical ranges in the JSON Schema.

    The descriptions and units as for every section (:func:`~etsearch.settings.describe_fields`),
    and :data:`~etsearch.robot.motors.PHYSICAL_RANGES` on every number of the motor fields.
    """
    describe_fields(schema, cls)

    def bound(node: Any, low: float, high: float | None) -> None:
        if isinstance(node, dict):
            if node.get("type") == "number":
                node["minimum"] = low
                if high is not None:
                    node["maximum"] = high
            for child in node.values():
                bound(child, low, high)
        elif isinstance(node, list):
            for child in node:
                bound(child, low, high)

    for name, prop in schema.get("properties", {}).items():
        if name in PHYSICAL_RANGES:
            low, high = PHYSICAL_RANGES[name]
            bound(prop, low, None if name in _RATINGS else high)


class MotorsConfig(Section):
    """Motor and gear parameters of the joint drives (a preset and overrides).

    Every field but ``preset`` is optional: one number for all joints, or a list of one per
    joint (six; seven for the Panda). Units:
    R [Ω], L [H], K_b [V·s/rad], K_m [N·m/A], J_a and J_g [kg·m², motor side], B_m
    [N·m·s/rad, motor side], r [-], tau_c, T_rated and T_peak [N·m, motor side], I_peak [A],
    n_rated and n_max [rad/s, motor shaft], V_bus [V], eta [-, in (0, 1]], P_standby and
    P_brake [W].

    The fields but ``preset`` are those of :class:`~etsearch.robot.motors.MotorParameters`,
    which holds the rules; this section only names the preset and the overrides. Beyond those
    rules, the resolved peak torque and peak current must hold the camera arm up in every pose
    (:func:`etsearch.dynamics.drive_train.holding_torque`).

    Attributes:
        preset: Starting point; ``"irb4600"`` (the default: a plausible IRB 4600 drive train,
            docs/energy.md) or ``"table_a4"`` (the paper's Table A4 on every joint, not
            physical; the paper's experiments use it) for the IRB 4600; ``"ur5"``, ``"ur10"``,
            ``"panda"`` for those arms (estimates, docs/arms.md). Each arm takes only its own
            preset (the IRB 4600 also ``table_a4``).
    """

    model_config = ConfigDict(json_schema_extra=_motor_ranges)
    #: The fields' descriptions and units come from MotorParameters' docstring.
    field_docs_from: ClassVar[tuple[type, ...]] = (MotorParameters,)

    preset: MotorPreset = MotorPreset.IRB4600
    R: JointValues | None = None
    L: JointValues | None = None
    K_b: JointValues | None = None
    K_m: JointValues | None = None
    J_a: JointValues | None = None
    J_g: JointValues | None = None
    B_m: JointValues | None = None
    r: JointValues | None = None
    tau_c: JointValues | None = None
    T_rated: JointValues | None = None
    T_peak: JointValues | None = None
    I_peak: JointValues | None = None
    n_rated: JointValues | None = None
    n_max: JointValues | None = None
    V_bus: JointValues | None = None
    eta: JointValues | None = None
    P_standby: JointValues | None = None
    P_brake: JointValues | None = None

    def parameters(self, robot: RobotModel = RobotModel.IRB4600) -> MotorParameters:
        """The resolved per-joint parameters of the camera arm ``robot``.

        Raises:
            ScenarioError: A preset of another arm (``energy.motors.preset``), an override that
                breaks a rule of MotorParameters (``energy.motors.R``), or a peak torque or
                current that cannot hold the camera arm up (``energy.motors.T_peak``,
                ``energy.motors.I_peak``).
        """
        name = str(robot)  # the plain name the robot and dynamics packages take
        spec = arm_spec(name)
        allowed = [str(spec.motor_preset)] if spec.motor_preset else []
        if spec.urdf is None:
            allowed.append(str(MotorPreset.TABLE_A4))
        if str(self.preset) not in allowed:
            raise ScenarioError(
                f"energy.motors.preset = {str(self.preset)!r} is not a drive train of "
                f"robot.model {name!r}; choose {' or '.join(allowed) or 'none (no preset yet)'}",
                field="energy.motors.preset",
            )
        base = MOTOR_PRESETS[self.preset]()
        overrides = {k: getattr(self, k) for k in type(self).model_fields if k != "preset"}
        try:
            motors = base.with_overrides(**{k: v for k, v in overrides.items() if v is not None})
            if spec.urdf is None:
                check_holding(motors)
            else:
                from etsearch.dynamics.arm_drive_train import check_arm_holding

                check_arm_holding(name, motors)
        except ScenarioError as exc:
            raise in_section("energy.motors", exc) from exc
        return motors


#: Largest energy budget E_bound (and E_T), in [J]: 10⁹ J, 280 kWh, far beyond any cell's
#: budget for moving a camera (the paper's largest is 2·10⁷ J). Beyond it the energy left,
#: E_bound minus moves of a few J, loses the moves to rounding (10³⁰⁰ J reported 0 J used).
MAX_BUDGET_J = 1.0e9


class EnergyBudget(Section):
    """The energy a search may spend (section 4.2).

    Attributes:
        e_bound: Energy available for moving the camera, E_bound, in [J], in [0, 10⁹] (10⁴ J:
            about 150 moves of 8 cm under the default irb4600 drive train; docs/search.md).
        e_threshold: Threshold E_T below which the search keeps a way back, in [J], in
            [0, 10⁹].
    """

    e_bound: Annotated[float, Field(ge=0.0, le=MAX_BUDGET_J)] = 1.0e4
    e_threshold: Annotated[float, Field(ge=0.0, le=MAX_BUDGET_J)] = 3.0e3


class EnergyConfig(EnergySettings, EnergyBudget):
    """The ``energy`` section: the budget, the motor-energy model and the motors (section 4.4).

    The keys are, in this order, those of :class:`EnergyBudget`, those of
    :class:`~etsearch.dynamics.energy.EnergySettings` (which holds their defaults and rules),
    ``motors`` and ``online_correction`` (not the energy model's: what the search does with
    measured moves, so the energy rows and their cache do not depend on it).

    Attributes:
        motors: Per-joint motor and gear parameters.
        online_correction: Let every measured move (MuJoCo backend) correct the planner's energy
            model, so later decisions price moves with the corrected model
            (:mod:`etsearch.dynamics.correction`); off by default (beyond the paper).
    """

    motors: MotorsConfig = MotorsConfig()
    online_correction: bool = False

    def settings(self) -> EnergySettings:
        """The energy model's settings (this section without the budget and the motors)."""
        return EnergySettings(**{k: getattr(self, k) for k in EnergySettings.model_fields})
