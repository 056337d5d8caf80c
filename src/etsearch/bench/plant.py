"""``etsearch bench plant``: the plant validation run and timed.

The protocol (random moves on the nominal and the mismatched plants, the predicted shifts, the
checks) is :func:`etsearch.experiments.plant_validation.validate_plant`; this module runs it and
reports the wall and CPU time it took.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from etsearch.config.scenario import Scenario
from etsearch.experiments.plant_validation import PlantValidation, validate_plant

__all__ = ["PlantBench", "bench_plant"]


@dataclass(frozen=True)
class PlantBench:
    """The plant validation and what it cost.

    Attributes:
        result: The validation's figures (every case and its check).
        wall_s: Wall time of the validation, in [s].
        cpu_s: CPU time of this process during it, in [s].
    """

    result: PlantValidation
    wall_s: float
    cpu_s: float

    def to_dict(self) -> dict[str, object]:
        """Plain-JSON view: the validation's, then ``wall_s`` and ``cpu_s``."""
        return self.result.to_dict() | {"wall_s": self.wall_s, "cpu_s": self.cpu_s}


def bench_plant(
    scenario: Scenario,
    *,
    moves: int = 100,
    progress: Callable[[int, int], None] | None = None,
) -> PlantBench:
    """Validate the plant on ``moves`` random moves and time it.

    Args:
        scenario: The scenario (see :func:`~etsearch.experiments.plant_validation.validate_plant`).
        moves: Random moves per plant, >= 1.
        progress: Called as ``progress(done, total)`` after each simulated move, over all plants.

    Returns:
        The validation with its wall and CPU time.

    Raises:
        ArgumentError: ``moves`` < 1.
    """
    wall, cpu = time.perf_counter(), time.process_time()
    result = validate_plant(scenario, moves=moves, progress=progress)
    return PlantBench(result, time.perf_counter() - wall, time.process_time() - cpu)
