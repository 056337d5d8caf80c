"""Checkpoints: an interrupted run's path so far; a resumed run is the uninterrupted one."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from etsearch import scenario_path
from etsearch.choices import Backend
from etsearch.config.scenario import Scenario, load_scenario
from etsearch.errors import CheckpointError, SearchInterrupted
from etsearch.search.checkpoint import CHECKPOINT_FILE, CheckpointWorld, read_checkpoint
from etsearch.search.loop import SearchSetup, run_search, setup_search
from etsearch.search.result import SearchResult
from helpers import StopAt, analytic_checkpoint_world

SMALL = ["space.grid_resolution=0.05", "energy.samples=32", "noise.estimator_noise=0.15"]


@pytest.fixture(scope="module")
def small() -> tuple[Scenario, SearchSetup, dict[str, Any]]:
    scenario = load_scenario(scenario_path("paper_fig22"), SMALL)
    setup = setup_search(scenario)
    return scenario, setup, run_search(scenario, setup=setup).to_dict()


def _world(scenario: Scenario, setup: SearchSetup, path: Path, resume: Any = None) -> Any:
    return analytic_checkpoint_world(scenario, setup, path, resume)


def _interrupt(scenario: Scenario, setup: SearchSetup, world: Any, k: int) -> SearchResult:
    with pytest.raises(SearchInterrupted) as caught:
        run_search(scenario, setup=setup, world=world, observer=StopAt(k))
    world.close()
    assert caught.value.signum == signal.SIGTERM
    result: SearchResult = caught.value.result
    return result


@pytest.mark.parametrize("k", [1, 2, 7, 15])
def test_a_resumed_run_is_the_uninterrupted_one(small: Any, tmp_path: Path, k: int) -> None:
    scenario, setup, reference = small
    path = tmp_path / CHECKPOINT_FILE
    part = _interrupt(scenario, setup, _world(scenario, setup, path), k)
    assert str(part.stop_reason) == "interrupted" and len(part.path) == k
    assert part.final_node == part.path[-1].index and part.final_frames == 0
    assert part.energy_used_J == pytest.approx(part.energy_budget_J - part.path[-1].energy_left_J)
    checkpoint = read_checkpoint(path)
    assert len(checkpoint.steps) == 2 * k - 1  # the start's measurement, then move and measure
    again = _world(scenario, setup, path, resume=checkpoint)
    assert run_search(scenario, setup=setup, world=again).to_dict() == reference
    again.close()
    assert again.replayed == 2 * k - 1


def test_a_record_cut_short_is_dropped(small: Any, tmp_path: Path) -> None:
    scenario, setup, reference = small
    path = tmp_path / CHECKPOINT_FILE
    _interrupt(scenario, setup, _world(scenario, setup, path), 6)
    whole = read_checkpoint(path)
    with path.open("r+b") as f:  # a kill in the middle of the last record
        f.truncate(path.stat().st_size - 40)
    cut = read_checkpoint(path)
    assert len(cut.steps) == len(whole.steps) - 1 and cut.size < path.stat().st_size
    again = _world(scenario, setup, path, resume=cut)
    assert run_search(scenario, setup=setup, world=again).to_dict() == reference
    again.close()


def test_a_checkpoint_of_another_run_is_refused(small: Any, tmp_path: Path) -> None:
    scenario, setup, _ = small
    path = tmp_path / CHECKPOINT_FILE
    _interrupt(scenario, setup, _world(scenario, setup, path), 3)
    checkpoint = read_checkpoint(path)
    checkpoint.check(scenario.model_dump(mode="json"), "analytic")
    other = load_scenario(scenario_path("paper_fig22"), [*SMALL, "seed=4"])
    with pytest.raises(CheckpointError, match="seed differs"):
        checkpoint.check(other.model_dump(mode="json"), "analytic")
    with pytest.raises(CheckpointError, match="mujoco"):
        checkpoint.check(scenario.model_dump(mode="json"), "mujoco")
    # the same settings but another start: the replay sees a different first node
    start = load_scenario(scenario_path("paper_fig22"), [*SMALL, "seed=4"])
    world = _world(start, setup_search(start), path, resume=checkpoint)
    with pytest.raises(CheckpointError, match="checkpoint has measure"):
        run_search(start, setup=setup_search(start), world=world)
    world.close()


def test_files_that_are_no_checkpoint_are_refused(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="no checkpoint"):
        read_checkpoint(tmp_path / "none.pkl")
    (tmp_path / "text.pkl").write_text("hello")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        read_checkpoint(tmp_path / "text.pkl")


@pytest.mark.slow
def test_the_mujoco_world_resumes_where_it_stopped(tmp_path: Path) -> None:
    from etsearch.sim.backends import make_world

    scenario = load_scenario(
        scenario_path("paper_fig22"), ["space.grid_resolution=0.05", "policy.max_iterations=8"]
    )
    setup = setup_search(scenario)

    def world(resume: Any = None) -> Any:
        inner = make_world(scenario, setup, Backend.MUJOCO).world
        return CheckpointWorld(
            inner,
            tmp_path / CHECKPOINT_FILE,
            scenario=scenario.model_dump(mode="json"),
            backend="mujoco",
            resume=resume,
        )

    first = world()
    reference = run_search(scenario, setup=setup, world=first).to_dict()
    first.close()
    assert len(reference["path"]) > 8
    _interrupt(scenario, setup, world(), 7)
    resumed = world(resume=read_checkpoint(tmp_path / CHECKPOINT_FILE))
    assert run_search(scenario, setup=setup, world=resumed).to_dict() == reference
    resumed.close()


@pytest.mark.slow
def test_sigterm_writes_the_path_so_far_and_resume_finishes(tmp_path: Path) -> None:
    args = [sys.executable, "-m", "etsearch", "run", "paper_fig22", "--backend", "mujoco"]
    args += [
        "--no-plot",
        "--set",
        "space.grid_resolution=0.05",
        "--set",
        "policy.max_iterations=30",
    ]
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [*args, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    checkpoint = out / CHECKPOINT_FILE
    deadline = time.monotonic() + 240
    while not (checkpoint.exists() and checkpoint.stat().st_size > 40_000):
        assert proc.poll() is None and time.monotonic() < deadline, "the run ended too soon"
        time.sleep(0.05)
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    took = time.monotonic() - sent
    assert proc.returncode == 143, err
    assert took < 2.0, f"{took:.2f} s from SIGTERM to exit"
    assert "--resume" in err and str(out) in err
    import json

    part = json.loads((out / "result.json").read_text())
    assert part["stop_reason"] == "interrupted" and len(part["path"]) > 3
    done = subprocess.run(
        [*args, "--resume", str(out)], capture_output=True, text=True, timeout=300, check=False
    )
    assert done.returncode == 0, done.stderr
    final = json.loads((out / "result.json").read_text())
    assert final["stop_reason"] != "interrupted"
    assert final["path"][: len(part["path"])] == part["path"]
    assert not checkpoint.exists() and not list(out.glob("*.tmp"))
    wrong = subprocess.run(
        [*args, "--seed", "5", "--resume", str(out)], capture_output=True, text=True, check=False
    )
    assert wrong.returncode == 2 and "no checkpoint" in wrong.stderr


def test_the_cli_names_the_checkpoint_file_the_checkpoint_writes() -> None:
    from etsearch.cli import run as cli_run

    assert cli_run._CHECKPOINT_FILE == CHECKPOINT_FILE
