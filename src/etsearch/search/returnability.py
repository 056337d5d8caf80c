"""Returnability over the energy graph.

The returnable set, cheapest multi-hop energies, and the check that a run ended able to reach
its best measured node.

The nodes and the energy model form a complete directed graph whose edge i → j costs E(P_i, P_j)
[J] (not symmetric, and not always obeying the triangle inequality, so a detour through a third
node can be cheaper than the direct move). Two questions are asked of it:

* while searching (:func:`returnable_mask`): from the current node c with energy E left, which
  nodes j can the camera move to and still come back to its home node h (the best node measured
  so far)? A SafeMDP-style returnable set, certified by the direct way back:
  E(c, j) + E(j, h) ≤ E. After that move the certificate still holds, because either h stays the
  home and E − E(c, j) ≥ E(j, h), or j is better and becomes the home at cost 0;
* after a run (:func:`return_check`): did it end where its best measured node is out of reach?
  That uses the cheapest multi-hop energy (:func:`shortest_energies`), so a run is not blamed for
  a way home that exists through other nodes.

This module imports only numpy and the energy rows; ``etsearch bench invariants`` reuses
:func:`return_check`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import ArgumentError

__all__ = [
    "ReturnCheck",
    "best_measured",
    "combined_n",
    "detour_energies",
    "energy_slack",
    "path_from_predecessors",
    "return_check",
    "returnable_mask",
    "shortest_energies",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Relative tolerance of every return-reserve comparison, dimensionless ([J] of slack per [J]).
#: Why it exists: a reserve check compares a sum of move energies, E(c, j) + E(j, h), with the
#: energy left, itself the budget minus a running sum of moves; both sides carry rounding errors of
#: a few ulps, so a move that leaves exactly the way back (the equality case of eq. (12)) could be
#: refused by rounding alone. The slack it grants is :func:`energy_slack`, in [J]:
#: ``RTOL · max(1 J, |E|)``, far below any move's energy and far above float64 rounding.
#: The policies' reserve checks (:func:`returnable_mask`, the paper rule of
#: :meth:`~etsearch.search.policy.BasePolicy.explorable`) and :func:`return_check` all use it.
RTOL = 1e-9


class _Rows(Protocol):
    """What :func:`return_check` reads of :class:`~etsearch.dynamics.energy_rows.EnergyRows`."""

    matrix: NDArray[np.float64] | None

    def row(self, source: int) -> FloatArray: ...


def energy_slack(energy_left: float) -> float:
    """The slack of a reserve check at ``energy_left``: ``RTOL · max(1 J, |E|)``, in [J].

    A cost C [J] is within the energy left E [J] when ``C <= E + energy_slack(E)``.
    """
    return RTOL * max(1.0, abs(energy_left))


def best_measured(explored: Mapping[int, float]) -> int:
    """The node with the smallest measured N; ties go to the lower index (as every policy does).

    Args:
        explored: Node index -> measured N, at least one entry.

    Raises:
        ArgumentError: Nothing explored.
    """
    if not explored:
        raise ArgumentError("best_measured needs at least one explored node")
    return min(explored, key=lambda i: (explored[i], i))


def returnable_mask(row: ArrayLike, back: ArrayLike, energy_left: float) -> NDArray[np.bool_]:
    """The returnable set: nodes j with E(c, j) + E(j, h) ≤ E.

    Args:
        row: E(P_c, P_j) from the current node c to every node, shape (n,), in [J].
        back: E(P_j, P_h) from every node to the home node h, shape (n,), in [J].
        energy_left: E, in [J].

    Returns:
        Boolean mask, shape (n,).
    """
    r = np.asarray(row, dtype=float)
    b = np.asarray(back, dtype=float)
    return np.asarray(r + b <= energy_left + energy_slack(energy_left))


def shortest_energies(
    matrix: ArrayLike, source: int, *, reverse: bool = False
) -> tuple[FloatArray, IntArray]:
    """Cheapest multi-hop energy from ``source`` to every node (Dijkstra on the dense graph).

    Args:
        matrix: E[i, j] >= 0, the energy of the move i → j, shape (n, n), in [J]; inf where a move
            is impossible.
        source: The start node.
        reverse: If true, the cheapest energy from every node *to* ``source`` (Dijkstra on the
            transposed graph); predecessors then point towards ``source``.

    Returns:
        ``(energy, predecessor)``: shape (n,) each, energy in [J] (inf where unreachable), and the
        node before each node on its cheapest path (−1 at the source and where unreachable).
        Ties between equal paths go to the lower-index predecessor, so the result is
        deterministic.

    Raises:
        ArgumentError: A matrix that is not square, a negative energy, or a bad source.
    """
    m = np.asarray(matrix, dtype=float)
    if m.ndim != 2 or m.shape[0] != m.shape[1]:
        raise ArgumentError(f"energy matrix must be square (n, n); got shape {m.shape}")
    n = m.shape[0]
    if not 0 <= source < n:
        raise ArgumentError(f"source node {source} is outside 0..{n - 1}")
    if np.any(m < 0.0):
        raise ArgumentError("energy matrix has negative entries; Dijkstra needs E >= 0")
    if reverse:
        m = m.T
    dist = np.full(n, np.inf)
    pred = np.full(n, -1, dtype=np.int64)
    done = np.zeros(n, dtype=bool)
    dist[source] = 0.0
    for _ in range(n):
        open_dist = np.where(done, np.inf, dist)
        u = int(np.argmin(open_dist))
        if not np.isfinite(open_dist[u]):
            break
        done[u] = True
        cand = dist[u] + m[u]
        better = ~done & (cand < dist)
        dist[better] = cand[better]
        pred[better] = u
    return dist, pred


def path_from_predecessors(pred: ArrayLike, source: int, target: int) -> list[int]:
    """The node sequence ``source … target`` from :func:`shortest_energies` predecessors.

    Args:
        pred: Predecessors, shape (n,), from a forward search from ``source``.
        source: The start node.
        target: The end node.

    Raises:
        ArgumentError: ``target`` is not reachable from ``source``.
    """
    p = np.asarray(pred, dtype=np.int64)
    path = [int(target)]
    while path[-1] != source:
        prev = int(p[path[-1]])
        if prev < 0 or len(path) > p.size:
            raise ArgumentError(f"node {target} is not reachable from node {source}")
        path.append(prev)
    return path[::-1]


@dataclass(frozen=True)
class ReturnCheck:
    """Whether a run ended able to reach its best measured node.

    Attributes:
        final_node: Where the run ended.
        best_node: The node with the smallest measured N (ties to the lower index).
        energy_left_J: Energy left at the end, in [J].
        return_energy_J: Cheapest energy from the final node to the best node, in [J]
            (multi-hop where the full energy matrix is known, else the direct move).
        multi_hop: Whether ``return_energy_J`` is the multi-hop cheapest energy.
        at_best: The run ended at its best measured node.
        violation: The run ended away from its best node and could not reach it:
            ``return_energy_J`` > ``energy_left_J``.
    """

    final_node: int
    best_node: int
    energy_left_J: float
    return_energy_J: float
    multi_hop: bool
    at_best: bool
    violation: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view."""
        return asdict(self)


