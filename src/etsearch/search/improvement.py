"""The expected improvement below a cap, eqs. (17)–(19), computed where double precision fails.

Eq. (19) scores an unexplored node by N̂ = E[min(Z, c)] for Z ~ 𝒩(μ, σ²) and the cap c (the best
measured N): N̂ = c − EI, with the expected improvement

    EI = σ h(α),   h(α) = α Φ(α) + φ(α),   α = (c − μ) / σ.

In exact arithmetic EI > 0 for every σ > 0, so an unexplored node always scores below the cap
and below every explored node (erratum 19). In double precision c − EI rounds to exactly c once
EI < c · 2⁻⁵³, which for N around 10 happens from (μ − c)/σ ≈ 8: the node then ties with the
explored nodes, the tie-break picks one of those and the search stops although the algorithm
would go on. :func:`log_improvement` gives log EI without that loss, the form of Ament et al.,
"Unexpected improvements to expected improvement for Bayesian optimization" (NeurIPS 2023,
BoTorch's ``log_ei``): for α > −1, log h(α) directly; below, log h(α) = log φ(α) +
log1mexp(log(|α| Φ(α)/φ(α))), with Φ(α)/φ(α) from the scaled complementary error function
(``scipy.special.erfcx``), and the asymptote h(α) → φ(α)/α² where even that underflows.

:func:`expected_capped` keeps N̂ itself (for the record and for ``policy.score: direct``, the
paper's form as computed before); the policies rank by :func:`log_improvement`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import erfcx, ndtr

__all__ = ["expected_capped", "log_improvement"]

FloatArray = NDArray[np.float64]

_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_HALF_LOG_PI_2 = 0.5 * math.log(0.5 * math.pi)
#: Below this α the asymptote h(α) ≈ φ(α) / α² is exact to double precision (1 − 3/α² ≈ 1).
_ASYMPTOTE = -1e6


def expected_capped(mu: ArrayLike, sigma: ArrayLike, cap: float) -> FloatArray:
    """E[min(Z, cap)] for Z ~ 𝒩(μ, σ²): eq. (19) in closed form (erratum 9).

    N̂ = μ Φ(α) − σ φ(α) + cap (1 − Φ(α)), α = (cap − μ)/σ, which is cap − EI(cap), the expected
    improvement below the cap. For σ = 0 it is min(μ, cap). In double precision it equals the
    cap exactly once (μ − cap)/σ exceeds about 8 (see the module); rank by
    :func:`log_improvement` instead.

    Args:
        mu: Means, shape (n,).
        sigma: Standard deviations >= 0, shape (n,).
        cap: The cap N_exp_min.

    Returns:
        Shape (n,).
    """
    mu = np.asarray(mu, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    out: FloatArray = np.minimum(mu, cap)
    pos = sigma > 0.0
    if np.any(pos):
        s = sigma[pos]
        m = mu[pos]
        with np.errstate(over="ignore"):  # a tiny σ makes α huge: φ(α) is then 0
            alpha = (cap - m) / s
            cdf = ndtr(alpha)
            pdf = _INV_SQRT_2PI * np.exp(-0.5 * alpha * alpha)
        out[pos] = m * cdf - s * pdf + cap * (1.0 - cdf)
    return out


def log_improvement(mu: ArrayLike, sigma: ArrayLike, cap: float) -> FloatArray:
    """The log of the expected improvement below the cap, log EI, without loss of precision.

    For σ > 0 it is finite wherever μ and σ are (down to about −10³⁰⁰ for a σ of 10⁻³⁰⁰ and
    (μ − cap)/σ of 10¹⁵⁰); for σ = 0 it is log(max(cap − μ, 0)), −inf at or above the cap.

    Args:
        mu: Means, shape (n,).
        sigma: Standard deviations >= 0, shape (n,).
        cap: The cap N_exp_min.

    Returns:
        log EI, shape (n,); −inf where no improvement is possible.
    """
    mu = np.asarray(mu, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    out = np.full(np.broadcast(mu, sigma).shape, -np.inf)
    gap = cap - mu
    zero = sigma <= 0.0
    with np.errstate(divide="ignore"):
        out[zero & (gap > 0.0)] = np.log(gap[zero & (gap > 0.0)])
    pos = ~zero
    if np.any(pos):
        s = sigma[pos]
        out[pos] = np.log(s) + _log_h(gap[pos] / s)
    return out


def _log_h(alpha: FloatArray) -> FloatArray:
    """The log of h(α) = α Φ(α) + φ(α) > 0, for every finite α; shape of ``alpha``."""
    out = np.empty_like(alpha)
    upper = alpha > -1.0
    a = alpha[upper]
    # h(α) ≥ h(−1) = 0.083 here: no cancellation; α Φ(α) + φ(α) for large α is α to 1e-16
    out[upper] = np.log(a * ndtr(a) + _INV_SQRT_2PI * np.exp(-0.5 * a * a))
    lower = ~upper
    if np.any(lower):
        a = alpha[lower]
        log_phi = -0.5 * a * a - _LOG_SQRT_2PI
        far = a < _ASYMPTOTE
        mid = np.maximum(a, _ASYMPTOTE)  # the branch not taken must stay finite
        # |α| Φ(α)/φ(α) = |α| √(π/2) erfcx(|α|/√2) < 1 for α < 0: h = φ (1 − that)
        w = np.log(-mid) + np.log(erfcx(-mid / math.sqrt(2.0))) + _HALF_LOG_PI_2
        out[lower] = log_phi + np.where(far, -2.0 * np.log(-a), _log1mexp(w))
    return out


def _log1mexp(x: FloatArray) -> FloatArray:
    """log(1 − eˣ) for x < 0, accurate at both ends (Mächler's switch at −log 2)."""
    with np.errstate(divide="ignore"):
        return np.where(x > -math.log(2.0), np.log(-np.expm1(x)), np.log1p(-np.exp(x)))
