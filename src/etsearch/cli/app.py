"""The ``etsearch`` command line.

Every way a command can fail ends in one line on standard error:

* etsearch's own errors (:class:`~etsearch.errors.EtsearchError`) and usage errors (an unknown
  option, a bad choice): ``etsearch: error: ...``, exit code 2;
* Ctrl-C (SIGINT): ``etsearch: interrupted ...`` (with a ``--resume`` hint where the command has
  one), exit code 130 within a second, even while worker processes are still busy; SIGTERM and
  SIGHUP the same (``etsearch: terminated by SIGTERM ...``, exit code 143 and 129), so worker
  processes are stopped, the caller's output streams released and a run's path so far written;
* a bad ``MUJOCO_GL`` or ``ETSEARCH_THREADS`` value: exit code 2 before any command runs.

Before a command runs, :func:`etsearch.threads.apply_thread_limit` limits BLAS and OpenMP to
``ETSEARCH_THREADS`` threads (one by default) for the whole process and its workers.

Warnings of etsearch (:class:`~etsearch.errors.EtsearchWarning`, e.g. a refused cache file) are
printed as one ``etsearch: warning: ...`` line. The commands live one group a module
(:data:`COMMAND_MODULES`); importing them registers them on :data:`app` in the order
``etsearch --help`` lists them.
"""

from __future__ import annotations

import contextlib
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

__all__ = ["COMMAND_MODULES", "HANDLED_SIGNALS", "INTERRUPT_GRACE_S", "app", "main"]

#: The command modules, in the order ``etsearch --help`` lists their commands; importing one
#: registers its commands on :data:`app`.
COMMAND_MODULES: tuple[str, ...] = (
    "space",
    "robots",
    "run",
    "compare",
    "view",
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
    # stderr closed or gone (a hung-up terminal): nothing left to tell
    with contextlib.suppress(OSError, ValueError, AttributeError):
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
    what = "interrupted"
    if _RECEIVED and _RECEIVED[0] != signal.SIGINT:
        what = f"terminated by {signal.Signals(_RECEIVED[0]).name}"
    _say(f"{what}{f'; {hint}' if hint else ''}")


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


#: The signals a command unwinds on (their handler raises Interrupted): Ctrl-C, ``kill``, a
#: closed terminal. The exit code is 128 + the signal number (130, 143, 129).
HANDLED_SIGNALS: tuple[signal.Signals, ...] = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)

#: The signal that interrupted the command (the first one).
_RECEIVED: list[int] = []


def _exit_code() -> int:
    return 128 + (_RECEIVED[0] if _RECEIVED else int(signal.SIGINT))


def _on_signal(signum: int, frame: FrameType | None) -> None:
    """First signal: unwind the command (workers stopped, files closed); if slow, exit anyway."""
    del frame
    for handled in HANDLED_SIGNALS:  # a second signal changes nothing
        signal.signal(handled, signal.SIG_IGN)
    _RECEIVED.append(signum)

    def hard_exit() -> None:
        _say_interrupted()
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        release_semaphores()  # os._exit skips their finalizers
        os._exit(_exit_code())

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


#: Options that name a file or a folder to write: an empty value is refused (``Path("")`` is the
#: working folder, which ``--out ''`` never means).
PATH_OPTIONS = ("--out", "--record", "--resume")


def _empty_path_option(args: list[str]) -> str | None:
    """The first of :data:`PATH_OPTIONS` given an empty value in ``args``, or None."""
    for i, arg in enumerate(args):
        if arg == "--":
            break
        for option in PATH_OPTIONS:
            if arg == f"{option}=" or (arg == option and i + 1 < len(args) and not args[i + 1]):
                return option
    return None


def _exit(code: int) -> NoReturn:
    try:
        if sys.stdout is not None:
            sys.stdout.flush()
    except (OSError, ValueError) as exc:  # stdout closed, a broken pipe, a full disk
        _stdout_lost(exc)
        code = code or 2
    sys.exit(code)


def _stdout_lost(exc: BaseException) -> None:
    """Say once that standard output could not be written, and stop writing to it."""
    reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
    with contextlib.suppress(Exception):
        _say(f"error: cannot write to standard output ({reason})")
    with contextlib.suppress(Exception):  # the interpreter's last flush must not fail again
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115


def _os_error_line(exc: OSError) -> str:
    """One line for an OSError no check caught (a disk filled meanwhile, a quota, a path)."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return f"error: {str(exc.filename)!r}: {reason}" if exc.filename else f"error: {reason}"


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
    empty = _empty_path_option(list(sys.argv[1:] if argv is None else argv))
    if empty is not None:
        _say(f"error: {empty} '': give a file or folder name ('.' for the working folder)")
        _exit(2)
    STATE["resume_hint"] = None
    _RECEIVED.clear()
    _SAID.clear()
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {s: signal.getsignal(s) for s in HANDLED_SIGNALS} if main_thread else {}
    for handled in previous:
        signal.signal(handled, _on_signal)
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
        _exit(_exit_code())
    except EtsearchError as exc:
        _say(f"error: {exc}")
        _exit(2)
    except BrokenPipeError as exc:  # the reader of stdout went away (| head)
        _stdout_lost(exc)
        _exit(2)
    except OSError as exc:
        _say(_os_error_line(exc))
        _exit(2)
    except MemoryError:
        _say("error: out of memory (a memory limit such as ulimit -v is too low for this command)")
        _exit(2)
    except ImportError as exc:  # a library that cannot be mapped under a low ulimit -v
        reason = " ".join(str(exc).split())
        _say(f"error: cannot load {exc.name or 'a library'} ({reason}); is memory limited?")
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
        for handled, handler in previous.items():
            signal.signal(handled, handler)
    if code == 130:  # Typer turns a KeyboardInterrupt raised inside a command into exit 130
        _say_interrupted()
    _exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
