"""etsearch: energy-aware camera location search for automated manufacturing.

A MuJoCo/Pinocchio testbed for the paper "Energy Aware Camera Location Search Algorithm for
Increasing Precision of Observation in Automated Manufacturing" (Li and Assadian).

Importing etsearch sets ``MUJOCO_GL=egl`` when no display is available and the variable is not
already set, so that offscreen rendering works on headless machines.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from etsearch import glenv as _glenv

_glenv.prepare()  # before anything imports mujoco

# ruff: noqa: E402 (the imports below must follow glenv.prepare())
from etsearch._version import __version__
from etsearch.errors import (
    ArgumentError,
    CacheError,
    CacheWarning,
    CheckpointError,
    DenoiseError,
    EtsearchError,
    EtsearchWarning,
    ExecutorError,
    FileError,
    ImageError,
    Interrupted,
    LensError,
    LimitError,
    ModelError,
    PlotInputError,
    PolicyError,
    RecordingError,
    RenderError,
    ScenarioError,
    SearchInterrupted,
    SensorError,
    UnreachableError,
    ViewerError,
)

if TYPE_CHECKING:
    from etsearch.assets import (
        arm_xml,
        load_mujoco_arm,
        load_pinocchio_arm,
        model_path,
        models_dir,
        scenario_path,
        scenarios_dir,
    )
    from etsearch.config.scenario import (
        Scenario,
        load_scenario,
        parse_scenario,
    )
    from etsearch.robot.arms import ARMS, load_arm_mujoco, load_arm_pinocchio, robot_info
    from etsearch.robot.camera import (
        ZED2_RESOLUTIONS,
        StereoCamera,
    )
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

#: Public name -> module that defines it; imported on first access (PEP 562), so that
#: ``import etsearch`` (and ``etsearch --help``) do not pay for NumPy-heavy modules.
_LAZY: dict[str, str] = {
    "arm_xml": "etsearch.assets",
    "load_mujoco_arm": "etsearch.assets",
    "load_pinocchio_arm": "etsearch.assets",
    "model_path": "etsearch.assets",
    "models_dir": "etsearch.assets",
    "scenario_path": "etsearch.assets",
    "scenarios_dir": "etsearch.assets",
    "Scenario": "etsearch.config.scenario",
    "load_scenario": "etsearch.config.scenario",
    "parse_scenario": "etsearch.config.scenario",
    "ARMS": "etsearch.robot.arms",
    "load_arm_mujoco": "etsearch.robot.arms",
    "load_arm_pinocchio": "etsearch.robot.arms",
    "robot_info": "etsearch.robot.arms",
    "NumericalNodeGrid": "etsearch.robot.numerical_space",
    "ToolArmEnvelope": "etsearch.robot.numerical_space",
    "ViewCone": "etsearch.robot.numerical_space",
    "build_numerical_nodes": "etsearch.robot.numerical_space",
    "ZED2_RESOLUTIONS": "etsearch.robot.camera",
    "StereoCamera": "etsearch.robot.camera",
    "IRB4600": "etsearch.robot.kinematics",
    "IKSolutions": "etsearch.robot.kinematics",
    "Pose": "etsearch.robot.kinematics",
    "fk": "etsearch.robot.kinematics",
    "fk_nsad": "etsearch.robot.kinematics",
    "ik": "etsearch.robot.kinematics",
    "ik_batch": "etsearch.robot.kinematics",
    "nsa_from_rotation": "etsearch.robot.kinematics",
    "rotation_from_nsa": "etsearch.robot.kinematics",
    "CAMERA_DOWN_ROTATION": "etsearch.robot.space",
    "NodeGrid": "etsearch.robot.space",
    "SpaceGeometry": "etsearch.robot.space",
    "SpaceParameters": "etsearch.robot.space",
    "build_nodes": "etsearch.robot.space",
    "camera_flange_pose": "etsearch.robot.space",
    "compute_geometry": "etsearch.robot.space",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'etsearch' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "ARMS",
    "CAMERA_DOWN_ROTATION",
    "IRB4600",
    "ZED2_RESOLUTIONS",
    "ArgumentError",
    "CacheError",
    "CacheWarning",
    "CheckpointError",
    "DenoiseError",
    "EtsearchError",
    "EtsearchWarning",
    "ExecutorError",
    "FileError",
    "IKSolutions",
    "ImageError",
    "Interrupted",
    "LensError",
    "LimitError",
    "ModelError",
    "NodeGrid",
    "NumericalNodeGrid",
    "PlotInputError",
    "PolicyError",
    "Pose",
    "RecordingError",
    "RenderError",
    "Scenario",
    "ScenarioError",
    "SearchInterrupted",
    "SensorError",
    "SpaceGeometry",
    "SpaceParameters",
    "StereoCamera",
    "ToolArmEnvelope",
    "UnreachableError",
    "ViewCone",
    "ViewerError",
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
