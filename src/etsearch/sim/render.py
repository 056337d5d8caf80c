"""Offscreen rendering of the cell's cameras, with a clear error when no GL works.

etsearch sets ``MUJOCO_GL=egl`` when no display is set (see ``etsearch/__init__.py``); MuJoCo
then renders through EGL (Mesa's software rasteriser on a machine without a GPU).
"""

from __future__ import annotations

import importlib
import os
from typing import TypeVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from etsearch import glenv
from etsearch.errors import RenderError

__all__ = ["Canvas", "camera_option", "make_canvas", "make_renderer", "render_camera"]

_R = TypeVar("_R", bound=mujoco.Renderer)


def _use_offscreen_backend() -> None:
    """Honour ``MUJOCO_GL=egl|osmesa`` even when mujoco was imported before it was set.

    MuJoCo picks its GL backend once, when ``mujoco`` is first imported; a program that imports
    mujoco before etsearch (which sets ``MUJOCO_GL=egl`` on a machine without a display) would
    otherwise try GLFW and fail without a display.
    """
    want = os.environ.get("MUJOCO_GL", "").lower().strip()
    if want not in ("egl", "osmesa"):
        return
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # another MuJoCo layout: leave its choice alone
        return
    current = getattr(gl_context, "GLContext", None)
    if current is not None and current.__module__.startswith(f"mujoco.{want}"):
        return
    try:
        gl_context.GLContext = importlib.import_module(f"mujoco.{want}").GLContext
    except (ImportError, AttributeError, OSError):
        return  # the renderer's own error (below) then says what is missing


class Canvas(mujoco.Renderer):
    """A renderer that draws frames of any size up to the model's offscreen buffer.

    MuJoCo's offscreen framebuffer is ``vis.global_.offwidth`` × ``offheight`` pixels whatever
    size a :class:`mujoco.Renderer` is made for; the renderer draws into, and reads back, its
    (0, 0, width, height) corner. A canvas moves that corner's size per frame (:meth:`resize`),
    so one GL context, with one upload of the model's meshes and textures (about 0.2 s of CPU
    each on Mesa's software rasteriser), serves frames, windows and reduced frames of every size;
    a frame's pixels are those a renderer made for its size gives
    (``tests/test_render.py`` checks that).
    """

    def resize(self, width: int, height: int) -> Canvas:
        """Draw the next frames at ``width`` × ``height`` pixels; returns the canvas.

        Raises:
            ValueError: The size is not positive or exceeds the offscreen buffer.
        """
        w, h = int(width), int(height)
        buffer = (int(self._model.vis.global_.offwidth), int(self._model.vis.global_.offheight))
        if not (0 < w <= buffer[0] and 0 < h <= buffer[1]):
            raise ValueError(
                f"a {w}x{h} frame does not fit the {buffer[0]}x{buffer[1]} offscreen buffer"
            )
        if (w, h) != (self.width, self.height):
            self._width, self._height = w, h
            self._rect = mujoco.MjrRect(0, 0, w, h)
        return self


def make_renderer(
    model: mujoco.MjModel, width: int, height: int, *, samples: int | None = None
) -> mujoco.Renderer:
    """An offscreen renderer of ``width`` × ``height`` pixels.

    Args:
        model: The compiled model.
        width: Frame width, in [px].
        height: Frame height, in [px].
        samples: Multisample anti-aliasing samples of its offscreen buffer (0: off); the
            model's ``vis.quality.offsamples`` when None. MuJoCo reads that field when it makes
            the GL context, so each renderer keeps the count it was made with. Mesa's software
            rasteriser (llvmpipe) offers 4 samples only: any count above 0 gives 4 there.

    Raises:
        RenderError: No OpenGL context could be made; the message says what to try.
    """
    return _make(mujoco.Renderer, model, width, height, samples)


def make_canvas(model: mujoco.MjModel, *, samples: int | None = None) -> Canvas:
    """A :class:`Canvas` over the model's whole offscreen buffer (first drawn at its full size).

    Args:
        model: The compiled model; its ``vis.global_.offwidth`` × ``offheight`` bound every
            frame the canvas draws.
        samples: As for :func:`make_renderer`.

    Raises:
        RenderError: No OpenGL context could be made; the message says what to try.
    """
    width, height = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
    return _make(Canvas, model, width, height, samples)


def _make(cls: type[_R], model: mujoco.MjModel, width: int, height: int, samples: int | None) -> _R:
    if glenv.MUJOCO_GL_ERROR is not None:
        raise RenderError(glenv.MUJOCO_GL_ERROR)
    _use_offscreen_backend()
    before = int(model.vis.quality.offsamples)
    if samples is not None:
        model.vis.quality.offsamples = int(samples)
    try:
        return cls(model, height=int(height), width=int(width))
    except Exception as exc:  # MuJoCo raises several types depending on the GL backend
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        raise RenderError(
            f"offscreen rendering failed with MUJOCO_GL={backend}: {exc}. Install Mesa's EGL "
            "(Debian: libegl1 libgl1-mesa-dri) or set MUJOCO_GL=osmesa with libosmesa6."
        ) from exc
    finally:
        model.vis.quality.offsamples = before


def camera_option() -> mujoco.MjvOption:
    """What a camera sees: the scene without MuJoCo's site markers.

    Sites are the model's reference frames (the marker's, the camera's optical centre, the tool
    tip); MuJoCo draws those of groups 0–2 by default, and the marker's 3 mm site sphere pokes
    1.6 mm through the red disk's face, biasing its detected centre. A real camera sees none of
    them.
    """
    option = mujoco.MjvOption()
    option.sitegroup[:] = 0
    return option


def render_camera(renderer: mujoco.Renderer, data: mujoco.MjData, camera: str) -> NDArray[np.uint8]:
    """Render one RGB frame from a named camera, shape (height, width, 3), without the sites."""
    renderer.update_scene(data, camera=camera, scene_option=camera_option())
    return renderer.render()
