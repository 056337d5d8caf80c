"""Bad inputs and faults end in one line on stderr and exit 2 (130 for Ctrl-C), before the work.

The reliability cases, each run through the command line (in process where possible, so the suite
stays fast; in a fresh process where the case needs one: MUJOCO_GL, SIGINT).
"""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

import etsearch.search.loop
from etsearch import scenario_path
from etsearch.config.scenario import MAX_YAML_BYTES, MAX_YAML_DEPTH, load_scenario
from etsearch.errors import ArgumentError, ScenarioError
from etsearch.files import atomic_write_bytes, check_name, check_output_dir
from helpers import cli, one_error_line, write_small_sweep

FIG22 = str(scenario_path("paper_fig22"))
PAPER = str(scenario_path("paper"))
SUITE = str(scenario_path("policy_suite"))
SMALL = "space.grid_resolution=0.1"


def alias_bomb(levels: int = 9) -> str:
    """A YAML list that expands to 9**levels items (the issue's "billion laughs")."""
    items = ["&a0 [x, x, x, x, x, x, x, x, x]"]
    items += [f"&a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels + 1)]
    return "[" + ", ".join(items) + "]"


# --- YAML limits ------------------------------------------------------------------------------


@pytest.mark.parametrize("where", ["scenario", "sweep", "suite", "set"])
def test_an_alias_bomb_is_refused_at_once(
    where: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bomb = alias_bomb()
    file = tmp_path / "bomb.yaml"
    file.write_text(f"name: bomb\ndescription: {bomb}\n")
    args = {
        "scenario": ["validate", str(file)],
        "sweep": ["sweep", str(file)],
        "suite": ["bench", "policies", str(file)],
        "set": ["validate", PAPER, "--set", f"description={bomb}"],
    }[where]
    start = time.perf_counter()
    code, _, err = cli(capsys, *args)
    assert time.perf_counter() - start < 5.0
    assert code == 2
    assert "expands to more than" in one_error_line(err)


def test_deep_nesting_is_refused_without_recursion_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "deep.yaml"
    file.write_text("name: " + "[" * 5000 + "]" * 5000 + "\n")
    code, _, err = cli(capsys, "validate", str(file))
    assert code == 2 and f"nesting deeper than {MAX_YAML_DEPTH}" in one_error_line(err)
    # the limit is not in the way of ordinary nesting
    ok = tmp_path / "ok.yaml"
    ok.write_text("name: ok\ndescription: " + "[" * 10 + "]" * 10 + "\n")
    with pytest.raises(ScenarioError, match="description"):  # a list is not a string
        load_scenario(ok)


def test_an_oversized_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = tmp_path / "big.yaml"
    file.write_text("name: big\ndescription: '" + "x" * (MAX_YAML_BYTES + 10) + "'\n")
    code, _, err = cli(capsys, "validate", str(file))
    assert code == 2 and "more than" in one_error_line(err)


@pytest.mark.parametrize(
    "args",
    [["validate"], ["sweep"], ["bench", "policies"], ["run"]],
    ids=["validate", "sweep", "bench-policies", "run"],
)
def test_a_binary_file_is_one_line(
    args: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "blob.yaml"
    file.write_bytes(bytes(range(256)) * 8)
    code, _, err = cli(capsys, *args, str(file))
    assert code == 2 and "not a text file" in one_error_line(err)


# --- output paths checked before the work ---------------------------------------------------


def test_run_out_an_existing_file_is_refused_before_the_search(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_search: None
) -> None:
    file = tmp_path / "taken"
    file.write_text("x")
    code, _, err = cli(capsys, "run", FIG22, "--set", SMALL, "--out", str(file))
    assert code == 2 and "is an existing file" in one_error_line(err)


def test_run_out_in_an_unwritable_place_is_refused_before_the_search(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_search: None
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = cli(capsys, "run", FIG22, "--set", SMALL, "--out", str(blocker / "sub"))
    assert code == 2 and "cannot be written" in one_error_line(err)


def test_run_record_in_an_unwritable_place_is_refused_before_the_search(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_search: None
) -> None:
    code, _, err = cli(
        capsys, "run", FIG22, "--out", str(tmp_path / "o"), "--record", "/proc/nope/x.rrd"
    )
    assert code == 2 and "x.rrd" in one_error_line(err)


def test_a_probe_write_not_os_access_decides(tmp_path: Path) -> None:
    """Root passes os.access everywhere; the probe file tells the truth (and leaves nothing)."""
    folder = check_output_dir(tmp_path / "new" / "deep", "--out")
    assert folder.is_dir() and list(folder.iterdir()) == []
    with pytest.raises(ArgumentError, match=r"--out '/proc/.*cannot be written"):
        check_output_dir("/proc/etsearch-nope", "--out")


# --- grids, fields and numbers checked up front ---------------------------------------------


def test_a_grid_too_fine_allocates_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    tracemalloc.start()
    try:
        code, _, err = cli(capsys, "space", PAPER, "--set", "space.grid_resolution=1e-9")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert code == 2 and "lattice points" in one_error_line(err)
    assert peak < 50e6, f"{peak / 1e6:.0f} MB allocated before the guard"


@pytest.mark.parametrize("resolution", ["0.0005", "1e-9", "0.6"])
def test_validate_refuses_the_grids_run_refuses(
    resolution: str, capsys: pytest.CaptureFixture[str]
) -> None:
    setting = f"space.grid_resolution={resolution}"
    v_code, _, v_err = cli(capsys, "validate", FIG22, "--set", setting)
    r_code, _, r_err = cli(capsys, "run", FIG22, "--set", setting, "--no-plot", "--out", "/tmp")
    assert v_code == r_code == 2
    assert one_error_line(v_err) == one_error_line(r_err)
    assert "grid_resolution" in v_err


def test_a_field_deeper_than_its_base_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    terms = "noise.field.terms=[{center: [1.35, 0.15, 1.70], amplitude: -1e308, width: 0.08}]"
    code, _, err = cli(capsys, "validate", PAPER, "--set", terms)
    assert code == 2 and "noise.field" in one_error_line(err)
    with pytest.raises(ScenarioError, match=r"noise\.field"):
        etsearch.search.loop.setup_search(load_scenario(PAPER, [terms]))
    # a field that goes through zero at only a few nodes is refused too
    code, _, err = cli(
        capsys,
        "validate",
        PAPER,
        "--set",
        "noise.field.terms=[{center: [1.35, 0.15, 1.70], amplitude: -9.0, width: 0.08}]",
    )
    assert code == 2 and "of 2185 realistic nodes" in one_error_line(err)


def test_bench_policies_refuses_zero_and_negative_seeds(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for seeds in ("-5", "0"):
        code, _, err = cli(capsys, "bench", "policies", SUITE, "--seeds", seeds)
        assert code == 2 and "--seeds" in one_error_line(err)
    from etsearch.bench.policies import bench_policies

    with pytest.raises(ArgumentError, match="--seeds 0"):
        bench_policies(SUITE, seeds=0)


def test_nan_coordinates_are_not_called_unreachable(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = cli(capsys, "energy", "--from", "nan", "0", "1", "--to", "1", "0", "1")
    line = one_error_line(err)
    assert code == 2 and "--from nan 0.0 1.0: coordinates must be finite" in line
    assert "IK" not in line


def test_immerkaer_refuses_a_tiny_image(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import cv2

    file = tmp_path / "tiny.png"
    cv2.imwrite(str(file), (np.arange(9).reshape(3, 3) * 20).astype(np.uint8))
    code, _, err = cli(capsys, "estimate", str(file), "--estimator", "immerkaer")
    assert code == 2 and "too small for immerkaer" in one_error_line(err)


def test_a_bad_choice_is_one_line_at_once(capsys: pytest.CaptureFixture[str]) -> None:
    start = time.perf_counter()
    code, _, err = cli(capsys, "run", FIG22, "--backend", "nonsense")
    assert time.perf_counter() - start < 2.0
    line = one_error_line(err)
    assert code == 2 and "'nonsense' is not one of 'analytic', 'mujoco'" in line
    code, _, err = cli(capsys, "run", "--no-such-option")
    assert code == 2 and "No such option" in one_error_line(err)


def test_plot_names_a_bad_path_entry(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, _, err = cli(capsys, "-q", "run", FIG22, "--set", SMALL, "--out", str(out), "--no-plot")
    assert code == 0, err
    good = json.loads((out / "result.json").read_text())
    for bad_entry, message in (
        ({"index": "x"}, "path[1] has index 'x'"),
        ([1, 2], "path[1] is [1, 2]"),
        ({**good["path"][1], "N": None}, "path[1] has N = None"),
    ):
        bad = dict(good, path=[good["path"][0], bad_entry, *good["path"][2:]])
        file = tmp_path / "bad.json"
        file.write_text(json.dumps(bad))
        code, _, err = cli(capsys, "plot", str(file), "--out", str(tmp_path / "p"))
        assert code == 2 and message in one_error_line(err)
    file.write_text(json.dumps(dict(good, global_min_node=10**6)))
    code, _, err = cli(capsys, "plot", str(file), "--out", str(tmp_path / "p"))
    assert code == 2 and "global_min_node = 1000000" in one_error_line(err)


# --- names from files that become paths -----------------------------------------------------


@pytest.mark.parametrize("name", ["../../evil", "/abs/path", "a/b", ".hidden", "", "x" * 200])
def test_unsafe_names_are_refused(name: str) -> None:
    with pytest.raises(ArgumentError, match="cannot be used in an output path"):
        check_name(name, "sweep name")


def test_sweep_and_suite_names_from_files_are_checked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = write_small_sweep(tmp_path)
    data = yaml.safe_load(sweep.read_text())
    sweep.write_text(yaml.safe_dump({**data, "name": "../../escape"}))
    code, _, err = cli(capsys, "sweep", str(sweep))
    assert code == 2 and "sweep name '../../escape'" in one_error_line(err)
    assert not (tmp_path.parent / "escape").exists()
    suite = yaml.safe_load(Path(SUITE).read_text())
    suite["scenarios"][0]["name"] = "/etc/owned"
    for sc in suite["scenarios"]:
        sc["scenario"] = str(Path(SUITE).parent / sc["scenario"])
    file = tmp_path / "suite.yaml"
    file.write_text(yaml.safe_dump(suite))
    code, _, err = cli(capsys, "bench", "policies", str(file))
    assert code == 2 and "'/etc/owned'" in one_error_line(err)


# --- files others can read -------------------------------------------------------------------


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_results_are_created_with_the_umask_not_0600(umask: int, mode: int, tmp_path: Path) -> None:
    old = os.umask(umask)
    try:
        path = atomic_write_bytes(tmp_path / "r.json", b"{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == mode
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary file left


def test_run_writes_a_result_others_can_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    old = os.umask(0o022)
    try:
        code, _, err = cli(capsys, "-q", "run", FIG22, "--set", SMALL, "--out", str(tmp_path))
    finally:
        os.umask(old)
    assert code == 0, err
    assert stat.S_IMODE((tmp_path / "result.json").stat().st_mode) == 0o644


# --- the environment, and Ctrl-C (fresh processes) ------------------------------------------


def _etsearch(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "etsearch", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
    )


def test_a_bad_mujoco_gl_is_one_line() -> None:
    proc = _etsearch("validate", PAPER, env={"MUJOCO_GL": "bogus"})
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert "MUJOCO_GL='bogus' is not a MuJoCo GL backend" in one_error_line(err)
    # the library still imports; only rendering refuses, with the same message
    script = (
        "from etsearch.sim.render import make_renderer\n"
        "from etsearch.errors import RenderError\n"
        "try:\n    make_renderer(None, 8, 8)\nexcept RenderError as e:\n    print(e)\n"
    )
    lib = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "bogus"},
        timeout=120,
        check=False,
    )
    assert lib.returncode == 0 and "is not a MuJoCo GL backend" in lib.stdout, lib.stderr


def _interrupt(
    proc: subprocess.Popen[str], after_s: float, ready: Callable[[], bool] | None = None
) -> tuple[float, str]:
    """Ctrl-C ``proc`` after ``after_s`` seconds, or once ``ready()`` (polled for up to 120 s)."""
    if ready is None:
        time.sleep(after_s)
    else:
        deadline = time.perf_counter() + 120.0
        while not ready() and proc.poll() is None and time.perf_counter() < deadline:
            time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    return time.perf_counter() - sent, err


@pytest.mark.slow
def test_ctrl_c_during_a_run_exits_130_within_a_second(tmp_path: Path) -> None:
    # An empty cache of its own and a 12 mm grid (7 442 nodes, every energy row 3.4 times the
    # work): with cached rows, or on a fast machine, paper_fig22 at 18 mm can finish within the
    # 6 s wait (seen at the dependency floors).
    cache = {"ETSEARCH_CACHE": str(tmp_path / "cache")}
    grid = ("--set", "space.grid_resolution=0.012")
    proc = _etsearch("run", FIG22, *grid, "--out", str(tmp_path / "out"), "--no-plot", env=cache)
    took, err = _interrupt(proc, 6.0)
    assert proc.returncode == 130, err
    assert took < 1.0
    lines = err.strip().splitlines()
    result = tmp_path / "out" / "result.json"
    if result.exists():  # stopped after the start node was measured: the path so far is kept
        assert json.loads(result.read_text())["stop_reason"] == "interrupted"
        assert len(lines) == 1 and lines[0].startswith("etsearch: interrupted; the path so far")
        assert lines[0].endswith(f"--resume {tmp_path / 'out'}"), err
    else:  # stopped while the energy rows were computed: nothing to keep
        assert lines == ["etsearch: interrupted"]


@pytest.mark.slow
def test_ctrl_c_during_a_sweep_says_resume_and_stops_the_workers(tmp_path: Path) -> None:
    sweep = write_small_sweep(tmp_path)
    data = yaml.safe_load(sweep.read_text())
    sweep.write_text(yaml.safe_dump({**data, "seeds": 2000}))  # far more than can finish
    out = tmp_path / "out"
    proc = _etsearch("sweep", str(sweep), "--workers", "2", "--out", str(out))

    def underway() -> bool:  # the first runs are logged: the workers are busy
        runs = out / "runs.jsonl"
        return runs.is_file() and runs.read_text(encoding="utf-8").count("\n") >= 2

    took, err = _interrupt(proc, 0.0, ready=underway)
    assert proc.returncode == 130, err
    assert took < 1.0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "to run only the rest: etsearch sweep" in lines[0], err
    assert lines[0].endswith(f"--out {out} --resume"), err
    assert "Traceback" not in err


def test_truth_and_denoise_check_out_before_rendering(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import etsearch.sim.truth
    import etsearch.vision.denoise

    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("the work started before --out was checked")

    monkeypatch.setattr(etsearch.sim.truth, "compute_truth", forbidden)
    monkeypatch.setattr(etsearch.vision.denoise, "compare_denoising", forbidden)
    taken = tmp_path / "taken"
    taken.write_text("x")
    cell = str(scenario_path("cell_lighting"))
    for args in (["truth", cell, "--out", str(taken)], ["denoise", "--out", str(taken)]):
        code, _, err = cli(capsys, *args)
        assert code == 2 and "is an existing file" in one_error_line(err)


def test_ik_calls_nan_an_argument_error_not_unreachable() -> None:
    from etsearch.errors import UnreachableError
    from etsearch.robot.kinematics import fk, ik

    pose = fk([0.1, 0.2, -0.3, 0.4, 0.5, 0.6])
    assert ik(pose.position, pose.rotation).shape[1] == 6
    with pytest.raises(ArgumentError, match="must be finite") as exc:
        ik([float("nan"), 0.0, 1.0], pose.rotation)
    assert not isinstance(exc.value, UnreachableError)
    with pytest.raises(UnreachableError):
        ik([9.0, 9.0, 9.0], pose.rotation)


def test_a_hard_exit_releases_the_semaphores_it_would_leak() -> None:
    """The hard exit after Ctrl-C (``os._exit``) skips multiprocessing's finalizers: without
    ``release_semaphores`` the resource tracker reports a leaked semaphore; with it, nothing."""
    script = (
        "import multiprocessing, os, sys\n"
        "from etsearch.cli.app import release_semaphores\n"
        "lock = multiprocessing.get_context('spawn').Lock()\n"
        "n = release_semaphores() if sys.argv[1] == 'release' else 0\n"
        "print(n, flush=True)\n"
        "os._exit(0)\n"
    )
    runs = {
        how: subprocess.run(
            [sys.executable, "-c", script, how], capture_output=True, text=True, timeout=60
        )
        for how in ("release", "plain")
    }
    assert runs["plain"].stdout.strip() == "0" and "leaked semaphore" in runs["plain"].stderr
    assert runs["release"].stdout.strip() == "1", runs["release"].stderr
    assert "leaked semaphore" not in runs["release"].stderr
