"""Per-joint closed-loop responses of the paper's feedback-linearised Youla controller (§4.4).

Each joint is the double integrator G_p(s) = 1/s² of eq. (33), driven by the virtual input
v = q̈ (erratum 2) and closed by G_c(s) = (3τs + 1)/(τ³s + 3τ²) with τ = ``tau_in`` (eq. (32),
corrected per erratum 1). The closed loop from the reference to q is

    T(s) = G_c G_p / (1 + G_c G_p) = (3τs + 1) / (τs + 1)³.

The reference is the delayed step of eq. (45), q_ref(t) = q_initial + Δq (1 − exp(−t/τ_d)) with
τ_d = ``tau_delay``; τ_d = 0 is the plain step of eqs. (37)-(39). The closed forms (47)-(49)
divide by (τ_in − τ_d) up to the third power, which is 0/0 at τ_in = τ_d (erratum 4) and loses
digits near it. This module never forms those quotients. The delayed response is the step
response passed through the first-order lag 1/(τ_d s + 1), so it is a sum of terms

    ∫₀ᵗ b e^{−b(t−u)} (u^k/k!) e^{−au} du = b t^{k+1} e^{−min(a,b) t} G_{k+1}((a − b) t),

with a = 1/τ_in, b = 1/τ_d and G_j one of two bounded, entire functions of z = (a − b)t:
φ_j(z) = ∫₀¹ e^{(1−θ)z} θ^{j−1}/(j−1)! dθ for z ≤ 0 (the φ-functions of exponential integrators)
or ψ_j(z) = ∫₀¹ e^{−zθ} θ^{j−1}/(j−1)! dθ for z ≥ 0. Both are evaluated by a Taylor series for
|z| < 1 and by a forward recurrence otherwise, to about 1e-15 relative, with no cancellation at
τ_in = τ_d (z ≡ 0 there). See ``docs/trajectory.md`` for the derivation and checks.

Angles are in [rad], times in [s]; every response is linear in Δq = q_final − q_initial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import ScenarioError

__all__ = [
    "DEFAULT_MOVE_RTOL",
    "DEFAULT_SETTLING_BAND",
    "DEFAULT_TAU_DELAY",
    "DEFAULT_TAU_IN",
    "JointResponse",
    "delayed_reference",
    "joint_response",
    "move_duration",
    "settling_time",
    "time_grid",
]

#: Controller time constant τ_in, in [s]. The paper does not give it; 10 ms with a 3 % band
#: reproduces Table 1's settling-time column within 0.03 s (erratum 5, docs/trajectory.md).
DEFAULT_TAU_IN: float = 0.01

#: Delay constant τ_delay of eq. (45), in [s]. Table 1's 0.2 s row costs about 0.1 ws a move,
#: the per-move cost that the paper's §6 budgets imply (erratum 15).
DEFAULT_TAU_DELAY: float = 0.2

#: Settling band as a fraction of |Δq| (3 %), the band that matches Table 1 (erratum 5).
DEFAULT_SETTLING_BAND: float = 0.03

#: Band, as a fraction of |Δq|, that :func:`move_duration` waits for by default.
DEFAULT_MOVE_RTOL: float = 1e-6

# Below this ratio τ_d/τ_in the step formulas are used. The lag changes a function f with
# f(0) = 0 by at most τ_d ‖f'‖ (‖lag(f) − f‖ ≤ τ_d ‖f'‖), so q and q̇ then differ from the
# delayed response by less than one rounding error; q̈ does too for t ≫ τ_d (the step's q̈ jumps
# to 3/τ_in² at t = 0, the delayed one rises within a few τ_d < 1e-18 τ_in). It also keeps
# 1/τ_d finite.
_STEP_RATIO = 2.0**-60

# Taylor coefficients, in increasing powers of z, of φ_j(z) = Σ z^m/(m + j)! and of
# ψ_j(z) = Σ (−z)^m / (m! (j − 1)! (m + j)), j = 1, 2, 3. Twenty terms give full double precision
# for |z| < 1 (the first dropped term is below 1/21! ≈ 2e-20).
_N_TAYLOR = 20
_PHI_COEFFS = tuple(
    np.array([1.0 / math.factorial(m + j) for m in range(_N_TAYLOR)])[::-1] for j in (1, 2, 3)
)
_PSI_COEFFS = tuple(
    np.array(
        [
            (-1.0) ** m / (math.factorial(m) * math.factorial(j - 1) * (m + j))
            for m in range(_N_TAYLOR)
        ]
    )[::-1]
    for j in (1, 2, 3)
)


@dataclass(frozen=True, eq=False)
class JointResponse:
    """Closed-loop response of one or more joints on a time grid, relative to q_initial.

    Shapes: ``t`` has shape (n,) (or whatever shape was passed); ``q``, ``qd`` and ``qdd`` have
    shape ``t.shape + delta_q.shape``, e.g. (n,) for a scalar Δq and (n, j) for j joints.

    Attributes:
        t: Time since the start of the move, in [s], shape (n,).
        q: Joint angle change q(t) − q_initial, in [rad] (eq. (48); eq. (38) for τ_delay = 0).
        qd: Joint velocity q̇(t), in [rad/s] (eq. (49); eq. (39) for τ_delay = 0).
        qdd: Joint acceleration q̈(t), in [rad/s²], equal to the virtual input v(t) (eq. (47)
            corrected per erratum 3; eq. (37) for τ_delay = 0).
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]

    @property
    def v(self) -> NDArray[np.float64]:
        """Virtual input of the feedback linearisation, equal to q̈, in [rad/s²] (erratum 2)."""
        return self.qdd


