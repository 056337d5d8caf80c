"""Batched damped-least-squares inverse kinematics of a :class:`SerialChain`'s end frame.

Levenberg–Marquardt steps q ← q + Jᵀ(JJᵀ + λ²I)⁻¹e with the step clipped and, where limits apply,
q projected onto them, for all problems at once (:func:`solve_ik`), from several deterministic
seeds: random configurations from the seeded generator, then the solution of the nearest solved
problem (:func:`solve_with_seeds`).

Lengths in [m], angles in [rad].
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field
from scipy.spatial import cKDTree

from etsearch.robot.serial_chain import SerialChain
from etsearch.settings import Settings

__all__ = ["IKSettings", "solve_ik", "solve_with_seeds"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class IKSettings(Settings):
    """Settings of the batched damped-least-squares IK.

    Attributes:
        seeds: Random seed configurations tried per problem (before the neighbour passes).
        neighbour_passes: Passes that seed each unsolved problem with its nearest solved one's q.
        iterations: Damped-least-squares steps per attempt.
        damping: λ of Jᵀ(JJᵀ + λ²I)⁻¹, in [m] (and [rad]).
        max_step: Largest joint step per iteration, in [rad] (the whole step is scaled down).
        tolerance_m: Largest position error of a solution, in [m].
        tolerance_rad: Largest orientation error of a solution, in [rad].
        seed: Seed of the generator that draws the seed configurations.
    """

    seeds: Annotated[int, Field(ge=1, le=64)] = 6
    neighbour_passes: Annotated[int, Field(ge=0, le=10)] = 2
    iterations: Annotated[int, Field(ge=1, le=2000)] = 120
    damping: Annotated[float, Field(gt=0.0, le=1.0)] = 0.03
    max_step: Annotated[float, Field(gt=0.0, le=3.2)] = 0.4
    tolerance_m: Annotated[float, Field(gt=0.0, le=0.01)] = 1e-5
    tolerance_rad: Annotated[float, Field(gt=0.0, le=0.1)] = 1e-3
    seed: Annotated[int, Field(ge=0)] = 0


def solve_ik(
    chain: SerialChain,
    positions: ArrayLike,
    *,
    rotations: ArrayLike | None = None,
    directions: ArrayLike | None = None,
    seeds: ArrayLike,
    limits: bool = True,
    settings: IKSettings | None = None,
) -> tuple[FloatArray, BoolArray]:
    """Batched damped-least-squares IK of the end frame, one attempt per problem.

    Exactly one of ``rotations`` (the full orientation) and ``directions`` (only the frame's x
    axis, the optical axis; the roll about it is free) is given.

    Args:
        chain: The arm.
        positions: Target positions, shape (n, 3), in [m].
        rotations: Target rotations, shape (n, 3, 3).
        directions: Target x axes, unit vectors, shape (n, 3).
        seeds: Start configurations, shape (n, nq), in [rad].
        limits: Project every iterate onto the joint limits.
        settings: Solver settings.

    Returns:
        ``(q, solved)``: the final configurations, shape (n, nq), in [rad], and whether each
        meets the tolerances (and the limits, when ``limits``), shape (n,).
    """
    s = settings or IKSettings()
    target = np.atleast_2d(np.asarray(positions, dtype=float))
    if (rotations is None) == (directions is None):
        raise ValueError("give exactly one of rotations and directions")
    q = np.array(seeds, dtype=float).reshape(target.shape[0], chain.nq)
    if limits:
        q = np.clip(q, chain.lower, chain.upper)
    goal = None if rotations is None else np.asarray(rotations, dtype=float)
    aim = None if directions is None else np.asarray(directions, dtype=float)
    _iterate(chain, q, target, goal, aim, limits, s)
    return q, _solved(chain, q, target, rotations, directions, limits, s)


def _iterate(
    chain: SerialChain,
    q: FloatArray,
    target: FloatArray,
    goal: FloatArray | None,
    aim: FloatArray | None,
    limits: bool,
    s: IKSettings,
) -> None:
    """The damped-least-squares steps, in place on ``q``, until each problem converges."""
    lo, hi = chain.lower, chain.upper
    eye = np.eye(6) * s.damping**2
    active = np.arange(target.shape[0])
    for _ in range(s.iterations):
        if active.size == 0:
            break
        pos, rot, jac = chain.jacobian(q[active])
        e_pos = target[active] - pos
        if goal is not None:
            g = goal[active]
            e_rot = 0.5 * np.sum(np.cross(rot.transpose(0, 2, 1), g.transpose(0, 2, 1)), axis=1)
        else:
            axis = rot[:, :, 0]
            e_rot = np.cross(axis, aim[active])  # type: ignore[index]
            perp = np.eye(3) - axis[:, :, None] * axis[:, None, :]
            jac[:, 3:] = perp @ jac[:, 3:]
        done = (np.linalg.norm(e_pos, axis=1) < 0.01 * s.tolerance_m) & (
            np.linalg.norm(e_rot, axis=1) < 0.01 * s.tolerance_rad
        )
        keep = ~done
        active, jac = active[keep], jac[keep]
        err = np.concatenate([e_pos[keep], e_rot[keep]], axis=1)
        jjt = jac @ jac.transpose(0, 2, 1) + eye
        step = (jac.transpose(0, 2, 1) @ np.linalg.solve(jjt, err[:, :, None]))[:, :, 0]
        norm = np.max(np.abs(step), axis=1, keepdims=True)
        step *= np.minimum(1.0, s.max_step / np.maximum(norm, 1e-300))
        q[active] += step
        if limits:
            q[active] = np.clip(q[active], lo, hi)


def _solved(
    chain: SerialChain,
    q: FloatArray,
    target: FloatArray,
    rotations: ArrayLike | None,
    directions: ArrayLike | None,
    limits: bool,
    s: IKSettings,
) -> BoolArray:
    """Whether each final configuration meets the tolerances (and the limits), shape (n,)."""
    lo, hi = chain.lower, chain.upper
    pos, rot = chain.fk(q)
    e_pos = np.linalg.norm(target - pos, axis=1)
    if rotations is not None:
        goal = np.asarray(rotations, dtype=float)
        cos = np.clip((np.einsum("nij,nij->n", rot, goal) - 1.0) / 2.0, -1.0, 1.0)
    else:
        cos = np.clip(np.einsum("ni,ni->n", rot[:, :, 0], np.asarray(directions)), -1.0, 1.0)
    solved: BoolArray = (e_pos <= s.tolerance_m) & (np.arccos(cos) <= s.tolerance_rad)
    if limits:
        solved &= np.all((q >= lo - 1e-9) & (q <= hi + 1e-9), axis=1)
    return solved


def _seed_configurations(chain: SerialChain, count: int, rng: np.random.Generator) -> FloatArray:
    """``count`` configurations drawn uniformly inside the limits (and [-π, π]), in [rad]."""
    lo = np.maximum(chain.lower, -math.pi)
    hi = np.minimum(chain.upper, math.pi)
    return rng.uniform(lo, hi, size=(count, chain.nq))


def solve_with_seeds(
    chain: SerialChain,
    positions: FloatArray,
    *,
    rotations: FloatArray | None = None,
    directions: FloatArray | None = None,
    limits: bool,
    settings: IKSettings,
    rng: np.random.Generator,
) -> tuple[FloatArray, BoolArray]:
    """:func:`solve_ik` from random seeds first, then neighbour passes, on the problems unsolved.

    Args:
        chain: The arm.
        positions: Target positions, shape (n, 3), in [m].
        rotations: Target rotations, shape (n, 3, 3) (or ``directions``, as for :func:`solve_ik`).
        directions: Target x axes, unit vectors, shape (n, 3).
        limits: Keep every configuration inside the joint limits.
        settings: Solver settings (seeds, neighbour passes).
        rng: Draws the seed configurations.

    Returns:
        ``(q, solved)``: configurations, shape (n, nq), in [rad] (NaN where unsolved), and
        whether each problem was solved, shape (n,).
    """
    n = positions.shape[0]
    q_out = np.full((n, chain.nq), np.nan)
    solved = np.zeros(n, dtype=bool)
    seeds = _seed_configurations(chain, settings.seeds, rng)

    def attempt(idx: NDArray[np.int64], start: FloatArray) -> None:
        if idx.size == 0:
            return
        q, ok = solve_ik(
            chain,
            positions[idx],
            rotations=None if rotations is None else rotations[idx],
            directions=None if directions is None else directions[idx],
            seeds=start,
            limits=limits,
            settings=settings,
        )
        q_out[idx[ok]] = q[ok]
        solved[idx[ok]] = True

    for seed in seeds:
        idx = np.flatnonzero(~solved)
        attempt(idx, np.broadcast_to(seed, (idx.size, chain.nq)))
    for _ in range(settings.neighbour_passes):
        idx = np.flatnonzero(~solved)
        done = np.flatnonzero(solved)
        if idx.size == 0 or done.size == 0:
            break
        _, nearest = cKDTree(positions[done]).query(positions[idx])
        attempt(idx, q_out[done[nearest]])
    return q_out, solved
