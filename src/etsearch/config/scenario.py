"""Scenario files: YAML loaded into frozen, validated objects.

A scenario has one section per part of the testbed and a seed::

    name: paper
    seed: 0
    robot:  {model: irb4600, camera: zed2, resolution: [1920, 1080]}
    space:  {chain: paper, L_M: 2.83, grid_resolution: 0.018}
    energy: {e_bound: 12.0, e_threshold: 2.0, tau_in: 0.01, tau_delay: 0.2}
    noise:  {sigma_target: 1.0, field: {kind: gaussians, base: 8.0, terms: [...]}}
    policy: {name: paper, k_est: 5.0, k_sd: 50.0}

Validation is strict: unknown keys, wrong types (a string where a number belongs, a number where
a flag belongs), NaN or infinite values, out-of-range values and duplicate keys are all errors.
Every error is a :class:`~etsearch.errors.ScenarioError` whose one-line message names the file,
the field, the bad value and what is allowed. Section 5's own bounds are checked too: L_M must
satisfy eq. (73) and L_VT eq. (60).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, Field, ValidationError, model_validator

from etsearch.choices import Backend, LensModel, NoiseSource
from etsearch.config.lens_section import LensConfig
from etsearch.config.noise_fields import (
    FIELDS,
    GaussiansField,
    GaussianTerm,
    GridFieldConfig,
    TwoMinimumField,
)
from etsearch.config.noise_section import InterfererConfig, NoiseConfig, SensorConfig
from etsearch.config.robot_sections import (
    EnergyBudget,
    EnergyConfig,
    MotorsConfig,
    RobotConfig,
    SpaceConfig,
    check_arm_drives,
)
from etsearch.config.run_sections import (
    MismatchConfig,
    PolicyConfig,
    SceneConfig,
    SimulationConfig,
    StartConfig,
)
from etsearch.config.section import Section
from etsearch.config.yaml_files import (
    MAX_YAML_BYTES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    apply_overrides,
    parse_override,
    parse_yaml,
    read_yaml_file,
)
from etsearch.dynamics.drive_train import DriveTrainCheck
from etsearch.dynamics.energy import EnergyModel, EnergySettings
from etsearch.errors import ScenarioError
from etsearch.robot.arms import arm_spec
from etsearch.robot.camera import ZED2_FRAME_RATES_HZ, StereoCamera
from etsearch.robot.cell import CameraCell, NumericalCell, camera_cell
from etsearch.robot.motors import MotorParameters
from etsearch.robot.space import (
    NodeGrid,
    SpaceGeometry,
    SpaceParameters,
)
from etsearch.settings import error_text

if TYPE_CHECKING:
    from etsearch.robot.arm_cell import ArmCell, ArmNodes
    from etsearch.vision.lens import Lens

__all__ = [
    "FIELDS",
    "MAX_YAML_BYTES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "MIN_NODES",
    "EnergyBudget",
    "EnergyConfig",
    "GaussianTerm",
    "GaussiansField",
    "GridFieldConfig",
    "InterfererConfig",
    "MismatchConfig",
    "MotorsConfig",
    "NoiseConfig",
    "PolicyConfig",
    "RobotConfig",
    "Scenario",
    "SceneConfig",
    "SensorConfig",
    "SimulationConfig",
    "SpaceConfig",
    "StartConfig",
    "TwoMinimumField",
    "apply_overrides",
    "load_scenario",
    "parse_override",
    "parse_scenario",
    "parse_yaml",
    "read_yaml_file",
]


FloatArray = NDArray[np.float64]

#: The key of ``noise``'s discriminated union of fields: pydantic puts the union's tag after it
#: in an error's path (``noise.field.two_minimum.jitter``). A field name, not a noise source.
_UNION_KEY = "field"

#: Fewest realistic nodes a scenario's grid may have (a search needs somewhere to go).
MIN_NODES = 2


class Scenario(Section):
    """A complete, validated scenario.

    Attributes:
        name: Short identifier, used in output names.
        description: Free text.
        seed: Seed of every random draw of a run [-], >= 0.
        backend: The world ``etsearch run`` uses: ``"analytic"`` (every move costs the energy
            model's joules and every measurement comes from the noise model; the fast
            surrogate for sweeps and benchmarks) or ``"mujoco"`` (the camera arm driven through
            MuJoCo physics, every rendered frame through the noise estimator). ``--backend``
            overrides it; sweeps and ``bench policies`` always use the analytic world.
        robot, space, energy, noise, policy, scene, simulation, lens: The sections.
    """

    name: Annotated[str, Field(min_length=1)]
    description: str = ""
    seed: Annotated[int, Field(ge=0)] = 0
    backend: Backend = Backend.ANALYTIC
    robot: RobotConfig = RobotConfig()
    space: SpaceConfig = SpaceConfig()
    energy: EnergyConfig = EnergyConfig()
    noise: NoiseConfig = NoiseConfig()
    policy: PolicyConfig = PolicyConfig()
    scene: SceneConfig = SceneConfig()
    simulation: SimulationConfig = SimulationConfig()
    lens: LensConfig = LensConfig()

    @model_validator(mode="after")
    def _camera_frame_rate(self) -> Self:
        """``energy.frame_rate_hz`` must be one the Zed 2 gives at ``robot.resolution``."""
        most = ZED2_FRAME_RATES_HZ[tuple(self.robot.resolution)]  # type: ignore[index]
        if self.energy.frame_rate_hz is not None and self.energy.frame_rate_hz > most:
            w, h = self.robot.resolution
            raise ScenarioError(
                f"energy.frame_rate_hz = {self.energy.frame_rate_hz}: the Zed 2 gives at most "
                f"{most:g} fps at robot.resolution [{w}, {h}]",
                field="energy.frame_rate_hz",
            )
        return self

    @property
    def render_headroom(self) -> float:
        """The factor the cell's lights are divided by for rendering (``scene.render_headroom``).

        It applies to the sensor model's frames (``noise.source: sensor``), whose sensor
        multiplies it back; the ``field`` noise is added to the rendered frame as it is, so
        there it is 1.
        """
        if self.noise.source == NoiseSource.SENSOR:
            return float(self.scene.render_headroom)
        return 1.0

    def lenses(self, scale: float = 1.0) -> dict[str, Lens]:
        """Each eye's lens on the rig's frame, or none (``lens.model: none``).

        Args:
            scale: The frame's resolution as a fraction of ``robot.resolution`` (the
                estimator's reduced frame): the intrinsics scale with it, the distortion of
                normalised points does not.
        """
        from etsearch.vision.stereo import StereoRig

        if self.lens.model == LensModel.NONE:
            return {}
        camera = self.camera()
        rig = StereoRig.from_sensor(
            focal_length_m=camera.focal_length,
            sensor_width_m=camera.sensor_width,
            sensor_height_m=camera.sensor_height,
            resolution=camera.resolution,
            baseline_m=camera.baseline,
        )
        return {eye: self.lens.lens(rig, eye, scale) for eye in ("left", "right")}

    def camera(self) -> StereoCamera:
        """The stereo camera at the scenario's resolution."""
        return StereoCamera(resolution=self.robot.resolution)

    def marker_position(self) -> FloatArray:
        """The marker M = (L_M, 0, 0) in the visual-system frame, in [m]."""
        return np.array([float(self.space.L_M), 0.0, 0.0])

    def space_parameters(self) -> SpaceParameters:
        """Inputs of section 5 for :func:`etsearch.robot.space.compute_geometry`."""
        return SpaceParameters(**dict(self.space), camera=self.camera())

    def cell(self) -> CameraCell:
        """The camera cell the scenario describes (:mod:`etsearch.robot.cell`).

        The IRB 4600's is section 5's closed form (:class:`~etsearch.robot.cell.ClosedFormCell`);
        every other arm's is numerical (:class:`~etsearch.robot.cell.NumericalCell`).
        """
        return camera_cell(str(self.robot.model), self.space, self.camera())

    @property
    def closed_form(self) -> bool:
        """Whether the camera arm is the IRB 4600, with section 5's closed-form space and cell."""
        return arm_spec(self.robot.model).urdf is None

    def geometry(self) -> SpaceGeometry:
        """The derived geometry of section 5 (the IRB 4600's closed form).

        Raises:
            ScenarioError: ``space.L_VT`` below eq. (60) or ``space.L_M`` outside eq. (73), or a
                camera arm other than the IRB 4600 (``robot.model``: its cell is
                :meth:`arm_nodes`' numerical one).
        """
        geometry = self.cell().geometry()
        if geometry is None:
            raise ScenarioError(
                f"robot.model {str(self.robot.model)!r}: section 5's closed-form geometry is the "
                "IRB 4600's; this arm has the numerical cell (Scenario.arm_nodes, "
                "Scenario.cell_layout)",
                field="robot.model",
            )
        return geometry

    def cell_layout(self) -> SpaceGeometry | ArmCell:
        """Where the arms and the marker stand, what the MuJoCo cell is composed from.

        Section 5's geometry for the IRB 4600, the numerical cell
        (:class:`~etsearch.robot.arm_cell.ArmCell`) for every other arm
        (:func:`etsearch.sim.cell.build_cell` takes either).
        """
        return self.cell().layout()

    def arm_nodes(self) -> ArmNodes:
        """The numerical cell, nodes and configurations of a camera arm other than the IRB 4600.

        Raises:
            ScenarioError: The arm cannot carry the camera (``robot.model``), the tool arm
                cannot reach the marker (``space.L_M``), or the IRB 4600 (closed form).
            UnreachableError: No realistic node; the message says which check emptied the set.
        """
        cell = self.cell()
        if not isinstance(cell, NumericalCell):
            raise ScenarioError(
                "robot.model 'irb4600' has section 5's closed-form cell (Scenario.nodes)",
                field="robot.model",
            )
        return cell.arm_nodes()

    def nodes(self) -> NodeGrid:
        """The node grid at ``space.grid_resolution``, ideal and realistic.

        The IRB 4600's is section 5's closed form; every other arm's is numerical
        (:meth:`arm_nodes`; its ``positions`` are the candidates in the view cone).

        Raises:
            ScenarioError: The geometry is invalid, or ``space.grid_resolution`` is too fine
                (too many lattice points) or too coarse (fewer than :data:`MIN_NODES`
                realistic nodes).
            UnreachableError: A numerical cell without any realistic node.
        """
        nodes = self.cell().nodes()
        if nodes.nodes_realistic < MIN_NODES:
            raise ScenarioError(
                f"space.grid_resolution = {self.space.grid_resolution} m leaves "
                f"{nodes.nodes_realistic} realistic node(s); a search needs at least "
                f"{MIN_NODES}: use a finer grid",
                field="space.grid_resolution",
            )
        return nodes

    def configurations(self, nodes: NodeGrid | None = None) -> FloatArray:
        """One joint configuration per realistic node, the one every move uses.

        Args:
            nodes: The scenario's :meth:`nodes` (computed when not given).

        Returns:
            Joint angles, shape (n, nq), in [rad] (nq = 6, 7 for the Panda): the cell's
            (:meth:`etsearch.robot.cell.CameraCell.configurations`).
        """
        nodes = self.nodes() if nodes is None else nodes
        return self.cell().configurations(nodes)

    def motors(self) -> MotorParameters:
        """The camera arm's drive train (``energy.motors`` for ``robot.model``)."""
        return self.energy.motors.parameters(self.robot.model)

    def energy_settings(self) -> EnergySettings:
        """The energy model's settings, the frame rate resolved from ``robot.resolution``."""
        settings = self.energy.settings()
        if settings.frame_rate_hz is not None:
            return settings
        rate = ZED2_FRAME_RATES_HZ[tuple(self.robot.resolution)]  # type: ignore[index]
        return settings.with_overrides(frame_rate_hz=rate)

    def energy_model(self, threads: int | None = None) -> EnergyModel:
        """The motor-energy model of the camera arm, as the ``energy`` section sets it."""
        cell = self.cell()
        return EnergyModel(
            settings=self.energy_settings(),
            motors=self.motors(),
            robot=cell.joint_limits(),
            payload="camera",
            threads=threads,
            arm=cell.robot,
        )

    def check_drive_train(self, payload_kg: float | None = None) -> DriveTrainCheck:
        """Checks (a)–(d) of :mod:`etsearch.dynamics.drive_train` on the camera arm's drive train.

        Args:
            payload_kg: Point payload at the flange, in [kg]; the arm's rated payload by default.
        """
        return check_arm_drives(self.robot.model, self.motors(), payload_kg)


