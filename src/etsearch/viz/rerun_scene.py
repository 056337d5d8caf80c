"""A compiled MuJoCo model as a Rerun entity tree: link geometry once, body poses over time.

Every body of the model gets one entity, ``<root>/<group>/<body>``, whose ``Transform3D`` is the
body's pose in the world frame (``data.xpos``, ``data.xquat``); its geoms are logged once, as
static data in the body frame, under it (``.../boxes``, ``.../capsules``, ``.../cylinders``,
``.../ellipsoids``, ``.../mesh_<geom id>``). Groups: ``camera_arm`` (bodies named ``cam_*``),
``tool_arm`` (``tool_*``) and ``scene`` (the rest, the world body's floor included). Bodies
that no moving joint carries are logged once, static; the others on every call of
:meth:`SceneLogger.log_poses` or :meth:`SceneLogger.send_trajectory`.

Shapes follow MuJoCo's conventions (``model.geom_type``, ``geom_size``, ``geom_pos``,
``geom_quat``, colour ``geom_rgba`` or the material's ``mat_rgba``): a box's size is its
half-extents, a capsule's and a cylinder's (radius, half-length) along the geom's z axis
(Rerun's capsule starts at its origin, so it is shifted by one half-length), a plane's its
half-extents (an infinite plane is drawn 10 m wide). Geoms in groups 3 and above (hidden by
MuJoCo's viewer by default) and fully transparent geoms are skipped; height fields and signed
distance fields are not drawn.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import rerun as rr
from numpy.typing import NDArray

__all__ = ["SceneLogger", "ScenePoses", "body_group", "camera_pinhole"]

FloatArray = NDArray[np.float64]

#: Half-extent used for an infinite MuJoCo plane (size 0), in [m].
_INFINITE_PLANE_HALF = 5.0
#: Half-thickness of the slab that draws a plane, in [m].
_PLANE_HALF_THICKNESS = 5e-4


def body_group(name: str) -> str:
    """The entity group of a body: ``camera_arm``, ``tool_arm`` or ``scene``."""
    if name.startswith("cam_"):
        return "camera_arm"
    if name.startswith("tool_"):
        return "tool_arm"
    return "scene"


def _xyzw(wxyz: NDArray[np.float64]) -> NDArray[np.float64]:
    """MuJoCo's (w, x, y, z) quaternions to Rerun's (x, y, z, w), shape (..., 4)."""
    q = np.asarray(wxyz, dtype=float)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def _rgba(model: mujoco.MjModel, geom: int) -> NDArray[np.uint8]:
    """The displayed colour of a geom, as uint8 RGBA, shape (4,)."""
    mat = int(model.geom_matid[geom])
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[geom]
    return np.clip(np.round(np.asarray(rgba) * 255.0), 0, 255).astype(np.uint8)


def camera_pinhole(
    width: int,
    height: int,
    *,
    focal_length: float,
    sensor_width: float,
    sensor_height: float,
    image_plane_distance: float = 0.15,
) -> rr.Pinhole:
    """A Rerun pinhole of a camera with a physical sensor, in MuJoCo's camera frame.

    Args:
        width: Image width, in [px].
        height: Image height, in [px].
        focal_length: Lens focal length, in [m].
        sensor_width: Sensor width, in [m].
        sensor_height: Sensor height, in [m].
        image_plane_distance: Where the viewer draws the image plane, in [m].

    Returns:
        The pinhole: f_x = f W / s_w, f_y = f H / s_h, principal point at the image centre,
        axes right-up-back (MuJoCo cameras look along −z with y up).
    """
    fx = focal_length * width / sensor_width
    fy = focal_length * height / sensor_height
    return rr.Pinhole(
        focal_length=[fx, fy],
        principal_point=[width / 2.0, height / 2.0],
        width=int(width),
        height=int(height),
        camera_xyz=rr.ViewCoordinates.RUB,
        image_plane_distance=image_plane_distance,
    )


@dataclass
class SceneLogger:
    """Logs a MuJoCo model's bodies and geoms to a Rerun recording.

    The logger keeps its own ``MjData``: poses are computed from joint positions with
    ``mj_kinematics`` (and ``mj_camlight`` for the cameras), so it never touches the data of a
    running simulation.

    Args:
        model: The compiled model.
        root: Entity path under which the bodies go (``world/cell``).
        cameras: Camera name → entity path, for cameras whose pose is logged with the bodies.
        joints: qpos addresses of the joints that move; bodies downstream of none of them are
            logged once, static. Every joint by default.
    """

    model: mujoco.MjModel
    root: str = "world/cell"
    cameras: dict[str, str] = field(default_factory=dict)
    joints: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        m = self.model
        self.data = mujoco.MjData(m)
        names = [m.body(b).name or f"body{b}" for b in range(m.nbody)]
        self.paths = [f"{self.root}/{body_group(n)}/{rr.escape_entity_path_part(n)}" for n in names]
        chosen = None if self.joints is None else set(self.joints)
        moved = np.zeros(m.nbody, dtype=bool)
        for j in range(m.njnt):
            if chosen is None or int(m.jnt_qposadr[j]) in chosen:
                moved[m.jnt_bodyid[j]] = True
        moving = np.zeros(m.nbody, dtype=bool)
        for b in range(1, m.nbody):  # parents come before children
            moving[b] = bool(moved[b] or m.body_mocapid[b] >= 0) or moving[m.body_parentid[b]]
        #: Bodies whose pose depends on qpos, shape (k,).
        self.moving = np.flatnonzero(moving)
        self.fixed = np.flatnonzero(~moving)
        self._camera_ids = {name: m.camera(name).id for name in self.cameras}

    # --- static geometry -----------------------------------------------------------------------

    def body_positions(self, names: tuple[str, ...]) -> FloatArray:
        """World positions of the named bodies the model has (others left out), shape (k, 3)."""
        m = self.model
        mujoco.mj_kinematics(m, self.data)
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name) for name in names]
        return np.array([self.data.xpos[i] for i in ids if i >= 0], dtype=float).reshape(-1, 3)

    def scene_boxes(self) -> FloatArray:
        """The world-frame bounding boxes of the scene's fixed boxes (cabinets, conveyor, duct).

        What can stand between the 3-D view's eye and the arm (``eye_for_nodes``); the arms and
        the floor are left out.

        Returns:
            ``(lo, hi)`` corners, shape (k, 2, 3), in [m], world frame.
        """
        m = self.model
        mujoco.mj_kinematics(m, self.data)
        boxes = []
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if int(m.geom_type[g]) != mujoco.mjtGeom.mjGEOM_BOX or b in self.moving:
                continue
            if body_group(m.body(b).name) != "scene" or m.geom_group[g] >= 3:
                continue
            rot = np.asarray(self.data.geom_xmat[g], dtype=float).reshape(3, 3)
            half = np.abs(rot) @ np.asarray(m.geom_size[g], dtype=float)
            centre = np.asarray(self.data.geom_xpos[g], dtype=float)
            boxes.append(np.stack([centre - half, centre + half]))
        return np.array(boxes, dtype=float).reshape(-1, 2, 3)

    def log_geometry(self, rec: rr.RecordingStream) -> None:
        """Log every drawable geom once, static, under its body's entity."""
        m = self.model
        shapes: dict[
            tuple[int, str], list[tuple[FloatArray, FloatArray, FloatArray, NDArray[np.uint8]]]
        ] = {}
        for g in range(m.ngeom):
            rgba = _rgba(m, g)
            if m.geom_group[g] >= 3 or rgba[3] == 0:
                continue
            b = int(m.geom_bodyid[g])
            kind = int(m.geom_type[g])
            size = np.asarray(m.geom_size[g], dtype=float)
            pos = np.asarray(m.geom_pos[g], dtype=float)
            quat = np.asarray(m.geom_quat[g], dtype=float)
            if kind == mujoco.mjtGeom.mjGEOM_MESH:
                self._log_mesh(rec, g, b, rgba)
                continue
            if kind == mujoco.mjtGeom.mjGEOM_BOX:
                half = size
                key = "boxes"
            elif kind == mujoco.mjtGeom.mjGEOM_PLANE:
                hx = size[0] if size[0] > 0 else _INFINITE_PLANE_HALF
                hy = size[1] if size[1] > 0 else _INFINITE_PLANE_HALF
                half = np.array([hx, hy, _PLANE_HALF_THICKNESS])
                rot = np.empty(9)
                mujoco.mju_quat2Mat(rot, quat)
                pos = pos - rot.reshape(3, 3)[:, 2] * _PLANE_HALF_THICKNESS
                key = "boxes"
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                rot = np.empty(9)
                mujoco.mju_quat2Mat(rot, quat)
                pos = pos - rot.reshape(3, 3)[:, 2] * size[1]
                half = np.array([size[0], 2.0 * size[1], 0.0])  # radius, length
                key = "capsules"
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                half = np.array([size[0], 2.0 * size[1], 0.0])  # radius, length
                key = "cylinders"
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                half = np.full(3, size[0])
                key = "ellipsoids"
            elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
                half = size
                key = "ellipsoids"
            else:  # height fields, SDFs
                continue
            shapes.setdefault((b, key), []).append((pos, _xyzw(quat), half, rgba))
        for (b, key), items in shapes.items():
            pos, quat, size, colors = (np.stack(column) for column in zip(*items, strict=True))
            rec.log(f"{self.paths[b]}/{key}", _shape(key, pos, quat, size, colors), static=True)

    def _log_mesh(self, rec: rr.RecordingStream, g: int, b: int, rgba: NDArray[np.uint8]) -> None:
        m = self.model
        mesh = int(m.geom_dataid[g])
        v0, nv = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
        f0, nf = int(m.mesh_faceadr[mesh]), int(m.mesh_facenum[mesh])
        path = f"{self.paths[b]}/mesh_{g}"
        rec.log(
            path,
            rr.Transform3D(
                translation=np.asarray(m.geom_pos[g], dtype=float),
                quaternion=rr.Quaternion(xyzw=_xyzw(m.geom_quat[g])),
            ),
            rr.Mesh3D(
                vertex_positions=np.asarray(m.mesh_vert[v0 : v0 + nv], dtype=np.float32),
                triangle_indices=np.asarray(m.mesh_face[f0 : f0 + nf], dtype=np.uint32),
                albedo_factor=rgba,
            ),
            static=True,
        )

    # --- poses ---------------------------------------------------------------------------------

    def _forward(self, qpos: NDArray[np.float64]) -> None:
        d = self.data
        d.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, d)
        if self._camera_ids:
            mujoco.mj_comPos(self.model, d)
            mujoco.mj_camlight(self.model, d)

    def log_static_poses(self, rec: rr.RecordingStream, qpos: NDArray[np.float64]) -> None:
        """Log the poses of the bodies that no joint moves, once, static."""
        self._forward(np.asarray(qpos, dtype=float))
        for b in self.fixed:
            if b == 0:
                continue
            rec.log(self.paths[b], self._transform(int(b)), static=True)

    def _transform(self, b: int) -> rr.Transform3D:
        return rr.Transform3D(
            translation=np.array(self.data.xpos[b]),
            quaternion=rr.Quaternion(xyzw=_xyzw(self.data.xquat[b])),
        )

    def compute(self, qpos: FloatArray) -> ScenePoses:
        """Poses of the moving bodies and the cameras for a batch of joint positions.

        Args:
            qpos: Full joint position vectors, shape (k, nq).
        """
        q = np.atleast_2d(np.asarray(qpos, dtype=float))
        k, d = q.shape[0], self.data
        nb, nc = len(self.moving), len(self._camera_ids)
        out = ScenePoses(
            np.empty((k, nb, 3)), np.empty((k, nb, 4)), np.empty((k, nc, 3)), np.empty((k, nc, 4))
        )
        cids = list(self._camera_ids.values())
        for i in range(k):
            self._forward(q[i])
            out.body_pos[i] = d.xpos[self.moving]
            out.body_quat[i] = d.xquat[self.moving]
            for c, cid in enumerate(cids):
                out.cam_pos[i, c] = d.cam_xpos[cid]
                mujoco.mju_mat2Quat(out.cam_quat[i, c], d.cam_xmat[cid])
        return out

    def send_poses(
        self, rec: rr.RecordingStream, poses: ScenePoses, indexes: list[rr.TimeColumn]
    ) -> None:
        """Send a batch of poses, one ``send_columns`` per entity, on the given time columns."""
        if poses.body_pos.shape[0] == 0:
            return
        for j, b in enumerate(self.moving):
            rec.send_columns(
                self.paths[b],
                indexes=indexes,
                columns=rr.Transform3D.columns(
                    translation=poses.body_pos[:, j], quaternion=_xyzw(poses.body_quat[:, j])
                ),
            )
        for c, name in enumerate(self._camera_ids):
            rec.send_columns(
                self.cameras[name],
                indexes=indexes,
                columns=rr.Transform3D.columns(
                    translation=poses.cam_pos[:, c], quaternion=_xyzw(poses.cam_quat[:, c])
                ),
            )

    def log_poses(self, rec: rr.RecordingStream, qpos: NDArray[np.float64]) -> None:
        """Log the pose of every moving body and camera for ``qpos``, at the current time.

        Args:
            rec: The recording (its time must be set already).
            qpos: Full joint position vector of the model, shape (nq,).
        """
        self._forward(np.asarray(qpos, dtype=float))
        d = self.data
        for b in self.moving:
            rec.log(self.paths[b], self._transform(int(b)))
        quat = np.empty(4)
        for name, cid in self._camera_ids.items():
            mujoco.mju_mat2Quat(quat, d.cam_xmat[cid])
            rec.log(
                self.cameras[name],
                rr.Transform3D(
                    translation=np.array(d.cam_xpos[cid]),
                    quaternion=rr.Quaternion(xyzw=_xyzw(quat)),
                ),
            )

    def send_trajectory(
        self,
        rec: rr.RecordingStream,
        times: FloatArray,
        qpos: FloatArray,
        timeline: str = "sim_time",
    ) -> None:
        """Send many poses at once (one column per entity) on a duration timeline.

        Args:
            rec: The recording.
            times: Sample times, shape (k,), in [s].
            qpos: Full joint position vectors, shape (k, nq).
            timeline: Name of the duration timeline.
        """
        t = np.asarray(times, dtype=float)
        if t.size == 0:
            return
        self.send_poses(rec, self.compute(qpos), [rr.TimeColumn(timeline, duration=t)])


