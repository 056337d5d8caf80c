"""Camera arms: the bundled IRB 4600 and arms from example-robot-data (UR5, UR10, Franka Panda).

``robot.model`` names one entry of :data:`ARMS`. The IRB 4600 is the bundled MJCF model
(:mod:`etsearch.assets`). Every other arm is read from the URDF files of the
`example-robot-data <https://github.com/Gepetto/example-robot-data>`_ package, installed as a
wheel (its files live under the wheel's ``cmeel.prefix/share/example-robot-data/robots``):

* The URDF is pruned to the kinematic chain from the base link to the arm's flange link (a
  gripper, such as the Panda hand and its fingers, is dropped: the camera replaces it), its
  ``<visual>`` elements are removed, and its ``package://`` mesh paths are made absolute. The
  visual meshes are COLLADA (``.dae``), which MuJoCo cannot read; the collision meshes are STL,
  which it can, so MuJoCo gets those.
* Pinocchio reads that text with the camera added as fixed URDF links (``zed2``,
  ``optical_center``, ``camera_far_end``) whose inertia is the one MuJoCo compiles from
  ``models/zed2.xml``; MuJoCo reads the same pruned text (``MjSpec``, static bodies kept) and
  gets ``zed2.xml`` attached at the same frame, with its two eye cameras. Both engines therefore
  hold the same kinematic tree and the same inertias (``tests/test_arms.py`` compares their mass
  matrices and gravity torques).

Every arm's *flange frame* follows the IRB 4600's convention (:mod:`etsearch.robot.kinematics`):
its x axis is the approach axis, the axis the camera looks along.

Lengths in [m], masses in [kg], angles in [rad].
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from etsearch.assets import load_mujoco_arm, load_pinocchio_arm, model_path
from etsearch.choices import RobotModel
from etsearch.errors import ModelError
from etsearch.robot.camera import StereoCamera

if TYPE_CHECKING:
    import mujoco
    import pinocchio

__all__ = [
    "ARMS",
    "ROBOT_MODELS",
    "ArmSpec",
    "RobotInfo",
    "arm_mjspec",
    "arm_spec",
    "arm_urdf",
    "check_can_carry",
    "load_arm_mujoco",
    "load_arm_pinocchio",
    "robot_info",
    "robots_dir",
]

#: Prefix of the mesh paths inside example-robot-data's URDFs.
_PACKAGE_PREFIX = "package://example-robot-data/robots/"
#: Where the wheel of example-robot-data keeps the robot folders.
_ROBOTS_IN_WHEEL = "cmeel.prefix/share/example-robot-data/robots"
#: Name of the Pinocchio frame / MuJoCo site at the camera's optical centre C.
OPTICAL_CENTRE = "optical_center"


@dataclass(frozen=True)
class ArmSpec:
    """What etsearch needs to know about one camera arm beyond its model file.

    Attributes:
        name: The ``robot.model`` value.
        title: Maker and model, for tables.
        urdf: URDF path inside example-robot-data's ``robots`` folder; ``None`` for the bundled
            MJCF model (the IRB 4600).
        flange_link: Link (URDF) or body (MJCF) that carries the camera.
        flange_rpy: Roll, pitch, yaw of the flange frame (x = approach) in ``flange_link``, in
            [rad] (URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)).
        payload_kg: Rated payload from the maker's datasheet, in [kg].
        reach_m: Reach from the maker's datasheet, in [m].
        source: Where ``payload_kg`` and ``reach_m`` come from.
        motor_preset: Its drive-train preset (``energy.motors.preset``); ``None``: none yet.
    """

    name: RobotModel
    title: str
    urdf: str | None
    flange_link: str
    flange_rpy: tuple[float, float, float]
    payload_kg: float
    reach_m: float
    source: str
    motor_preset: str | None = None


#: Every camera arm, by ``robot.model``.
ARMS: dict[RobotModel, ArmSpec] = {
    RobotModel.IRB4600: ArmSpec(
        name=RobotModel.IRB4600,
        title="ABB IRB 4600-45/2.05",
        urdf=None,
        flange_link="link6",
        flange_rpy=(0.0, 0.0, 0.0),
        payload_kg=45.0,
        reach_m=2.05,
        source="ABB IRB 4600 product specification (45 kg, 2.05 m variant)",
        motor_preset="irb4600",
    ),
    RobotModel.UR5: ArmSpec(
        name=RobotModel.UR5,
        title="Universal Robots UR5",
        urdf="ur_description/urdf/ur5_robot.urdf",
        flange_link="ee_link",  # x is the approach axis, 82.3 mm beyond wrist 3
        flange_rpy=(0.0, 0.0, 0.0),
        payload_kg=5.0,
        reach_m=0.85,
        source="Universal Robots UR5 technical specifications (5 kg, 850 mm)",
        motor_preset="ur5",
    ),
    RobotModel.UR10: ArmSpec(
        name=RobotModel.UR10,
        title="Universal Robots UR10",
        urdf="ur_description/urdf/ur10_robot.urdf",
        flange_link="ee_link",
        flange_rpy=(0.0, 0.0, 0.0),
        payload_kg=10.0,
        reach_m=1.30,
        source="Universal Robots UR10 technical specifications (10 kg, 1300 mm)",
        motor_preset="ur10",
    ),
    RobotModel.PANDA: ArmSpec(
        name=RobotModel.PANDA,
        title="Franka Emika Panda",
        urdf="panda_description/urdf/panda.urdf",
        flange_link="panda_link8",  # the flange; its z is the approach axis
        flange_rpy=(0.0, -math.pi / 2.0, 0.0),  # flange x = link8 z
        payload_kg=3.0,
        reach_m=0.855,
        source="Franka Emika Panda datasheet (3 kg, 855 mm)",
        motor_preset="panda",
    ),
}

#: The ``robot.model`` choices, in the order ``etsearch robots`` lists them.
ROBOT_MODELS: tuple[str, ...] = tuple(str(name) for name in ARMS)


def arm_spec(name: str) -> ArmSpec:
    """The :class:`ArmSpec` of ``name``.

    Raises:
        ModelError: Unknown arm; the message lists the available ones.
    """
    for key, spec in ARMS.items():
        if key == name:
            return spec
    raise ModelError(f"unknown robot.model {name!r}; available: {', '.join(ROBOT_MODELS)}")


def robots_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data wheel.

    Raises:
        ModelError: example-robot-data is not installed, or its files are missing.
    """
    try:
        folder = Path(str(distribution("example-robot-data").locate_file(_ROBOTS_IN_WHEEL)))
    except PackageNotFoundError as exc:
        raise ModelError(
            "example-robot-data is not installed; pip install example-robot-data"
        ) from exc
    if not folder.is_dir():
        raise ModelError(f"example-robot-data has no robots folder at {folder}; reinstall it")
    return folder


