"""Thread counts (etsearch.threads): the setting, its error, and where the limit is applied."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace

import numpy as np
import pytest

from etsearch import ArgumentError
from etsearch.bench.run_job import THREAD_RATIO_TARGET, ChildRun, RunBench
from etsearch.dynamics import energy as energy_module
from etsearch.dynamics.arm_dynamics import InverseDynamics
from etsearch.experiments.executors import run_tasks
from etsearch.threads import (
    BLAS_THREAD_VARIABLES,
    DEFAULT_THREADS,
    THREADS_VARIABLE,
    library_threads,
    limited_threads,
)

# Job functions live at module level: spawned worker processes import them by name.


def blas_threads(job: int) -> list[int]:
    """The thread counts of the BLAS pools loaded in the process that runs the job."""
    del job
    from threadpoolctl import threadpool_info

    return [int(p["num_threads"]) for p in threadpool_info() if p["user_api"] == "blas"]


_MOVES = np.array([[0.0] * 6, [0.3, 0, 0, 0, 0, 0], [0, -0.2, 0, 0, 0, 0.4]])


def energy_bytes(threads: int) -> bytes:
    """The energies of three moves on ``threads`` threads (BLAS, OpenMP and Pinocchio), as bytes."""
    os.environ[THREADS_VARIABLE] = str(threads)
    model = energy_module.EnergyModel()
    if model.threads_used != threads:
        raise AssertionError(f"Pinocchio on {model.threads_used} threads, not {threads}")
    with limited_threads() as n:
        if n != threads:
            raise AssertionError(f"limit {n}, not {threads}")
    return model.energies(_MOVES[0], _MOVES).energy_J.tobytes()


def _clean_env(**extra: str) -> dict[str, str]:
    """This environment without any thread variable, plus ``extra``."""
    env = {
        k: v for k, v in os.environ.items() if k not in {THREADS_VARIABLE, *BLAS_THREAD_VARIABLES}
    }
    return env | extra


@pytest.fixture
def no_thread_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(THREADS_VARIABLE, raising=False)


# --- the setting --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "expected"),
    [(None, DEFAULT_THREADS), ("", DEFAULT_THREADS), ("1", 1), ("2", 2), (" 8 ", 8)],
)
def test_the_setting_is_an_integer_of_at_least_one(value: str | None, expected: int) -> None:
    env = {} if value is None else {THREADS_VARIABLE: value}
    assert library_threads(env) == expected


def test_the_default_is_one_thread() -> None:
    assert DEFAULT_THREADS == 1


@pytest.mark.parametrize("value", ["0", "-1", "abc", "1.5", "two"])
def test_a_bad_setting_names_the_variable_and_the_valid_values(value: str) -> None:
    with pytest.raises(ArgumentError) as info:
        library_threads({THREADS_VARIABLE: value})
    message = str(info.value)
    assert message.startswith(f"{THREADS_VARIABLE}={value!r}")
    assert "integer >= 1" in message and "\n" not in message


@pytest.mark.parametrize("value", ["0", "abc"])
def test_a_bad_setting_is_one_line_and_exit_2_through_the_cli(value: str) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "etsearch", "scenarios"],
        env=_clean_env(**{THREADS_VARIABLE: value}),
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith(f"etsearch: error: {THREADS_VARIABLE}={value!r}: must be")


def test_a_bad_thread_argument_is_refused() -> None:
    with pytest.raises(ArgumentError, match="threads = 0"), limited_threads(0):
        pass


# --- where it is applied ------------------------------------------------------------------------

_CLI_START = """
import json, sys
from threadpoolctl import threadpool_info
import numpy  # OpenBLAS loaded with its own default (all cores) before the CLI starts
def blas():
    return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
before = blas()
from etsearch.cli.app import main
try:
    main(["scenarios"])
except SystemExit:
    pass
