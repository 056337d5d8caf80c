"""Plain helpers shared by several test modules (fixtures live in ``conftest.py``).

Test modules import them as ``from helpers import ...``: pytest puts ``tests/`` on ``sys.path``
(its default ``prepend`` import mode), and no test module imports another test module.
"""

from __future__ import annotations

import base64
import json
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from etsearch import scenarios_dir
from etsearch.cli.app import main
from etsearch.errors import Interrupted
from etsearch.search.checkpoint import CheckpointWorld
from etsearch.search.loop import SearchSetup, analytic_world

__all__ = [
    "StopAt",
    "analytic_checkpoint_world",
    "browser_screenshots",
    "cli",
    "find_browser",
    "one_error_line",
    "replay_reserve_ok",
    "whole_run",
    "write_small_sweep",
]


class StopAt:
    """A search observer that interrupts the run at its k-th visit, as a SIGTERM would."""

    def __init__(self, k: int) -> None:
        self.k, self.visits = k, 0

    def on_start(self, *args: Any) -> None:
        pass

    def on_visit(self, *args: Any) -> None:
        self.visits += 1
        if self.visits == self.k:
            raise Interrupted(signum=signal.SIGTERM)

    def on_finish(self, result: Any) -> None:
        pass


def analytic_checkpoint_world(
    scenario: Any, setup: SearchSetup, path: Path, resume: Any = None
) -> CheckpointWorld:
    """The scenario's analytic world, its answers written to (or replayed from) ``path``."""
    return CheckpointWorld(
        analytic_world(scenario, setup),
        path,
        scenario=scenario.model_dump(mode="json"),
        backend="analytic",
        resume=resume,
    )


def whole_run(**changes: object) -> dict[str, object]:
    """A run as ``runs.jsonl`` stores it, every field of ``RUN_FIELDS`` there; ``changes`` win."""
    from etsearch.experiments.sweep_log import RUN_FIELDS

    run: dict[str, object] = {name: types[0]() for name, types in RUN_FIELDS.items()}
    return {**run, "stop_reason": "budget", "avg_dis_new_m": 0.1, **changes}


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """Run ``etsearch ARGS`` in this process; (exit code, stdout, stderr)."""
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 0), out.out, out.err


def one_error_line(err: str) -> str:
    """The one ``etsearch: error: ...`` line of ``err``; fails on more lines or a traceback."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("etsearch: error: "), err
    assert "Traceback" not in err
    return lines[0]


def replay_reserve_ok(result: dict[str, Any], setup: SearchSetup, e_threshold: float) -> bool:
    """Below E_T every chosen node leaves enough energy to reach the best explored feasible node.

    Args:
        result: A run's ``result.json`` as a dict (its ``path`` records, energies in [J]).
        setup: The search setup the run used (its energy rows, in [J]).
        e_threshold: The energy threshold E_T of the run, in [J].

    Returns:
        Whether every search move below E_T kept the reserve.
    """
    rows = setup.rows
    path = result["path"]
    explored: dict[int, float] = {}
    for k, rec in enumerate(path):
        if k > 0 and rec["phase"] == "search":
            prev = path[k - 1]
            current, energy = prev["index"], prev["energy_left_J"]
            if energy <= e_threshold:
                row = rows.row(current)
                feas = [i for i in explored if row[i] <= energy or i == current]
                best = min(feas, key=lambda i: (explored[i], i))
                back = rows.row(rec["index"])[best]
                if rec["energy_left_J"] < back - 1e-6 * max(1.0, back):
                    return False
        explored.setdefault(rec["index"], rec["N"])
    return True


def write_small_sweep(tmp_path: Path) -> Path:
    """Write a small sweep file (3 seeds × 2 values of k_sd on a 0.05 m grid) into ``tmp_path``.

    Returns:
        The path of the written ``small.yaml``.
    """
    path = tmp_path / "small.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "scenario": str(scenarios_dir() / "paper_fig22.yaml"),
                "seeds": 3,
                "set": {
                    "space.grid_resolution": 0.05,
                    "energy.samples": 32,
                    "energy.e_bound": 8.0e6,
                },
                "vary": {"policy.k_sd": [5.0, 50.0]},
                "cache": False,
            }
        )
    )
    return path


def full_mass_matrix(model: Any, data: Any, out: Any) -> None:
    """``mujoco.mj_fullM`` into ``out`` (nv, nv), for MuJoCo's old and new signatures.

    MuJoCo 3.7 (the floor) takes ``(model, dst, qM)``; later releases take ``(model, data, dst)``.
    """
    import mujoco

    try:
        mujoco.mj_fullM(model, data, out)
    except TypeError:
        mujoco.mj_fullM(model, out, data.qM)


def two_minimum_scenario(resolution: float, **sections: Any) -> Any:
    """A small analytic scenario on the paper's space with a two-minimum field (search tests).

    Args:
        resolution: Grid spacing, in [m].
        sections: Sections to update (a dict is merged into the section, anything else replaces
            the top-level key).
    """
    from etsearch.config.scenario import parse_scenario

    data: dict[str, Any] = {
        "name": "prop",
        "space": {"grid_resolution": resolution},
        "energy": {"e_bound": 1e6, "e_threshold": 2e5, "samples": 32},
        "noise": {
            "field": {
                "kind": "two_minimum",
                "global_center": [1.35, 0.1, 1.7],
                "local_center": [1.55, -0.1, 1.45],
            },
        },
    }
    for key, value in sections.items():
        if isinstance(value, dict):
            data.setdefault(key, {}).update(value)
        else:
            data[key] = value
    return parse_scenario(data)


def find_browser() -> str | None:
    """The path of a Chromium-family browser on PATH, or None (the screenshot tests skip)."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    return None


def browser_screenshots(
    browser: str, url: str, *, every_s: float = 5.0, size: tuple[int, int] = (1600, 900)
) -> Iterator[bytes]:
    """PNG screenshots of ``url`` in a headless browser, one every ``every_s`` seconds.

    The browser runs with a software WebGL (SwiftShader) and is driven through its DevTools
    protocol; it is closed when the caller stops iterating.
    """
    from websockets.sync.client import connect

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = int(probe.getsockname()[1])
    profile = tempfile.mkdtemp(prefix="etsearch-browser-")
    flags = ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader"]
    flags += ["--enable-unsafe-swiftshader", f"--window-size={size[0]},{size[1]}"]
    args = [browser, *flags, f"--remote-debugging-port={port}", f"--user-data-dir={profile}"]
    process = subprocess.Popen(
        [*args, "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        pages: list[dict[str, Any]] = []
        for _ in range(150):
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json") as answer:
                    pages = json.load(answer)
                break
            except OSError:
                time.sleep(0.2)
        page = next(p["webSocketDebuggerUrl"] for p in pages if p["type"] == "page")
        with connect(page, max_size=2**27) as devtools:
            calls = iter(range(1, 1 << 30))

            def call(method: str, **params: Any) -> dict[str, Any]:
                number = next(calls)
                devtools.send(json.dumps({"id": number, "method": method, "params": params}))
                while True:
                    message = json.loads(devtools.recv())
                    if message.get("id") == number:
                        return dict(message.get("result", {}))

            call("Page.navigate", url=url)
            while True:
                time.sleep(every_s)
                yield base64.b64decode(call("Page.captureScreenshot", format="png")["data"])
    finally:
        process.terminate()
        process.wait(timeout=10)
        shutil.rmtree(profile, ignore_errors=True)
