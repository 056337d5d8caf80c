"""``etsearch view FILE.rrd``: a recording served to a browser, for machines without a display."""

from __future__ import annotations

import contextlib
import io
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from etsearch import scenario_path
from etsearch.cli.app import main
from etsearch.cli.view import serve_command, viewer_url
from helpers import browser_screenshots, find_browser

OVERRIDES = ["--set", "space.grid_resolution=0.06", "--set", "policy.max_iterations=5"]


def test_the_address_names_the_stream_of_the_same_host() -> None:
    url = viewer_url("127.0.0.1", 9090, 9876)
    assert url == "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Frelay"
    command = serve_command(Path("a.rrd"), "0.0.0.0", 9090, 9876)
    assert command[:4] == [sys.executable, "-m", "rerun_cli", "--serve-web"]
    assert command[-1] == "a.rrd" and "--web-viewer-port" in command


@pytest.mark.parametrize(("name", "why"), [("missing.rrd", "not found"), ("a.json", "not a .rrd")])
def test_a_file_that_is_no_recording_is_one_line_exit_2(
    name: str, why: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "a.json").write_text("{}")
    with pytest.raises(SystemExit) as exc:
        main(["view", str(tmp_path / name)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0] and "--record" in err[0]


def test_a_port_in_use_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    recording = tmp_path / "a.rrd"
    recording.write_bytes(b"")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(SystemExit) as exc:
            main(["view", str(recording), "--port", str(port)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--port {port}: the port is in use" in err[0]


def test_a_viewer_that_exits_at_once_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    recording = tmp_path / "a.rrd"
    recording.write_bytes(b"")
    fails = [sys.executable, "-c", "import sys; sys.stderr.write('no such thing\\n'); sys.exit(3)"]
    monkeypatch.setattr("etsearch.cli.view.serve_command", lambda *args: fails)
    with pytest.raises(SystemExit) as exc:
        main(["view", str(recording)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["etsearch: error: the Rerun web viewer exited with code 3: no such thing"]


def _record(tmp_path: Path) -> Path:
    path = tmp_path / "run.rrd"
    args = ["run", str(scenario_path("paper_fig22")), *OVERRIDES, "--out", str(tmp_path)]
    with pytest.raises(SystemExit) as exc:
        main([*args, "--no-plot", "--record", str(path)])
    assert exc.value.code == 0
    return path


def _serve(path: Path) -> tuple[subprocess.Popen[str], str]:
    """``etsearch view PATH`` in its own process group, and the address it printed."""
    view = subprocess.Popen(
        [sys.executable, "-m", "etsearch", "view", str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    assert view.stdout is not None
    line = view.stdout.readline()
    assert line.startswith(f"serving {path} at http://127.0.0.1:"), line
    return view, line.split(" at ", 1)[1].strip()


def _stop(view: subprocess.Popen[str]) -> int:
    """Ctrl-C to the command's process group (the terminal's way); its exit code."""
    with contextlib.suppress(ProcessLookupError):  # it may have ended already
        os.killpg(view.pid, signal.SIGINT)
    try:
        return view.wait(timeout=30)
    finally:
        if view.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(view.pid, signal.SIGKILL)
            view.wait(timeout=10)
        for pipe in (view.stdout, view.stderr):
            if pipe is not None:
                pipe.close()


def _serving(path: Path) -> list[int]:
    """The live processes (zombies left out) whose command line names ``path``."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError, ValueError):
            continue
        if str(path) in cmdline and state != "Z":
            found.append(int(entry.name))
    return found


def _gone(path: Path, timeout_s: float = 30.0) -> bool:
    """Whether every process serving ``path`` has ended within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while _serving(path):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


@pytest.mark.slow
def test_view_serves_the_web_viewer_and_stops_on_ctrl_c(tmp_path: Path) -> None:
    recording = _record(tmp_path)
    view, url = _serve(recording)
    try:
        assert view.stdout is not None
        assert "ssh -L" in view.stdout.readline()
        with urllib.request.urlopen(url.split("?", 1)[0], timeout=60) as page:
            assert page.status == 200 and b"rerun" in page.read().lower()
        assert len(_serving(recording)) >= 2  # the command and its viewer
    finally:
        code = _stop(view)
    assert code == 130
    assert _gone(recording), f"the Rerun viewer outlived the command: {_serving(recording)}"


@pytest.mark.slow
def test_sigterm_to_the_command_alone_stops_its_viewer(tmp_path: Path) -> None:
    """``kill PID`` (a service manager's stop): the viewer, in its own group, goes too."""
    recording = _record(tmp_path)
    view, _ = _serve(recording)
    try:
        os.kill(view.pid, signal.SIGTERM)  # the command only, not its process group
        assert view.wait(timeout=30) == 143
    finally:
        _stop(view)
    assert _gone(recording), f"the Rerun viewer outlived the command: {_serving(recording)}"


def _share(png: bytes) -> tuple[float, float]:
    """Shares of the 3-D view's pixels (left part, below the bar) that are machine and arm."""
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    h, w, _ = rgb.shape
    r, g, b = np.moveaxis(rgb[int(0.07 * h) : int(0.78 * h), int(0.13 * w) : int(0.53 * w)], 2, 0)
    machine = (b > r + 25) & (b >= g) & (b < 170) & (r < 110)  # the cabinets' blue-grey
    arm = (r > 150) & (g > 50) & (g < 140) & (b < 60)  # the IRB 4600's orange
    return float(machine.mean()), float(arm.mean())


@pytest.mark.slow
@pytest.mark.skipif(find_browser() is None, reason="no Chromium-family browser on PATH")
def test_the_web_viewer_shows_the_arm_without_a_cabinet_in_front(tmp_path: Path) -> None:
    """A headless browser's screenshot of the served recording: the default 3-D view shows the
    camera arm, and the cell's blue-grey machines fill less than a quarter of it (with the
    former eye, a cabinet in front filled 36 %)."""
    pytest.importorskip("websockets.sync.client")  # drives the browser (mujoco brings it)
    browser = find_browser()
    assert browser is not None
    view, url = _serve(_record(tmp_path))
    try:
        deadline = time.monotonic() + 240.0
        shares, previous = (1.0, 0.0), b""
        for png in browser_screenshots(browser, url):
            shares = _share(png)
            # loaded: the arm is drawn and nothing changed in the last 5 s (the stream is in)
            if (shares[1] > 0.02 and png == previous) or time.monotonic() > deadline:
                (tmp_path / "view.png").write_bytes(png)
                break
            previous = png
    finally:
        _stop(view)
    machine, arm = shares
    assert arm > 0.02, f"the 3-D view shows no arm ({arm:.3f}); see {tmp_path / 'view.png'}"
    assert machine < 0.25, f"machines fill {machine:.0%} of the 3-D view"
