"""A Gaussian-process posterior over a fixed node set, grown one measurement at a time.

For measured nodes m = (m_1 … m_k) with values y (shape (k,)), a kernel K and noise variance
σ², the posterior at every node x of the fixed set (n nodes) with a constant prior mean μ₀ is

    mean(x) = μ₀ + K(x, m) (K(m, m) + σ² I)⁻¹ (y − μ₀),
    var(x)  = K(x, x) − K(x, m) (K(m, m) + σ² I)⁻¹ K(m, x).

With L the lower Cholesky factor of K(m, m) + σ² I, this class keeps V = L⁻¹ K(m, ·)
(shape (k, n)), a = L⁻¹ y and b = L⁻¹ 1 (shape (k,)) and the column sums of V², so that

    mean = μ₀ + Vᵀ (a − μ₀ b),   var = K(x, x) − Σ_rows V².

μ₀ may change between calls (``safe_bo`` uses the mean of y) at no extra cost. Adding a
measurement at node j needs no triangular solve: the new row of L is l = V[:, j] (column j of
V is L⁻¹ K(m, j)), its diagonal d = √(K(j, j) + σ² − ‖l‖²), and the new row of V is
(K(j, ·) − lᵀ V) / d: O(k n) operations instead of the O(k² n) of a fresh factorisation
(k = 1 000, n = 2 185: about 2 · 10⁶ multiply-adds instead of 2 · 10⁹). A fresh factorisation
(:meth:`rebuild`) gives the same numbers up to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, solve_triangular

from etsearch.errors import ArgumentError

__all__ = ["GrowingPosterior"]

FloatArray = NDArray[np.float64]


@dataclass
class GrowingPosterior:
    """GP posterior at ``n`` fixed nodes, updated by rank-one steps (module docstring).

    Args:
        n: Number of nodes of the fixed set.
        prior_var: K(x, x), the same at every node (a stationary kernel), in units of y².
        noise_var: σ², the noise variance of one measurement, in units of y², > 0.
    """

    n: int
    prior_var: float
    noise_var: float
    nodes: list[int] = field(default_factory=list)
    _v: FloatArray = field(default_factory=lambda: np.empty((0, 0)), repr=False)
    _a: FloatArray = field(default_factory=lambda: np.empty(0), repr=False)
    _b: FloatArray = field(default_factory=lambda: np.empty(0), repr=False)
    _sumsq: FloatArray = field(default_factory=lambda: np.empty(0), repr=False)

    def __post_init__(self) -> None:
        if self.noise_var <= 0.0:
            raise ArgumentError(f"noise_var must be > 0; got {self.noise_var}")
        self._sumsq = np.zeros(self.n)

    @property
    def size(self) -> int:
        """Number of measurements k."""
        return len(self.nodes)

    def _reserve(self, needed: int) -> None:
        if self._v.shape[0] >= needed:
            return
        cap = min(max(32, 2 * needed), max(self.n, needed))
        k = self.size
        grown, a, b = np.empty((cap, self.n)), np.empty(cap), np.empty(cap)
        if k:
            grown[:k], a[:k], b[:k] = self._v[:k], self._a[:k], self._b[:k]
        self._v, self._a, self._b = grown, a, b

    def append(self, node: int, y: float, k_row: FloatArray) -> None:
        """Add one measurement.

        Args:
            node: Its node index, in 0..n−1, not measured yet.
            y: The measured value.
            k_row: K(node, x) for every node x, shape (n,).
        """
        k = self.size
        self._reserve(k + 1)
        v = self._v[:k]
        l_vec = v[:, node]
        d2 = self.prior_var + self.noise_var - float(self._sumsq[node])
        d = float(np.sqrt(max(d2, 1e-12 * self.noise_var)))
        row = (k_row - l_vec @ v) / d
        self._v[k] = row
        self._a[k] = (y - float(l_vec @ self._a[:k])) / d
        self._b[k] = (1.0 - float(l_vec @ self._b[:k])) / d
        self._sumsq += row * row
        self.nodes.append(int(node))

    def rebuild(self, nodes: list[int], y: FloatArray, k_mm: FloatArray, k_mx: FloatArray) -> None:
        """Factorise from scratch.

        Args:
            nodes: The measured nodes, length k.
            y: Their values, shape (k,).
            k_mm: K(m, m) without the noise, shape (k, k).
            k_mx: K(m, x) for every node x, shape (k, n).
        """
        k = len(nodes)
        self.nodes = []
        self._sumsq = np.zeros(self.n)
        self._reserve(k)
        if k == 0:
            return
        chol = cho_factor(k_mm + self.noise_var * np.eye(k), lower=True)[0]
        self._v[:k] = solve_triangular(chol, k_mx, lower=True)
        both = solve_triangular(chol, np.column_stack([y, np.ones(k)]), lower=True)
        self._a[:k], self._b[:k] = both[:, 0], both[:, 1]
        self._sumsq = np.einsum("kn,kn->n", self._v[:k], self._v[:k])
        self.nodes = [int(i) for i in nodes]

    def posterior(self, prior_mean: float) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and variance at every node, shape (n,) each, in units of y and y²."""
        k = self.size
        coef = self._a[:k] - prior_mean * self._b[:k]
        mean = prior_mean + coef @ self._v[:k]
        var = np.maximum(self.prior_var - self._sumsq, 0.0)
        return mean, var
