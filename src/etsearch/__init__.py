"""etsearch: energy-aware camera location search for automated manufacturing.

A MuJoCo/Pinocchio testbed for the paper "Energy Aware Camera Location Search Algorithm for
Increasing Precision of Observation in Automated Manufacturing" (Li and Assadian).

Importing etsearch sets ``MUJOCO_GL=egl`` when no display is available and the variable is not
already set, so that offscreen rendering works on headless machines.
"""

from __future__ import annotations

from etsearch import glenv as _glenv

_glenv.prepare()  # before anything imports mujoco

# ruff: noqa: E402 (the imports below must follow glenv.prepare())
from etsearch._version import __version__
from etsearch.assets import (
    arm_xml,
    load_mujoco_arm,
    load_pinocchio_arm,
    model_path,
    models_dir,
    scenario_path,
    scenarios_dir,
)
from etsearch.config.scenario import Scenario, load_scenario, parse_scenario
from etsearch.errors import (
    ArgumentError,
    CacheError,
    CacheWarning,
    DenoiseError,
    EtsearchError,
    EtsearchWarning,
    ExecutorError,
    ImageError,
    Interrupted,
    ModelError,
    PlotInputError,
    RecordingError,
    RenderError,
    ScenarioError,
    SensorError,
    UnreachableError,
)
from etsearch.robot.camera import ZED2_RESOLUTIONS, StereoCamera
from etsearch.robot.kinematics import (
    IRB4600,
    IKSolutions,
    Pose,
    fk,
    fk_nsad,
    ik,
    ik_batch,
    nsa_from_rotation,
    rotation_from_nsa,
)
from etsearch.robot.space import (
    CAMERA_DOWN_ROTATION,
    NodeGrid,
    SpaceGeometry,
    SpaceParameters,
    build_nodes,
    camera_flange_pose,
    compute_geometry,
)

__all__ = [
    "CAMERA_DOWN_ROTATION",
    "IRB4600",
    "ZED2_RESOLUTIONS",
    "ArgumentError",
    "CacheError",
    "CacheWarning",
    "DenoiseError",
    "EtsearchError",
    "EtsearchWarning",
    "ExecutorError",
    "IKSolutions",
    "ImageError",
    "Interrupted",
    "ModelError",
    "NodeGrid",
    "PlotInputError",
    "Pose",
    "RecordingError",
    "RenderError",
    "Scenario",
    "ScenarioError",
    "SensorError",
    "SpaceGeometry",
    "SpaceParameters",
    "StereoCamera",
    "UnreachableError",
    "__version__",
    "arm_xml",
    "build_nodes",
    "camera_flange_pose",
    "compute_geometry",
    "fk",
    "fk_nsad",
    "ik",
    "ik_batch",
    "load_mujoco_arm",
    "load_pinocchio_arm",
    "load_scenario",
    "model_path",
    "models_dir",
    "nsa_from_rotation",
    "parse_scenario",
    "rotation_from_nsa",
    "scenario_path",
    "scenarios_dir",
]
