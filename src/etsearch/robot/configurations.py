"""Which IK solution each node gets: the arm configuration a controller would hold there.

The camera's pose at a node (its optical centre, looking straight down) has up to eight
closed-form IK branches for the IRB 4600, each with copies whose q4 and q6 differ by whole turns
(:func:`etsearch.robot.kinematics.ik_batch`). A move between two nodes follows the joints from
one configuration to the other, so the choice decides what every move costs. Two branches that
differ only in the wrist (q5 against −q5, with q4 and q6 each turned by half a turn) put the
camera in the same pose; moving between them turns the wrist over: about 180° of q4 and up to
240° of q5 for a move of a few centimetres.

:func:`choose_configurations` places the nodes outward from the one nearest the centroid; each
takes, among its candidates, the one nearest in time (at full joint speed) to its nearest
already-placed node's configuration. The rule (:class:`~etsearch.choices.ConfigurationRule`)
decides the candidates:

* ``continuous`` (the default): the solutions in the seed node's wrist family (the sign of q5),
  where the node has one, else all. The wrist therefore turns over only between a node that has
  a solution in the family and one that has none, and nowhere else.
* ``paper``: all of them. A region where the wrist must be flipped then spreads to neighbours
  that have an unflipped solution, because their nearest placed node is flipped (27 nodes of
  ``paper_fig22`` at z = 1.800–1.818 m).

:func:`wrist_flipped` and :func:`wrist_flip_moves` measure the result.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.choices import ConfigurationRule

__all__ = [
    "FLIP_TURN_RAD",
    "choose_configurations",
    "seed_node",
    "wrist_family",
    "wrist_flip_moves",
    "wrist_flipped",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: A move turns the wrist over when joint 4 or joint 6 turns by more than this, in [rad] (90°).
FLIP_TURN_RAD = 0.5 * np.pi


def wrist_family(q: ArrayLike) -> NDArray[np.int64]:
    """The wrist family of configurations: 0 where q5 ≥ 0, 1 where q5 < 0; shape (...,)."""
    q5 = np.asarray(q, dtype=float)[..., 4]
    return np.where(q5 < 0.0, 1, 0).astype(np.int64)


def _in_family(solutions: ArrayLike, valid: BoolArray, family: int) -> BoolArray:
    """Valid solutions in wrist ``family``, shape (n, b) (NaN solutions count as none)."""
    sols = np.nan_to_num(np.asarray(solutions, dtype=float))
    out: BoolArray = valid & (wrist_family(sols) == family)
    return out


def _nearest(
    q_all: FloatArray, allowed: BoolArray, target: FloatArray, speed: FloatArray
) -> FloatArray:
    """The allowed solution nearest ``target`` in time at full joint speed (ties: sum, order)."""
    with np.errstate(invalid="ignore"):
        times = np.abs(q_all - target) / speed
    cost = times.max(axis=-1) + 1e-3 * times.sum(axis=-1)
    cost = np.where(allowed, cost, np.inf)
    best: FloatArray = q_all[int(np.argmin(cost))]
    return best


def choose_configurations(
    centres: ArrayLike,
    solutions: ArrayLike,
    valid: ArrayLike,
    speed: ArrayLike,
    rule: ConfigurationRule | str = ConfigurationRule.CONTINUOUS,
    reference: ArrayLike | None = None,
) -> FloatArray:
    """One configuration per node, placed outward from the node nearest the centroid.

    Args:
        centres: Node positions, shape (n, 3), in [m].
        solutions: Every IK solution per node, shape (n, b, nq), in [rad] (NaN: none).
        valid: Which solutions exist inside the joint limits, shape (n, b).
        speed: Joint speed limits, shape (nq,), in [rad/s] (the time metric).
        rule: ``continuous`` or ``paper`` (module docstring).
        reference: The configuration the first node's choice is nearest to, shape (nq,), in
            [rad]; its first valid solution when None.

    Returns:
        Joint angles, shape (n, nq), in [rad]; NaN rows where a node has no valid solution.
    """
    rule = ConfigurationRule(rule)
    c = np.atleast_2d(np.asarray(centres, dtype=float))
    sols = np.asarray(solutions, dtype=float)
    ok = np.asarray(valid, dtype=bool)
    rate = np.asarray(speed, dtype=float)
    n, nq = c.shape[0], sols.shape[-1]
    out = np.full((n, nq), np.nan)
    reachable = ok.any(axis=1)
    if not reachable.any():
        return out
    q_all = np.where(np.isfinite(sols), sols, np.inf)
    idx = np.flatnonzero(reachable)
    first = seed_node(c, reachable)
    if reference is None:
        out[first] = sols[first, int(np.argmax(ok[first]))]
    else:
        target = np.asarray(reference, dtype=float).reshape(nq)
        out[first] = _nearest(q_all[first], ok[first], target, rate)
    # the seed's wrist family, and which solutions lie in it
    in_family = _in_family(sols, ok, int(wrist_family(out[first])))
    order = idx[np.argsort(np.linalg.norm(c[idx] - c[first], axis=1), kind="stable")]
    placed = [first]
    for node in order:
        if node == first:
            continue
        d = np.linalg.norm(c[placed] - c[node], axis=1)
        anchor = placed[int(np.argmin(d))]
        allowed = ok[node]
        if rule == ConfigurationRule.CONTINUOUS and in_family[node].any():
            allowed = in_family[node]
        out[node] = _nearest(q_all[node], allowed, out[anchor], rate)
        placed.append(int(node))
    return out


def seed_node(centres: ArrayLike, reachable: ArrayLike) -> int:
    """The node :func:`choose_configurations` places first (-1 when none is reachable).

    The reachable node nearest the centroid of the reachable nodes.
    """
    c = np.atleast_2d(np.asarray(centres, dtype=float))
    idx = np.flatnonzero(np.asarray(reachable, dtype=bool))
    if idx.size == 0:
        return -1
    return int(idx[np.argmin(np.linalg.norm(c[idx] - c[idx].mean(axis=0), axis=1))])


def wrist_flipped(
    centres: ArrayLike, configurations: ArrayLike, solutions: ArrayLike, valid: ArrayLike
) -> BoolArray:
    """Nodes whose configuration has the wrist turned over although an unturned one exists.

    "Turned over" is relative to the seed node's wrist family (:func:`seed_node`); a node is
    counted when its chosen configuration is in the other family while it has a valid solution
    in the seed's.

    Args:
        centres: Node positions, shape (n, 3), in [m].
        configurations: The chosen configurations, shape (n, nq), in [rad].
        solutions: Every IK solution per node, shape (n, b, nq), in [rad] (NaN: none).
        valid: Which solutions exist inside the joint limits, shape (n, b).

    Returns:
        Shape (n,).
    """
    q = np.asarray(configurations, dtype=float)
    ok = np.asarray(valid, dtype=bool)
    seed = seed_node(centres, ok.any(axis=1))
    if seed < 0:
        return np.zeros(q.shape[0], dtype=bool)
    family = int(wrist_family(q[seed]))
    has_family = _in_family(solutions, ok, family).any(axis=1)
    finite = np.isfinite(q).all(axis=1)
    out: BoolArray = finite & has_family & (wrist_family(np.nan_to_num(q)) != family)
    return out


def wrist_flip_moves(q_from: ArrayLike, q_to: ArrayLike) -> BoolArray:
    """Moves that turn joint 4 or joint 6 by more than :data:`FLIP_TURN_RAD`.

    Args:
        q_from: Start configurations, shape (m, nq) or (nq,), in [rad].
        q_to: End configurations, the same shape, in [rad].

    Returns:
        Shape (m,) (or a 0-d array for one move).
    """
    dq = np.abs(np.asarray(q_to, dtype=float) - np.asarray(q_from, dtype=float))
    out: BoolArray = (dq[..., 3] > FLIP_TURN_RAD) | (dq[..., 5] > FLIP_TURN_RAD)
    return out
