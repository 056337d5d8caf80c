"""Writing files that can be trusted: atomic, readable by others, checked before the work.

Every result and cache file of etsearch is written through :func:`atomic_write_bytes` (or its
text and JSON forms): the bytes go to a temporary file beside the target, are flushed to disk,
and replace the target in one ``os.replace``, so a reader sees the old file or the new one,
never half of one, and two processes writing the same file leave one whole copy. The file is
created with mode ``0o666`` minus the umask (0644 under the usual umask 022), not the 0600 of
:func:`tempfile.mkstemp`.

:func:`check_output_dir` and :func:`check_output_file` are called by the commands before any
expensive work, so a run is never lost to an output folder that cannot be written.
:func:`check_name` keeps names read from files (a sweep's or a suite's ``name``) from walking out
of their output folder.

A base module: it imports only :mod:`etsearch.errors`.
"""

from __future__ import annotations

import json
import os
import re
import stat
import tempfile
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from etsearch.errors import ArgumentError, FileError

__all__ = [
    "NAME_PATTERN",
    "PROBE_BYTES",
    "atomic_output",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_name",
    "check_output_dir",
    "check_output_file",
    "create_new",
    "open_regular",
    "read_regular_bytes",
    "save_elsewhere",
    "temporary_name",
]

#: Bytes the probe of :func:`check_output_dir` writes and flushes to disk, so that a full file
#: system or a file-size limit (``ulimit -f``) is found before the work, not after it.
PROBE_BYTES = 1 << 16

#: What a name that becomes part of an output path may look like: letters, digits, ``.``, ``_``
#: and ``-``, starting with a letter or digit (so no ``..``, no ``/``, no absolute path).
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")


def check_name(name: str, what: str) -> str:
    """``name`` if it is safe as one component of an output path.

    Args:
        name: The name (a sweep's or a suite's ``name``).
        what: How the message calls it (``"sweep name"``).

    Raises:
        ArgumentError: The name is empty, too long, or holds anything but letters, digits,
            ``.``, ``_`` and ``-`` (or starts with ``.``, ``_`` or ``-``).
    """
    if not NAME_PATTERN.fullmatch(name) or ".." in name:
        raise ArgumentError(
            f"{what} {name!r} cannot be used in an output path: use 1-128 letters, digits, "
            "'.', '_' or '-', starting with a letter or digit, without '..'"
        )
    return name


def create_new(path: Path) -> int:
    """Create ``path`` exclusively for writing, mode 0o666 minus the umask; a file descriptor.

    Raises:
        FileExistsError: ``path`` exists.
        OSError: It cannot be created.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    return os.open(path, flags, 0o666)


def temporary_name(path: Path) -> Path:
    """A fresh temporary name beside ``path``: ``.NAME.PID.RANDOM.tmp`` in its folder.

    Beside the target, so the final ``os.replace`` is a rename within one file system; hidden
    and ending in ``.tmp``, so listings (``etsearch cache info``) know it for an unfinished write.
    """
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp")


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_BINARY", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write a file to; renamed onto ``path`` on success.

    For writers that want a file name, not bytes (a PNG encoder, a recording sink). The
    temporary file is created empty and exclusively (mode 0o666 minus the umask) before the
    block runs; when the block returns it is flushed to disk and replaces ``path`` in one
    ``os.replace``, so a symlink planted at ``path`` is replaced, never followed, and an
    interrupted or failed write leaves the previous file whole. When the block raises, the
    temporary file is removed.

    Yields:
        The temporary path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    os.close(create_new(tmp))
    try:
        yield tmp
        _fsync_path(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes, *, fsync: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, ``os.replace``).

    The folder is created if needed. The file gets mode 0o666 minus the umask. Two processes
    writing the same path at once leave one of the two complete files.

    Args:
        path: The target file.
        data: Its whole contents.
        fsync: Flush the data to disk before the rename.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    fd = create_new(tmp)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON (and a final newline) atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=2) + "\n")


def check_output_dir(path: str | Path, option: str) -> Path:
    """Make sure ``path`` is (or can become) a folder this process can write files into.

    Creates the folder and writes (:data:`PROBE_BYTES`, flushed to disk) and removes a probe
    file in it, so that a run learns before any work that its results could not be saved: a
    read-only folder, a full file system and a file-size limit are all found here.

    Args:
        path: The output folder.
        option: The option that named it (``"--out"``), for the message.

    Raises:
        ArgumentError: ``path`` is a file, or the folder cannot be created or written.
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_dir():
            raise ArgumentError(f"{option} {str(path)!r} is an existing file; give a folder")
        path.mkdir(parents=True, exist_ok=True)
        _probe(path)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ArgumentError(f"{option} {str(path)!r} cannot be written: {reason}") from exc
    return path