def _chain_to(root: ET.Element, flange: str, source: str) -> set[str]:
    """Names of the links from the URDF's root to ``flange``."""
    parent_of: dict[str | None, str | None] = {}
    for joint in root.findall("joint"):
        child, parent = joint.find("child"), joint.find("parent")
        if child is not None and parent is not None:
            parent_of[child.get("link")] = parent.get("link")
    if flange not in {link.get("name") for link in root.findall("link")}:
        raise ModelError(f"{source} has no link {flange!r}")
    keep: set[str] = set()
    link: str | None = flange
    while link is not None:
        keep.add(link)
        link = parent_of.get(link)
    return keep


def _pruned_urdf(spec: ArmSpec) -> ET.Element:
    """The URDF of ``spec`` pruned to base → flange, without visuals, absolute mesh paths."""
    if spec.urdf is None:
        raise ModelError(f"robot.model {str(spec.name)!r} is a bundled MJCF model, not a URDF")
    folder = robots_dir()
    path = folder / spec.urdf
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"cannot read {path}: {exc}") from exc
    keep = _chain_to(root, spec.flange_link, spec.urdf)
    for element in list(root):
        if element.tag == "link" and element.get("name") in keep:
            for visual in element.findall("visual"):
                element.remove(visual)
            continue
        if element.tag == "joint":
            child = element.find("child")
            if child is not None and child.get("link") in keep:
                continue
        root.remove(element)  # links and joints off the chain, transmissions, gazebo tags
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith(_PACKAGE_PREFIX):
            mesh.set("filename", str(folder / name.removeprefix(_PACKAGE_PREFIX)))
    root.set("name", str(spec.name))
    return root


