"""The arm's poses during a recorded move: the designed response of an analytic move, decimation.

A recording shows the camera arm moving between nodes. With the MuJoCo backend the simulated
trajectory is decimated to the recording's rate (:func:`decimate`); with the analytic backend
the designed joint response is rebuilt from the energy model (:func:`designed_move`), timed as
the model times the move (:func:`move_timing`) without pricing its energy.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import SpeedLimit

if TYPE_CHECKING:
    from etsearch.search.loop import SearchSetup

__all__ = ["decimate", "designed_move", "move_timing"]

FloatArray = NDArray[np.float64]


def designed_move(
    setup: SearchSetup, source: int, target: int, trajectory_hz: float
) -> tuple[FloatArray, FloatArray, float]:
    """The designed joint response of an analytic move up to its end.

    Eqs. 47–49 for the delayed step, the loop's response to the minimum-jerk reference for
    the smooth one.

    Args:
        setup: The run's setup (its energy rows and camera configurations).
        source: The node the move leaves.
        target: The node it reaches.
        trajectory_hz: Rate of the poses, in [Hz]; 0 gives none.

    Returns:
        ``(times, q, settle)``: times from the move's start, shape (k,), in [s]; the camera
        arm's joint positions, shape (k, n_joints), in [rad]; the move's duration, in [s].
    """
    from etsearch.dynamics.trajectory import joint_response

    rows = setup.rows
    q = setup.configurations
    model = rows.model
    dq = q[target] - q[source]
    if model.smooth:
        # The smooth reference's duration depends on the drive limits: ask the model.
        planned = model.energies(q[source], q[target])
        scale, settle = float(planned.scale_s[0]), float(planned.duration_s[0])
    else:
        scale, settle = move_timing(rows, source, target)
    if trajectory_hz <= 0.0 or settle <= 0.0:
        return np.zeros(0), np.zeros((0, 6)), settle
    times = np.arange(0.0, settle, 1.0 / trajectory_hz)
    smooth = model.profile(scale).smooth if model.smooth else None
    if smooth is not None:
        return times, q[source] + np.multiply.outer(smooth.designed(times), dq), settle
    resp = joint_response(times, dq, model.settings.tau_in, scale)
    return times, q[source] + resp.q, settle


def move_timing(rows: Any, source: int, target: int) -> tuple[float, float]:
    """τ_delay and settling time of the model's move, in [s], without pricing its energy.

    The speed-limit rule of :meth:`etsearch.dynamics.energy.EnergyModel.energies`: a move whose peak
    joint speed would pass a limit is slowed to the smallest τ_delay on the 5 % ladder that
    respects it (``speed_limit: time_scale``). The peak speed falls about as 1/τ_delay, so the
    search starts at the rung that rule predicts and steps from there (two or three unit
    responses instead of one per rung).
    """
    from etsearch.dynamics.energy import TIME_SCALE_LADDER

    model = rows.model
    s = model.settings
    q = rows.configurations
    dq = np.abs(q[target] - q[source])
    if not np.any(dq > 0.0):
        return float(s.tau_delay), 0.0
    prof = model.profile()
    ratio = float((dq / np.asarray(model.robot.max_speed, dtype=float)).max())
    tau = prof.tau_delay
    if s.speed_limit == SpeedLimit.TIME_SCALE and ratio * prof.peak_speed > 1.0 + 1e-12:
        start = s.tau_delay if s.tau_delay > 0.0 else s.tau_in

        def ok(k: int) -> bool:
            return bool(model.profile(start * TIME_SCALE_LADDER**k).peak_speed * ratio <= 1.0)

        # peak speed × τ_delay is nearly constant: start next to the answer, then step
        k = max(0, math.floor(math.log(ratio * model.profile(start).peak_speed, TIME_SCALE_LADDER)))
        k = min(k, 2000)
        if ok(k):
            while k > 0 and ok(k - 1):
                k -= 1
        else:
            while k < 2000 and not ok(k + 1):
                k += 1
            k += 1
        tau = start * TIME_SCALE_LADDER**k
    return float(tau), float(model.profile(tau).settling_s)


def decimate(times: FloatArray, rate_hz: float) -> NDArray[np.int64]:
    """Indices of ``times`` about 1/rate_hz apart, the first and last included."""
    t = np.asarray(times, dtype=float)
    slots = np.floor((t - t[0]) * rate_hz + 1e-9).astype(np.int64)
    keep = np.flatnonzero(np.diff(slots, prepend=-1) > 0)
    return np.unique(np.append(keep, t.size - 1))
