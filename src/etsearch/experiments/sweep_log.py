"""``runs.jsonl``: the resumable log of a sweep's finished runs, one JSON line per run by key.

A run is keyed by the base scenario's bytes, its effective overrides and its seed
(:func:`job_key`), so ``etsearch sweep --resume`` takes a stored run only for the very same job.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from etsearch.files import atomic_write_text

__all__ = ["RUNS_FILE", "RunLog", "job_key", "read_runs"]

#: The file in a sweep's output folder that holds one JSON line per finished run.
RUNS_FILE = "runs.jsonl"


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


def read_runs(path: str | Path) -> dict[str, dict[str, Any]]:
    """The finished runs in a ``runs.jsonl`` file, by job key.

    Lines that do not parse (the half-written last line of a killed sweep) are skipped; when a
    key appears twice, the first line wins.

    Args:
        path: The file; a missing file holds no runs.

    Returns:
        Job key -> the stored line (``{"key", "seed", "overrides", "run"}``).
    """
    path = Path(path)
    if not path.is_file():
        return {}
    found: dict[str, dict[str, Any]] = {}
    with path.open(encoding="utf-8", errors="replace") as fh:
        for line in fh:
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            if (
                isinstance(entry, dict)
                and isinstance(entry.get("key"), str)
                and isinstance(entry.get("run"), dict)
            ):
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
