"""How moves are executed and costed: :class:`EnergySettings` and the time-scaling ladder.

The ``energy`` section of a scenario embeds :class:`EnergySettings`; the constants fix the ladder
of time scales a move is slowed down on when it exceeds a limit
(see :mod:`etsearch.dynamics.energy`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import Field, model_validator

from etsearch.choices import Accounting, EnergyBus, Gravity, MotorModel, Reference, SpeedLimit
from etsearch.dynamics.trajectory import DEFAULT_SETTLING_BAND, DEFAULT_TAU_DELAY, DEFAULT_TAU_IN
from etsearch.settings import Settings

__all__ = [
    "DEFAULT_FRAME_RATE_HZ",
    "DEFAULT_SETTLE_S",
    "MAX_SMOOTH_STEP",
    "PAPER_ACCOUNTING",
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


#: How long the camera holds still after a move before its first frame, in [s]: residual
#: vibration of the arm dies out (an estimate; the move itself already ends in the settling band).
DEFAULT_SETTLE_S = 0.1

#: The Zed 2's frame rate at its default 1920 × 1080 mode, in [Hz] (Stereolabs: 30 fps at HD1080).
DEFAULT_FRAME_RATE_HZ = 30.0

#: The fields ``accounting: paper`` fixes, and their values: moves only, per axis, ideal gears.
PAPER_ACCOUNTING: dict[str, object] = {
    "bus": EnergyBus.PER_AXIS,
    "gear_losses": False,
    "standstill": False,
}


#: The range of the closed loop's time constant tau_in a real drive can have, in [s]: 0.1 ms
#: (a current loop) to 100 s; below it the responses' exponentials underflow and every energy
#: is NaN (1e-300 s did), above it a move never settles.
TAU_IN_RANGE_S = (1.0e-4, 100.0)

#: Longest reference delay tau_delay, in [s]: 1000 s (the table of eq. 50 searches up to 100 s;
#: a move that waits longer is not a move).
TAU_DELAY_MAX_S = 1000.0


def smooth_duration(step: int) -> float:
    """Duration T of rung ``step`` of the smooth reference's ladder, in [s]."""
    return SMOOTH_MIN_DURATION * TIME_SCALE_LADDER**step


class EnergySettings(Settings):
    """How moves are executed and costed (the ``energy`` section of a scenario embeds these).

    Attributes:
        tau_in: Controller time constant τ_in of G_c, in [s], > 0 (10 ms reproduces Table 1's
            t_s column).
        tau_delay: Time constant τ_delay of the delayed reference (eq. 45), in [s], >= 0.
        settling_band: Settling band as a fraction of the step [-], in (0, 1) (3 %, erratum 5); a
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
        samples: Time samples per move of the energy integral, a count [-], in [8, 100 000]
            (accuracy: see ``bench energy``).
        accounting: ``"cell"`` (what a real cell draws, the default) or ``"paper"`` (the
            paper's: moves only, per axis, ideal gears). ``paper`` fixes ``bus``,
            ``gear_losses`` and ``standstill`` (:data:`PAPER_ACCOUNTING`); giving one of them
            another value is an error.
        bus: ``"shared"`` (one DC link for every drive, the IRC5's: a move draws the positive
            part of the summed power, the bleeder resistor burns the rest) or ``"per_axis"``
            (each drive draws its own positive part).
        gear_losses: Apply the gears' efficiency (``energy.motors.eta``; physical motor model).
        standstill: Price the energy of standing still: after each move the arm holds the
            camera for ``settle_s`` and one frame, and at the end for the final node's N
            frames, drawing the holding currents' copper loss and the drives' standby and
            brake power (:mod:`etsearch.dynamics.standstill`); the drives' standby and brake
            power during a move too.
        settle_s: How long the camera holds still after a move before it takes a frame, in
            [s], in [0, 10].
        frame_rate_hz: The camera's frame rate, in [Hz], in (0, 1000]: one frame takes
            1 / frame_rate_hz. None (the default): a scenario takes the Zed 2's highest rate at
            its ``robot.resolution`` (15 fps at 2208 × 1242, 30 at 1920 × 1080, 60 at
            1280 × 720, 100 at 672 × 376) and must not ask for more; the energy model alone
            takes :data:`DEFAULT_FRAME_RATE_HZ`.
    """

    tau_in: Annotated[float, Field(ge=TAU_IN_RANGE_S[0], le=TAU_IN_RANGE_S[1])] = DEFAULT_TAU_IN
    tau_delay: Annotated[float, Field(ge=0.0, le=TAU_DELAY_MAX_S)] = DEFAULT_TAU_DELAY
    settling_band: Annotated[float, Field(gt=0.0, lt=1.0)] = DEFAULT_SETTLING_BAND
    motor_model: Annotated[MotorModel, Field(strict=False)] = MotorModel.PHYSICAL
    gravity: Annotated[Gravity, Field(strict=False)] = Gravity.FULL
    regeneration: bool = False
    reference: Annotated[Reference, Field(strict=False)] = Reference.SMOOTH
    speed_limit: Annotated[SpeedLimit, Field(strict=False)] = SpeedLimit.TIME_SCALE
    samples: Annotated[int, Field(ge=8, le=100_000)] = 64
    accounting: Annotated[Accounting, Field(strict=False)] = Accounting.CELL
    bus: Annotated[EnergyBus, Field(strict=False)] = EnergyBus.SHARED
    gear_losses: bool = True
    standstill: bool = True
    settle_s: Annotated[float, Field(ge=0.0, le=10.0)] = DEFAULT_SETTLE_S
    frame_rate_hz: Annotated[float, Field(gt=0.0, le=1000.0)] | None = None

    @model_validator(mode="before")
    @classmethod
    def _paper_accounting(cls, data: Any) -> Any:
        """``accounting: paper`` sets bus, gear_losses and standstill; a contrary value fails."""
        if not isinstance(data, dict) or str(data.get("accounting", "")) != Accounting.PAPER:
            return data
        for key, value in PAPER_ACCOUNTING.items():
            given = data.get(key, value)
            if str(given) != str(value):
                raise ValueError(
                    f"{key} = {given!r} contradicts accounting 'paper', which sets "
                    f"{key} = {str(value)!r} (leave {key} out, or use accounting 'cell')"
                )
        return data | PAPER_ACCOUNTING
