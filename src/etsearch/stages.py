"""Where a run's time goes: wall and CPU time accumulated per named stage.

The loop's expensive steps (building the search setup, pricing energy rows, simulating moves,
rendering, the sensor model, the estimator, finding and triangulating the marker, the truth
map, the figures) each run inside
``with stage("render"):``. Timing is off unless a :class:`StageClock` is active, and then costs
two clock reads a stage. ``etsearch bench run`` turns it on in the process it times and prints
the totals as its ``stages``.

Stages may nest (the truth map renders): a nested stage's time is counted in its own stage *and*
in the enclosing one, so the totals are not meant to add up to the run's wall time.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from etsearch.files import atomic_write_text

__all__ = ["STAGES", "StageClock", "StageTime", "active_clock", "stage"]

#: The stages the loop reports, in the order ``etsearch bench run`` prints them.
STAGES: tuple[str, ...] = (
    "setup",
    "energy",
    "moves",
    "render",
    "lens",
    "sensor",
    "estimate",
    "observe",
    "truth",
    "plots",
)

#: Environment variable naming a JSON file: a process started with it set writes its stage
#: totals there when it exits (how ``etsearch bench run`` reads a child ``etsearch run``).
STAGES_FILE_ENV = "ETSEARCH_STAGES_FILE"


@dataclass
class StageTime:
    """Accumulated time of one stage.

    Attributes:
        wall_s: Wall-clock time, in [s].
        cpu_s: CPU time of this process (all threads), in [s].
        calls: How many times the stage was entered.
    """

    wall_s: float = 0.0
    cpu_s: float = 0.0
    calls: int = 0

    def to_dict(self) -> dict[str, Any]:
        """``{"wall_s", "cpu_s", "calls"}``."""
        return {"wall_s": self.wall_s, "cpu_s": self.cpu_s, "calls": self.calls}


@dataclass
class StageClock:
    """Collects :class:`StageTime` per stage while it is active (see :meth:`activate`)."""

    times: dict[str, StageTime] = field(default_factory=dict)

    @contextmanager
    def activate(self) -> Iterator[StageClock]:
        """Make this the clock :func:`stage` reports to, for the duration of the block."""
        global _ACTIVE
        previous, _ACTIVE = _ACTIVE, self
        try:
            yield self
        finally:
            _ACTIVE = previous

    def add(self, name: str, wall_s: float, cpu_s: float) -> None:
        """Add one pass through stage ``name``."""
        entry = self.times.setdefault(name, StageTime())
        entry.wall_s += wall_s
        entry.cpu_s += cpu_s
        entry.calls += 1

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every stage of :data:`STAGES` (zeros where not entered), then any others."""
        names = list(STAGES) + sorted(set(self.times) - set(STAGES))
        return {n: self.times.get(n, StageTime()).to_dict() for n in names}

    def write(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON to ``path``."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")


_ACTIVE: StageClock | None = None


def active_clock() -> StageClock | None:
    """The clock :func:`stage` reports to, or None when timing is off."""
    return _ACTIVE


@contextmanager
def stage(name: str) -> Iterator[None]:
    """Time the block as stage ``name`` on the active clock; nothing when none is active."""
    clock = _ACTIVE
    if clock is None:
        yield
        return
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        yield
    finally:
        clock.add(name, time.perf_counter() - wall, time.process_time() - cpu)


def clock_from_environment() -> StageClock | None:
    """A clock to activate when :data:`STAGES_FILE_ENV` is set (the CLI writes it at exit)."""
    return StageClock() if os.environ.get(STAGES_FILE_ENV) else None