def joint_response(
    t: ArrayLike,
    delta_q: ArrayLike = 1.0,
    tau_in: float = DEFAULT_TAU_IN,
    tau_delay: float = DEFAULT_TAU_DELAY,
) -> JointResponse:
    """Closed-loop angle, velocity and acceleration of joints following a delayed step.

    For τ_delay > 0 these are eqs. (48), (49) and (47) of the paper (the latter corrected per
    erratum 3), evaluated in a form without the (τ_in − τ_delay) denominators, so they are exact
    at τ_in = τ_delay too (erratum 4). For τ_delay = 0 they are the step responses (38), (39)
    and (37). The work is one pass of numpy over ``t``; the Δq dependence is an outer product.

    Args:
        t: Time since the start of the move, in [s], shape (n,) (any shape works), each finite
            and >= 0.
        delta_q: Step size Δq = q_final − q_initial, in [rad]; scalar, shape (j,) for j joints,
            or any shape, e.g. (m, j) for m moves.
        tau_in: Controller time constant τ_in, in [s], > 0.
        tau_delay: Delay constant τ_delay of the reference, in [s], >= 0.

    Returns:
        The response; ``q``, ``qd`` and ``qdd`` have shape ``t.shape + delta_q.shape``, e.g.
        (n, j), and ``q`` is relative to q_initial.

    Raises:
        ScenarioError: If ``tau_in`` or ``tau_delay`` is out of range, ``t`` is negative or not
            finite, or ``delta_q`` is not finite.
    """
    tau_in = _check_tau_in(tau_in)
    tau_delay = _check_tau_delay(tau_delay)
    times = _check_times(t)
    dq = _check_delta_q(delta_q)
    _, q, qd, qdd = _unit_response(times, tau_in, tau_delay)
    return JointResponse(
        t=times,
        q=np.multiply.outer(q, dq),
        qd=np.multiply.outer(qd, dq),
        qdd=np.multiply.outer(qdd, dq),
    )


def delayed_reference(
    t: ArrayLike, delta_q: ArrayLike = 1.0, tau_delay: float = DEFAULT_TAU_DELAY
) -> NDArray[np.float64]:
    """Delayed target q_ref(t) − q_initial = Δq (1 − exp(−t/τ_delay)), eq. (45).

    Eq. (45) is printed without q_initial; the reference here moves from q_initial by Δq, as
    eqs. (47)-(49) assume. τ_delay = 0 gives the step (Δq for every t >= 0).

    Args:
        t: Time since the start of the move, in [s], shape (n,), each finite and >= 0.
        delta_q: Step size Δq, in [rad]; scalar or shape (j,).
        tau_delay: Delay constant τ_delay, in [s], >= 0.

    Returns:
        The reference relative to q_initial, in [rad], shape ``t.shape + delta_q.shape``.

    Raises:
        ScenarioError: If ``tau_delay`` is out of range, ``t`` is negative or not finite, or
            ``delta_q`` is not finite.
    """
    tau_delay = _check_tau_delay(tau_delay)
    times = _check_times(t)
    unit = np.ones_like(times) if tau_delay == 0.0 else -np.expm1(-times / tau_delay)
    return np.multiply.outer(unit, _check_delta_q(delta_q))