@lru_cache(maxsize=1)
def _camera_inertia() -> tuple[float, tuple[float, ...], tuple[float, ...]]:
    """Mass [kg], centre of mass [m] and inertia [kg·m²] of ``zed2.xml``'s camera body.

    In the body's own frame, as MuJoCo compiles it; the inertia as (ixx, iyy, izz, ixy, ixz, iyz).
    """
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(model_path("zed2.xml")))
    body = model.body("zed2").id
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[body])
    r = rot.reshape(3, 3)
    inertia = r @ np.diag(model.body_inertia[body]) @ r.T
    return (
        float(model.body_mass[body]),
        tuple(float(v) for v in model.body_ipos[body]),
        tuple(float(inertia[i, j]) for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))),
    )


def _fixed_link(
    root: ET.Element, name: str, parent: str, xyz: str, rpy: str = "0 0 0"
) -> ET.Element:
    link = ET.SubElement(root, "link", name=name)
    joint = ET.SubElement(root, "joint", name=f"{name}_fixed", type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=name)
    ET.SubElement(joint, "origin", xyz=xyz, rpy=rpy)
    return link


def arm_urdf(name: str, *, camera: bool = True) -> str:
    """URDF text of an example-robot-data arm, pruned to base → flange, optionally with the camera.

    Args:
        name: A ``robot.model`` other than ``irb4600``.
        camera: Append the Zed-2-like camera as fixed links on the flange frame (``zed2``, with
            ``zed2.xml``'s inertia; ``optical_center`` at PC = 17 mm; ``camera_far_end``).

    Raises:
        ModelError: Unknown arm, the bundled IRB 4600, or unreadable package files.
    """
    spec = arm_spec(name)
    root = _pruned_urdf(spec)
    if camera:
        mass, com, inertia = _camera_inertia()
        cam = StereoCamera()
        zed2 = _fixed_link(
            root, "zed2", spec.flange_link, "0 0 0", " ".join(repr(v) for v in spec.flange_rpy)
        )
        inertial = ET.SubElement(zed2, "inertial")
        ET.SubElement(inertial, "origin", xyz=" ".join(repr(v) for v in com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=repr(mass))
        keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        ET.SubElement(inertial, "inertia", {k: repr(v) for k, v in zip(keys, inertia, strict=True)})
        _fixed_link(root, OPTICAL_CENTRE, "zed2", f"{cam.optical_centre!r} 0 0")
        _fixed_link(root, "camera_far_end", "zed2", f"{cam.depth!r} 0 0")
    return ET.tostring(root, encoding="unicode")


def load_arm_pinocchio(name: str) -> pinocchio.Model:
    """The camera arm ``name`` with the camera on its flange, in Pinocchio.

    The IRB 4600 comes from its MJCF model (:func:`etsearch.assets.load_pinocchio_arm`), every
    other arm from :func:`arm_urdf`. Each has a frame ``optical_center`` at C.

    Raises:
        ModelError: Unknown arm, or Pinocchio cannot read the model.
    """
    spec = arm_spec(name)
    if spec.urdf is None:
        return load_pinocchio_arm("camera")
    import pinocchio

    try:
        return pinocchio.buildModelFromXML(arm_urdf(name))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"Pinocchio could not load robot.model {name!r}: {exc}") from exc


