"""``runs.jsonl``: the resumable log of a sweep's finished runs, one JSON line per run by key.

A run is keyed by the base scenario's bytes, its effective overrides and its seed
(:func:`job_key`), so ``etsearch sweep --resume`` takes a stored run only for the very same job.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
from pathlib import Path
from typing import Any

from etsearch.errors import FileError
from etsearch.files import atomic_write_text, read_regular_bytes

__all__ = [
    "MAX_RUNS_FILE_BYTES",
    "RUNS_FILE",
    "RUN_FIELDS",
    "RunLog",
    "check_runs_file",
    "job_key",
    "read_runs",
]

#: The file in a sweep's output folder that holds one JSON line per finished run.
RUNS_FILE = "runs.jsonl"

#: Largest ``runs.jsonl`` read back, in [bytes]: 1 GiB, about two million runs of ~500 bytes.
MAX_RUNS_FILE_BYTES = 1 << 30

#: The figures of one run as a line stores them, and the JSON types each must have; a stored
#: run missing one, or with another type, is damaged and is run again.
RUN_FIELDS: dict[str, tuple[type, ...]] = {
    "seed": (int,),
    "iterations": (int,),
    "avg_dis_new_m": (int, float),
    "reached_global_min": (bool,),
    "energy_used_J": (int, float),
    "final_true_N": (int, float),
    "global_min_N": (int, float),
    "stop_reason": (str,),
    "ended_at_best_explored": (bool,),
    "explored_nodes": (int,),
}


def job_key(scenario_sha256: str, overrides: dict[str, Any], seed: int) -> str:
    """The stable key of one sweep run, as stored in ``runs.jsonl``.

    Args:
        scenario_sha256: SHA-256 of the base scenario file's bytes, so that runs of an edited
            scenario are never taken for runs of the new one.
        overrides: The run's effective overrides (``set`` merged with the row's ``vary``
            values), dotted field -> value; the order does not matter.
        seed: The run's seed.

    Returns:
        The SHA-256 (hex) of the canonical JSON of the three.
    """
    canonical = json.dumps(
        {"scenario": scenario_sha256, "overrides": overrides, "seed": seed},
        sort_keys=True,
        separators=(",", ":"),
        default=str,
    )
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def check_runs_file(path: str | Path) -> None:
    """Refuse a ``runs.jsonl`` that is there but is not a regular file (a folder, a FIFO).

    Called before a sweep's work, so that its finished runs are not lost to a log that cannot
    be written.

    Raises:
        FileError: ``path`` exists and is not a regular file (a symlink to one is accepted).
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise FileError(f"runs file {str(path)!r} cannot be used ({exc.strerror or exc})") from exc
    if not stat.S_ISREG(mode):
        raise FileError(
            f"runs file {str(path)!r} is not a regular file; remove it or choose another --out"
        )


def _valid_entry(entry: Any) -> bool:
    """Whether a parsed line is a whole run: a key and every field of :data:`RUN_FIELDS`."""
    if not (isinstance(entry, dict) and isinstance(entry.get("key"), str)):
        return False
    run = entry.get("run")
    if not isinstance(run, dict):
        return False
    for name, types in RUN_FIELDS.items():
        value = run.get(name)
        if not isinstance(value, types) or (bool not in types and isinstance(value, bool)):
            return False
        if isinstance(value, float) and not math.isfinite(value) and name != "final_true_N":
            return False
    return True


def read_runs(path: str | Path) -> dict[str, dict[str, Any]]:
    """The finished runs in a ``runs.jsonl`` file, by job key.

    The file is read only if it is a regular file of at most :data:`MAX_RUNS_FILE_BYTES`, with
    that bound. Lines that do not parse (the half-written last line of a killed sweep) or that
    lack a field of :data:`RUN_FIELDS` (a damaged line) are skipped, so their runs are run
    again; when a key appears twice, the first line wins.

    Args:
        path: The file; a missing file holds no runs.

    Returns:
        Job key -> the stored line (``{"key", "seed", "overrides", "run"}``).

    Raises:
        FileError: The file is there but is not a regular file, or is too large.
    """
    path = Path(path)
    if not (path.exists() or path.is_symlink()):
        return {}
    data = read_regular_bytes(path, MAX_RUNS_FILE_BYTES, "runs file")
    found: dict[str, dict[str, Any]] = {}
    for line in data.decode("utf-8", errors="replace").splitlines():
        try:
            entry = json.loads(line)
        except (ValueError, RecursionError):
            continue
        if _valid_entry(entry):
            found.setdefault(entry["key"], entry)
    return found


class RunLog:
    """Appends one JSON line per finished run to ``runs.jsonl``, flushed and fsynced."""

    def __init__(self, path: Path, keep: list[dict[str, Any]]) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        # Start from a clean file holding only whole lines (a killed run may have left half of
        # one at the end, which the next append would otherwise glue onto).
        atomic_write_text(path, "".join(json.dumps(entry) + "\n" for entry in keep))
        self.fh = path.open("a", encoding="utf-8")

    def append(self, entry: dict[str, Any]) -> None:
        """Append one run's line and make it durable (flushed and fsynced) before returning."""
        self.fh.write(json.dumps(entry) + "\n")
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        """Close the file."""
        self.fh.close()
