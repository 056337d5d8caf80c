"""The ``noise.field`` sections: the spatial noise field σ(p) a scenario describes."""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, model_validator

from etsearch.choices import FieldKind
from etsearch.config.section import NoiseLevel, Point, Section, Width
from etsearch.vision.fields import GaussianMixtureField, GridField, load_grid_field

__all__ = [
    "FIELDS",
    "FieldConfig",
    "GaussianTerm",
    "GaussiansField",
    "GridFieldConfig",
    "TwoMinimumField",
]


class GaussianTerm(Section):
    """One Gaussian well (negative amplitude) or bump (positive) of a noise field.

    Attributes:
        center: Centre (x, y, z) in [m], visual-system frame.
        amplitude: Peak change of the single-frame noise σ, in [DN] (the 0–255 scale).
        width: Standard deviation of the Gaussian, in [m].
    """

    center: Point
    amplitude: NoiseLevel
    width: Width


class GaussiansField(Section):
    """Single-frame noise σ(p) = base + Σ amplitude · exp(−|p − center|² / (2 width²)).

    Attributes:
        kind: ``"gaussians"``.
        base: Noise level far from every term, in [DN] (the 0–255 scale).
        terms: The wells and bumps.
    """

    kind: Literal["gaussians"] = "gaussians"
    base: Annotated[float, Field(gt=0.0, le=1.0e4)] = 8.0
    terms: tuple[GaussianTerm, ...] = ()

    def build(self, rng: np.random.Generator) -> GaussianMixtureField:
        """The field (no randomness)."""
        del rng
        return _mixture(self.base, [(t.center, t.amplitude, t.width) for t in self.terms])


class TwoMinimumField(Section):
    """The paper's Figure 22 field: a base level with two Gaussian wells.

    Attributes:
        kind: ``"two_minimum"``.
        base: Noise level far from the wells, in [DN] (the 0–255 scale).
        global_center, local_center: Well centres (x, y, z), in [m], visual-system frame.
        global_depth, local_depth: How much each well lowers σ at its centre, in [DN]; the
            global well is the deeper one.
        global_width, local_width: Standard deviations of the wells, in [m].
        jitter: Standard deviation of a random offset of each well centre, in [m], drawn from the
            run's seed (0: the same field for every seed).
    """

    kind: Literal["two_minimum"]
    base: Annotated[float, Field(gt=0.0, le=1.0e4)] = 8.0
    global_center: Point
    global_depth: Annotated[float, Field(gt=0.0, le=1.0e4)] = 6.0
    global_width: Width = 0.08
    local_center: Point
    local_depth: Annotated[float, Field(gt=0.0, le=1.0e4)] = 4.0
    local_width: Width = 0.08
    jitter: Annotated[float, Field(ge=0.0, le=10.0)] = 0.0

    @model_validator(mode="after")
    def _global_is_deeper(self) -> TwoMinimumField:
        if not self.global_depth > self.local_depth:
            raise ValueError(
                f"global_depth ({self.global_depth}) must exceed local_depth ({self.local_depth})"
            )
        if not self.global_depth < self.base:
            raise ValueError(
                f"global_depth ({self.global_depth}) must stay below base ({self.base}) so σ > 0"
            )
        return self

    def build(self, rng: np.random.Generator) -> GaussianMixtureField:
        """The field, with the wells jittered by ``rng`` when ``jitter`` > 0."""
        centers = np.array([self.global_center, self.local_center], dtype=float)
        if self.jitter > 0.0:
            centers = centers + self.jitter * rng.standard_normal(centers.shape)
        return _mixture(
            self.base,
            [
                (centers[0], -self.global_depth, self.global_width),
                (centers[1], -self.local_depth, self.local_width),
            ],
        )


class GridFieldConfig(Section):
    """σ given on a regular grid in an ``.npz`` file (arrays x, y, z, sigma), interpolated.

    Attributes:
        kind: ``"grid"``.
        file: Path of the ``.npz`` file; relative paths are relative to the scenario file.
    """

    kind: Literal["grid"]
    file: Annotated[str, Field(min_length=1)]

    def build(self, rng: np.random.Generator) -> GridField:
        """The field (no randomness)."""
        del rng
        return load_grid_field(self.file)


def _mixture(base: float, terms: list[tuple[Any, float, float]]) -> GaussianMixtureField:
    return GaussianMixtureField(
        base=float(base),
        centers=np.array([t[0] for t in terms], dtype=float).reshape(-1, 3),
        amplitudes=np.array([t[1] for t in terms], dtype=float),
        widths=np.array([t[2] for t in terms], dtype=float),
    )


FieldConfig = Annotated[
    GaussiansField | TwoMinimumField | GridFieldConfig, Field(discriminator="kind")
]

#: The noise-field sections by ``noise.field.kind`` (each class's ``kind`` is its key).
FIELDS: dict[FieldKind, type[GaussiansField | TwoMinimumField | GridFieldConfig]] = {
    FieldKind.GAUSSIANS: GaussiansField,
    FieldKind.TWO_MINIMUM: TwoMinimumField,
    FieldKind.GRID: GridFieldConfig,
}
