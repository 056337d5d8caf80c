"""Energy rows on demand, kept in the cache, and the whole matrix as chunks on an executor."""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from etsearch.assets import scenario_path
from etsearch.config.scenario import load_scenario
from etsearch.dynamics.energy_rows import DEFAULT_CHUNK_ROWS, EnergyRows, plan_chunks
from etsearch.dynamics.row_store import RowStore
from etsearch.errors import ArgumentError, CacheWarning
from etsearch.experiments.energy_matrix import compute_matrix, needs_matrix
from etsearch.search.loop import run_search, setup_search

FIG22 = str(scenario_path("paper_fig22"))
SMALL = ["space.grid_resolution=0.07", "energy.samples=32"]  # 36 nodes


@pytest.fixture(scope="module")
def small():  # type: ignore[no-untyped-def]
    """The small scenario and its whole matrix, computed row by row without any cache."""
    scenario = load_scenario(FIG22, SMALL)
    rows = setup_search(scenario).rows
    return scenario, rows.precompute(None)


def _rows(scenario, cache_dir: Path | None = None) -> EnergyRows:  # type: ignore[no-untyped-def]
    return setup_search(scenario, cache_dir=cache_dir).rows


# --- chunks -----------------------------------------------------------------------------------


def test_chunks_lie_on_the_grid_and_skip_cached_rows() -> None:
    assert plan_chunks(np.arange(10), 4) == [(0, 4), (4, 8), (8, 10)]
    # rows 2 and 5 are cached: the blocks split around them, nothing is computed twice
    assert plan_chunks([0, 1, 3, 4, 6, 7, 8, 9], 4) == [(0, 2), (3, 4), (4, 5), (6, 8), (8, 10)]
    assert plan_chunks([], 4) == []
    with pytest.raises(ArgumentError, match="chunk_rows = 0"):
        plan_chunks([1], 0)


def test_the_cli_default_chunk_is_the_library_default() -> None:
    import inspect

    from etsearch.cli.energy import energy_matrix

    assert inspect.signature(energy_matrix).parameters["chunk_rows"].default == DEFAULT_CHUNK_ROWS


# --- rows on demand, kept in the cache --------------------------------------------------------


