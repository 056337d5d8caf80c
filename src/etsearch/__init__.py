"""etsearch: energy-aware camera location search for automated manufacturing.

A MuJoCo/Pinocchio testbed for the paper "Energy Aware Camera Location Search Algorithm for
Increasing Precision of Observation in Automated Manufacturing" (Li and Assadian).

Importing etsearch sets ``MUJOCO_GL=egl`` when no display is available and the variable is not
already set, so that offscreen rendering works on headless machines.
"""

from __future__ import annotations

import os as _os

if not _os.environ.get("DISPLAY") and "MUJOCO_GL" not in _os.environ:
    _os.environ["MUJOCO_GL"] = "egl"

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
    DenoiseError,
    EtsearchError,
    ExecutorError,
    ImageError,
    ModelError,
    PlotInputError,
    RecordingError,
    RenderError,
    ScenarioError,
    SensorError,
    UnreachableError,
)
from etsearch.robot.arms import ARMS, load_arm_mujoco, load_arm_pinocchio, robot_info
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
from etsearch.robot.numerical_space import (
    NumericalNodeGrid,
    ToolArmEnvelope,
    ViewCone,
    build_numerical_nodes,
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
    "ARMS",
    "CAMERA_DOWN_ROTATION",
    "IRB4600",
    "ZED2_RESOLUTIONS",
    "ArgumentError",
    "CacheError",
    "DenoiseError",
    "EtsearchError",
    "ExecutorError",
    "IKSolutions",
    "ImageError",
    "ModelError",
    "NodeGrid",
    "NumericalNodeGrid",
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
    "ToolArmEnvelope",
    "UnreachableError",
    "ViewCone",
    "__version__",
    "arm_xml",
    "build_nodes",
    "build_numerical_nodes",
    "camera_flange_pose",
    "compute_geometry",
    "fk",
    "fk_nsad",
    "ik",
    "ik_batch",
    "load_arm_mujoco",
    "load_arm_pinocchio",
    "load_mujoco_arm",
    "load_pinocchio_arm",
    "load_scenario",
    "model_path",
    "models_dir",
    "nsa_from_rotation",
    "parse_scenario",
    "robot_info",
    "rotation_from_nsa",
    "scenario_path",
    "scenarios_dir",
]
