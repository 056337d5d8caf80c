"""``MUJOCO_GL`` before MuJoCo is imported: a bad value is caught, a headless default is set.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and raises a bare
``RuntimeError`` for a value it does not know, so a typo would make every etsearch command a
traceback. :func:`prepare` (called first thing by ``import etsearch``) checks the value: a bad one
is removed from this process's environment and remembered in :data:`MUJOCO_GL_ERROR`, so that
etsearch still imports, the CLI refuses to run in one line (exit code 2) and
:func:`etsearch.sim.render.make_renderer` raises a RenderError with the same message. With no
display and no value it sets ``MUJOCO_GL=egl``, so offscreen rendering works on headless machines.

A base module: it imports nothing of etsearch.
"""

from __future__ import annotations

import os

__all__ = ["MUJOCO_GL_ERROR", "MUJOCO_GL_VALUES", "prepare"]

#: The values of ``MUJOCO_GL`` MuJoCo accepts on Linux (any other makes ``import mujoco`` raise).
MUJOCO_GL_VALUES: tuple[str, ...] = (
    "",
    "egl",
    "osmesa",
    "glfw",
    "glx",
    "enable",
    "enabled",
    "on",
    "true",
    "1",
    "disable",
    "disabled",
    "off",
    "false",
    "0",
)

#: Why ``MUJOCO_GL`` was refused, or None when its value is usable (or unset).
MUJOCO_GL_ERROR: str | None = None


def prepare() -> str | None:
    """Check ``MUJOCO_GL`` and set the headless default; returns :data:`MUJOCO_GL_ERROR`."""
    global MUJOCO_GL_ERROR
    value = os.environ.get("MUJOCO_GL")
    if value is not None and value.lower().strip() not in MUJOCO_GL_VALUES:
        MUJOCO_GL_ERROR = (
            f"MUJOCO_GL={value!r} is not a MuJoCo GL backend; use egl, osmesa or glfw, or unset it"
        )
        del os.environ["MUJOCO_GL"]
    if not os.environ.get("DISPLAY") and "MUJOCO_GL" not in os.environ:
        os.environ["MUJOCO_GL"] = "egl"
    return MUJOCO_GL_ERROR
