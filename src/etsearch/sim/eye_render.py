"""The stereo camera's eyes rendered offscreen: whole, in a window, reduced, through the lens.

:class:`EyeRenderer` owns the GL canvases of one compiled cell (one per sample count,
:class:`~etsearch.sim.render.Canvas`). Every frame is a MuJoCo
pinhole render, with the site markers hidden (:func:`etsearch.sim.render.camera_option`):

* a **whole frame** at ``robot.resolution``;
* a **window** of it: the eye's frustum cut to the window, so its pixels are those of the whole
  frame (to 1 DN on a few pixels) at the cost of the shadow passes and the window's pixels;
* the **reduced frame** the noise estimator reads (``noise.estimator_scale`` < 1), drawn
  without multisampling.

With a lens (``lens.model: brown_conrady``, :mod:`etsearch.vision.lens`), each of them is
rendered a little wider (the frame plus the lens's margins: a frustum that reaches past the
frame), remapped through the eye's distortion and darkened by its vignetting; a window is
rendered from only the part of the wider frame its remap reads.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np
from numpy.typing import NDArray

from etsearch.sim.node_frames import EYES, Window
from etsearch.sim.render import Canvas, camera_option, make_canvas, render_camera
from etsearch.stages import stage
from etsearch.vision.lens import Lens

__all__ = ["EyeRenderer"]

Image = NDArray[np.uint8]
#: A window's source in the wide render is rendered in whole blocks of this many pixels.
_BLOCK_PX = 16


class EyeRenderer:
    """Renders both eyes of the cell's stereo camera.

    Args:
        model: The compiled cell.
        width, height: The eyes' frame, in [px].
        msaa_samples: Multisample anti-aliasing of the full-resolution frames (0: off).
        reduced_size: (width, height) of the estimator's reduced frame, in [px].
        lenses: Each eye's lens at full resolution; none (the pinhole frames) when empty.
        reduced_lenses: Each eye's lens on the reduced frame.

    Raises:
        RenderError: No OpenGL context could be made.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int,
        height: int,
        *,
        msaa_samples: int = 0,
        reduced_size: tuple[int, int] | None = None,
        lenses: Mapping[str, Lens] | None = None,
        reduced_lenses: Mapping[str, Lens] | None = None,
    ) -> None:
        self.model = model
        self.width, self.height = int(width), int(height)
        self.msaa_samples = int(msaa_samples)
        self.reduced_size = reduced_size or (self.width, self.height)
        self.lenses: dict[str, Lens] = dict(lenses or {})
        self.reduced_lenses: dict[str, Lens] = dict(reduced_lenses or {})
        self._option = camera_option()  # no site markers in a camera's frame
        # the offscreen buffer must hold the widest render (a lens's frame and its margins);
        # MuJoCo reads its size when a GL context is made
        sizes = [
            lens.maps().wide_size for lens in (*self.lenses.values(), *self.reduced_lenses.values())
        ]
        wide = max([self.width, *(w for w, _ in sizes)])
        high = max([self.height, *(h for _, h in sizes)])
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), wide)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), high)
        #: One canvas (GL context) per sample count, drawing every size (:class:`Canvas`).
        self.canvases: dict[int, Canvas] = {}
        self._canvas(self.msaa_samples)  # fails here, with the message, when no GL works

    @property
    def renderer(self) -> Canvas:
        """The canvas of the full-resolution frames, drawing whole frames."""
        return self._renderer(self.width, self.height, self.msaa_samples)

    def close(self) -> None:
        """Free the canvases' GL contexts."""
        for canvas in self.canvases.values():
            canvas.close()
        self.canvases.clear()

    def _canvas(self, samples: int) -> Canvas:
        canvas = self.canvases.get(int(samples))
        if canvas is None:
            canvas = make_canvas(self.model, samples=int(samples))
            self.canvases[int(samples)] = canvas
        return canvas

    def _renderer(self, width: int, height: int, samples: int) -> Canvas:
        return self._canvas(samples).resize(width, height)

    def _region(
        self,
        data: mujoco.MjData,
        eye: str,
        region: Window,
        frame: tuple[int, int],
        samples: int,
    ) -> Image:
        """Pixels (row0, row1, col0, col1) of the pinhole frame of size ``frame`` = (w, h).

        The region may reach past the frame: the eye's frustum is cut (or widened) to it.
        """
        r0, r1, c0, c1 = (int(v) for v in region)
        width, height = frame
        renderer = self._renderer(c1 - c0, r1 - r0, samples)
        renderer.update_scene(data, camera=EYES[eye], scene_option=self._option)
        for gl in renderer.scene.camera:
            near = float(gl.frustum_near)
            top, bottom = float(gl.frustum_top), float(gl.frustum_bottom)
            half = float(gl.frustum_width)
            if half <= 0.0:  # no intrinsics: the width follows the whole frame's aspect
                half = 0.5 * (top - bottom) * width / height
            left = float(gl.frustum_center) - half
            span_x, span_y = 2.0 * half, top - bottom
            x0 = left + span_x * c0 / width
            x1 = left + span_x * c1 / width
            gl.frustum_center = 0.5 * (x0 + x1)
            gl.frustum_width = 0.5 * (x1 - x0)
            gl.frustum_top = top - span_y * r0 / height
            gl.frustum_bottom = top - span_y * r1 / height
            gl.frustum_near = near
        return renderer.render()

    def _wide(
        self, data: mujoco.MjData, eye: str, lens: Lens, frame: tuple[int, int], samples: int
    ) -> Image:
        """The pinhole render of ``eye`` that ``lens`` remaps: the frame and its margins."""
        top, bottom, left, right = lens.maps().margin
        w, h = frame
        return self._region(data, eye, (-top, h + bottom, -left, w + right), frame, samples)

    def render(
        self, data: mujoco.MjData, eyes: tuple[str, ...] = ("left", "right")
    ) -> dict[str, Image]:
        """Whole frames of ``eyes`` at the current state, uint8 RGB (H, W, 3).

        One ``render`` stage for the eyes, one ``lens`` stage for each eye's remap.
        """
        frame = (self.width, self.height)
        out: dict[str, Image] = {}
        with stage("render"):
            for eye in eyes:
                lens = self.lenses.get(eye)
                if lens is None:  # render_camera returns a new array: no copy needed
                    out[eye] = render_camera(self.renderer, data, EYES[eye])
                else:
                    out[eye] = self._wide(data, eye, lens, frame, self.msaa_samples)
        for eye in eyes:
            lens = self.lenses.get(eye)
            if lens is not None:
                with stage("lens"):
                    out[eye] = lens.apply(out[eye])
        return out

    def render_reduced(self, data: mujoco.MjData, eye: str) -> Image:
        """The estimator's reduced frame of ``eye``, uint8 RGB (h, w, 3), without MSAA."""
        lens = self.reduced_lenses.get(eye)
        with stage("render"):
            if lens is None:
                return render_camera(self._renderer(*self.reduced_size, 0), data, EYES[eye])
            wide = self._wide(data, eye, lens, self.reduced_size, 0)
        with stage("lens"):
            return lens.apply(wide)

    def render_window(self, data: mujoco.MjData, eye: str, window: Window) -> tuple[Image, Window]:
        """The frame of one eye in ``window`` only, and the part of it inside the frame.

        Args:
            data: The cell's state.
            eye: ``"left"`` or ``"right"``.
            window: (row0, row1, col0, col1) in frame pixels; it may reach past the frame.

        Returns:
            The window's pixels inside the frame, uint8 RGB (h, w, 3), and that part as
            (row0, row1, col0, col1) in frame pixels.

        Raises:
            ValueError: The window lies outside the frame.
        """
        r0, r1, c0, c1 = (int(v) for v in window)
        clipped = (max(r0, 0), min(r1, self.height), max(c0, 0), min(c1, self.width))
        if clipped[1] <= clipped[0] or clipped[3] <= clipped[2]:
            raise ValueError(f"window {window} lies outside the {self.width}x{self.height} frame")
        frame = (self.width, self.height)
        lens = self.lenses.get(eye)
        if lens is None:
            with stage("render"):
                image = self._region(data, eye, (r0, r1, c0, c1), frame, self.msaa_samples)
            crop = image[clipped[0] - r0 : clipped[1] - r0, clipped[2] - c0 : clipped[3] - c0]
            return np.ascontiguousarray(crop), clipped
        top, _, left, _ = lens.maps().margin
        s0, s1, s2, s3 = lens.source_window(clipped)  # in the wide render's pixels
        # rounded up to whole blocks of pixels (a few sizes)
        s1 = s0 + -(-(s1 - s0) // _BLOCK_PX) * _BLOCK_PX
        s3 = s2 + -(-(s3 - s2) // _BLOCK_PX) * _BLOCK_PX
        source = (s0 - top, s1 - top, s2 - left, s3 - left)
        with stage("render"):
            wide_crop = self._region(data, eye, source, frame, self.msaa_samples)
        with stage("lens"):
            return lens.apply_window(wide_crop, (s0, s2), clipped), clipped