print(json.dumps({"before": before, "after": blas()}), file=sys.stderr)
"""


def _cli_start(**extra: str) -> dict[str, list[int]]:
    out = subprocess.run(
        [sys.executable, "-c", _CLI_START],
        env=_clean_env(**extra),
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    result: dict[str, list[int]] = json.loads(out.stderr.strip().splitlines()[-1])
    return result


def test_the_cli_limits_blas_to_one_thread_when_it_starts() -> None:
    r = _cli_start()
    assert r["after"] and set(r["after"]) == {1}
    if (os.cpu_count() or 1) >= 2:
        assert max(r["before"]) >= 2  # the limit changed something


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_the_setting_changes_the_cli_limit() -> None:
    r = _cli_start(**{THREADS_VARIABLE: "2"})
    assert set(r["after"]) == {2}


def test_a_local_worker_runs_blas_on_one_thread(
    monkeypatch: pytest.MonkeyPatch, no_thread_setting: None
) -> None:
    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)  # the spawned workers would start with all cores
    results = run_tasks(blas_threads, [0, 1], executor="local", workers=2)
    assert all(r and set(r) == {1} for r in results), results


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_a_local_worker_gets_the_callers_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(THREADS_VARIABLE, "2")
    results = run_tasks(blas_threads, [0, 1], executor="local", workers=2)
    assert all(set(r) == {2} for r in results), results


@pytest.mark.slow
def test_a_ray_task_runs_blas_on_the_callers_setting(no_thread_setting: None) -> None:
    pytest.importorskip("ray")
    results = run_tasks(blas_threads, [0, 1], executor="ray", workers=1)
    assert all(r and set(r) == {1} for r in results), results


def rasteriser_threads(_: int) -> str | None:
    """A job: the LP_NUM_THREADS its worker process sees."""
    return os.environ.get("LP_NUM_THREADS")


def test_a_local_worker_gives_the_rasteriser_one_thread_unless_told(
    monkeypatch: pytest.MonkeyPatch, no_thread_setting: None
) -> None:
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    assert run_tasks(rasteriser_threads, [0, 1], executor="local", workers=2) == ["1", "1"]
    monkeypatch.setenv("LP_NUM_THREADS", "3")  # the user's own setting is kept
    assert run_tasks(rasteriser_threads, [0, 1], executor="local", workers=2) == ["3", "3"]


def test_limit_rasteriser_threads_keeps_a_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    from etsearch.threads import limit_rasteriser_threads

    monkeypatch.setenv("LP_NUM_THREADS", "9")  # recorded, so the test's own setting is undone
    monkeypatch.delenv("LP_NUM_THREADS")
    assert limit_rasteriser_threads(2) == 2 and os.environ["LP_NUM_THREADS"] == "2"
    assert limit_rasteriser_threads(1) == 2  # set already: left alone
    with pytest.raises(ArgumentError):
        limit_rasteriser_threads(0)


def test_inline_jobs_run_under_the_limit(no_thread_setting: None) -> None:
    assert set(run_tasks(blas_threads, [0], executor="local", workers=1)[0]) == {1}


def test_a_bad_setting_fails_before_any_job(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(THREADS_VARIABLE, "abc")
    with pytest.raises(ArgumentError, match=THREADS_VARIABLE):
        run_tasks(blas_threads, [0, 1], executor="local", workers=2)


def test_pinocchio_gets_the_thread_count(
    monkeypatch: pytest.MonkeyPatch, no_thread_setting: None
) -> None:
    from etsearch.dynamics.arm_dynamics import load_arm_dynamics

    model = load_arm_dynamics("irb4600", "camera", 0.0, 1.0)
    assert InverseDynamics(model).threads == 1
    assert InverseDynamics(model, 3).threads == 3
    assert energy_module.EnergyModel().threads_used == 1
    monkeypatch.setenv(THREADS_VARIABLE, "2")
    assert InverseDynamics(model).threads == 2
    assert energy_module.EnergyModel().threads_used == 2
    assert energy_module.EnergyModel(threads=1).threads_used == 1


def test_energies_run_under_the_limit(
    monkeypatch: pytest.MonkeyPatch, no_thread_setting: None
) -> None:
    entered: list[int] = []
    real = energy_module.limited_threads

    @contextmanager
    def spy(threads: int | None = None) -> Iterator[int]:
        with real(threads) as n:
            entered.append(n)
            yield n

    monkeypatch.setattr(energy_module, "limited_threads", spy)
    energy_module.EnergyModel().energies(_MOVES[0], _MOVES)
    assert entered == [1]


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_energies_are_the_same_bits_on_one_thread_and_on_two() -> None:
    # Each count in its own worker process: threads left spinning after a two-thread call would
    # bill their CPU time to the tests that run after it in this one.
    one, two = run_tasks(energy_bytes, [1, 2], executor="local", workers=2)
    assert one == two


# --- bench run's figures ------------------------------------------------------------------------


def test_bench_run_adds_threads_and_the_thread_ratio_after_the_contract_keys() -> None:
    run = ChildRun(wall_s=2.0, cpu_s=4.0)
    bench = RunBench(
        scenario="paper",
        command=["etsearch", "run", "paper"],
        cold=ChildRun(wall_s=10.0, cpu_s=12.0),
        warm=run,
        help=ChildRun(wall_s=0.3, cpu_s=0.3),
        threads=1,
        warm_one_thread=ChildRun(wall_s=1.9, cpu_s=3.9),
    )
    d = bench.to_dict()
    contract = ["cold_s", "warm_s", "cpu_s", "stages", "warm_cpu_s", "warm_stages", "help_cpu_s"]
    contract += ["warm_over_cold", "targets", "scenario", "command"]
    assert list(d)[: len(contract)] == contract
    assert d["threads"] == 1
    assert d["warm_one_thread_cpu_s"] == 3.9 and d["warm_one_thread_s"] == 1.9
    assert d["thread_ratio"] == pytest.approx(4.0 / 3.9)
    assert d["targets"]["thread_ratio"] == THREAD_RATIO_TARGET
    assert d["targets"]["thread_ratio_met"] is True
    assert d["peak_rss_mb"] == 0.0  # added after the others
    assert list(d)[list(d).index("peak_rss_mb") :] == [
        "peak_rss_mb",
        "warm_loaded_s",
        "warm_loaded_cpu_s",
        "loaded_over_idle",
        "load_job",
        "load_average_1m",
    ]
    assert d["warm_loaded_s"] is None and d["loaded_over_idle"] is None  # not asked
    assert replace(bench, peak_rss_mb=512.5).to_dict()["peak_rss_mb"] == 512.5
    again = replace(bench, warm_again=ChildRun(wall_s=2.1, cpu_s=3.8)).to_dict()
    assert again["warm_again_cpu_s"] == 3.8 and again["warm_again_s"] == 2.1
    assert again["thread_ratio"] == pytest.approx((4.0 + 3.8) / 2 / 3.9)  # both default runs
    assert d["warm_again_cpu_s"] is None
    loaded = replace(bench, warm_loaded=ChildRun(wall_s=3.0, cpu_s=4.2)).to_dict()
    assert loaded["warm_loaded_s"] == 3.0 and loaded["warm_loaded_cpu_s"] == 4.2
    assert loaded["loaded_over_idle"] == pytest.approx(1.5)


def test_child_peak_rss_is_the_largest_waited_for_child_in_mb() -> None:
    from etsearch.bench.run_job import _child_peak_rss_mb

    # a child that touches 150 MiB: the children's peak is at least that (in MB of 2**20 bytes)
    code = "b = bytearray(150 * 2**20); b[::4096] = b'x' * len(b[::4096])"
    subprocess.run([sys.executable, "-c", code], check=True)
    assert 150.0 <= _child_peak_rss_mb() < 64 * 1024


def test_noise_estimates_run_under_the_limit(
    monkeypatch: pytest.MonkeyPatch, no_thread_setting: None
) -> None:
    import etsearch.vision.noise as noise_module

    entered: list[int] = []
    real = noise_module.limited_threads

    @contextmanager
    def spy(threads: int | None = None) -> Iterator[int]:
        with real(threads) as n:
            entered.append(n)
            yield n

    monkeypatch.setattr(noise_module, "limited_threads", spy)
    image = np.random.default_rng(0).normal(128.0, 5.0, (64, 64)).clip(0, 255).astype(np.uint8)
    noise_module.estimate_sigma(image, "liu2013")
    assert entered == [1]
