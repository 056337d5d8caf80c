"""Caches that cannot lie: keyed, checksummed, verified on load, rebuilt when bad, atomic."""

from __future__ import annotations

import json
import multiprocessing
import os
import stat
import time
from pathlib import Path

import numpy as np
import pytest

from etsearch import scenario_path
from etsearch.cachefile import (
    CACHE_MAGIC,
    cache_path,
    clean_cache,
    list_cache,
    read_cache,
    read_header,
    write_cache,
)
from etsearch.cli.app import main
from etsearch.config.scenario import load_scenario
from etsearch.errors import CacheError, CacheWarning
from etsearch.search.loop import run_search, setup_search
from etsearch.sim.truth import TruthMap, load_cached_truth

FIG22 = str(scenario_path("paper_fig22"))
SMALL = ["space.grid_resolution=0.07", "energy.samples=32"]


def _arrays() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {"matrix": rng.random((7, 7)), "index": np.arange(5, dtype=np.int64)}


# --- the format --------------------------------------------------------------------------------


def test_a_cache_file_round_trips_with_its_key(tmp_path: Path) -> None:
    path = write_cache(tmp_path / "energy-k1.cache", "energy", "k1", _arrays(), meta={"nodes": 7})
    arrays, header = read_cache(path, "energy", "k1")
    for name, value in _arrays().items():
        np.testing.assert_array_equal(arrays[name], value)
        assert arrays[name].dtype == value.dtype
    assert header.key == "k1" and header.meta == {"nodes": 7}
    assert not arrays["matrix"].flags.writeable  # nobody edits a cached matrix in place


def _damaged(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) - 10])
    elif how == "garbage":
        path.write_bytes(os.urandom(len(data)))
    elif how == "zeros":
        path.write_bytes(bytes(len(data)))
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "flipped":  # one byte of the data changed: only the checksum can tell
        body = bytearray(data)
        body[-3] ^= 0xFF
        path.write_bytes(bytes(body))
    elif how == "zeroed-data":  # a valid header over zeros: the "energy used 0 J"
        header_len = len(data) - 7 * 7 * 8 - 5 * 8
        path.write_bytes(data[:header_len] + bytes(len(data) - header_len))
    elif how == "bad-header":
        path.write_bytes(CACHE_MAGIC + b"{not json\n" + data[len(CACHE_MAGIC) :])
    elif how == "npy":  # the format before the checksummed cache files
        np.save(path.with_suffix(".npy"), _arrays()["matrix"])
        path.write_bytes(path.with_suffix(".npy").read_bytes())


@pytest.mark.parametrize(
    ("how", "message"),
    [
        ("truncated", "truncated"),
        ("garbage", "not an etsearch cache file"),
        ("zeros", "not an etsearch cache file"),
        ("empty", "not an etsearch cache file"),
        ("flipped", "fails its checksum"),
        ("zeroed-data", "fails its checksum"),
        ("bad-header", "malformed header"),
        ("npy", "not an etsearch cache file"),
    ],
)
def test_a_damaged_cache_file_is_one_readable_error(how: str, message: str, tmp_path: Path) -> None:
    path = write_cache(tmp_path / "energy-k1.cache", "energy", "k1", _arrays())
    _damaged(path, how)
    with pytest.raises(CacheError, match=message) as exc:
        read_cache(path, "energy", "k1")
    assert "\n" not in str(exc.value)
    assert "pickle" not in str(exc.value)


def test_a_foreign_file_is_refused(tmp_path: Path) -> None:
    path = write_cache(tmp_path / "energy-k2.cache", "energy", "k1", _arrays())
    with pytest.raises(CacheError, match="written for key 'k1', not 'k2'"):
        read_cache(path, "energy", "k2")
    with pytest.raises(CacheError, match="holds 'energy' data, not 'truth'"):
        read_cache(path, "truth", "k1")


# --- the energy matrix -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_setup():  # type: ignore[no-untyped-def]
    scenario = load_scenario(FIG22, SMALL)
    return scenario, setup_search(scenario)


