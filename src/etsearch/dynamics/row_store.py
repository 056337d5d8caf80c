"""Energy rows persisted in the cache folder: one checksummed file per computed block.

The energies of one energy model over one node set have one key
(:meth:`etsearch.dynamics.energy_rows.EnergyRows.cache_key`: the arm, the drive train, the
energy settings, the mismatch fields and the node configurations). Under that key the cache
folder holds any of:

``energy-<key>.cache``
    The whole matrix E[i, j], shape (n, n), in [J] (array ``matrix``), once every row is known.
``energy-<key>-r<start>-<stop>.cache``
    Rows ``start .. stop-1`` of the matrix, shape (stop - start, n) (array ``rows``): one row a
    search asked for (``stop = start + 1``), or one chunk of a distributed matrix
    (:mod:`etsearch.experiments.energy_matrix`).
``energy-<key>-c<start>-<stop>.cache``
    Columns ``start .. stop-1`` (moves from every node back to one node), stored as their
    transposes, shape (stop - start, n) (array ``rows``).

Every file is one :func:`etsearch.cachefile.write_cache` file: it names its own part key
(``<key>-r<start>-<stop>``), so a file renamed to another part or another scenario is refused, and
it is written atomically, so two processes filling the same cache (two sweep workers computing
the same row) leave one whole file; both computed the same numbers. A part that fails any check
is reported as a :class:`~etsearch.errors.CacheWarning`, removed and computed again.

:meth:`RowStore.assemble` joins the row parts into the matrix file once they cover every row, and
removes the parts it no longer needs.
"""

from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from etsearch.cachefile import CACHE_SUFFIX, cache_path, read_cache, write_cache
from etsearch.errors import ArgumentError, CacheError, CacheWarning

__all__ = ["AXES", "RowPart", "RowStore"]

FloatArray = NDArray[np.float64]

#: The two kinds of part: ``"r"`` rows E[i, :], ``"c"`` columns E[:, j] (stored transposed).
AXES = ("r", "c")


@dataclass(frozen=True)
class RowPart:
    """One part file: rows (or columns) ``start .. stop-1`` of one key.

    Attributes:
        axis: ``"r"`` or ``"c"``.
        start: First index, >= 0.
        stop: One past the last index, > start.
        path: The file.
    """

    axis: str
    start: int
    stop: int
    path: Path

    def __contains__(self, index: object) -> bool:
        return isinstance(index, int | np.integer) and self.start <= int(index) < self.stop


