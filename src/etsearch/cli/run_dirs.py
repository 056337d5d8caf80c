"""Where ``etsearch run`` writes without ``--out``: a folder per run, ``runs/latest`` to the newest.

Each run gets ``runs/<scenario>-s<seed>-<UTC time>/`` (``paper-s0-20261225-041502``; ``-2``,
``-3``, … when two runs start in the same second), created exclusively, so a run never replaces
another one's files. Once its ``result.json`` is written, ``runs/latest`` is made a relative
symbolic link to that folder, swapped in atomically (a reader of ``runs/latest/result.json``
sees the previous run or the new one, never a mix). A ``runs/latest`` that is a real folder, the
layout of earlier versions, is left as it is, with a warning.
"""

from __future__ import annotations

import os
import re
from datetime import UTC, datetime
from pathlib import Path

from etsearch.errors import ArgumentError
from etsearch.files import check_output_dir

__all__ = ["LATEST", "RUNS_ROOT", "new_run_dir", "point_latest", "run_folder_name"]

#: The folder the run folders go in, relative to the working directory.
RUNS_ROOT = Path("runs")
#: The link in :data:`RUNS_ROOT` to the newest finished run.
LATEST = "latest"
#: Most folders one (scenario, seed, second) may get (``-2`` … ``-99``).
_MAX_SAME_SECOND = 99


def run_folder_name(scenario: str, seed: int, when: datetime) -> str:
    """``<scenario>-s<seed>-<YYYYmmdd-HHMMSS>`` in UTC; characters a path dislikes become ``_``.

    Args:
        scenario: The scenario's name.
        seed: The run's seed.
        when: The start of the run (a naive time is taken as UTC).
    """
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", scenario).strip("._") or "run"
    stamp = (when if when.tzinfo else when.replace(tzinfo=UTC)).astimezone(UTC)
    return f"{safe[:80]}-s{seed}-{stamp:%Y%m%d-%H%M%S}"


def new_run_dir(
    scenario: str, seed: int, *, root: Path = RUNS_ROOT, when: datetime | None = None
) -> Path:
    """Create and return a new, empty folder for one run under ``root``.

    Args:
        scenario: The scenario's name.
        seed: The run's seed.
        root: The folder of run folders (created if missing).
        when: The start of the run (now by default).

    Raises:
        ArgumentError: ``root`` cannot be written, or every name of that second is taken.
    """
    check_output_dir(root, "the runs folder")
    base = run_folder_name(scenario, seed, when or datetime.now(UTC))
    for k in range(1, _MAX_SAME_SECOND + 1):
        path = root / (base if k == 1 else f"{base}-{k}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise ArgumentError(
                f"cannot create the run folder {str(path)!r}: {exc.strerror or exc}"
            ) from exc
        return path
    raise ArgumentError(
        f"{_MAX_SAME_SECOND} runs of {scenario!r} seed {seed} started in one second under "
        f"{str(root)!r}; give --out"
    )


def point_latest(run_dir: Path, *, root: Path = RUNS_ROOT) -> str | None:
    """Make ``root/latest`` a relative link to ``run_dir``, atomically.

    Args:
        run_dir: A folder directly under ``root``.
        root: The folder of run folders.

    Returns:
        None, or a warning when the link could not be made (``root/latest`` is a real folder
        or file, or the file system has no symbolic links); the run's files are in place
        either way.
    """
    link = root / LATEST
    if link.exists() and not link.is_symlink():
        return (
            f"{link} is not a link (a folder from an earlier etsearch?); left as it is, "
            f"the run is in {run_dir}"
        )
    tmp = root / f".{LATEST}.{os.getpid()}.tmp"
    try:
        tmp.unlink(missing_ok=True)
        os.symlink(run_dir.name, tmp, target_is_directory=True)
        os.replace(tmp, link)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        return f"could not point {link} at {run_dir}: {exc.strerror or exc}"
    return None
