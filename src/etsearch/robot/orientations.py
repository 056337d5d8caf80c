"""Which way the camera looks from a node: the orientations of ``space.orientations``.

The paper fixes the camera looking straight down with its stereo baseline along X̄_V
(:data:`etsearch.robot.space.CAMERA_DOWN_ROTATION`). A *pose* is a node position with one of
these orientations:

* ``down``: the paper's.
* ``tilt_<deg>`` (``tilt_10``, ``tilt_20``, or a number of degrees in a scenario): the optical
  axis turned from straight down by that angle towards the marker, in the vertical plane through
  the optical centre C and the marker M.
* ``look_at``: the optical axis through the marker (the tilt that centres it).

**Roll.** A tilted camera keeps no roll about its optical axis: the baseline (image rows) lies in
the vertical plane through C and M and the image columns stay horizontal, so the marker stays on
the image's middle row and keeps the frame's full 86° width to move in. The baseline is then
inclined by the tilt. ``space.roll: level_baseline`` keeps the baseline itself horizontal
instead (perpendicular to that plane); the marker then moves along the frame's 55° height.

Frames: a rotation's columns are the flange axes in the visual-system frame: x the optical axis,
y the baseline (image right), z = x × y (image down), as in ``models/zed2.xml``. Angles in [rad]
unless a name says degrees, lengths in [m].
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.choices import CameraRoll
from etsearch.errors import ScenarioError
from etsearch.robot.camera import StereoCamera

__all__ = [
    "DOWN",
    "LOOK_AT",
    "MAX_TILT_DEG",
    "ORIENTATIONS_SCHEMA",
    "Orientation",
    "angles_between",
    "checked_orientations",
    "marker_in_frame",
    "marker_pixels",
    "names_of",
    "optical_axes",
    "orientation_names",
    "parse_orientations",
    "pose_coordinates",
    "rotations_for",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

DOWN = "down"
LOOK_AT = "look_at"
_TILT = re.compile(r"^tilt_(\d+(?:\.\d+)?)$")
#: Tilts are refused at or beyond this, in [deg] (the camera would look sideways or up).
MAX_TILT_DEG = 90.0


@dataclass(frozen=True)
class Orientation:
    """One orientation of ``space.orientations``.

    Attributes:
        name: ``down``, ``look_at`` or ``tilt_<deg>`` (degrees without a trailing ``.0``).
        tilt_deg: The tilt towards the marker, in [deg]; 0 for ``down``, None for ``look_at``
            (it depends on the node).
    """

    name: str
    tilt_deg: float | None


def _tilt_name(deg: float) -> str:
    text = f"{deg:g}"
    return f"tilt_{text}"


def _parse_one(item: object, index: int) -> Orientation:
    where = f"space.orientations[{index}]"
    if isinstance(item, bool):
        raise ScenarioError(f"{where} = {item!r} is not an orientation", field=where)
    if isinstance(item, int | float):
        deg = float(item)
        if not (math.isfinite(deg) and 0.0 < deg < MAX_TILT_DEG):
            raise ScenarioError(
                f"{where} = {item!r}: a tilt in degrees must be in (0, {MAX_TILT_DEG:g})",
                field=where,
            )
        return Orientation(_tilt_name(deg), deg)
    if not isinstance(item, str):
        raise ScenarioError(f"{where} = {item!r} is not an orientation", field=where)
    if item == DOWN:
        return Orientation(DOWN, 0.0)
    if item == LOOK_AT:
        return Orientation(LOOK_AT, None)
    match = _TILT.match(item)
    if match is None:
        raise ScenarioError(
            f"{where} = {item!r} is not an orientation; choose down, look_at, tilt_<degrees> "
            "(tilt_10, tilt_20) or a number of degrees",
            field=where,
        )
    deg = float(match.group(1))
    if not 0.0 < deg < MAX_TILT_DEG:
        raise ScenarioError(
            f"{where} = {item!r}: a tilt must be in (0, {MAX_TILT_DEG:g}) degrees", field=where
        )
    return Orientation(_tilt_name(deg), deg)


def parse_orientations(items: Iterable[object]) -> tuple[Orientation, ...]:
    """The orientations of a ``space.orientations`` list, checked, in the order given.

    Raises:
        ScenarioError: An empty list, an unknown name, a tilt outside (0°, 90°) or a repeat
            (``field`` is the item's path, ``space.orientations[i]``).
    """
    out: list[Orientation] = []
    for i, item in enumerate(items):
        o = _parse_one(item, i)
        if any(o.name == seen.name for seen in out):
            raise ScenarioError(
                f"space.orientations[{i}] = {item!r} repeats {o.name}",
                field=f"space.orientations[{i}]",
            )
        out.append(o)
    if not out:
        raise ScenarioError(
            "space.orientations is empty; list at least one (down is the paper's)",
            field="space.orientations",
        )
    return tuple(out)


#: The JSON Schema of ``space.orientations``' items (:func:`checked_orientations` checks the same).
ORIENTATIONS_SCHEMA: dict[str, object] = {
    "items": {
        "anyOf": [
            {"type": "string", "pattern": r"^(down|look_at|tilt_\d+(\.\d+)?)$"},
            {"type": "number", "exclusiveMinimum": 0.0, "exclusiveMaximum": MAX_TILT_DEG},
        ]
    }
}


def checked_orientations(value: tuple[str | float, ...]) -> tuple[str | float, ...]:
    """``value`` when :func:`parse_orientations` accepts it (a settings validator).

    Raises:
        ValueError: The first problem, named by its place in the list (``orientations[1]``).
    """
    try:
        parse_orientations(value)
    except ScenarioError as exc:
        raise ValueError(str(exc).removeprefix("space.")) from None
    return value


def orientation_names(items: Iterable[object]) -> tuple[str, ...]:
    """The canonical names of a ``space.orientations`` list (``15`` becomes ``tilt_15``)."""
    return tuple(o.name for o in parse_orientations(items))


def _frames(axis: FloatArray, baseline: FloatArray) -> FloatArray:
    """Rotations with columns (axis, baseline, axis × baseline), shape (n, 3, 3)."""
    return np.stack([axis, baseline, np.cross(axis, baseline)], axis=-1)


def rotations_for(
    orientation: Orientation,
    optical_centres: ArrayLike,
    marker: ArrayLike,
    roll: CameraRoll | str = CameraRoll.MARKER_PLANE,
) -> FloatArray:
    """Flange rotations that give each optical centre ``orientation`` (module docstring).

    Args:
        orientation: One orientation.
        optical_centres: Optical-centre positions C, shape (n, 3), in [m].
        marker: The marker's position M, shape (3,), in [m].
        roll: ``space.roll`` (:class:`~etsearch.choices.CameraRoll`).

    Returns:
        Rotations, shape (n, 3, 3), columns the flange axes in the visual-system frame. Where C
        lies straight above M the tilt direction is +X̄_V.
    """
    from etsearch.robot.space import CAMERA_DOWN_ROTATION  # space imports this module

    c = np.atleast_2d(np.asarray(optical_centres, dtype=float))
    n = c.shape[0]
    if orientation.name == DOWN:
        return np.broadcast_to(CAMERA_DOWN_ROTATION, (n, 3, 3)).copy()
    to_marker = np.asarray(marker, dtype=float)[None, :] - c
    horizontal = to_marker.copy()
    horizontal[:, 2] = 0.0
    length = np.linalg.norm(horizontal, axis=1)
    above = length < 1e-12
    h = np.where(
        above[:, None],
        np.array([1.0, 0.0, 0.0]),
        horizontal / np.where(above, 1.0, length)[:, None],
    )
    if orientation.tilt_deg is None:  # look_at: the angle of M below the horizontal
        theta = np.arctan2(length, -to_marker[:, 2])
    else:
        theta = np.full(n, math.radians(orientation.tilt_deg))
    up = np.array([0.0, 0.0, 1.0])
    axis = np.cos(theta)[:, None] * -up + np.sin(theta)[:, None] * h
    if CameraRoll(roll) == CameraRoll.LEVEL_BASELINE:
        baseline = np.cross(up, h)  # horizontal, perpendicular to the tilt plane
    else:
        baseline = np.cos(theta)[:, None] * h + np.sin(theta)[:, None] * up
    return _frames(axis, baseline)


def optical_axes(rotations: ArrayLike) -> FloatArray:
    """The optical axes (the rotations' first columns), unit vectors, shape (n, 3)."""
    r = np.asarray(rotations, dtype=float)
    out: FloatArray = np.ascontiguousarray(r[..., :, 0])
    return out


def marker_pixels(
    optical_centres: ArrayLike,
    rotations: ArrayLike,
    marker: ArrayLike,
    camera: StereoCamera,
) -> tuple[FloatArray, FloatArray]:
    """Where the marker images in each eye through a pinhole, in [px].

    The eyes sit ±b/2 along the baseline from C (``models/zed2.xml``); a pinhole of the
    camera's focal length and sensor at its resolution (what the renderer draws before the
    lens model). A marker behind an eye gets NaN.

    Args:
        optical_centres: C, shape (n, 3), in [m].
        rotations: Flange rotations, shape (n, 3, 3).
        marker: M, shape (3,), in [m].
        camera: The camera (focal length, sensor, resolution, baseline).

    Returns:
        ``(left, right)``: (u, v) per pose, each shape (n, 2), in [px], u along the image's
        rows (right), v down its columns.
    """
    c = np.atleast_2d(np.asarray(optical_centres, dtype=float))
    r = np.asarray(rotations, dtype=float).reshape(c.shape[0], 3, 3)
    width, height = camera.resolution
    fx = camera.focal_length * width / camera.sensor_width
    fy = camera.focal_length * height / camera.sensor_height
    m = np.asarray(marker, dtype=float)
    out = []
    for side in (-0.5, 0.5):
        eye = c + side * camera.baseline * r[:, :, 1]
        rel = np.einsum("nij,ni->nj", r, m[None, :] - eye)  # (axis, right, down) in the eye
        depth = rel[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(depth > 0.0, fx * rel[:, 1] / depth + width / 2.0, np.nan)
            v = np.where(depth > 0.0, fy * rel[:, 2] / depth + height / 2.0, np.nan)
        out.append(np.stack([u, v], axis=-1))
    return out[0], out[1]


def marker_in_frame(
    optical_centres: ArrayLike,
    rotations: ArrayLike,
    marker: ArrayLike,
    camera: StereoCamera,
    margin_px: float = 0.0,
) -> BoolArray:
    """Whether the marker images at least ``margin_px`` inside the frame in both eyes, (n,).

    Args:
        optical_centres: C, shape (n, 3), in [m].
        rotations: Flange rotations, shape (n, 3, 3).
        marker: M, shape (3,), in [m].
        camera: The camera.
        margin_px: Smallest distance from the frame's edge, in [px], >= 0.
    """
    width, height = camera.resolution
    ok = np.ones(np.atleast_2d(np.asarray(optical_centres)).shape[0], dtype=bool)
    for px in marker_pixels(optical_centres, rotations, marker, camera):
        u, v = px[:, 0], px[:, 1]
        with np.errstate(invalid="ignore"):
            ok &= (u >= margin_px) & (u <= width - margin_px)
            ok &= (v >= margin_px) & (v <= height - margin_px)
    return ok


def pose_coordinates(
    positions: ArrayLike, rotations: ArrayLike | None, angle_weight_m: float
) -> FloatArray:
    """Coordinates whose Euclidean distance is the pose distance the policies use.

    ``(C, w · a)``: the optical centre and the optical axis a scaled by ``w`` [m/rad], so that
    d² = ‖ΔC‖² + w² ‖Δa‖², with ‖Δa‖ = 2 sin(Δθ/2) ≈ Δθ the chord of the angle Δθ between the
    two axes. With one orientation (``rotations`` None) the positions alone.

    Args:
        positions: C, shape (n, 3), in [m].
        rotations: Flange rotations, shape (n, 3, 3), or None.
        angle_weight_m: w, in [m/rad].

    Returns:
        Shape (n, 3) or (n, 6), in [m].
    """
    p = np.atleast_2d(np.asarray(positions, dtype=float))
    if rotations is None:
        return p
    return np.hstack([p, angle_weight_m * optical_axes(rotations)])


def angles_between(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Angles between unit vectors a (n, 3) and b (n, 3) or (3,), in [rad], shape (n,)."""
    dot = np.sum(np.asarray(a, dtype=float) * np.asarray(b, dtype=float), axis=-1)
    out: FloatArray = np.arccos(np.clip(dot, -1.0, 1.0))
    return out


def names_of(orientations: Sequence[Orientation]) -> tuple[str, ...]:
    """The orientations' names."""
    return tuple(o.name for o in orientations)
