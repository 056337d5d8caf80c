"""Energy rows: E(P_i, P_j) from one node to every node of the operational space, cached.

Each iteration of the search needs the energy of the move from the current node to every node
(eq. 8), and below E_T also from every node to the best explored node (eq. 13). Both are one
batched call of :meth:`etsearch.energy.EnergyModel.energies`; this class adds the node
configurations and a least-recently-used cache, so a node visited twice costs nothing.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.energy import EnergyBatch, EnergyModel
from etsearch.errors import EtsearchError

__all__ = ["EnergyRows"]

FloatArray = NDArray[np.float64]


class EnergyRows:
    """Cached energy rows and columns over a fixed set of node configurations.

    Args:
        model: The energy model.
        configurations: One joint configuration per node, shape (n, 6), in [rad]
            (see :func:`etsearch.space.camera_configurations`).
        max_cached: How many rows and columns to keep.
    """

    def __init__(self, model: EnergyModel, configurations: ArrayLike, max_cached: int = 4096):
        q = np.asarray(configurations, dtype=float)
        if q.ndim != 2 or q.shape[1] != 6 or not np.isfinite(q).all():
            raise EtsearchError(
                f"configurations must be a finite array of shape (n, 6); got {q.shape}"
            )
        self.model = model
        self.configurations = q
        self.max_cached = int(max_cached)
        self._cache: OrderedDict[tuple[str, int], EnergyBatch] = OrderedDict()
        self.hits = 0
        self.misses = 0

    @property
    def size(self) -> int:
        """Number of nodes."""
        return int(self.configurations.shape[0])

    def _check(self, index: int) -> int:
        if not 0 <= int(index) < self.size:
            raise EtsearchError(f"node index {index} is outside 0..{self.size - 1}")
        return int(index)

    def _lookup(self, kind: str, index: int) -> EnergyBatch:
        key = (kind, self._check(index))
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            self.hits += 1
            return hit
        self.misses += 1
        q = self.configurations
        if kind == "row":
            batch = self.model.energies(q[key[1]], q)
        else:
            batch = self.model.energies(q, np.broadcast_to(q[key[1]], q.shape))
        self._cache[key] = batch
        if len(self._cache) > self.max_cached:
            self._cache.popitem(last=False)
        return batch

    def row_batch(self, source: int) -> EnergyBatch:
        """All moves from ``source`` to every node, with settling times and feasibility."""
        return self._lookup("row", source)

    def row(self, source: int) -> FloatArray:
        """E(P_source, P_j) for every node j, shape (n,), in [J]; 0 at j = source."""
        return self.row_batch(source).energy_J

    def column(self, target: int) -> FloatArray:
        """E(P_i, P_target) for every node i, shape (n,), in [J] (moves back to ``target``)."""
        return self._lookup("column", target).energy_J

    def clear(self) -> None:
        """Forget every cached row and column."""
        self._cache.clear()
