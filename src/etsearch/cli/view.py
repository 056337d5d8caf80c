"""``etsearch view FILE.rrd``: serve a recording to a browser, for machines without a display.

The stock ``rerun FILE.rrd`` opens a native window and fails without a display. This command
runs Rerun's own web viewer instead (``rerun --serve-web``, the rerun-sdk this package depends
on), waits until it answers and prints the address to open, and the ``ssh -L`` line that brings
both of its ports to a laptop when the recording is on a server. Ctrl-C stops the viewer.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import IO, Annotated
from urllib.parse import quote

import typer

from etsearch.cli._common import app
from etsearch.errors import ArgumentError, ViewerError

#: How long the viewer may take to answer before the command gives up, in [s].
START_TIMEOUT_S = 30.0


def free_port(host: str) -> int:
    """A TCP port on ``host`` that nothing listens on now (the system picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        return int(probe.getsockname()[1])


def check_free(host: str, port: int, option: str) -> int:
    """``port`` when nothing listens on it at ``host``; else an ArgumentError naming ``option``."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, port))
        except OSError as exc:
            raise ArgumentError(
                f"{option} {port}: the port is in use or not allowed ({exc.strerror}); choose "
                f"another, or leave {option} out for a free one"
            ) from None
    return port


def viewer_url(host: str, web_port: int, grpc_port: int) -> str:
    """The address of the web viewer with the recording's gRPC stream in its ``url`` query.

    The browser connects to both ports, so the stream is named by the same host as the page.
    """
    stream = f"rerun+http://{host}:{grpc_port}/relay"
    return f"http://{host}:{web_port}/?url={quote(stream, safe='')}"


def serve_command(path: Path, bind: str, web_port: int, grpc_port: int) -> list[str]:
    """The ``rerun --serve-web`` command line that serves ``path`` (the installed rerun-sdk)."""
    return [
        sys.executable,
        "-m",
        "rerun_cli",
        "--serve-web",
        "--bind",
        bind,
        "--web-viewer-port",
        str(web_port),
        "--port",
        str(grpc_port),
        str(path),
    ]


def _answers(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.5):
            return True
    except OSError:
        return False


def _wait_until_served(
    viewer: subprocess.Popen[bytes], log: IO[bytes], host: str, port: int
) -> None:
    """Return once ``host:port`` accepts connections.

    Raises:
        ViewerError: The viewer exited first (its last line of ``log`` says why), or nothing
            answered within :data:`START_TIMEOUT_S`.
    """
    deadline = time.monotonic() + START_TIMEOUT_S
    while not _answers(host, port):
        if viewer.poll() is not None:
            log.seek(0)
            lines = [line for line in log.read().decode(errors="replace").splitlines() if line]
            raise ViewerError(
                f"the Rerun web viewer exited with code {viewer.returncode}: "
                f"{lines[-1].strip() if lines else 'no output'}"
            )
        if time.monotonic() > deadline:
            raise ViewerError(
                f"the Rerun web viewer did not answer on port {port} in {START_TIMEOUT_S:g} s"
            )
        time.sleep(0.1)


def _stop(viewer: subprocess.Popen[bytes]) -> None:
    """End the viewer's process group and reap it.

    The viewer runs in a group of its own: ``python -m rerun_cli`` starts the ``rerun`` binary
    as its child, and ending the wrapper alone would leave the binary serving.
    """
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(viewer.pid, sig)
        except ProcessLookupError:  # the whole group has gone already
            break
        try:
            viewer.wait(timeout=0.5 if sig == signal.SIGTERM else 5.0)
            break
        except subprocess.TimeoutExpired:
            continue


def _run_viewer(file: Path, bind: str, host: str, web_port: int, stream_port: int) -> None:
    """Start the viewer, print its address once it answers and wait; it stops with the command.

    The viewer runs in a process group of its own, which the command ends on its way out:
    after Ctrl-C, and after SIGTERM, which ends the command like Ctrl-C does. Its log goes to a
    temporary file (a pipe nobody reads would fill up and stall it).
    """
    previous = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    with tempfile.TemporaryFile() as log:
        viewer = subprocess.Popen(
            serve_command(file, bind, web_port, stream_port),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=log,
            start_new_session=True,  # one group to end: the wrapper and the rerun binary
        )
        try:
            _wait_until_served(viewer, log, host, web_port)
            typer.echo(f"serving {file} at {viewer_url(host, web_port, stream_port)}")
            typer.echo(
                f"from another machine: ssh -L {web_port}:localhost:{web_port} "
                f"-L {stream_port}:localhost:{stream_port} THIS_HOST, then open the address there"
            )
            typer.echo("Ctrl-C stops the viewer", err=True)
            sys.stdout.flush()
            viewer.wait()
        finally:
            signal.signal(signal.SIGTERM, previous)
            _stop(viewer)


@app.command()
def view(
    file: Annotated[
        Path, typer.Argument(help="A Rerun recording (etsearch run --record FILE.rrd).")
    ],
    port: Annotated[
        int | None,
        typer.Option("--port", help="HTTP port of the web viewer (default: a free one)."),
    ] = None,
    grpc_port: Annotated[
        int | None,
        typer.Option("--grpc-port", help="Port of the recording's stream (default: a free one)."),
    ] = None,
    bind: Annotated[
        str,
        typer.Option("--bind", help="Address to listen on; 0.0.0.0 for other machines too."),
    ] = "127.0.0.1",
) -> None:
    """Serve a recording to a browser (Rerun's web viewer) and print the address; Ctrl-C stops.

    For a machine without a display, where `rerun FILE.rrd` cannot open a window. On a server,
    forward both ports (the printed ssh -L line) and open the address on your own machine.

    Example: etsearch view runs/fig22.rrd --port 9090
    """
    if file.suffix != ".rrd" or not file.is_file():
        why = "not found" if not file.exists() else "not a .rrd file"
        raise ArgumentError(
            f"{file}: {why}; record one with: etsearch run SCENARIO --record FILE.rrd"
        )
    host = "127.0.0.1" if bind in ("0.0.0.0", "::") else bind
    web_port = free_port(host) if port is None else check_free(host, port, "--port")
    stream_port = (
        free_port(host) if grpc_port is None else check_free(host, grpc_port, "--grpc-port")
    )
    _run_viewer(file, bind, host, web_port, stream_port)
