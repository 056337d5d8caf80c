"""Camera frames in a Rerun recording: JPEG encoding, the eyes' pinholes, the detected marker."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from etsearch.errors import RecordingError

if TYPE_CHECKING:
    import rerun as rr

__all__ = ["encode_frame", "eye_pinhole", "log_marker"]


def encode_frame(
    image: NDArray[np.uint8], image_width: int | None, jpeg_quality: int
) -> tuple[bytes, tuple[int, int]]:
    """Downscale (area average) and JPEG-encode an RGB frame; the bytes and (width, height).

    Args:
        image: The frame, shape (h, w, 3 or 4) or (h, w), uint8.
        image_width: Frames wider than this are downscaled to it, in [px]; None keeps the size.
        jpeg_quality: JPEG quality, 1–100.

    Raises:
        RecordingError: OpenCV could not encode the frame.
    """
    import cv2

    rgb = image if image.ndim == 3 else np.repeat(image[..., None], 3, axis=2)
    img: NDArray[np.uint8] = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
    h, w = img.shape[:2]
    if image_width is not None and w > image_width:
        nh = max(1, round(h * image_width / w))
        img = np.asarray(cv2.resize(img, (image_width, nh), interpolation=cv2.INTER_AREA), np.uint8)
        h, w = img.shape[:2]
    ok, buf = cv2.imencode(".jpg", img[..., ::-1], [int(cv2.IMWRITE_JPEG_QUALITY), jpeg_quality])
    if not ok:
        raise RecordingError(f"JPEG encoding of a {w}×{h} frame failed")
    return buf.tobytes(), (w, h)


def eye_pinhole(cam: Any, size: tuple[int, int]) -> Any:
    """The Pinhole of an eye of ``cam`` for images of ``size`` = (width, height) in [px]."""
    from etsearch.viz.rerun_scene import camera_pinhole

    return camera_pinhole(
        size[0],
        size[1],
        focal_length=cam.focal_length,
        sensor_width=cam.sensor_width,
        sensor_height=cam.sensor_height,
    )


def log_marker(rec: rr.RecordingStream, summary: Mapping[str, Any], scale: float) -> None:
    """The detected centre on both noisy images and the triangulated point in 3-D.

    ``world/camera/{left,right}/noisy/marker``: the detected centre (u, v), scaled to the
    logged image's size; ``world/marker/estimate``: the triangulated position, in [m];
    ``world/marker/truth``: the disk face's true centre. Where the marker is not observable
    the centres and the estimate are cleared, so no stale point stays on screen.

    Args:
        rec: The recording (its time set already).
        summary: The measurement's summary (``marker_eyes``, ``marker_truth``,
            ``marker_position``, ``marker_error_m``).
        scale: Logged image width over the camera's width (detections are in full-size [px]).
    """
    import rerun as rr

    eyes = summary.get("marker_eyes") or {}
    for side in ("left", "right"):
        entity = f"world/camera/{side}/noisy/marker"
        det = eyes.get(side) or {}
        if det.get("detected"):
            centre = [[float(det["u"]) * scale, float(det["v"]) * scale]]
            rec.log(entity, rr.Points2D(centre, radii=[2.0], colors=[[0, 255, 0]]))
        else:
            rec.log(entity, rr.Clear(recursive=False))
    truth = summary.get("marker_truth")
    if truth is not None:
        rec.log("world/marker/truth", rr.Points3D([truth], radii=[0.004], colors=[[255, 0, 0]]))
    position = summary.get("marker_position")
    if position is not None:
        label = f"error {1e3 * float(summary['marker_error_m']):.2f} mm"
        rec.log(
            "world/marker/estimate",
            rr.Points3D([position], radii=[0.006], colors=[[0, 255, 0]], labels=[label]),
        )
    else:
        rec.log("world/marker/estimate", rr.Clear(recursive=False))