def arm_mjspec(name: str, *, tool_length: float | None = None) -> mujoco.MjSpec:
    """The MuJoCo spec (not compiled) of an example-robot-data arm, from :func:`arm_urdf`'s text.

    Args:
        name: A ``robot.model`` other than ``irb4600``.
        tool_length: ``None``: the camera arm (the camera's links, inertia, shell and eye cameras
            on the flange). Otherwise the tool arm: no camera, a screwdriver of this length in
            [m] on the flange frame (a massless 8 mm capsule along the approach axis, the
            IRB 4600 cell's ``pj_tool`` is a tool of 127 mm) with a site ``tool_tip`` at its end.

    Raises:
        ModelError: Unknown arm, the IRB 4600, or MuJoCo cannot read the text.
    """
    spec = arm_spec(name)
    if spec.urdf is None:
        raise ModelError(f"robot.model {str(spec.name)!r} is a bundled MJCF model, not a URDF")
    import mujoco

    root = ET.fromstring(arm_urdf(name, camera=tool_length is None))
    if tool_length is not None:
        rpy = " ".join(repr(v) for v in spec.flange_rpy)
        _fixed_link(root, "tool", spec.flange_link, "0 0 0", rpy)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension, "compiler", discardvisual="true", fusestatic="false", balanceinertia="false"
    )
    try:
        arm = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    except ValueError as exc:
        raise ModelError(f"MuJoCo could not read robot.model {name!r}: {exc}") from exc
    if tool_length is None:
        _add_eyes(arm)
        arm.modelname = f"{spec.name}_camera"
    else:
        tool = arm.body("tool")
        tool.add_geom(
            name="tool_shaft",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0.0, 0.0, 0.0, float(tool_length), 0.0, 0.0],
            size=[0.004, 0, 0],
            mass=0.0,
            rgba=[0.75, 0.75, 0.78, 1.0],
        )
        tool.add_site(name="tool_tip", pos=[float(tool_length), 0.0, 0.0], size=[0.004, 0, 0])
        arm.modelname = f"{spec.name}_tool"
    return arm


def load_arm_mujoco(name: str) -> mujoco.MjModel:
    """The camera arm ``name`` with the camera (and its two eye cameras) on its flange, in MuJoCo.

    Every other arm than the IRB 4600 is compiled from the very text Pinocchio reads
    (:func:`arm_urdf`: STL collision meshes, static bodies kept, the camera's links and inertia),
    and the ``zed2`` body gets the shell geom and the two eye cameras of ``models/zed2.xml``; the
    body ``optical_center`` sits at C (:func:`arm_mjspec`).

    Raises:
        ModelError: Unknown arm, or MuJoCo cannot compile the model.
    """
    spec = arm_spec(name)
    if spec.urdf is None:
        return load_mujoco_arm("camera")
    try:
        return arm_mjspec(name).compile()
    except ValueError as exc:
        raise ModelError(f"MuJoCo could not compile robot.model {name!r}: {exc}") from exc


def _add_eyes(arm: mujoco.MjSpec) -> None:
    """Give the URDF's ``zed2`` body the shell, sites and eye cameras of ``models/zed2.xml``.

    The URDF carries the camera's inertia, not its geometry.
    """
    import mujoco

    source = ET.parse(model_path("zed2.xml")).getroot().find("./worldbody/body")
    body = arm.body("zed2")
    if source is None or body is None:
        raise ModelError("zed2.xml has no camera body, or the arm has no zed2 link")

    def numbers(element: ET.Element, key: str) -> list[float]:
        return [float(v) for v in element.get(key, "").split()]

    for cam in source.findall("camera"):
        x_axis, y_axis = np.array(numbers(cam, "xyaxes")[:3]), np.array(numbers(cam, "xyaxes")[3:])
        mat = np.column_stack([x_axis, y_axis, np.cross(x_axis, y_axis)])
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, mat.ravel())
        eye = body.add_camera(name=cam.get("name"), pos=numbers(cam, "pos"), quat=quat)
        eye.sensor_size = numbers(cam, "sensorsize")
        eye.focal_length = numbers(cam, "focal")
        eye.resolution = [int(v) for v in numbers(cam, "resolution")]
    for site in source.findall("site"):
        if arm.site(site.get("name", "")) is None:
            body.add_site(name=site.get("name"), pos=numbers(site, "pos"), size=[0.005, 0, 0])
    shell = source.find("geom")
    if shell is not None:
        body.add_geom(
            name=shell.get("name"),
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=numbers(shell, "size"),
            pos=numbers(shell, "pos"),
            mass=0.0,  # the URDF inertial already holds the camera's mass
            rgba=numbers(shell, "rgba"),
        )


