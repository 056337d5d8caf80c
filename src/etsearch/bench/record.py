"""``etsearch bench record``: the same run timed with and without a Rerun recording.

The recorder itself is :class:`etsearch.viz.recording.RerunRecorder`; this module only runs and
times searches around it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from etsearch.choices import Backend
from etsearch.errors import RecordingError
from etsearch.viz.recording import RerunRecorder

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario
    from etsearch.search.loop import SearchSetup

__all__ = ["RecordBench", "bench_record"]


@dataclass(frozen=True)
class RecordBench:
    """The figures of ``etsearch bench record`` (:func:`bench_record` describes each).

    Times in [s] (``per_visit_ms`` in [ms]), the recording's size in [bytes].
    """

    scenario: str
    backend: Backend
    repeats: int
    visits: int
    run_s: float
    record_s: float
    ratio: float
    overhead_s: float
    recorder_s: float
    ratio_recorder: float
    per_visit_ms: float
    rrd_bytes: int
    import_s: float
    search_run_s: float
    search_record_s: float
    search_ratio: float

    def to_dict(self) -> dict[str, Any]:
        """The figures as plain JSON, in the order above."""
        return asdict(self)


class _TimedRuns:
    """Timed runs of one scenario, plain or recorded, each what ``etsearch run`` does.

    Args:
        scenario: The scenario.
        backend: ``"analytic"`` or ``"mujoco"``.
        cache_dir: Folder of cached energy matrices.
        out: Where the recordings go.
        progress: Called as ``progress(done, total)`` after each run, outside the timed part.
        total: The number of runs ``progress`` counts to.
    """

    def __init__(
        self,
        scenario: Scenario,
        backend: Backend,
        cache_dir: str | Path | None,
        out: Path,
        progress: Callable[[int, int], None] | None,
        total: int,
    ) -> None:
        self.scenario = scenario
        self.backend = backend
        self.cache_dir = cache_dir
        self.out = out
        self.progress = progress
        self.total = total
        #: The recordings written so far.
        self.files: list[Path] = []
        #: Wall time inside each recorder's callbacks, less the rows it priced first, in [s].
        self.busy: list[float] = []
        self.done = 0

    def _make_world(self, setup: SearchSetup) -> Any:
        from etsearch.sim.backends import make_world as backend_world

        return backend_world(self.scenario, setup, self.backend, cache_dir=self.cache_dir)

    def one(self, record: bool, setup: SearchSetup | None = None) -> tuple[float, int]:
        """Run once (with a fresh setup unless ``setup``); wall time in [s] and the visits."""
        from etsearch.search.loop import run_search, setup_search

        scenario, cache_dir = self.scenario, self.cache_dir
        t0 = time.perf_counter()
        s = setup if setup is not None else setup_search(scenario, cache_dir=cache_dir)
        observer = None
        if record:
            self.files.append(self.out / f"bench-{len(self.files)}.rrd")
            observer = RerunRecorder(self.files[-1])
        run_world = self._make_world(s)
        result = run_search(
            scenario,
            setup=s,
            world=run_world.world,
            observer=observer,
            true_n=run_world.true_n,
        )
        run_world.close()  # the MuJoCo world frees its renderer
        if observer is not None:
            self.busy.append(observer.busy_s - observer.rows_s)
        elapsed = time.perf_counter() - t0
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, self.total)
        return elapsed, len(result.path)

    def alternate(
        self, repeats: int, setup: SearchSetup | None = None
    ) -> tuple[list[float], list[float], int]:
        """Plain and recorded runs alternating, ``repeats`` of each: their times and the visits."""
        plain: list[float] = []
        recorded: list[float] = []
        visits = 0
        for k in range(repeats):
            order = (False, True) if k % 2 == 0 else (True, False)
            for record in order:
                dt, visits = self.one(record, setup)
                (recorded if record else plain).append(dt)
        return plain, recorded, visits


def _import_rerun_s() -> float:
    """Import rerun (a one-off cost of the process, reported apart); the time it took, in [s]."""
    t_import = time.perf_counter()
    import rerun

    import_s = time.perf_counter() - t_import
    del rerun
    return import_s


def bench_record(
    scenario: Scenario,
    *,
    repeats: int = 3,
    backend: Backend = Backend.ANALYTIC,
    cache_dir: str | Path | None = None,
    folder: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RecordBench:
    """Time the same run with and without a recording, in one process.

    Each timed run is what ``etsearch run`` does: build the setup (node grid, configurations,
    energy rows, from ``cache_dir`` when a matrix is cached there), make the world, search.
    Plain and recorded runs alternate, ``repeats`` of each, and the medians are compared. A
    second figure times the search alone on one warm setup (every energy row already in
    memory), the harshest comparison.

    Args:
        scenario: The scenario.
        repeats: Timed runs of each kind, >= 1.
        backend: ``"analytic"`` or ``"mujoco"``.
        cache_dir: Folder of cached energy matrices (``etsearch sweep`` writes them).
        folder: Where the recordings go (a temporary folder by default).
        progress: Called as ``progress(done, total)`` after each of the ``4 * repeats + 1``
            runs, outside the timed part.

    Returns:
        The figures (``to_dict()`` is the JSON): ``run_s``, ``record_s`` (medians, in [s]),
        ``ratio`` (record_s / run_s), ``overhead_s``,
        ``recorder_s`` (time spent inside the recorder's callbacks, median, less the energy
        rows it priced first for the explorable set, which the policy then reads from the
        cache) and
        ``ratio_recorder`` ((run_s + recorder_s) / run_s, the same ratio without the noise of
        two separate timings on a shared machine),
        ``per_visit_ms``, ``visits``, ``rrd_bytes``, ``import_s`` (importing rerun, once per
        process, not in the timed runs), and the same for the warm search
        (``search_run_s``, ``search_record_s``, ``search_ratio``).

    Raises:
        RecordingError: ``repeats`` < 1 or an unknown ``backend``.
    """
    import tempfile

    from etsearch.search.loop import setup_search

    if repeats < 1:
        raise RecordingError(f"repeats = {repeats}; need >= 1")
    if backend not in tuple(Backend):
        raise RecordingError(f"backend {backend!r}; choose analytic or mujoco")
    import_s = _import_rerun_s()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(folder) if folder is not None else Path(tmp)
        runs = _TimedRuns(scenario, backend, cache_dir, out, progress, 4 * repeats + 1)
        plain, recorded, visits = runs.alternate(repeats)
        recorder_s = float(np.median(runs.busy))
        warm = setup_search(scenario, cache_dir=cache_dir)
        runs.one(False, warm)  # fill the rows cache
        warm_plain, warm_recorded, _ = runs.alternate(repeats, warm)
        rrd_bytes = int(np.median([f.stat().st_size for f in runs.files]))
    run_s, record_s = float(np.median(plain)), float(np.median(recorded))
    search_run_s, search_record_s = float(np.median(warm_plain)), float(np.median(warm_recorded))
    return RecordBench(
        scenario=scenario.name,
        backend=backend,
        repeats=repeats,
        visits=visits,
        run_s=run_s,
        record_s=record_s,
        ratio=record_s / run_s,
        overhead_s=record_s - run_s,
        recorder_s=recorder_s,
        ratio_recorder=(run_s + recorder_s) / run_s,
        per_visit_ms=1e3 * (search_record_s - search_run_s) / max(visits, 1),
        rrd_bytes=rrd_bytes,
        import_s=import_s,
        search_run_s=search_run_s,
        search_record_s=search_record_s,
        search_ratio=search_record_s / search_run_s,
    )