@pytest.mark.slow
def test_the_energy_matrix_is_rebuilt_when_its_file_is_bad(small_setup, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    scenario, setup = small_setup
    rows = setup.rows
    rows.matrix = None
    matrix = rows.precompute(tmp_path)
    path = rows.cache_file(tmp_path)
    assert path.name == f"energy-{rows.cache_key()}.cache"
    assert read_header(path).meta["nodes"] == rows.size
    rows.matrix = None
    assert rows.load_cached(tmp_path)
    np.testing.assert_array_equal(rows.matrix, matrix)
    for how in ("zeroed-data", "truncated", "garbage"):
        data = path.read_bytes()
        if how == "zeroed-data":
            path.write_bytes(data[: len(data) - matrix.nbytes] + bytes(matrix.nbytes))
        else:
            _damaged(path, how)
        rows.matrix = None
        with pytest.warns(CacheWarning, match="removed it, computing the energy matrix again"):
            assert not rows.load_cached(tmp_path)
        assert rows.matrix is None  # never used
        assert not path.exists()  # and not read again
        again = rows.precompute(tmp_path)  # rebuilt
        np.testing.assert_array_equal(again, matrix)
        rows.matrix = None
        assert rows.load_cached(tmp_path)  # the file is good again
    result = run_search(scenario, setup=setup)
    assert result.energy_used_J > 0.0


def test_another_scenarios_matrix_under_this_name_is_not_used(small_setup, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _, setup = small_setup
    rows = setup.rows
    other = load_scenario(FIG22, [*SMALL, "energy.tau_in=0.02"])
    other_rows = setup_search(other).rows
    assert other_rows.cache_key() != rows.cache_key()
    other_rows.precompute(tmp_path)
    # someone copies the other scenario's matrix (same grid, same shape) under this key's name
    other_rows.cache_file(tmp_path).rename(rows.cache_file(tmp_path))
    rows.matrix = None
    with pytest.warns(CacheWarning, match="foreign"):
        assert not rows.load_cached(tmp_path)


def _fill(args: tuple[str, int]) -> None:
    folder, seed = args
    rng = np.random.default_rng(seed)
    for _ in range(30):
        write_cache(
            cache_path(folder, "energy", "shared"),
            "energy",
            "shared",
            {"matrix": np.full((60, 60), float(rng.integers(1, 1000)))},
        )


@pytest.mark.slow
def test_two_processes_filling_one_cache_leave_a_whole_file(tmp_path: Path) -> None:
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_fill, args=((str(tmp_path), s),)) for s in (1, 2)]
    for p in procs:
        p.start()
    path = cache_path(tmp_path, "energy", "shared")
    reads = 0
    while any(p.is_alive() for p in procs):
        if path.exists():
            arrays, _ = read_cache(path, "energy", "shared")  # never half a file
            assert np.unique(arrays["matrix"]).size == 1
            reads += 1
    for p in procs:
        p.join()
        assert p.exitcode == 0
    read_cache(path, "energy", "shared")
    assert [e.status for e in list_cache(tmp_path)] == ["ok"]  # no temporary file left


def test_cache_files_are_created_with_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        path = write_cache(tmp_path / "energy-k.cache", "energy", "k", _arrays())
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


# --- the truth map -----------------------------------------------------------------------------


def _truth(n: int = 6, key: str = "tk") -> TruthMap:
    rng = np.random.default_rng(1)
    v = rng.random(n) + 1.0
    z = np.zeros(n)
    return TruthMap(
        positions=rng.random((n, 3)),
        sigma=v,
        N=np.ceil(v),
        sigma_left=v,
        sigma_right=v,
        gain_db_left=z,
        gain_db_right=z,
        metered_left=z,
        metered_right=z,
        interference=z,
        source="sensor",
        key=key,
    )


def test_a_truth_map_cache_is_keyed_and_checked(tmp_path: Path) -> None:
    truth = _truth()
    path = truth.write_cache(cache_path(tmp_path, "truth", truth.key))
    back = load_cached_truth(path, truth.key, truth.positions)
    assert back is not None
    np.testing.assert_array_equal(back.N, truth.N)
    assert back.source == "sensor" and back.key == truth.key
    with pytest.warns(CacheWarning, match="foreign"):
        assert load_cached_truth(path, "another", truth.positions) is None
    with pytest.warns(CacheWarning, match="other nodes"):
        assert load_cached_truth(path, truth.key, truth.positions + 1.0) is None
    for how in ("truncated", "garbage", "empty", "flipped"):
        truth.write_cache(path)
        _damaged(path, how)
        with pytest.warns(CacheWarning, match="rendering the truth map again"):
            assert load_cached_truth(path, truth.key, truth.positions) is None


