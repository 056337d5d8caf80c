"""The errors of σ estimates against the injected σ (``etsearch bench noise``'s metrics)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["NoiseMetrics", "noise_metrics"]


@dataclass(frozen=True)
class NoiseMetrics:
    """Errors of σ estimates against the injected σ (:func:`noise_metrics`).

    Attributes:
        mae: Mean |σ̂ - σ|, on the 0–255 scale.
        median_rel_error: Median |σ̂/σ - 1|.
        n_error: Median |(σ̂/σ)² - 1|, the error of the paper's N = (σ/σ_target)².
        median_bias: Median σ̂/σ - 1, signed.
        n: How many estimates.
    """

    mae: float
    median_rel_error: float
    n_error: float
    median_bias: float
    n: int

    def to_dict(self) -> dict[str, Any]:
        """The metrics as plain JSON, in the order above."""
        return asdict(self)


def noise_metrics(estimates: NDArray[np.float64], truth: NDArray[np.float64]) -> NoiseMetrics:
    """Errors of σ estimates against the injected σ.

    Args:
        estimates: σ̂, shape (k,), 0–255 scale.
        truth: σ, shape (k,), > 0.
    """
    est = np.asarray(estimates, dtype=np.float64)
    sig = np.asarray(truth, dtype=np.float64)
    ratio = est / sig
    return NoiseMetrics(
        mae=float(np.mean(np.abs(est - sig))),
        median_rel_error=float(np.median(np.abs(ratio - 1.0))),
        n_error=float(np.median(np.abs(ratio**2 - 1.0))),
        median_bias=float(np.median(ratio - 1.0)),
        n=int(est.size),
    )
