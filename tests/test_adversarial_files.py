"""Files that are not what they seem, other people's files, full disks, writes through symlinks.

Each case is what an adversarial user (or an unlucky machine) does to etsearch's files: a FIFO or
``/dev/zero`` where a cache file should be, a folder where ``runs.jsonl`` should be, a symlink
planted at an output path, two sweeps on one ``--out``, a file-size limit, a full device. Each
must end in a warning and a rebuild (caches) or in one ``etsearch: error:`` line with exit code 2,
with nothing half-written and nothing outside the output touched.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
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
from etsearch.dynamics.row_store import RowStore
from etsearch.errors import ArgumentError, CacheError, CacheWarning, FileError
from etsearch.experiments.sweep_log import check_runs_file, read_runs
from etsearch.files import (
    atomic_output,
    check_output_dir,
    read_regular_bytes,
)
from etsearch.folder_lock import LOCK_FILE, lock_folder
from helpers import cli, one_error_line, whole_run, write_small_sweep

FIG22 = str(scenario_path("paper_fig22"))
SMALL = "space.grid_resolution=0.1"
ETSEARCH = (sys.executable, "-m", "etsearch")

needs_fifo = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
needs_dev_zero = pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero here")
needs_dev_full = pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full here")
needs_proc = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="finding a process's children needs /proc"
)


def _a_cache(path: Path, key: str = "k") -> Path:
    return write_cache(path, "energy", key, {"rows": np.arange(6.0).reshape(1, 6)})


# --- reads: regular files only, with a bound ----------------------------------------------------


@needs_fifo
def test_a_fifo_is_refused_at_once_not_waited_on(tmp_path: Path) -> None:
    fifo = tmp_path / "energy-k.cache"
    os.mkfifo(fifo)
    started = time.perf_counter()
    with pytest.raises(CacheError, match="is a FIFO, not a regular file"):
        read_cache(fifo, "energy", "k")
    with pytest.raises(CacheError, match="FIFO"):
        read_header(fifo)
    assert time.perf_counter() - started < 5.0  # no writer ever comes: it must not block


@needs_dev_zero
def test_a_symlink_to_dev_zero_is_refused_before_a_byte_is_read(tmp_path: Path) -> None:
    link = tmp_path / "energy-k.cache"
    link.symlink_to("/dev/zero")
    with pytest.raises(CacheError, match="is a character device, not a regular file"):
        read_cache(link, "energy", "k")


def test_a_folder_is_refused_and_a_file_over_the_bound_too(tmp_path: Path) -> None:
    folder = tmp_path / "energy-k.cache"
    folder.mkdir()
    with pytest.raises(CacheError, match="is a folder"):
        read_cache(folder, "energy", "k")
    big = tmp_path / "big"
    big.write_bytes(b"x" * 101)
    with pytest.raises(FileError, match="is 101 bytes, more than the 100 bytes"):
        read_regular_bytes(big, 100, "test file")
    assert read_regular_bytes(big, 101, "test file") == b"x" * 101


def test_a_symlink_to_a_good_cache_file_is_still_read(tmp_path: Path) -> None:
    real = _a_cache(tmp_path / "real.cache")
    link = tmp_path / "energy-k.cache"
    link.symlink_to(real)
    arrays, _ = read_cache(link, "energy", "k")
    np.testing.assert_array_equal(arrays["rows"], np.arange(6.0).reshape(1, 6))


def test_a_cache_part_that_is_a_folder_warns_once_and_the_rows_stay_in_memory(
    tmp_path: Path,
) -> None:
    store = RowStore(tmp_path, "key", 4)
    store.part_path("r", 0, 1).mkdir()
    store.part_path("r", 1, 2).mkdir()
    with pytest.warns(CacheWarning, match="kept in memory only") as record:
        assert store.write("r", 0, np.ones((1, 4))) is None
        assert store.write("r", 1, np.ones((1, 4))) is None
    assert len(record) == 1  # once per store, not once per row
    # read back: the folder is refused (never read as rows) and left where it is
    with pytest.warns(CacheWarning, match="is a folder, not a regular file"):
        assert store.read("r", 0) is None
    assert store.part_path("r", 0, 1).is_dir()


# --- cache clean: only files with the cache's own header ----------------------------------------


def test_cache_clean_leaves_other_programs_files_and_symlinks(tmp_path: Path) -> None:
    ours = _a_cache(cache_path(tmp_path, "energy", "k"))
    victim = tmp_path / "elsewhere.txt"
    victim.write_text("keep me")
    (tmp_path / "energy-link.cache").symlink_to(victim)
    (tmp_path / "notes.cache").write_text("my notes")
    (tmp_path / ".report.tmp").write_text("another program's temporary file")
    half = tmp_path / f".energy-k.cache.{os.getpid()}.0123456789ab.tmp"
    half.write_bytes(CACHE_MAGIC[:5])  # an unfinished write of ours
    old = time.time() - 3600
    for p in (half, tmp_path / ".report.tmp"):
        os.utime(p, (old, old))
    assert {e.path.name for e in list_cache(tmp_path)} == {ours.name, half.name}
    removed = {e.path.name for e in clean_cache(tmp_path)}
    assert removed == {ours.name, half.name}
    left = {p.name for p in tmp_path.iterdir()}
    assert left == {"elsewhere.txt", "energy-link.cache", "notes.cache", ".report.tmp"}
    assert victim.read_text() == "keep me"


# --- runs.jsonl ---------------------------------------------------------------------------------


def _run_line(key: str, **changes: object) -> str:
    run = whole_run(**changes)
    return json.dumps({"key": key, "seed": 0, "overrides": {}, "run": run}) + "\n"


def test_damaged_lines_of_a_resumed_log_are_skipped(tmp_path: Path) -> None:
    path = tmp_path / "runs.jsonl"
    path.write_text(
        _run_line("good")
        + _run_line("wrong-type", iterations="many")
        + _run_line("bool-as-int", explored_nodes=True)
        + json.dumps({"key": "no-fields", "run": {}})
        + "\n"
        + '{"key": "cut", "run": {"seed"'  # the half line of a killed sweep
        + "\n[1, 2]\n\x00\xff\n"
    )
    assert list(read_runs(path)) == ["good"]


def test_a_runs_file_that_is_a_folder_is_one_line_before_the_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_search: None
) -> None:
    out = tmp_path / "out"
    (out / "runs.jsonl").mkdir(parents=True)
    with pytest.raises(FileError, match="not a regular file"):
        check_runs_file(out / "runs.jsonl")
    with pytest.raises(FileError):
        read_runs(out / "runs.jsonl")
    sweep = write_small_sweep(tmp_path)
    for extra in ([], ["--resume"]):
        code, _, err = cli(capsys, "sweep", str(sweep), "--out", str(out), *extra)
        assert code == 2
        assert "runs.jsonl' is not a regular file" in one_error_line(err)


# --- one sweep per --out ------------------------------------------------------------------------


def test_a_second_sweep_on_a_locked_out_is_refused_naming_the_holder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_search: None
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    sweep = write_small_sweep(tmp_path)
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from etsearch.folder_lock import lock_folder\n"
            f"with lock_folder({str(out)!r}):\n"
            "    print('locked', flush=True)\n"
            "    time.sleep(60)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        code, _, err = cli(capsys, "sweep", str(sweep), "--out", str(out))
        assert code == 2
        line = one_error_line(err)
        assert f"is in use by process {holder.pid}" in line and "another --out" in line
    finally:
        holder.kill()
        holder.communicate()
    with lock_folder(out):  # the holder is gone: the kernel released its lock
        assert (out / LOCK_FILE).read_text().strip() == str(os.getpid())


def test_the_lock_is_exclusive_within_one_process_too(tmp_path: Path) -> None:
    with (
        lock_folder(tmp_path),
        pytest.raises(ArgumentError, match=f"process {os.getpid()}"),
        lock_folder(tmp_path),
    ):
        pass


# --- writes: temporary file and rename; never through a symlink ---------------------------------


def test_atomic_output_keeps_the_previous_file_when_the_writer_fails(tmp_path: Path) -> None:
    path = tmp_path / "figure.png"
    path.write_bytes(b"previous")
    with pytest.raises(RuntimeError), atomic_output(path) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("the encoder failed")
    assert path.read_bytes() == b"previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figure.png"]
    with atomic_output(path) as tmp:
        tmp.write_bytes(b"new")
    assert path.read_bytes() == b"new"


def test_a_symlink_at_a_figure_path_is_replaced_not_followed(tmp_path: Path) -> None:
    from etsearch.viz.canvas import new_figure, save_png

    victim = tmp_path / "victim.txt"
    victim.write_text("someone else's file")
    path = tmp_path / "path.png"
    path.symlink_to(victim)
    fig = new_figure(2.0, 2.0)
    fig.add_subplot().plot([0, 1], [1, 0])
    save_png(fig, path, dpi=20)
    assert victim.read_text() == "someone else's file"
    assert not path.is_symlink() and path.read_bytes().startswith(b"\x89PNG")


def test_a_symlink_at_a_run_output_is_replaced_not_followed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    victims = {}
    for name in ("result.json", "path.png"):
        victim = tmp_path / f"victim-{name}"
        victim.write_text("someone else's file")
        (out / name).symlink_to(victim)
        victims[name] = victim
    code, _, err = cli(capsys, "run", FIG22, "--set", SMALL, "--out", str(out))
    assert code == 0, err
    for name, victim in victims.items():
        assert victim.read_text() == "someone else's file", name
        assert not (out / name).is_symlink()


# --- full disks, quotas, caches that cannot be written ------------------------------------------


@needs_dev_full
def test_a_cache_folder_on_dev_full_is_one_line_before_the_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    no_search: None,
) -> None:
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    for cache in ("/dev/full", str(a_file), str(a_file / "below")):
        monkeypatch.setenv("ETSEARCH_CACHE", cache)
        code, _, err = cli(capsys, "run", FIG22, "--set", SMALL, "--out", str(tmp_path / "o"))
        assert code == 2
        assert one_error_line(err).startswith(f"etsearch: error: ETSEARCH_CACHE {cache!r}")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_cache_folder_is_one_line_before_the_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    no_search: None,
) -> None:
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o555)
    monkeypatch.setenv("ETSEARCH_CACHE", str(cache))
    code, _, err = cli(capsys, "run", FIG22, "--set", SMALL, "--out", str(tmp_path / "o"))
    assert code == 2 and "cannot be written" in one_error_line(err)


def _limited(kib: int) -> None:
    """``preexec_fn``: ``ulimit -f KIB`` for the child."""
    resource.setrlimit(resource.RLIMIT_FSIZE, (kib * 1024, kib * 1024))


def test_a_file_size_limit_below_the_probe_is_found_before_the_work(tmp_path: Path) -> None:
    env = {**os.environ, "ETSEARCH_CACHE": str(tmp_path / "cache")}
    proc = subprocess.run(
        [*ETSEARCH, "run", FIG22, "--set", SMALL, "--no-plot", "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        env=env,
        preexec_fn=lambda: _limited(32),
        timeout=300,
        check=False,
    )
    assert proc.returncode == 2, proc.stderr
    assert "--out" in one_error_line(proc.stderr) and "File too large" in proc.stderr


def test_a_result_json_that_cannot_be_written_is_kept_elsewhere(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The disk fills during the work: the probe passed, the final write fails."""
    import etsearch.cli._common

    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    real = etsearch.cli._common.atomic_write_json

    def full_disk(path: Path, obj: object) -> Path:
        if Path(path).name == "result.json":
            raise OSError(28, "No space left on device")
        return real(path, obj)

    monkeypatch.setattr(etsearch.cli._common, "atomic_write_json", full_disk)
    out = tmp_path / "out"
    code, _, err = cli(capsys, "run", FIG22, "--set", SMALL, "--no-plot", "--out", str(out))
    assert code == 2
    line = one_error_line(err)
    assert "result.json cannot be written (No space left on device); it is saved in" in line
    kept = Path(line.rsplit("it is saved in ", 1)[1])
    assert kept.parent == tmp_path / "tmp"
    assert json.loads(kept.read_text())["final_node"] >= 0
    assert not (out / "result.json").exists()