def test_the_truth_export_reads_back_without_pickle(tmp_path: Path) -> None:
    truth = _truth()
    path = truth.save(tmp_path / "truth.npz")
    np.testing.assert_array_equal(TruthMap.load(path).sigma, truth.sigma)
    path.write_bytes(b"not a zip file")
    with pytest.raises(CacheError, match="cannot be read"):
        TruthMap.load(path)


# --- etsearch cache info / clean ---------------------------------------------------------------


def test_cache_info_and_clean(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("ETSEARCH_CACHE", str(tmp_path))
    write_cache(cache_path(tmp_path, "energy", "aaa"), "energy", "aaa", _arrays(), {"nodes": 7})
    old = _truth(key="bbb").write_cache(cache_path(tmp_path, "truth", "bbb"))
    week = time.time() - 8 * 86400
    os.utime(old, (week, week))
    (tmp_path / "energy-ccc.cache").write_bytes(CACHE_MAGIC + b"junk")
    (tmp_path / "energy-ddd.npy").write_bytes(b"\x93NUMPY legacy")
    (tmp_path / "notes.txt").write_text("not ours")
    others = ["energy-eee.cache", "notes.cache", "thumbnails.cache", ".x.tmp", "energy-fff.npy"]
    for name in others:  # names like ours, contents not: another program's files
        (tmp_path / name).write_bytes(b"another program's data")
    stale = time.time() - 3600
    os.utime(tmp_path / ".x.tmp", (stale, stale))

    with pytest.raises(SystemExit) as exc:
        main(["cache", "info", "--json"])
    assert exc.value.code == 0
    info = json.loads(capsys.readouterr().out)
    assert info["cache_dir"] == str(tmp_path) and info["files"] == 4
    by_key = {e["key"] or Path(e["path"]).name: e for e in info["entries"]}
    assert by_key["aaa"]["kind"] == "energy" and by_key["aaa"]["status"] == "ok"
    assert by_key["aaa"]["meta"]["nodes"] == 7
    assert by_key["aaa"]["size_bytes"] == (tmp_path / "energy-aaa.cache").stat().st_size
    assert by_key["bbb"]["kind"] == "truth" and by_key["bbb"]["age_s"] > 7 * 86400
    assert by_key["energy-ccc.cache"]["status"] == "corrupt"
    assert by_key["ddd"]["status"] == "legacy"
    assert info["total_bytes"] == sum(e["size_bytes"] for e in info["entries"])

    with pytest.raises(SystemExit):
        main(["cache", "clean", "--older-than", "7"])
    assert "removed 1 file(s)" in capsys.readouterr().err
    assert not old.exists() and (tmp_path / "energy-aaa.cache").exists()
    with pytest.raises(SystemExit):
        main(["cache", "clean"])
    # others' files stay, whatever their names
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*others, "notes.txt"])
    assert clean_cache(tmp_path / "missing") == []


def test_run_with_a_zeroed_cache_warns_once_and_spends_real_energy(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The issue's case: zeros of the right shape made a run report "energy used 0 J"."""
    monkeypatch.setenv("ETSEARCH_CACHE", str(tmp_path / "cache"))
    overrides = ["space.grid_resolution=0.1", "energy.samples=32"]
    setup = setup_search(load_scenario(FIG22, overrides))
    matrix = setup.rows.precompute(tmp_path / "cache")
    path = setup.rows.cache_file(tmp_path / "cache")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - matrix.nbytes] + bytes(matrix.nbytes))
    out = tmp_path / "run"
    args = ["-q", "run", FIG22, "--no-plot", "--out", str(out), "--json"]
    for item in overrides:
        args += ["--set", item]
    with pytest.raises(SystemExit) as exc:
        main(args)
    captured = capsys.readouterr()
    assert exc.value.code == 0, captured.err
    warnings_ = [line for line in captured.err.splitlines() if line.startswith("etsearch: warning")]
    assert len(warnings_) == 1 and "fails its checksum" in warnings_[0]
    result = json.loads((out / "result.json").read_text())
    assert result["energy_used_J"] > 0.0
