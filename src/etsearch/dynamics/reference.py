"""A reference a real joint controller can track: a minimum-jerk move through the Youla loop.

The paper's reference (eq. 45) is a delayed step, q_ref(t) = q_a + Δq (1 − exp(−t/τ_delay)):
its velocity jumps to Δq/τ_delay at t = 0, and with τ_in = 10 ms the loop chases that jump with
an acceleration spike (96 % of ∫q̈² in the first 50 ms, 5.3 kN·m on joint 1 for Table 1's move).
No industrial controller is commanded that way: trajectory generators hand the position loop a
reference whose speed and acceleration are bounded and continuous.

The ``smooth`` reference is the minimum-jerk (quintic) move of duration T,

    q_ref(t) = q_a + Δq s(t/T),   s(x) = 10x³ − 15x⁴ + 6x⁵ for 0 <= x <= 1, 1 after,

whose speed and acceleration start and end at zero (peak speed 15/8·Δq/T, peak acceleration
10/√3·Δq/T²). The joint follows it through the same closed loop as the paper's reference,
T(s) = (3τs + 1)/(τs + 1)³ with τ = τ_in (:mod:`etsearch.dynamics.trajectory`); because the
quintic is twice continuously differentiable and starts at rest, q̇ and q̈ are the loop's
responses to ṡ and s̈, each computed by :func:`scipy.signal.lsim` (exact for a piecewise-linear
input) on a dense uniform grid. The tracking error is about 3τ_in² s̈, millimetres of a radian.

The response is linear in Δq, so one unit profile of duration T serves every move of that
duration. Angles are in [rad], times in [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import ArgumentError

__all__ = [
    "SMOOTH_PEAK_ACCEL",
    "SMOOTH_PEAK_SPEED",
    "SMOOTH_TAIL_TAUS",
    "SmoothResponse",
    "min_jerk",
    "smooth_response",
]

FloatArray = NDArray[np.float64]

#: Peak of ṡ for a unit move of unit duration: 15/8.
SMOOTH_PEAK_SPEED = 15.0 / 8.0

#: Peak of |s̈| for a unit move of unit duration: 10/√3.
SMOOTH_PEAK_ACCEL = 10.0 / math.sqrt(3.0)

#: The move is over this many τ_in after the reference ends (e^-8 of the lag is left).
SMOOTH_TAIL_TAUS = 8.0

#: Dense samples per interval of the energy grid (the lsim grid is this much finer).
_REFINE = 8


def min_jerk(t: ArrayLike, duration: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The unit minimum-jerk reference s(t/T) and its first two time derivatives.

    Args:
        t: Times since the start of the move, any shape, in [s], >= 0.
        duration: The reference's duration T, in [s], > 0.

    Returns:
        s, ṡ in [1/s] and s̈ in [1/s²], each of the shape of ``t``; s = 1 and ṡ = s̈ = 0
        for t >= T.

    Raises:
        ArgumentError: ``duration`` is not finite and positive.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ArgumentError(f"duration = {duration!r}: the reference needs a finite T > 0 s")
    x = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)
    x2 = x * x
    s = x2 * x * (10.0 + x * (-15.0 + 6.0 * x))
    sd = 30.0 * x2 * (1.0 - x) ** 2 / duration
    sdd = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / duration**2
    return s, sd, sdd


@dataclass(frozen=True)
class SmoothResponse:
    """The closed-loop unit response to a minimum-jerk reference, on a uniform grid.

    Attributes:
        duration: The reference's duration T, in [s].
        tau_in: The loop's time constant τ_in, in [s].
        t: Sample times from 0 to ``end_s``, shape (n,), in [s].
        q, qd, qdd: Unit response (Δq = 1) and its derivatives, shape (n,), in [1], [1/s],
            [1/s²].
        end_s: When the move is over: T + 8 τ_in, in [s].
        settling_s: Last time the response is outside ``band`` of its end, in [s].
        peak_speed: max |q̇| for Δq = 1 (dense grid), in [1/s].
        peak_accel: max |q̈| for Δq = 1 (dense grid), in [1/s²].
        dense_t, dense_q: The dense response the grid was taken from, shape (k,), for
            interpolating the designed trajectory at other times.
    """

    duration: float
    tau_in: float
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    end_s: float
    settling_s: float
    peak_speed: float
    peak_accel: float
    dense_t: FloatArray
    dense_q: FloatArray

    def designed(self, t: ArrayLike) -> FloatArray:
        """The unit response at arbitrary times ``t`` (any shape), in [1]; 1 after the end."""
        q: FloatArray = np.interp(np.asarray(t, dtype=float), self.dense_t, self.dense_q, right=1.0)
        return q


def smooth_response(
    duration: float, tau_in: float, *, samples: int = 64, band: float = 0.03
) -> SmoothResponse:
    """The unit response of the Youla loop to a minimum-jerk reference of duration T.

    Args:
        duration: T, in [s], > 0.
        tau_in: τ_in of the loop, in [s], > 0.
        samples: Points of the returned uniform grid over [0, T + 8 τ_in], >= 3.
        band: Settling band, a fraction of Δq, in (0, 1).

    Returns:
        The response; see :class:`SmoothResponse`.

    Raises:
        ArgumentError: A bad duration, τ_in, sample count or band.
    """
    if not (math.isfinite(tau_in) and tau_in > 0.0):
        raise ArgumentError(f"tau_in = {tau_in!r}: the loop needs a finite τ_in > 0 s")
    if samples < 3:
        raise ArgumentError(f"samples = {samples}: need at least 3")
    if not 0.0 < band < 1.0:
        raise ArgumentError(f"band = {band!r}: need 0 < band < 1")
    end = duration + SMOOTH_TAIL_TAUS * tau_in
    dense = np.linspace(0.0, end, (samples - 1) * _REFINE + 1)
    s, sd, sdd = min_jerk(dense, duration)
    tau = tau_in
    from scipy import signal  # imported here: scipy.signal costs 0.8 s of CPU to import

    loop = signal.lti([3.0 * tau, 1.0], [tau**3, 3.0 * tau**2, 3.0 * tau, 1.0])
    q = signal.lsim(loop, s, dense)[1]
    qd = signal.lsim(loop, sd, dense)[1]
    qdd = signal.lsim(loop, sdd, dense)[1]
    outside = np.flatnonzero(np.abs(q - 1.0) > band)
    settling = float(dense[outside[-1] + 1]) if outside.size else 0.0
    keep = slice(None, None, _REFINE)
    return SmoothResponse(
        duration=float(duration),
        tau_in=float(tau_in),
        t=dense[keep].copy(),
        q=np.asarray(q[keep], dtype=float),
        qd=np.asarray(qd[keep], dtype=float),
        qdd=np.asarray(qdd[keep], dtype=float),
        end_s=float(end),
        settling_s=settling,
        peak_speed=float(np.abs(qd).max()),
        peak_accel=float(np.abs(qdd).max()),
        dense_t=dense,
        dense_q=np.asarray(q, dtype=float),
    )