@needs_dev_full
def test_a_full_stdout_is_one_line() -> None:
    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [*ETSEARCH, "scenarios"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
            check=False,
        )
    assert proc.returncode == 2
    assert "No space left on device" in one_error_line(proc.stderr)


def test_a_closed_stdout_is_no_traceback() -> None:
    proc = subprocess.run(
        [*ETSEARCH, "scenarios"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        check=False,
        preexec_fn=lambda: os.close(1),
    )
    assert "Traceback" not in proc.stderr and proc.returncode in (0, 2), proc.stderr


def test_check_output_dir_refuses_a_name_too_long_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(ArgumentError, match="File name too long"):
        check_output_dir(tmp_path / ("x" * 300), "--out")


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 256 KiB tmpfs under ``tmp_path`` (root only; skipped where it cannot be mounted)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    try:
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)],
            capture_output=True,
            timeout=30,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        pytest.skip("no mount command here: a full-disk case needs a small tmpfs")
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {done.stderr.decode().strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, timeout=30, check=False)


def test_an_output_on_a_full_disk_is_one_line_before_the_work(
    small_disk: Path, capsys: pytest.CaptureFixture[str], no_search: None
) -> None:
    filler = small_disk / "filler"
    with pytest.raises(OSError), filler.open("wb") as fh:  # fill it up
        while True:
            fh.write(b"\0" * 4096)
            fh.flush()
    code, _, err = cli(capsys, "run", FIG22, "--set", SMALL, "--out", str(small_disk / "out"))
    assert code == 2
    assert "No space left on device" in one_error_line(err)


