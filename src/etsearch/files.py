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
import uuid
from pathlib import Path
from typing import Any

from etsearch.errors import ArgumentError

__all__ = [
    "NAME_PATTERN",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_name",
    "check_output_dir",
    "check_output_file",
    "create_new",
]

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
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp")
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

    Creates the folder and writes and removes a probe file in it, so that a run learns before
    any work that its results could not be saved.

    Args:
        path: The output folder.
        option: The option that named it (``"--out"``), for the message.

    Raises:
        ArgumentError: ``path`` is a file, or the folder cannot be created or written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ArgumentError(f"{option} {str(path)!r} is an existing file; give a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".etsearch-probe-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        os.close(create_new(probe))
        probe.unlink()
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
    if path.is_dir():
        raise ArgumentError(f"{option} {str(path)!r} is a folder; give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise ArgumentError(f"{option} {str(path)!r} cannot be written: permission denied")
    check_output_dir(path.parent, option)
    return path