def detour_energies(
    row: FloatArray, back: FloatArray, current: int, candidates: IntArray
) -> FloatArray:
    """What visiting each candidate adds to going home now: E(c, j) + E(j, h) − E(c, h) ≥ 0.

    Args:
        row: E(c, ·) from the current node c, shape (n,), in [J].
        back: E(·, h) to the home node h, shape (n,), in [J].
        current: The current node c.
        candidates: The nodes j, shape (m,).

    Returns:
        The detours, shape (m,), in [J].
    """
    return np.asarray(np.maximum(row[candidates] + back[candidates] - back[current], 0.0))


def combined_n(values: Sequence[float]) -> float:
    """The N of a node measured k times: (mean of √N_i)², the N of the mean σ̂.

    σ̂ is proportional to √N with a relative, unbiased error, so the mean σ̂ has 1/√k of one
    measurement's relative error. Equal measurements keep their value exactly.

    Args:
        values: The node's N, one per measurement, at least one.
    """
    if not values:
        raise ArgumentError("combined_n needs at least one measurement")
    if all(v == values[0] for v in values):
        return float(values[0])
    return float(np.mean([math.sqrt(max(float(v), 0.0)) for v in values])) ** 2


def return_check(
    path: Sequence[tuple[int, float] | tuple[int, float, bool]], energy_left: float, rows: _Rows
) -> ReturnCheck:
    """Check the end of a run: can the camera still reach its best measured node?

    Args:
        path: Every visited node in order as ``(index, N)`` or ``(index, N, measured)``
            (:attr:`~etsearch.search.result.PathRecord.measured`: False for a revisit that
            took no new measurement, whose N is then left out); a node's measurements are
            combined as the policies combine them (:func:`combined_n`).
        energy_left: Energy left at the end of the run, in [J].
        rows: The energy rows the run used; with a full ``matrix`` the way back is the cheapest
            multi-hop one, else the direct move.

    Raises:
        ArgumentError: An empty path.
    """
    if not path:
        raise ArgumentError("return_check needs a path with at least the start node")
    measured: dict[int, list[float]] = {}
    for entry in path:
        values = measured.setdefault(int(entry[0]), [])
        if not values or len(entry) < 3 or entry[2]:
            values.append(float(entry[1]))
    explored = {node: combined_n(values) for node, values in measured.items()}
    final = int(path[-1][0])
    best = best_measured(explored)
    multi = rows.matrix is not None
    if final == best:
        back = 0.0
    elif rows.matrix is not None:
        back = float(shortest_energies(rows.matrix, best, reverse=True)[0][final])
    else:
        back = float(rows.row(final)[best])
    violation = final != best and back > energy_left + energy_slack(energy_left)
    return ReturnCheck(final, best, float(energy_left), back, multi, final == best, violation)
