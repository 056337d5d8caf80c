"""The unit responses that moves share, and the rung of the time-scaling ladder a move needs.

A move of Δq follows Δq times the unit response of its time scale
(:class:`~etsearch.dynamics.energy_results.MoveProfile`): τ_delay for the delayed step (eq. 45,
:mod:`etsearch.dynamics.trajectory`), the duration T for the smooth reference
(:mod:`etsearch.dynamics.reference`). A move over a limit is slowed down along a geometric ladder
of time scales (:data:`~etsearch.dynamics.energy_settings.TIME_SCALE_LADDER`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Reference
from etsearch.dynamics.energy_results import MoveProfile
from etsearch.dynamics.energy_settings import (
    MAX_SMOOTH_STEP,
    SMOOTH_MIN_DURATION,
    TIME_SCALE_LADDER,
    EnergySettings,
    smooth_duration,
)
from etsearch.dynamics.reference import SMOOTH_PEAK_ACCEL, SMOOTH_PEAK_SPEED, smooth_response
from etsearch.dynamics.trajectory import joint_response, move_duration, settling_time, time_grid
from etsearch.errors import ScenarioError

__all__ = ["delayed_profile", "kinematic_step", "scaled_tau", "smooth_profile"]

FloatArray = NDArray[np.float64]

#: The unit response of a time scale, in [s] (``EnergyModel.profile``, cached).
ProfileOf = Callable[[float], MoveProfile]


def delayed_profile(s: EnergySettings, tau: float, n: int) -> MoveProfile:
    """The delayed step's unit response for τ_delay = ``tau`` [s] on ``n`` samples to settling."""
    t = time_grid(s.tau_in, tau, n=n, rtol=s.settling_band)
    resp = joint_response(t, 1.0, s.tau_in, tau)
    dense_t = np.linspace(0.0, move_duration(s.tau_in, tau), 20001)
    dense = joint_response(dense_t, 1.0, s.tau_in, tau)
    settle = settling_time(s.tau_in, tau, s.settling_band)
    return MoveProfile(
        reference=Reference.DELAYED_STEP,
        scale_s=tau,
        t=t,
        q=resp.q,
        qd=resp.qd,
        qdd=resp.qdd,
        settling_s=settle,
        end_s=settle,
        peak_speed=float(np.abs(dense.qd).max()),
        peak_accel=float(np.abs(dense.qdd).max()),
    )


def smooth_profile(s: EnergySettings, duration: float, n: int) -> MoveProfile:
    """The smooth reference's unit response for T = ``duration`` [s] on ``n`` samples."""
    resp = smooth_response(duration, s.tau_in, samples=n, band=s.settling_band)
    return MoveProfile(
        reference=Reference.SMOOTH,
        scale_s=duration,
        t=resp.t,
        q=resp.q,
        qd=resp.qd,
        qdd=resp.qdd,
        settling_s=resp.settling_s,
        end_s=resp.end_s,
        peak_speed=resp.peak_speed,
        peak_accel=resp.peak_accel,
        smooth=resp,
    )


def scaled_tau(ratio: float, start: float, profile: ProfileOf) -> float:
    """Smallest ladder τ_delay from ``start`` [s] whose unit peak speed × ``ratio`` is within 1.

    Raises:
        ScenarioError: No τ_delay within 2000 rungs will do.
    """
    tau = start
    for _ in range(2000):
        if profile(tau).peak_speed * ratio <= 1.0:
            return tau
        tau *= TIME_SCALE_LADDER
    raise ScenarioError("a move needs an absurd time scaling; check the joint speed limits")


def kinematic_step(
    dq: FloatArray, speed_limit: FloatArray, accel_limit: FloatArray, profile: ProfileOf
) -> NDArray[np.int64]:
    """Shortest ladder rung within the joint speed and acceleration limits, per move.

    Args:
        dq: Joint steps, shape (m, n_joints), in [rad].
        speed_limit: Joint speed limits, shape (6,), in [rad/s].
        accel_limit: Joint acceleration limits, shape (6,), in [rad/s²].
        profile: The smooth reference's unit response of a duration T.

    Returns:
        Ladder rungs, shape (m,).
    """
    speed = (np.abs(dq) / speed_limit).max(axis=1)
    accel = (np.abs(dq) / accel_limit).max(axis=1)
    # T from the quintic's own peaks; then checked against the loop's (a little higher).
    need = np.maximum(SMOOTH_PEAK_SPEED * speed, np.sqrt(SMOOTH_PEAK_ACCEL * accel))
    with np.errstate(divide="ignore"):
        steps = np.ceil(
            np.log(np.maximum(need, 1e-300) / SMOOTH_MIN_DURATION) / math.log(TIME_SCALE_LADDER)
        )
    rungs: NDArray[np.int64] = np.clip(steps, 0, MAX_SMOOTH_STEP).astype(np.int64)
    for i in range(rungs.size):
        while rungs[i] < MAX_SMOOTH_STEP:
            prof = profile(smooth_duration(int(rungs[i])))
            if speed[i] * prof.peak_speed <= 1.0 + 1e-12 and (
                accel[i] * prof.peak_accel <= 1.0 + 1e-12
            ):
                break
            rungs[i] += 1
    return rungs