def settling_time(
    tau_in: float = DEFAULT_TAU_IN,
    tau_delay: float = DEFAULT_TAU_DELAY,
    band: float = DEFAULT_SETTLING_BAND,
) -> float:
    """Last time the response leaves the band |q(t) − q_final| <= band·|Δq|.

    The system is linear, so the result does not depend on Δq. q̇ is an exponential polynomial
    with at most three real zeros counted with multiplicity, two of them at t = 0, so q has at
    most one extremum for t > 0: the overshoot peak (present for τ_delay < 3 τ_in). The peak is
    found with Brent's method on q̇; the answer is then the unique crossing of +band after the
    peak, if the peak is above the band, or else the unique crossing of −band before it. Both are
    found with Brent's method on the closed form, to about 1e-15 relative.

    Args:
        tau_in: Controller time constant τ_in, in [s], > 0.
        tau_delay: Delay constant τ_delay, in [s], >= 0.
        band: Half-width of the band as a fraction of |Δq|, in (0, 1).

    Returns:
        The settling time t_s, in [s] (Table 1 of the paper).

    Raises:
        ScenarioError: If an argument is out of range.
    """
    return _settling_time(_check_tau_in(tau_in), _check_tau_delay(tau_delay), _check_band(band))


def move_duration(
    tau_in: float = DEFAULT_TAU_IN,
    tau_delay: float = DEFAULT_TAU_DELAY,
    rtol: float = DEFAULT_MOVE_RTOL,
) -> float:
    """Time horizon of a move: the last time |q(t) − q_final| exceeds rtol·|Δq|.

    q̇ and q̈ decay with the same exponential as q − q_final, so after this time the remaining
    motion (and the energy it needs) is of relative order ``rtol`` as well.

    Args:
        tau_in: Controller time constant τ_in, in [s], > 0.
        tau_delay: Delay constant τ_delay, in [s], >= 0.
        rtol: Remaining error as a fraction of |Δq|, in (0, 1), e.g. 1e-6.

    Returns:
        The duration, in [s]: :func:`settling_time` with ``band=rtol``.

    Raises:
        ScenarioError: If an argument is out of range.
    """
    return _settling_time(
        _check_tau_in(tau_in), _check_tau_delay(tau_delay), _check_band(rtol, "rtol")
    )


def time_grid(
    tau_in: float = DEFAULT_TAU_IN,
    tau_delay: float = DEFAULT_TAU_DELAY,
    *,
    n: int = 1001,
    rtol: float = DEFAULT_MOVE_RTOL,
) -> NDArray[np.float64]:
    """Sample times for one move, graded to resolve both the fast and the slow time constant.

    The times are t_k = h sinh(s_k) with s uniform on [0, asinh(T/h)], T = :func:`move_duration`
    and h the faster time constant, min(τ_in, τ_delay) (τ_in for a step). The spacing is about
    h·Δs near t = 0 and about t·Δs later, so with the default n the first few τ_in hold hundreds
    of samples while the slow tail is still sampled every ~0.1 τ_delay. Use it with
    ``scipy.integrate.simpson`` or ``numpy.trapezoid``, which accept a non-uniform grid.

    Args:
        tau_in: Controller time constant τ_in, in [s], > 0.
        tau_delay: Delay constant τ_delay, in [s], >= 0.
        n: Number of samples, >= 2.
        rtol: Remaining error at the end of the grid, as a fraction of |Δq|, in (0, 1).

    Returns:
        Increasing times from 0 to T, in [s], shape (n,).

    Raises:
        ScenarioError: If an argument is out of range.
    """
    tau_in = _check_tau_in(tau_in)
    tau_delay = _check_tau_delay(tau_delay)
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
        raise ScenarioError(f"n must be an integer >= 2; got {n!r}", field="n")
    duration = _settling_time(tau_in, tau_delay, _check_band(rtol, "rtol"))
    h = _fast_scale(tau_in, tau_delay)
    s = np.linspace(0.0, math.asinh(duration / h), int(n))
    grid = h * np.sinh(s)
    grid[0], grid[-1] = 0.0, duration
    return grid


# --- closed forms ---------------------------------------------------------------------------


