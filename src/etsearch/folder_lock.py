"""One writer per output folder: an advisory lock that a second sweep on the same ``--out`` meets.

:func:`lock_folder` takes an exclusive ``flock`` on ``FOLDER/.etsearch.lock`` and writes the
holder's process id into it. A second process asking for the same folder fails at once with an
:class:`~etsearch.errors.ArgumentError` that names the folder and the process holding it, instead
of both appending to one ``runs.jsonl`` and replacing each other's files. The kernel releases the
lock when the holder exits, however it exits (``kill -9`` included), so a stale lock file never
blocks the next run. Where ``fcntl`` is missing (Windows) the lock is a no-op.

A base module: it imports only :mod:`etsearch.errors`.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from etsearch.errors import ArgumentError

__all__ = ["LOCK_FILE", "lock_folder"]

#: The lock file in a locked folder (hidden; it holds the holder's process id).
LOCK_FILE = ".etsearch.lock"


def _holder(fd: int) -> str:
    """The process id written in an open lock file, or "another process"."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii", errors="replace").strip()
    except OSError:
        text = ""
    return f"process {text}" if text.isdigit() else "another process"


@contextmanager
def lock_folder(folder: str | Path, option: str = "--out") -> Iterator[Path]:
    """Hold an exclusive lock on ``folder`` for the duration of the block.

    Args:
        folder: An existing folder (checked with :func:`etsearch.files.check_output_dir`).
        option: The option that named it, for the message.

    Yields:
        The lock file.

    Raises:
        ArgumentError: Another process holds the lock, or the lock file cannot be opened.
    """
    try:
        import fcntl
    except ImportError:  # no flock on this platform
        yield Path(folder) / LOCK_FILE
        return
    path = Path(folder) / LOCK_FILE
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as exc:
        raise ArgumentError(
            f"{option} {str(folder)!r}: cannot open its lock file ({exc.strerror or exc})"
        ) from exc
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ArgumentError(
                f"{option} {str(folder)!r} is in use by {_holder(fd)} (another sweep writes "
                "there); wait for it to finish or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        yield path
    finally:
        os.close(fd)  # releases the lock
