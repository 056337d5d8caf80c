"""The ``etsearch`` command line.

Every way a command can fail ends in one line on standard error:

* etsearch's own errors (:class:`~etsearch.errors.EtsearchError`) and usage errors (an unknown
  option, a bad choice): ``etsearch: error: ...``, exit code 2;
* Ctrl-C (SIGINT): ``etsearch: interrupted ...`` (with a ``--resume`` hint where the command has
  one), exit code 130 within a second, even while worker processes are still busy;
* a bad ``MUJOCO_GL`` or ``ETSEARCH_THREADS`` value: exit code 2 before any command runs.

Before a command runs, :func:`etsearch.threads.apply_thread_limit` limits BLAS and OpenMP to
``ETSEARCH_THREADS`` threads (one by default) for the whole process and its workers.

Warnings of etsearch (:class:`~etsearch.errors.EtsearchWarning`, e.g. a refused cache file) are
printed as one ``etsearch: warning: ...`` line. The commands live one group a module
(:data:`COMMAND_MODULES`); importing them registers them on :data:`app` in the order
``etsearch --help`` lists them.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
import warnings
from types import FrameType
from typing import Any, NoReturn, TextIO

import typer

from etsearch import glenv
from etsearch.cli._common import STATE, app
from etsearch.errors import EtsearchError, EtsearchWarning, Interrupted
from etsearch.stages import STAGES_FILE_ENV, clock_from_environment
from etsearch.threads import apply_thread_limit

__all__ = ["COMMAND_MODULES", "INTERRUPT_GRACE_S", "app", "main"]

#: The command modules, in the order ``etsearch --help`` lists their commands; importing one
#: registers its commands on :data:`app`.
COMMAND_MODULES: tuple[str, ...] = (
    "space",
    "robots",
    "run",
    "compare",
    "oracle",
    "sweep",
    "vision",
    "energy",
    "bench",
    "cache",
    "scenarios",
    "policies",
    "schema",
)
for _name in COMMAND_MODULES:
    importlib.import_module(f"etsearch.cli.{_name}")

#: Seconds a command may take to unwind after Ctrl-C before the process exits anyway, in [s].
INTERRUPT_GRACE_S = 0.7


def _say(line: str) -> None:
    print(f"etsearch: {' '.join(line.split())}", file=sys.stderr, flush=True)


_SAID = threading.Event()


def _say_interrupted() -> None:
    """Print the interrupt line once (the graceful path and the hard exit may both get here)."""
    if _SAID.is_set():
        return
    _SAID.set()
    hint = STATE.get("resume_hint")
    if callable(hint):  # computed now, e.g. how many runs a sweep has kept
        try:
            hint = hint()
        except Exception:  # the hint must never hide the interrupt itself
            hint = None
    _say(f"interrupted{f'; {hint}' if hint else ''}")


def release_semaphores() -> int:
    """Unlink this process's named multiprocessing semaphores and tell the resource tracker.

    A hard exit (``os._exit``) skips the finalizers that would do this, and the tracker then
    prints "There appear to be N leaked semaphore objects" after the interrupt line. A process
    that never imported ``multiprocessing.synchronize`` has none, and nothing is imported here.

    Returns:
        How many semaphores were released.
    """
    synchronize = sys.modules.get("multiprocessing.synchronize")
    if synchronize is None:
        return 0
    import gc
    from multiprocessing import resource_tracker

    try:
        import _multiprocessing
    except ImportError:  # a platform without named semaphores
        return 0
    released = 0
    for obj in gc.get_objects():
        if not isinstance(obj, synchronize.SemLock):
            continue
        name = getattr(getattr(obj, "_semlock", None), "name", None)
        if not name:
            continue
        try:
            _multiprocessing.sem_unlink(name)
            resource_tracker.unregister(name, "semaphore")
            released += 1
        except Exception:  # gone already, or no tracker: nothing to release
            continue
    return released


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    """First Ctrl-C: unwind the command; if that takes too long, exit anyway."""
    del signum, frame
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C changes nothing

    def hard_exit() -> None:
        _say_interrupted()
        sys.stdout.flush()
        release_semaphores()  # os._exit skips their finalizers
        os._exit(130)

    timer = threading.Timer(INTERRUPT_GRACE_S, hard_exit)
    timer.daemon = True
    timer.start()
    raise Interrupted


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
    *,
    _default: Any = warnings.showwarning,
) -> None:
    if issubclass(category, EtsearchWarning):
        _say(f"warning: {message}")
    else:
        _default(message, category, filename, lineno, file, line)


def _usage_line(exc: Any) -> str:
    """One line for a usage error of the CLI library: the problem and where the help is."""
    text = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    ctx = getattr(exc, "ctx", None)
    if ctx is not None:
        text += f" (see '{ctx.command_path} --help')"
    return f"error: {text}"


def _exit(code: int) -> NoReturn:
    sys.stdout.flush()
    sys.exit(code)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``etsearch`` console script.

    Every failure is one line on standard error: exit code 2 for usage errors and etsearch's
    own errors, 130 for Ctrl-C (see the module docstring).
    """
    if glenv.MUJOCO_GL_ERROR is not None:
        _say(f"error: {glenv.MUJOCO_GL_ERROR}")
        _exit(2)
    try:
        apply_thread_limit()  # one BLAS/OpenMP thread unless ETSEARCH_THREADS says otherwise
    except EtsearchError as exc:
        _say(f"error: {exc}")
        _exit(2)
    STATE["resume_hint"] = None
    previous = signal.getsignal(signal.SIGINT)
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        signal.signal(signal.SIGINT, _on_sigint)
    clock = clock_from_environment()  # etsearch bench run times this process's stages
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            warnings.simplefilter("always", EtsearchWarning)  # shown, never an error
            if clock is None:
                code = app(args=argv, prog_name="etsearch", standalone_mode=False)
            else:
                with clock.activate():
                    try:
                        code = app(args=argv, prog_name="etsearch", standalone_mode=False)
                    finally:
                        clock.write(os.environ[STAGES_FILE_ENV])
    except Interrupted:
        _say_interrupted()
        _exit(130)
    except EtsearchError as exc:
        _say(f"error: {exc}")
        _exit(2)
    except typer.Abort:
        _say_interrupted()
        _exit(130)
    except typer.TyperException as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":  # bare `etsearch` or a group: the help
            exc.show()  # type: ignore[attr-defined]
        else:
            _say(_usage_line(exc))
        _exit(int(getattr(exc, "exit_code", 2)))
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    if code == 130:  # Typer turns a KeyboardInterrupt raised inside a command into exit 130
        _say_interrupted()
    _exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