def _unit_response(
    t: NDArray[np.float64], tau_in: float, tau_delay: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Response to a unit step, Δq = 1: (q − 1, q, q̇, q̈), each of the shape of ``t``.

    ``t`` in [s] (validated, >= 0); the result in [1], [1], [1/s] and [1/s²].
    """
    a = 1.0 / tau_in
    x = t * a
    if tau_delay <= tau_in * _STEP_RATIO:
        # Eqs. (37)-(39): q = 1 − e^{−x}(1 + x − x²), q̇ = a e^{−x}(3x − x²),
        # q̈ = a² e^{−x}(3 − 5x + x²), with x = t/τ_in.
        ex = np.exp(-x)
        err = -ex * (1.0 + x * (1.0 - x))
        q = -np.expm1(-x) - ex * x * (1.0 - x)
        qd = a * ex * x * (3.0 - x)
        qdd = a * a * ex * (3.0 + x * (x - 5.0))
        return err, q, qd, qdd

    # Delayed step: the step response passed through the lag b/(s + b), b = 1/τ_d. With
    # J_k = a^k ∫₀ᵗ b e^{−b(t−u)} u^k/k! e^{−au} du = x^k e^{−mt} H_{k+1}, m = min(a, b),
    # H_j = y G_j(z), y = t/τ_d, z = (a − b)t:
    #   q − 1 = −e^{−y} − (J_0 + J_1 − 2 J_2),
    #   q̇ = a (3 J_1 − 2 J_2),  q̈ = a² (3 J_0 − 5 J_1 + 2 J_2).
    # (τ_d − τ_in) is exact in floating point when the two are close (Sterbenz).
    c = (tau_delay - tau_in) / (tau_in * tau_delay)  # a − b, in [1/s]
    z = c * t
    H1, H2, H3 = _h_functions(z, t, tau_in, tau_delay, c)
    with np.errstate(over="ignore"):  # t/τ_d may overflow to inf for tiny τ_d: e^{−inf} = 0
        y = t / tau_delay
    em = np.exp(-t / max(tau_in, tau_delay))
    J0 = em * H1
    J1 = em * x * H2
    J2 = em * x * x * H3
    S = J0 + J1 - 2.0 * J2
    err = -np.exp(-y) - S
    q = -np.expm1(-y) - S
    qd = a * (3.0 * J1 - 2.0 * J2)
    qdd = a * a * (3.0 * J0 - 5.0 * J1 + 2.0 * J2)
    return err, q, qd, qdd


def _h_functions(
    z: NDArray[np.float64], t: NDArray[np.float64], tau_in: float, tau_delay: float, c: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """H_j = (t/τ_d) G_j(z) for j = 1, 2, 3, with G = ψ for z >= 0 and G = φ for z < 0.

    The sign of z is that of c = a − b for every sample. Where |z| < 1 a Taylor series is used;
    elsewhere the recurrences φ_{j+1} = (φ_j − 1/j!)/z and ψ_{j+1} = (ψ_j − e^{−z}/j!)/z,
    multiplied through by y = t/τ_d, with y/z = ρ = τ_in/(τ_d − τ_in) so that y itself (which
    overflows for tiny τ_d) is never needed there.
    """
    coeffs = _PSI_COEFFS if c >= 0.0 else _PHI_COEFFS
    H1 = np.empty_like(z)
    H2 = np.empty_like(z)
    H3 = np.empty_like(z)
    small = np.abs(z) < 1.0
    if np.any(small):
        zs = z[small]
        ys = t[small] / tau_delay
        H1[small] = ys * np.polyval(coeffs[0], zs)
        H2[small] = ys * np.polyval(coeffs[1], zs)
        H3[small] = ys * np.polyval(coeffs[2], zs)
    large = ~small
    if np.any(large):
        zl = z[large]
        rho = tau_in / (tau_delay - tau_in)  # y/z; finite because |z| >= 1 needs c != 0
        if c >= 0.0:
            ez = np.exp(-zl)
            h1 = -np.expm1(-zl) * rho
            h2 = h1 / zl - rho * ez
            h3 = h2 / zl - 0.5 * rho * ez
        else:
            h1 = np.expm1(zl) * rho
            h2 = h1 / zl - rho
            h3 = h2 / zl - 0.5 * rho
        H1[large], H2[large], H3[large] = h1, h2, h3
    return H1, H2, H3


# --- settling ---------------------------------------------------------------------------------


def _fast_scale(tau_in: float, tau_delay: float) -> float:
    """Faster time constant of the response, in [s]: τ_in for a step, else min(τ_in, τ_d)."""
    return tau_in if tau_delay <= tau_in * _STEP_RATIO else min(tau_in, tau_delay)


@lru_cache(maxsize=256)
def _settling_time(tau_in: float, tau_delay: float, band: float) -> float:
    """Validated core of :func:`settling_time`, in [s]; cached, since moves share τ's."""
    fast = _fast_scale(tau_in, tau_delay)
    slow = max(tau_in, tau_delay)
    xtol = 1e-15 * fast

    from scipy.optimize import brentq  # imported here: scipy.optimize costs 0.29 s of CPU

    def err(time: float) -> float:
        return float(_unit_response(np.array([time]), tau_in, tau_delay)[0][0])

    def vel(time: float) -> float:
        return float(_unit_response(np.array([time]), tau_in, tau_delay)[2][0])

    # A horizon where the error is well inside the band; the tail decays like e^{−t/slow}.
    t_end = slow * (10.0 + math.log(1.0 / band))
    while abs(err(t_end)) > 1e-3 * band:
        t_end *= 2.0
    # Geometric grid to bracket the (at most one) zero of q̇ in (0, t_end). q̇ > 0 just after 0.
    grid = np.geomspace(1e-6 * fast, t_end, 600)
    qd = _unit_response(grid, tau_in, tau_delay)[2]
    negative = np.flatnonzero(qd < 0.0)
    t_peak = None
    if negative.size:
        i = int(negative[0])
        lo = float(grid[i - 1]) if i > 0 else 0.0
        t_peak = brentq(vel, lo, float(grid[i]), xtol=xtol, rtol=4 * np.finfo(float).eps)
    if t_peak is not None and err(t_peak) > band:
        # Overshoot above the band: q decreases monotonically to q_final after the peak.
        return float(brentq(lambda s: err(s) - band, t_peak, t_end, xtol=xtol, rtol=1e-15))
    # Otherwise q rises monotonically from 0 through 1 − band (before the peak, if any).
    upper = t_peak if t_peak is not None else t_end
    return float(brentq(lambda s: err(s) + band, 0.0, upper, xtol=xtol, rtol=1e-15))


# --- validation -----------------------------------------------------------------------------


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _real(value: object, name: str, allowed: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ScenarioError(
            f"{name} must be a real number ({allowed}); got {_show(value)}", field=name
        )
    number = float(value)
    if not math.isfinite(number):
        raise ScenarioError(f"{name} must be finite ({allowed}); got {number!r}", field=name)
    return number


def _check_tau_in(value: object) -> float:
    allowed = "a time constant in [s], finite and > 0, e.g. 0.01"
    tau = _real(value, "tau_in", allowed)
    if tau <= 0.0:
        raise ScenarioError(f"tau_in must be > 0 ({allowed}); got {tau!r}", field="tau_in")
    return tau


def _check_tau_delay(value: object) -> float:
    allowed = "a time constant in [s], finite and >= 0; 0 means a plain step"
    tau = _real(value, "tau_delay", allowed)
    if tau < 0.0:
        raise ScenarioError(f"tau_delay must be >= 0 ({allowed}); got {tau!r}", field="tau_delay")
    return tau


def _check_band(value: object, name: str = "band") -> float:
    allowed = "a fraction of |Δq| strictly between 0 and 1, e.g. 0.03"
    band = _real(value, name, allowed)
    if not 0.0 < band < 1.0:
        raise ScenarioError(f"{name} must be in (0, 1) ({allowed}); got {band!r}", field=name)
    return band


def _check_times(t: ArrayLike) -> NDArray[np.float64]:
    try:
        times = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(
            f"t must be an array of times in [s]; got {_show(t)}", field="t"
        ) from None
    if not np.all(np.isfinite(times)) or np.any(times < 0.0):
        bad = times[~(np.isfinite(times) & (times >= 0.0))].ravel()[0]
        raise ScenarioError(
            f"t must hold finite times >= 0 in [s] since the start of the move; got {bad!r}",
            field="t",
        )
    return times


def _check_delta_q(delta_q: ArrayLike) -> NDArray[np.float64]:
    try:
        dq = np.asarray(delta_q, dtype=float)
    except (TypeError, ValueError):
        dq = np.array(math.nan)
    if not np.all(np.isfinite(dq)):
        raise ScenarioError(
            f"delta_q must be finite angle changes in [rad]; got {_show(delta_q)}",
            field="delta_q",
        )
    return dq
