"""The ``.rrd`` file of a recording: its path checked before the run, renamed into place after.

:func:`check_record_path` runs before any work (suffix, folder, a probe write). The recorder
streams to a temporary file beside the target; :func:`move_into_place` renames it onto the
target once the sink is closed, and only when the file is whole: Rerun's file sink reports a
write error (a full disk, a quota) on its own log, not to the caller, so the file's end is
checked for the stream footer that a closed sink writes, where this Rerun writes one
(:func:`writes_footer`, found once per process from a tiny recording). A file without it is a
:class:`~etsearch.errors.RecordingError`, the temporary file is removed and the previous
recording is left whole.
"""

from __future__ import annotations

import functools
import os
import tempfile
from pathlib import Path

from etsearch.errors import ArgumentError, RecordingError
from etsearch.files import check_output_dir

__all__ = ["FOOTER_MAGIC", "check_record_path", "move_into_place", "writes_footer"]

#: What the last bytes of a closed ``.rrd`` stream hold (Rerun's stream footer frame).
FOOTER_MAGIC = b"RRF2FOOT"

#: How many bytes at the end of a file are searched for :data:`FOOTER_MAGIC`.
_TAIL_BYTES = 64


def check_record_path(path: str | Path) -> Path:
    """Check that a recording can be written to ``path``.

    Args:
        path: The ``.rrd`` file to write.

    Returns:
        The path.

    Raises:
        RecordingError: The suffix is not ``.rrd``, the path is a folder, or its parent folder
            does not exist or is not writable.
    """
    p = Path(path)
    if p.suffix != ".rrd":
        raise RecordingError(
            f"recording file {str(p)!r} must end in .rrd (the file the Rerun viewer opens)"
        )
    if p.is_dir():
        raise RecordingError(f"recording file {str(p)!r} is a folder; name a .rrd file")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise RecordingError(
            f"recording file {str(p)!r}: folder {str(parent)!r} does not exist; create it first"
        )
    try:  # a probe file, not os.access: that says yes to root on a read-only file system
        check_output_dir(parent, "recording folder")
    except ArgumentError as exc:
        raise RecordingError(f"recording file {str(p)!r}: {exc}") from exc
    return p


def _has_footer(path: Path) -> bool:
    with path.open("rb") as fh:
        size = fh.seek(0, os.SEEK_END)
        fh.seek(max(0, size - _TAIL_BYTES))
        return FOOTER_MAGIC in fh.read()


@functools.cache
def writes_footer() -> bool:
    """Whether this Rerun ends a closed file sink with :data:`FOOTER_MAGIC` (found once)."""
    import rerun as rr

    with tempfile.TemporaryDirectory(prefix="etsearch-rrd-") as folder:
        probe = Path(folder) / "probe.rrd"
        rec = rr.RecordingStream("etsearch-probe")
        rec.save(probe)
        rec.log("probe", rr.Scalars([0.0]))
        rec.flush(timeout_sec=10.0)
        rec.disconnect()
        return probe.is_file() and _has_footer(probe)


def move_into_place(written: Path, target: Path, *, check: bool) -> None:
    """Rename a closed recording onto ``target``; with ``check``, only if it is whole.

    Args:
        written: The temporary file the sink wrote.
        target: Where it goes (replaced in one ``os.replace``: a symlink there is replaced,
            never followed).
        check: Refuse a file without the stream footer (where :func:`writes_footer`).

    Raises:
        RecordingError: With ``check``: the file is incomplete or cannot be renamed; the
            temporary file is removed and ``target`` left as it was. Without ``check`` (an
            interrupted run, whose own exception is the one to report) nothing is raised.
    """
    try:
        if check and writes_footer() and not _has_footer(written):
            raise RecordingError(
                f"recording file {str(target)!r} could not be written completely (a full disk "
                "or a quota?); the previous file, if any, is left as it was"
            )
        os.replace(written, target)
    except (OSError, RecordingError) as exc:
        written.unlink(missing_ok=True)
        if not check:
            return
        if isinstance(exc, RecordingError):
            raise
        raise RecordingError(
            f"recording file {str(target)!r} could not be written ({exc.strerror or exc}); the "
            "previous file, if any, is left as it was"
        ) from exc
