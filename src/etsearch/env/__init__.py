"""The search as a Gymnasium environment (the ``env`` extra): :class:`CameraSearchEnv`.

Importing this package registers ``etsearch/CameraSearch-v0``, so that
``gymnasium.make("etsearch/CameraSearch-v0", scenario="paper_fig22")`` builds one (without the
import, ``gymnasium.make("etsearch.env:etsearch/CameraSearch-v0", ...)`` imports it first). It
may import ``sim`` and everything below it; nothing else in etsearch imports it, so
``import etsearch`` never loads gymnasium.
"""

from __future__ import annotations

import gymnasium as gym

from etsearch.env.camera_search import ENV_ID, CameraSearchEnv

__all__ = ["ENV_ID", "CameraSearchEnv"]

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="etsearch.env.camera_search:CameraSearchEnv")
