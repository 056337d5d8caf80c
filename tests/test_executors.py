"""Executors: results in job order, one callback per job, retries, failures, and Ray."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from etsearch import EtsearchError, ExecutorError
from etsearch.experiments.executors import run_tasks

# Job functions live at module level: spawned processes and Ray workers import them by name.


def slow_square(x: int) -> int:
    """Later jobs finish first, so completion order differs from job order."""
    time.sleep(0.02 * (5 - x) if x < 5 else 0.0)
    return x * x


def fails_on_three(x: int) -> int:
    if x == 3:
        raise ValueError(f"job value {x} is cursed")
    return x


def fails_once(job: tuple[int, str]) -> int:
    """Fails on its first attempt only: the marker file remembers that it has failed."""
    x, marker = job
    if not os.path.exists(marker):
        Path(marker).touch()
        raise RuntimeError("first attempt fails")
    return 10 * x


@pytest.mark.parametrize("workers", [1, 2])
def test_local_results_in_job_order_and_one_callback_per_job(workers: int) -> None:
    seen: list[int] = []
    ticks: list[tuple[int, int]] = []
    jobs = list(range(6))
    out = run_tasks(
        slow_square,
        jobs,
        workers=workers,
        on_result=lambda i, r: seen.append(i),
        progress=lambda d, n: ticks.append((d, n)),
    )
    assert out == [x * x for x in jobs]
    assert sorted(seen) == jobs
    assert ticks == [(d, 6) for d in range(1, 7)]


def test_no_jobs_no_work() -> None:
    assert run_tasks(slow_square, []) == []


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_job_is_reported_with_its_index(workers: int) -> None:
    done: list[int] = []
    with pytest.raises(ExecutorError, match=r"job 3 of 5 failed after 2 attempt\(s\)") as info:
        run_tasks(
            fails_on_three,
            range(5),
            workers=workers,
            retries=1,
            on_result=lambda i, r: done.append(i),
        )
    err = info.value
    assert isinstance(err, EtsearchError)
    assert (err.index, err.job, err.attempts) == (3, 3, 2)
    assert "ValueError: job value 3 is cursed" in str(err)
    assert "\n" not in str(err)
    assert isinstance(err.__cause__, ValueError)
    assert 3 not in done
    if workers == 1:
        assert done == [0, 1, 2]  # serial: the call stops at the failed job


def test_local_retry_recovers_and_is_logged(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    jobs = [(x, str(tmp_path / f"{x}.failed")) for x in range(3)]
    with caplog.at_level(logging.INFO, logger="etsearch.experiments.executors"):
        out = run_tasks(fails_once, jobs, workers=2, retries=1)
    assert out == [0, 10, 20]
    retried = [r.getMessage() for r in caplog.records if "retrying" in r.getMessage()]
    assert len(retried) == 3 and all("first attempt fails" in m for m in retried)


def test_no_retries_means_one_attempt(tmp_path: Path) -> None:
    with pytest.raises(ExecutorError, match=r"after 1 attempt\(s\): RuntimeError"):
        run_tasks(fails_once, [(0, str(tmp_path / "m"))], workers=1, retries=0)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"executor": "dask"}, "choose one of local, ray"),
        ({"workers": 0}, "workers = 0"),
        ({"retries": -1}, "retries = -1"),
        ({"address": "auto"}, "only used by the 'ray' executor"),
    ],
)
def test_bad_arguments(kwargs: dict, pattern: str) -> None:
    with pytest.raises(ExecutorError, match=pattern):
        run_tasks(slow_square, [1], **kwargs)


def test_ray_missing_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` fail
    with pytest.raises(ExecutorError, match=r'pip install "etsearch\[ray\]"'):
        run_tasks(slow_square, [1], executor="ray")


def test_importing_etsearch_does_not_import_ray() -> None:
    code = (
        "import sys, etsearch, etsearch.experiments.executors, etsearch.experiments.sweep;"
        " print('ray' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


# --- Ray ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ray_runtime() -> Iterator[object]:
    """One local Ray runtime with 2 CPUs, shared by the tests that do not start their own."""
    import ray

    ray.init(
        num_cpus=2,
        include_dashboard=False,
        logging_level=logging.WARNING,
        runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}},
    )
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_sweep_matches_the_local_sweep(tmp_path: Path) -> None:
    import ray

    from etsearch.experiments.sweep import run_sweep
    from helpers import write_small_sweep

    path = write_small_sweep(tmp_path)
    local = run_sweep(path, workers=2).to_dict()
    assert not ray.is_initialized()
    start = time.perf_counter()
    distributed = run_sweep(path, executor="ray", workers=2, out_dir=tmp_path / "o").to_dict()
    elapsed = time.perf_counter() - start
    assert not ray.is_initialized(), "run_tasks must shut down the runtime it started"
    assert distributed["runs"] == local["runs"]
    assert distributed["rows"] == local["rows"]
    assert len((tmp_path / "o" / "runs.jsonl").read_text().splitlines()) == 6
    assert elapsed < 120


def test_ray_unreachable_cluster_is_one_readable_error() -> None:
    # Before the tests that share one runtime: an initialised Ray is used as it is.
    with pytest.raises(ExecutorError, match=r"cannot connect to '127\.0\.0\.1:1': nothing answers"):
        run_tasks(slow_square, [1], executor="ray", address="127.0.0.1:1")


@pytest.mark.slow
def test_ray_retries_a_failed_task(
    ray_runtime: object, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    jobs = [(x, str(tmp_path / f"{x}.failed")) for x in range(4)]
    seen: list[int] = []
    with caplog.at_level(logging.WARNING, logger="etsearch.experiments.executors"):
        out = run_tasks(
            fails_once, jobs, executor="ray", retries=1, on_result=lambda i, r: seen.append(i)
        )
    assert out == [0, 10, 20, 30]
    assert sorted(seen) == [0, 1, 2, 3]
    assert sum("retrying" in r.getMessage() for r in caplog.records) == 4


@pytest.mark.slow
def test_ray_task_that_always_fails_raises(ray_runtime: object) -> None:
    with pytest.raises(ExecutorError, match=r"job 3 of 5 failed after 3 attempt\(s\): ValueError"):
        run_tasks(fails_on_three, range(5), executor="ray", retries=2)
    assert ray_runtime.is_initialized()  # type: ignore[attr-defined]  # left as it was found
