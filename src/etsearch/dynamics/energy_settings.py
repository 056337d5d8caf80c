"""How moves are executed and costed: :class:`EnergySettings` and the time-scaling ladder.

The ``energy`` section of a scenario embeds :class:`EnergySettings`; the constants fix the ladder
of time scales a move is slowed down on when it exceeds a limit
(see :mod:`etsearch.dynamics.energy`).
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field

from etsearch.choices import Gravity, MotorModel, Reference, SpeedLimit
from etsearch.dynamics.trajectory import DEFAULT_SETTLING_BAND, DEFAULT_TAU_DELAY, DEFAULT_TAU_IN
from etsearch.settings import Settings

__all__ = [
    "MAX_SMOOTH_STEP",
    "SMOOTH_MAX_DURATION",
    "SMOOTH_MIN_DURATION",
    "TIME_SCALE_LADDER",
    "EnergySettings",
    "smooth_duration",
]

#: Ratio between consecutive τ_delay values (delayed step) or durations T (smooth) tried when
#: a move is time-scaled.
TIME_SCALE_LADDER = 1.05

#: Shortest duration T of a ``smooth`` reference, in [s]; the ladder of durations starts here.
SMOOTH_MIN_DURATION = 0.1

#: Longest duration T of a ``smooth`` reference, in [s]; a move that needs more is refused.
SMOOTH_MAX_DURATION = 60.0

#: The last rung of the smooth reference's ladder, the first at or above
#: :data:`SMOOTH_MAX_DURATION`.
MAX_SMOOTH_STEP = math.ceil(math.log(SMOOTH_MAX_DURATION / SMOOTH_MIN_DURATION, TIME_SCALE_LADDER))


def smooth_duration(step: int) -> float:
    """Duration T of rung ``step`` of the smooth reference's ladder, in [s]."""
    return SMOOTH_MIN_DURATION * TIME_SCALE_LADDER**step


class EnergySettings(Settings):
    """How moves are executed and costed (the ``energy`` section of a scenario embeds these).

    Attributes:
        tau_in: Controller time constant τ_in of G_c, in [s], > 0 (10 ms reproduces Table 1's
            t_s column).
        tau_delay: Time constant τ_delay of the delayed reference (eq. 45), in [s], >= 0.
        settling_band: Settling band as a fraction of the step, in (0, 1) (3 %, erratum 5); a
            move ends when it is settled.
        motor_model: ``"physical"`` (dimensionally consistent, the default) or ``"paper"``
            (eqs. 27–28 as printed, erratum 7).
        gravity: ``"full"`` (the motors hold the arm up) or ``"balanced"`` (static gravity is
            carried by a balancer).
        regeneration: Count regenerated (negative) electrical power as returned energy.
        reference: ``"delayed_step"`` (eq. 45, the paper's) or ``"smooth"`` (a minimum-jerk
            move, as short as the joint speed and acceleration limits allow;
            :mod:`etsearch.dynamics.reference`). ``tau_delay`` applies to the delayed step only.
        speed_limit: What to do with a move over a limit: ``"time_scale"`` (slow it down),
            ``"infeasible"`` (refuse it) or ``"ignore"``. For the delayed step the limits are
            the joint speeds; for the smooth reference they are the drive's motor torque,
            current, voltage and speed (its speed and acceleration limits always hold).
        samples: Time samples per move of the energy integral, in [8, 100 000] (accuracy: see
            ``bench energy``).
    """

    tau_in: Annotated[float, Field(gt=0.0)] = DEFAULT_TAU_IN
    tau_delay: Annotated[float, Field(ge=0.0)] = DEFAULT_TAU_DELAY
    settling_band: Annotated[float, Field(gt=0.0, lt=1.0)] = DEFAULT_SETTLING_BAND
    motor_model: Annotated[MotorModel, Field(strict=False)] = MotorModel.PHYSICAL
    gravity: Annotated[Gravity, Field(strict=False)] = Gravity.FULL
    regeneration: bool = False
    reference: Annotated[Reference, Field(strict=False)] = Reference.SMOOTH
    speed_limit: Annotated[SpeedLimit, Field(strict=False)] = SpeedLimit.TIME_SCALE
    samples: Annotated[int, Field(ge=8, le=100_000)] = 64