class RowStore:
    """The energy rows and columns of one key in one cache folder.

    Args:
        cache_dir: The cache folder (created when the first file is written).
        key: The key of the energies (:meth:`EnergyRows.cache_key`).
        size: Number of nodes n; every row has shape (n,).
    """

    def __init__(self, cache_dir: str | Path, key: str, size: int) -> None:
        if size < 1:
            raise ArgumentError(f"size = {size}: a row store needs at least one node")
        self.cache_dir = Path(cache_dir)
        self.key = key
        self.size = int(size)
        self._parts: dict[str, list[RowPart]] = {axis: [] for axis in AXES}
        self._write_warned = False
        self._pattern = re.compile(
            rf"energy-{re.escape(key)}-(?P<axis>[rc])(?P<start>\d+)-(?P<stop>\d+)"
            rf"{re.escape(CACHE_SUFFIX)}"
        )

    # --- names ----------------------------------------------------------------------------

    @property
    def matrix_path(self) -> Path:
        """``energy-<key>.cache``, the assembled matrix."""
        return cache_path(self.cache_dir, "energy", self.key)

    def part_key(self, axis: str, start: int, stop: int) -> str:
        """The key a part's header carries: ``<key>-<axis><start>-<stop>``."""
        return f"{self.key}-{axis}{start}-{stop}"

    def part_path(self, axis: str, start: int, stop: int) -> Path:
        """``energy-<key>-<axis><start>-<stop>.cache``."""
        return cache_path(self.cache_dir, "energy", self.part_key(axis, start, stop))

    # --- listing --------------------------------------------------------------------------

    def scan(self) -> dict[str, list[RowPart]]:
        """List the part files of this key now in the folder, by axis, sorted by ``start``."""
        found: dict[str, list[RowPart]] = {axis: [] for axis in AXES}
        try:
            names = os.listdir(self.cache_dir)
        except OSError:
            names = []
        for name in names:
            m = self._pattern.fullmatch(name)
            if m is None:
                continue
            start, stop = int(m["start"]), int(m["stop"])
            if start < stop <= self.size:
                found[m["axis"]].append(RowPart(m["axis"], start, stop, self.cache_dir / name))
        for parts in found.values():
            parts.sort(key=lambda p: (p.start, p.stop))
        self._parts = found
        return found

    def missing(self, axis: str = "r") -> NDArray[np.int64]:
        """Indices that no part of ``axis`` covers (after a :meth:`scan`), ascending."""
        covered = np.zeros(self.size, dtype=bool)
        for part in self.scan()[_axis(axis)]:
            covered[part.start : part.stop] = True
        return np.flatnonzero(~covered).astype(np.int64)

    # --- reading and writing --------------------------------------------------------------

    def _read_part(self, part: RowPart) -> FloatArray | None:
        """A part's array, shape (stop - start, n); None (warned, file removed) when bad."""
        try:
            arrays, _ = read_cache(
                part.path, "energy", self.part_key(part.axis, part.start, part.stop)
            )
            values = arrays.get("rows")
            shape = (part.stop - part.start, self.size)
            if values is None or values.shape != shape or values.dtype != np.float64:
                got = None if values is None else (values.shape, str(values.dtype))
                raise CacheError(
                    f"cache file {str(part.path)!r} holds {got}, expected float64 of shape {shape}"
                )
            if np.isnan(values).any():
                raise CacheError(f"cache file {str(part.path)!r} holds NaN energies")
        except CacheError as exc:
            if not part.path.exists():
                return None  # removed meanwhile (assembled by another process): not an error
            _discard(part.path, exc)
            return None
        return values

    def read(self, axis: str, index: int) -> FloatArray | None:
        """Row (``"r"``) or column (``"c"``) ``index`` from a part file, shape (n,), in [J].

        Looks in the parts listed by the last :meth:`scan`, and scans the folder again before
        it gives up, so a part another process wrote meanwhile is found.

        Returns:
            A read-only array, or None when no good part holds it.
        """
        axis = _axis(axis)
        for attempt in range(2):
            parts = self._parts[axis] if attempt == 0 else self.scan()[axis]
            for part in parts:
                if index in part:
                    values = self._read_part(part)
                    if values is not None:
                        row: FloatArray = values[int(index) - part.start]
                        return row
        return None

    def write(self, axis: str, start: int, values: FloatArray) -> Path | None:
        """Write ``values`` (shape (k, n), in [J]) as the part ``start .. start+k-1`` of ``axis``.

        Atomic: a reader sees no file or the whole one. A part that cannot be written (a folder
        in its place, a full disk) is a :class:`~etsearch.errors.CacheWarning`, once per store,
        and None is returned: the rows stay in memory and are computed again next time.
        """
        axis = _axis(axis)
        a = np.ascontiguousarray(values, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != self.size or a.shape[0] < 1:
            raise ArgumentError(f"part values have shape {a.shape}; expected (k, {self.size})")
        stop = start + a.shape[0]
        if not 0 <= start < stop <= self.size:
            raise ArgumentError(f"part {start}..{stop - 1} is outside 0..{self.size - 1}")
        try:
            path = self._write_part(axis, start, stop, a)
        except CacheError as exc:
            if not self._write_warned:
                self._write_warned = True
                warnings.warn(
                    f"{exc}; the energy rows are kept in memory only", CacheWarning, stacklevel=2
                )
            return None
        self._parts[axis].append(RowPart(axis, start, stop, path))
        return path

    def _write_part(self, axis: str, start: int, stop: int, a: FloatArray) -> Path:
        return write_cache(
            self.part_path(axis, start, stop),
            "energy",
            self.part_key(axis, start, stop),
            {"rows": a},
            meta={
                "nodes": self.size,
                "part": axis,
                "start": start,
                "stop": stop,
                "what": "energy rows E[i, :] in J" if axis == "r" else "energy columns E[:, j]^T",
            },
        )

    def read_rows(self) -> FloatArray | None:
        """The matrix joined from the row parts, shape (n, n), in [J]; None while rows miss."""
        out = np.empty((self.size, self.size))
        covered = np.zeros(self.size, dtype=bool)
        for part in self.scan()["r"]:
            if covered[part.start : part.stop].all():
                continue
            values = self._read_part(part)
            if values is None:
                continue
            out[part.start : part.stop] = values
            covered[part.start : part.stop] = True
        return out if covered.all() else None

    def assemble(self) -> FloatArray | None:
        """Join the row parts into ``energy-<key>.cache`` and remove every part of this key.

        A matrix file that cannot be written (a folder in its place, a full disk) is a
        :class:`~etsearch.errors.CacheWarning`; the parts are kept and the matrix returned.

        Returns:
            The matrix, shape (n, n), in [J]; None (nothing written) while rows are missing.
        """
        matrix = self.read_rows()
        if matrix is None:
            return None
        try:
            write_cache(
                self.matrix_path,
                "energy",
                self.key,
                {"matrix": matrix},
                meta={"nodes": self.size, "what": "energy matrix E[i, j] in J"},
            )
        except CacheError as exc:  # the parts stay; the matrix is used from memory
            warnings.warn(f"{exc}; the energy matrix is kept in memory only", CacheWarning, 2)
            return matrix
        for parts in self.scan().values():
            for part in parts:
                part.path.unlink(missing_ok=True)
        self._parts = {axis: [] for axis in AXES}
        return matrix


def _axis(axis: str) -> str:
    if axis not in AXES:
        raise ArgumentError(f"axis {axis!r}: choose 'r' (rows) or 'c' (columns)")
    return axis


def _discard(path: Path, exc: CacheError) -> None:
    """Warn about a refused file and remove it, so that it is computed again and not re-read."""
    try:
        path.unlink(missing_ok=True)
        what = "removed it"
    except OSError:
        what = "could not remove it"
    warnings.warn(f"{exc}; {what}, computing these energy rows again", CacheWarning, stacklevel=3)