def test_a_row_computed_once_is_read_back_by_the_next_run(small, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    scenario, matrix = small
    first = _rows(scenario, tmp_path)
    row, col = first.row(4), first.column(9)
    assert first.misses == 2 and first.loaded == 0
    np.testing.assert_array_equal(row, matrix[4])  # the same bits as the whole matrix's
    np.testing.assert_array_equal(col, matrix[:, 9])
    names = sorted(p.name for p in tmp_path.iterdir())
    key = first.cache_key()
    assert names == [f"energy-{key}-c9-10.cache", f"energy-{key}-r4-5.cache"]
    again = _rows(scenario, tmp_path)  # a new process would build exactly this
    np.testing.assert_array_equal(again.row(4), matrix[4])
    np.testing.assert_array_equal(again.column(9), matrix[:, 9])
    assert again.misses == 0 and again.loaded == 2
    # another energy setting has another key: nothing of this one is read
    other = _rows(load_scenario(FIG22, [*SMALL, "energy.tau_in=0.02"]), tmp_path)
    assert other.cache_key() != key
    other.row(4)
    assert other.loaded == 0 and other.misses == 1


def test_a_bad_or_renamed_part_is_refused_and_computed_again(small, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    scenario, matrix = small
    rows = _rows(scenario, tmp_path)
    rows.row(4)
    store = rows.store
    assert store is not None
    path = store.part_path("r", 4, 5)
    # renamed to row 7: its header names row 4, so it is a foreign file for row 7
    path.rename(store.part_path("r", 7, 8))
    fresh = _rows(scenario, tmp_path)
    with pytest.warns(CacheWarning, match="not .*-r7-8'.*computing these energy rows again"):
        np.testing.assert_array_equal(fresh.row(7), matrix[7])
    assert fresh.misses == 1 and fresh.loaded == 0
    # zeroed data fails the checksum
    good = store.part_path("r", 7, 8)
    data = good.read_bytes()
    good.write_bytes(data[: len(data) - matrix[7].nbytes] + bytes(matrix[7].nbytes))
    fresh = _rows(scenario, tmp_path)
    with pytest.warns(CacheWarning, match="fails its checksum"):
        np.testing.assert_array_equal(fresh.row(7), matrix[7])
    assert fresh.misses == 1
    assert _rows(scenario, tmp_path).row(7).tobytes() == matrix[7].tobytes()  # good again


def test_a_run_is_the_same_from_an_empty_cache_a_filled_one_and_the_matrix(
    small,  # type: ignore[no-untyped-def]
    tmp_path: Path,
) -> None:
    scenario, _ = small
    scenario = load_scenario(FIG22, [*SMALL, "energy.e_bound=8.0e6", "seed=3"])
    plain = run_search(scenario, setup=setup_search(scenario)).to_dict()
    cold_setup = setup_search(scenario, cache_dir=tmp_path)
    cold = run_search(scenario, setup=cold_setup).to_dict()
    assert cold_setup.rows.misses > 0
    warm_setup = setup_search(scenario, cache_dir=tmp_path)
    warm = run_search(scenario, setup=warm_setup).to_dict()
    assert warm_setup.rows.misses == 0 and warm_setup.rows.loaded > 0
    compute_matrix(warm_setup.rows, tmp_path)
    matrix_setup = setup_search(scenario, cache_dir=tmp_path)
    assert matrix_setup.rows.matrix is not None
    full = run_search(scenario, setup=matrix_setup).to_dict()
    for result in (cold, warm, full):
        for volatile in ("wall_s", "cpu_s", "decision_ms"):
            result.pop(volatile, None)
    for volatile in ("wall_s", "cpu_s", "decision_ms"):
        plain.pop(volatile, None)
    assert cold == plain and warm == plain and full == plain


# --- the whole matrix in chunks ---------------------------------------------------------------


@pytest.mark.slow
def test_chunks_on_a_process_pool_give_the_serial_matrix_and_resume(small, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    scenario, matrix = small
    rows = _rows(scenario, tmp_path)
    rows.row(5)  # one row cached by a search: not computed again
    seen: list[tuple[int, int]] = []
    part = compute_matrix(
        rows, tmp_path, workers=2, chunk_rows=8, max_chunks=2, progress=lambda *a: seen.append(a)
    )
    assert (part.rows_cached, part.chunks_total, part.chunks_computed) == (1, 6, 2)
    assert not part.complete and part.matrix is None and rows.matrix is None
    assert seen[0] == (1, 36) and seen[-1] == (8, 36) and len(seen) == 3  # (0, 5), (6, 8)
    assert part.worker_peak_rss_bytes > 50 * 2**20  # a worker holds Python, numpy, Pinocchio
    # an interrupted matrix resumes: only the missing rows are computed
    rest = compute_matrix(_rows(scenario, tmp_path), tmp_path, workers=2, chunk_rows=8)
    assert (rest.rows_cached, rest.chunks_computed, rest.complete) == (8, 4, True)
    assert rest.matrix is not None
    np.testing.assert_array_equal(rest.matrix, matrix)  # bit for bit the serial rows
    key = rows.cache_key()
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"energy-{key}.cache"]  # parts joined
    loaded = _rows(scenario, tmp_path)
    assert loaded.matrix is not None
    np.testing.assert_array_equal(loaded.matrix, matrix)
    again = compute_matrix(loaded, tmp_path)  # nothing left to do
    assert again.complete and again.chunks_computed == 0


def test_a_missing_row_keeps_the_matrix_from_being_assembled(small, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    scenario, matrix = small
    store = RowStore(tmp_path, _rows(scenario).cache_key(), matrix.shape[0])
    store.write("r", 0, matrix[:20])
    assert store.assemble() is None and not store.matrix_path.exists()
    store.write("r", 21, matrix[21:])
    assert store.assemble() is None  # row 20 is still missing
    np.testing.assert_array_equal(store.missing("r"), [20])
    store.write("r", 20, matrix[20:21])
    np.testing.assert_array_equal(store.assemble(), matrix)
    with pytest.raises(ArgumentError, match=r"outside 0\.\.35"):
        store.write("r", 30, matrix[:10])


def _fill_matrix(cache_dir: str) -> None:
    scenario = load_scenario(FIG22, SMALL)
    rows = setup_search(scenario, cache_dir=cache_dir).rows
    for i in range(rows.size):  # both processes ask for the same rows at the same time
        rows.row(i)
    rows.precompute(cache_dir, chunk_rows=4)


@pytest.mark.slow
def test_two_processes_filling_one_cache_agree(small, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    scenario, matrix = small
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_fill_matrix, args=(str(tmp_path),)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=600)
        assert p.exitcode == 0
    rows = _rows(scenario, tmp_path)
    assert rows.matrix is not None
    np.testing.assert_array_equal(rows.matrix, matrix)
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert leftovers == []


def test_only_the_brute_force_tour_needs_the_whole_matrix() -> None:
    assert needs_matrix(load_scenario(FIG22, ["policy.name=brute_force"]))
    assert not needs_matrix(load_scenario(FIG22, []))
    assert not needs_matrix(load_scenario(FIG22, ["policy.name=greedy"]))


# --- a running Ray cluster --------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def ray_cluster() -> Iterator[str]:
    """A one-CPU Ray head started with ``ray start --head`` here, stopped (by its id) after."""
    pytest.importorskip("ray")
    ray_bin = shutil.which("ray") or str(Path(sys.executable).with_name("ray"))
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="rt", dir="/tmp")  # short: Ray's sockets live below it
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)  # the workers import etsearch
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    head = subprocess.Popen(
        [ray_bin, "start", "--head", "--block", "--num-cpus", "1", "--port", str(port),
         "--node-ip-address", "127.0.0.1", "--include-dashboard", "false",
         "--temp-dir", temp, "--disable-usage-stats"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 180
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=2).close()
                break
            except OSError:
                if head.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"ray start --head did not come up (exit {head.poll()})")
                time.sleep(1.0)
        yield address
    finally:
        os.killpg(head.pid, signal.SIGTERM)  # the head and the processes it started, only those
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait(timeout=30)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow
def test_chunks_on_a_running_ray_cluster_give_the_serial_matrix(  # type: ignore[no-untyped-def]
    small, ray_cluster: str, tmp_path: Path
) -> None:
    import ray

    scenario, matrix = small
    rows = _rows(scenario, tmp_path)
    report = compute_matrix(rows, tmp_path, executor="ray", address=ray_cluster, chunk_rows=12)
    assert not ray.is_initialized()  # the driver left the cluster; the cluster runs on
    assert (report.chunks_total, report.chunks_computed, report.complete) == (3, 3, True)
    np.testing.assert_array_equal(report.matrix, matrix)
    assert report.worker_peak_rss_bytes > 50 * 2**20
    assert _rows(scenario, tmp_path).matrix is not None  # assembled into this cache
