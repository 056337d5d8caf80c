"""The result of a noise estimate, shared by every estimator."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from etsearch.choices import Channel, EstimatorName

__all__ = ["NoiseEstimate"]


@dataclass(frozen=True)
class NoiseEstimate:
    """One single-image (or two-frame) estimate of the noise standard deviation.

    Attributes:
        sigma: Estimated standard deviation of additive white noise, on the 0–255 scale of the
            chosen channel, >= 0.
        estimator: Name of the estimator (a key of :data:`etsearch.vision.noise.ESTIMATORS`).
        channel: Channel the estimate is for: ``"grey"``, ``"red"``, ``"green"`` or ``"blue"``.
        patches: Number of patches the estimate used (patch-based estimators), else ``None``.
    """

    sigma: float
    estimator: EstimatorName
    channel: Channel
    patches: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """The estimate as a JSON-ready dict: ``sigma``, ``estimator``, ``channel``, ``patches``."""
        return asdict(self)