# --- loading ----------------------------------------------------------------------------------


def _section_model(loc: Sequence[int | str]) -> type[BaseModel] | None:
    """The model class that owns the field at ``loc`` (for listing allowed keys)."""
    model: type[BaseModel] = Scenario
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        info = model.model_fields.get(str(part))
        if info is None:
            return None
        annotation = info.annotation
        candidates = [annotation, *getattr(annotation, "__args__", ())]
        nxt = next(
            (c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None
        )
        if nxt is None:
            return None
        model = nxt
    return model


def _format_error(source: str, exc: ValidationError) -> str:
    errors = exc.errors(include_url=False)
    first = errors[0]
    raw = [p for p in first["loc"] if not (isinstance(p, str) and p.startswith("function-"))]
    # A discriminated union puts the tag in the path (noise.field.two_minimum.jitter): drop it.
    loc = [p for i, p in enumerate(raw) if not (i > 0 and raw[i - 1] == _UNION_KEY and p in FIELDS)]
    where = ".".join(str(p) for p in loc) or "(top level)"
    if first["type"] == "extra_forbidden":
        owner = _section_model(loc)
        allowed = ", ".join(owner.model_fields) if owner else "?"
        section = ".".join(str(p) for p in loc[:-1]) or "the top level"
        msg = f"unknown key {where!r}; allowed keys in {section}: {allowed}"
    else:
        cause = first.get("ctx", {}).get("error")
        whole = not loc and isinstance(cause, ScenarioError)  # a check across sections
        msg = str(cause) if whole else error_text(first, where)
    more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
    return f"{source}: {msg}{more}"


def parse_scenario(data: object, source: str = "<scenario>") -> Scenario:
    """Validate already-parsed scenario data.

    Args:
        data: The mapping read from YAML.
        source: Name used in error messages (usually the file path).

    Returns:
        The frozen scenario, with section 5's bounds checked.

    Raises:
        ScenarioError: Anything invalid, in one line naming the field.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(
            f"{source}: a scenario must be a mapping of sections, got {type(data).__name__}"
        )
    try:
        text = json.dumps(data, default=str, allow_nan=True)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{source}: cannot read the scenario values: {exc}") from exc
    try:
        scenario = Scenario.model_validate_json(text)
    except ValidationError as exc:
        raise ScenarioError(_format_error(source, exc)) from exc
    try:
        scenario.cell().check()
        scenario.motors()
        if isinstance(scenario.noise.field, GridFieldConfig):
            scenario.noise.field.build(np.random.default_rng(0))
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}", field=exc.field) from exc
    return scenario


def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Read and validate a scenario file.

    Args:
        path: The YAML file, or the name of a bundled scenario (``"paper"``; see
            :func:`etsearch.config.bundled.bundled_files`). An existing path wins over a name.
        overrides: ``section.field=value`` strings applied before validation.

    Returns:
        The frozen scenario.

    Raises:
        ScenarioError: The file is missing, unreadable, not YAML, or invalid.
    """
    from etsearch.config.bundled import FileKind, not_found_hint, resolve_file

    path = resolve_file(path, FileKind.SCENARIO)
    source = str(path)
    if not path.exists():
        raise ScenarioError(
            f"{source}: scenario file not found{not_found_hint(FileKind.SCENARIO, source)}"
        )
    data = read_yaml_file(path, "scenario")
    if data is None:
        raise ScenarioError(f"{source}: the file is empty")
    if overrides:
        if not isinstance(data, Mapping):
            raise ScenarioError(f"{source}: a scenario must be a mapping of sections")
        data = apply_overrides(data, overrides)
    _resolve_relative_files(data, path.parent)
    return parse_scenario(data, source)


def _resolve_relative_files(data: Any, base: Path) -> None:
    """Make ``noise.field.file`` absolute, relative to the scenario's folder."""
    try:
        fld = data["noise"]["field"]
    except (KeyError, TypeError):
        return
    if isinstance(fld, dict) and isinstance(fld.get("file"), str):
        file = Path(fld["file"])
        if not file.is_absolute():
            fld["file"] = str((base / file).resolve())