def test_a_recording_that_fills_the_disk_keeps_the_previous_one_and_the_result(
    small_disk: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The probe passes (256 KiB free), the recording (about 400 kB) does not fit."""
    previous = small_disk / "prev.rrd"
    previous.write_bytes(b"the previous recording")
    out = tmp_path / "out"
    args = ("run", FIG22, "--set", SMALL, "--no-plot", "--out", str(out), "--record", str(previous))
    code, _, err = cli(capsys, *args)
    assert code == 2
    line = one_error_line(err)
    assert "could not be written completely" in line and "result.json" in line
    assert previous.read_bytes() == b"the previous recording"
    assert sorted(p.name for p in small_disk.iterdir()) == ["prev.rrd"]  # no temporary left
    assert json.loads((out / "result.json").read_text())["final_node"] >= 0


# --- workers die with their parent; signals release the caller's streams ------------------------


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (read from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _sweep_underway(tmp_path: Path) -> tuple[subprocess.Popen[str], Path, list[int]]:
    import yaml

    sweep = write_small_sweep(tmp_path)
    data = yaml.safe_load(sweep.read_text())
    sweep.write_text(yaml.safe_dump({**data, "seeds": 2000}))  # far more than can finish
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [*ETSEARCH, "sweep", str(sweep), "--workers", "2", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    runs = out / "runs.jsonl"
    deadline = time.perf_counter() + 240.0
    while time.perf_counter() < deadline and proc.poll() is None:
        if runs.is_file() and runs.read_text(encoding="utf-8").count("\n") >= 2:
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    workers = _children(proc.pid)
    assert len(workers) >= 2, workers
    return proc, out, workers


def _gone_within(pids: list[int], seconds: float) -> list[int]:
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline:
        left = [p for p in pids if _alive(p)]
        if not left:
            return []
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


@needs_proc
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGHUP])
def test_workers_die_with_a_killed_sweep_and_release_its_streams(
    tmp_path: Path, sig: signal.Signals
) -> None:
    proc, _, workers = _sweep_underway(tmp_path)
    proc.send_signal(sig)
    # the caller reads the streams to their end: every holder of them must be gone
    _, err = proc.communicate(timeout=20)
    assert _gone_within(workers, 10.0) == []
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 128 + sig, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"etsearch: terminated by {sig.name}")
        assert "--resume" in lines[0]


def test_the_cli_handles_sigterm_and_sighup() -> None:
    from etsearch.cli.app import HANDLED_SIGNALS

    assert {signal.SIGINT, signal.SIGTERM, signal.SIGHUP} <= set(HANDLED_SIGNALS)


def test_a_worker_whose_parent_is_gone_exits_at_once() -> None:
    code = (
        "import os\n"
        "from etsearch.experiments.executors import die_with_parent\n"
        "die_with_parent(os.getppid() + 1 if os.getppid() != 1 else 2)\n"
        "print('survived')\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 1 and "survived" not in proc.stdout


def _memory_limited(mib: int) -> None:
    """``preexec_fn``: ``ulimit -v MIB`` (address space) for the child."""
    resource.setrlimit(resource.RLIMIT_AS, (mib << 20, mib << 20))


@pytest.mark.parametrize("mib", [150, 250, 400])
def test_a_low_memory_limit_is_one_line(tmp_path: Path, mib: int) -> None:
    """Out of memory in Python (MemoryError) or in a library's loader (ImportError): one line."""
    env = {**os.environ, "ETSEARCH_CACHE": str(tmp_path / "cache")}
    proc = subprocess.run(
        [*ETSEARCH, "run", FIG22, "--no-plot", "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        env=env,
        preexec_fn=lambda: _memory_limited(mib),
        timeout=300,
        check=False,
    )
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    if proc.returncode != 0:
        assert proc.returncode == 2
        line = one_error_line(proc.stderr)
        assert "out of memory" in line or "is memory limited?" in line