@dataclass
class ScenePoses:
    """Poses of a :class:`SceneLogger`'s moving bodies and cameras at k instants.

    Attributes:
        body_pos: Body positions, shape (k, b, 3), in [m], world frame.
        body_quat: Body orientations, (w, x, y, z), shape (k, b, 4).
        cam_pos: Camera positions, shape (k, c, 3), in [m].
        cam_quat: Camera orientations, (w, x, y, z), shape (k, c, 4).
    """

    body_pos: FloatArray
    body_quat: FloatArray
    cam_pos: FloatArray
    cam_quat: FloatArray

    @staticmethod
    def concat(parts: list[ScenePoses]) -> ScenePoses:
        """Join batches along the time axis."""
        return ScenePoses(
            *(np.concatenate([getattr(p, f) for p in parts]) for f in ScenePoses.__annotations__)
        )


def _shape(
    key: str,
    pos: FloatArray,
    quat: FloatArray,
    size: FloatArray,
    colors: NDArray[np.uint8],
) -> rr.Boxes3D | rr.Capsules3D | rr.Cylinders3D | rr.Ellipsoids3D:
    quats = [rr.Quaternion(xyzw=q) for q in quat]
    solid = rr.components.FillMode.Solid
    if key == "boxes":
        return rr.Boxes3D(
            half_sizes=size, centers=pos, quaternions=quats, colors=colors, fill_mode=solid
        )
    if key == "capsules":
        return rr.Capsules3D(
            radii=size[:, 0],
            lengths=size[:, 1],
            translations=pos,
            quaternions=quats,
            colors=colors,
            fill_mode=solid,
        )
    if key == "cylinders":
        return rr.Cylinders3D(
            radii=size[:, 0],
            lengths=size[:, 1],
            centers=pos,
            quaternions=quats,
            colors=colors,
            fill_mode=solid,
        )
    return rr.Ellipsoids3D(
        half_sizes=size, centers=pos, quaternions=quats, colors=colors, fill_mode=solid
    )
