"""Reading an image file for the estimators (OpenCV, every depth and channel count it gives)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from etsearch.errors import ImageError

__all__ = ["MAX_IMAGE_PIXELS", "ImageFile", "read_image"]


@dataclass(frozen=True)
class ImageFile:
    """An image read from a file.

    Attributes:
        pixels: Grey, shape (H, W), or RGB (R, G, B order), shape (H, W, 3); uint8 or uint16
            as stored (an alpha channel is dropped).
        path: The file.
        bit_depth: 8 or 16.
        scale: Divide a σ on the file's own scale by this to get it on the 0–255 scale
            (1 for 8 bit, 257 = 65535/255 for 16 bit).
        layout: ``"grey"``, ``"bgr"`` or ``"bgra"``, as stored.
    """

    pixels: NDArray[np.generic]
    path: Path
    bit_depth: int
    scale: float
    layout: str


#: Most pixels an image may have, width × height: 100 megapixels (a Zed 2 frame has 0.9).
#: Checked on the header before the pixels are decoded, so a small file whose header claims
#: 60 000 × 60 000 is refused at once.
MAX_IMAGE_PIXELS = 100_000_000


def _check_pixel_count(file: Path) -> None:
    """Refuse an image whose header claims more than :data:`MAX_IMAGE_PIXELS` pixels.

    The header is read with Pillow, which decodes nothing yet; a format Pillow does not know is
    left to OpenCV's own limit.
    """
    from PIL import Image, UnidentifiedImageError

    too_many = f"more than the {MAX_IMAGE_PIXELS} pixels an image may have"
    try:
        with Image.open(file) as image:
            width, height = image.size
    except Image.DecompressionBombError as exc:  # Pillow's own, higher limit
        raise ImageError(f"image {str(file)!r}: its header claims {too_many}") from exc
    except (UnidentifiedImageError, OSError, ValueError):
        return
    if width * height > MAX_IMAGE_PIXELS:
        raise ImageError(f"image {str(file)!r}: its header says {width} x {height}, {too_many}")


def read_image(path: str | Path) -> ImageFile:
    """Read an image with ``cv2.imread(..., IMREAD_UNCHANGED)`` and turn BGR(A) into RGB.

    Args:
        path: Any file OpenCV reads (PNG, JPEG, TIFF, ...), grey, BGR or BGRA, 8 or 16 bit.

    Returns:
        The pixels, at their stored depth, and how to bring a σ to the 0–255 scale.

    Raises:
        ImageError: The file is missing or unreadable, or has another depth or channel count.
    """
    import cv2

    file = Path(path)
    if not file.is_file():
        raise ImageError(f"image {str(file)!r}: no such file")
    _check_pixel_count(file)
    try:
        pixels = cv2.imread(str(file), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:  # OpenCV's own size limit, a damaged header
        reason = " ".join(str(exc).split()).rsplit(") ", 1)[-1]
        raise ImageError(f"image {str(file)!r}: OpenCV cannot read it ({reason})") from exc
    if pixels is None:
        raise ImageError(f"image {str(file)!r}: OpenCV cannot read it as an image")
    if pixels.dtype == np.uint8:
        depth, scale = 8, 1.0
    elif pixels.dtype == np.uint16:
        depth, scale = 16, 65535.0 / 255.0
    else:
        raise ImageError(
            f"image {str(file)!r}: {pixels.dtype} pixels are not supported; give 8 or 16 bit"
        )
    if pixels.ndim == 3 and pixels.shape[2] == 1:
        pixels = pixels[:, :, 0]
    if pixels.ndim == 2:
        layout = "grey"
    elif pixels.ndim == 3 and pixels.shape[2] in (3, 4):
        layout = "bgr" if pixels.shape[2] == 3 else "bgra"
        pixels = np.ascontiguousarray(pixels[:, :, 2::-1])  # BGR(A) -> RGB, alpha dropped
    else:
        raise ImageError(
            f"image {str(file)!r}: shape {pixels.shape} is not supported; give grey, BGR or BGRA"
        )
    return ImageFile(pixels=pixels, path=file, bit_depth=depth, scale=scale, layout=layout)