def check_can_carry(name: str, camera: StereoCamera | None = None) -> None:
    """Refuse an arm whose rated payload is below the camera's mass.

    Raises:
        ModelError: The payload is too small; the message names the arm and both masses.
    """
    spec = arm_spec(name)
    camera = camera or StereoCamera()
    if spec.payload_kg < camera.mass:
        raise ModelError(
            f"robot.model {name!r} cannot carry the camera: rated payload {spec.payload_kg} kg "
            f"< camera mass {camera.mass} kg"
        )


@dataclass(frozen=True)
class RobotInfo:
    """One row of ``etsearch robots``.

    Attributes:
        name: The ``robot.model`` value.
        title: Maker and model.
        dof: Number of joints that move.
        payload_kg: Rated payload, in [kg] (datasheet).
        reach_m: Reach, in [m] (datasheet).
        reach_model_m: Largest horizontal distance of the flange point from axis 1 over 4 096
            seeded random configurations inside the model's joint limits, in [m].
        mass_kg: Mass of the model's moving links with the camera, in [kg].
        camera_ok: Whether the rated payload carries the camera.
        motor_preset: Its drive-train preset, or ``None``.
        source: Where the datasheet numbers come from (and the model file).
    """

    name: str
    title: str
    dof: int
    payload_kg: float
    reach_m: float
    reach_model_m: float
    mass_kg: float
    camera_ok: bool
    motor_preset: str | None
    source: str

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view of every field."""
        return {
            "name": self.name,
            "title": self.title,
            "dof": self.dof,
            "payload_kg": self.payload_kg,
            "reach_m": self.reach_m,
            "reach_model_m": self.reach_model_m,
            "mass_kg": self.mass_kg,
            "camera_ok": self.camera_ok,
            "motor_preset": self.motor_preset,
            "source": self.source,
        }


def robot_info(name: str, *, samples: int = 4096, seed: int = 0) -> RobotInfo:
    """Datasheet and model figures of one camera arm (:class:`RobotInfo`).

    Args:
        name: A ``robot.model``.
        samples: Random configurations for ``reach_model_m``.
        seed: Seed of their generator.
    """
    import pinocchio

    spec = arm_spec(name)
    model = load_arm_pinocchio(name)
    data = model.createData()
    flange = model.getFrameId("zed2") if spec.urdf is not None else model.getFrameId("flange")
    lower = np.maximum(model.lowerPositionLimit, -math.pi)
    upper = np.minimum(model.upperPositionLimit, math.pi)
    rng = np.random.default_rng(seed)
    reach = 0.0
    for q in rng.uniform(lower, upper, size=(samples, model.nq)):
        pinocchio.framesForwardKinematics(model, data, q)
        reach = max(reach, float(np.hypot(*data.oMf[flange].translation[:2])))
    moving = sum(inertia.mass for inertia in model.inertias[1:])
    camera = StereoCamera()
    where = "bundled models/irb4600.xml" if spec.urdf is None else f"example-robot-data {spec.urdf}"
    return RobotInfo(
        name=str(spec.name),
        title=spec.title,
        dof=int(model.nv),
        payload_kg=spec.payload_kg,
        reach_m=spec.reach_m,
        reach_model_m=reach,
        mass_kg=float(moving),
        camera_ok=spec.payload_kg >= camera.mass,
        motor_preset=spec.motor_preset,
        source=f"{spec.source}; model: {where}",
    )
