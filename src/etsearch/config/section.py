"""The base of every scenario section and the value types the sections share.

A section is a frozen, strictly validated pydantic model
(:data:`etsearch.settings.SETTINGS_CONFIG`); a section that is a domain's own settings
(``space``, the energy model's part of ``energy``) subclasses that domain's
:class:`~etsearch.settings.Settings` instead.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, Field

from etsearch.settings import SETTINGS_CONFIG, in_section

__all__ = ["Coordinate", "NoiseLevel", "Point", "Section", "Width", "in_section"]


class Section(BaseModel):
    """A scenario section: frozen, strict, no unknown keys, no NaN or inf."""

    model_config = SETTINGS_CONFIG


#: A coordinate of a point in the cell, in [m] (the cell is a few metres across).
Coordinate = Annotated[float, Field(ge=-100.0, le=100.0)]

#: A point (x, y, z) in the cell, in [m], visual-system frame.
Point = tuple[Coordinate, Coordinate, Coordinate]

#: A noise level or a change of it, in [DN] on the 0–255 scale (bounded so σ² stays finite).
NoiseLevel = Annotated[float, Field(ge=-1.0e4, le=1.0e4)]

#: A well's width, in [m], > 0 and at most 100 m.
Width = Annotated[float, Field(gt=0.0, le=100.0)]