def check_output_file(path: str | Path, option: str) -> Path:
    """Make sure a file can be written at ``path``.

    Its folder is checked as by :func:`check_output_dir`; a folder at ``path`` is refused.

    Raises:
        ArgumentError: ``path`` is a folder, or its folder cannot be created or written.
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise ArgumentError(f"{option} {str(path)!r} is a folder; give a file name")
        if path.exists() and not os.access(path, os.W_OK):
            raise ArgumentError(f"{option} {str(path)!r} cannot be written: permission denied")
    except OSError as exc:
        raise ArgumentError(f"{option} {str(path)!r} cannot be written: {_reason(exc)}") from exc
    check_output_dir(path.parent, option)
    return path


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _probe(folder: Path) -> None:
    """Write :data:`PROBE_BYTES` to a fresh file in ``folder``, flush them to disk, remove it."""
    probe = folder / f".etsearch-probe-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    fd = create_new(probe)
    try:
        block = memoryview(b"\0" * PROBE_BYTES)
        while block:  # a file-size limit first cuts a write short, then refuses the next one
            block = block[os.write(fd, block) :]
        os.fsync(fd)
    finally:
        os.close(fd)
        probe.unlink(missing_ok=True)


def _file_type(mode: int) -> str:
    """What a non-regular file is, in words."""
    for test, name in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def open_regular(path: str | Path, limit: int, what: str) -> tuple[int, int]:
    """Open ``path`` for reading if it is a regular file of at most ``limit`` bytes.

    Opened without blocking (a FIFO does not wait for a writer), then checked on the open file
    (``fstat``: no window for a swap between check and read). A symlink to a regular file is
    followed; one to a device, a FIFO or a folder is refused like the thing it points to.

    Args:
        path: The file.
        limit: Largest size accepted, in [bytes].
        what: What the file is, for the message (``"cache file"``, ``"runs file"``).

    Returns:
        ``(fd, size)``: an open file descriptor (the caller closes it) and the size in [bytes].

    Raises:
        FileError: The file cannot be opened, is not a regular file, or is larger than
            ``limit``.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise FileError(f"{what} {str(path)!r} cannot be opened ({_reason(exc)})") from exc
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise FileError(
                f"{what} {str(path)!r} is {_file_type(info.st_mode)}, not a regular file"
            )
        if info.st_size > limit:
            raise FileError(
                f"{what} {str(path)!r} is {info.st_size} bytes, more than the {limit} bytes "
                f"a {what} may have"
            )
    except BaseException:
        os.close(fd)
        raise
    return fd, int(info.st_size)


def read_regular_bytes(path: str | Path, limit: int, what: str) -> bytes:
    """The bytes of ``path``, a regular file of at most ``limit`` bytes, read with that bound.

    See :func:`open_regular` for the checks made before the first byte is read; the read stops
    after ``limit + 1`` bytes whatever the file claims, so a file that grows meanwhile is refused,
    not read to the end.

    Raises:
        FileError: As :func:`open_regular`, or the file grew past ``limit`` or could not be
            read.
    """
    fd, _ = open_regular(path, limit, what)
    chunks: list[bytes] = []
    left = limit + 1
    try:
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 24))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    except OSError as exc:
        raise FileError(f"{what} {str(path)!r} cannot be read ({_reason(exc)})") from exc
    finally:
        os.close(fd)
    if left <= 0:
        raise FileError(f"{what} {str(path)!r} grew past the {limit} bytes a {what} may have")
    return b"".join(chunks)


def save_elsewhere(name: str, data: bytes) -> Path | None:
    """Keep ``data`` that could not be written where it belonged; where it went, or None.

    Tried in order: the system's temporary folder (``$TMPDIR``, ``/tmp``), then the home
    folder. The file is ``etsearch-<time>-<pid>-<name>``, written atomically.
    """
    stamp = time.strftime("%Y%m%dT%H%M%S")
    for folder in (Path(tempfile.gettempdir()), Path.home()):
        target = folder / f"etsearch-{stamp}-{os.getpid()}-{name}"
        try:
            return atomic_write_bytes(target, data)
        except OSError:
            continue
    return None
