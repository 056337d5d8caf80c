"""Energy rows: E(P_i, P_j) from one node to every node of the operational space, cached.

Each iteration of the search needs the energy of the move from the current node to every node
(eq. 8), and below E_T also from every node to the best explored node (eq. 13). Both are one
batched call of :meth:`etsearch.dynamics.energy.EnergyModel.energies`; this class adds the node
configurations, a least-recently-used cache in memory, so a node visited twice costs nothing,
and the cache folder (:mod:`etsearch.dynamics.row_store`), so that a row computed by one run is
read by the next. Only the rows a run asks for are computed; the whole matrix only when asked
(:meth:`EnergyRows.precompute`, or in chunks on an executor with
:mod:`etsearch.experiments.energy_matrix`).
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.cachefile import cache_path, read_cache
from etsearch.choices import RobotModel
from etsearch.dynamics.energy import EnergyBatch, EnergyModel
from etsearch.dynamics.row_store import RowStore
from etsearch.errors import ArgumentError, CacheError, CacheWarning, ScenarioError
from etsearch.files import check_output_dir
from etsearch.stages import stage

__all__ = [
    "DEFAULT_CHUNK_ROWS",
    "CorrectedRows",
    "EnergyCorrection",
    "EnergyRows",
    "checked_cache_dir",
    "default_cache_dir",
    "energy_rows_block",
    "plan_chunks",
]


def default_cache_dir() -> Path:
    """``$ETSEARCH_CACHE``, else ``$XDG_CACHE_HOME/etsearch``, else ``~/.cache/etsearch``."""
    env = os.environ.get("ETSEARCH_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME")
    return (Path(base) if base else Path.home() / ".cache") / "etsearch"


def checked_cache_dir() -> Path:
    """:func:`default_cache_dir`, created and probed with a real write before any work.

    Called by the commands that fill the cache, so that ``ETSEARCH_CACHE`` naming a file,
    ``/dev/full``, a read-only folder or a full file system is one line before the work, not a
    traceback seconds into it (:func:`etsearch.files.check_output_dir`).

    Raises:
        ArgumentError: The folder cannot be created or written; the message names the variable.
    """
    folder = default_cache_dir()
    what = "ETSEARCH_CACHE" if os.environ.get("ETSEARCH_CACHE") else "the cache folder"
    return check_output_dir(folder, what)


FloatArray = NDArray[np.float64]


#: Rows per chunk of a whole matrix: one part file each (about 1 MiB at 2 185 nodes).
DEFAULT_CHUNK_ROWS = 64


def energy_rows_block(
    model: EnergyModel, configurations: FloatArray, start: int, stop: int
) -> FloatArray:
    """Rows ``start .. stop-1`` of E[i, j] = E(P_i, P_j), shape (stop - start, n), in [J].

    Each row is one batched call ``model.energies(q[i], q)``, exactly as :meth:`EnergyRows.row`
    computes it on demand, so a row is the same to the bit whether a search, a serial
    :meth:`EnergyRows.precompute` or a worker of a distributed matrix computed it.

    Args:
        model: The energy model.
        configurations: Joint configuration per node, shape (n, n_joints), in [rad].
        start: First row, >= 0.
        stop: One past the last row, <= n.
    """
    q = np.asarray(configurations, dtype=float)
    out = np.empty((stop - start, q.shape[0]))
    for k, i in enumerate(range(start, stop)):
        with stage("energy"):
            out[k] = model.energies(q[i], q).energy_J
    return out


def plan_chunks(missing: ArrayLike, chunk_rows: int = DEFAULT_CHUNK_ROWS) -> list[tuple[int, int]]:
    """Cover the ``missing`` rows with chunks ``(start, stop)`` of at most ``chunk_rows`` rows.

    Chunks lie on the grid of multiples of ``chunk_rows`` and hold only missing rows (a block
    with rows already cached splits around them), so no row is computed twice.

    Args:
        missing: Row indices, ascending.
        chunk_rows: Rows per chunk, >= 1.

    Returns:
        The chunks in ascending order.
    """
    if chunk_rows < 1:
        raise ArgumentError(f"chunk_rows = {chunk_rows}: need at least 1 row per chunk")
    chunks: list[tuple[int, int]] = []
    for i in np.asarray(missing, dtype=np.int64).tolist():
        if chunks and chunks[-1][1] == i and i % chunk_rows != 0:
            chunks[-1] = (chunks[-1][0], i + 1)
        else:
            chunks.append((i, i + 1))
    return chunks


class EnergyRows:
    """Energy rows and columns over a fixed set of node configurations, computed on demand.

    A row (or column) is looked up in memory (the last ``max_cached`` used), then in the cache
    folder when one is attached (:meth:`attach`, :mod:`etsearch.dynamics.row_store`), and only
    then computed, and the computed one is written to the folder for the next run. The numbers
    are the same whichever way a row came: a cached row is the bytes a computation gave.

    Args:
        model: The energy model.
        configurations: One joint configuration per node, shape (n, nq) (nq: the model's
            joints), in [rad]
            (see :func:`etsearch.robot.space.camera_configurations`).
        max_cached: How many rows and columns to keep in memory.
        matrix: A precomputed matrix E[i, j] = E(P_i, P_j), shape (n, n), in [J]
            (:meth:`precompute`); rows and columns are then read from it.

    Attributes:
        hits: Rows and columns served from memory.
        loaded: Rows and columns read from the cache folder.
        misses: Rows and columns computed.
        store: The cache folder's rows of this key, or None (nothing on disk).
    """

    def __init__(
        self,
        model: EnergyModel,
        configurations: ArrayLike,
        max_cached: int = 4096,
        matrix: NDArray[np.float64] | None = None,
    ):
        q = np.asarray(configurations, dtype=float)
        # the model's joint count; without a model (rows read from ``matrix``) any width
        nq = model.joints if model is not None else (q.shape[1] if q.ndim == 2 else 6)
        if q.ndim != 2 or q.shape[1] != nq or not np.isfinite(q).all():
            raise ArgumentError(
                f"configurations must be a finite array of shape (n, {nq}); got {q.shape}"
            )
        if matrix is not None and np.shape(matrix) != (q.shape[0], q.shape[0]):
            raise ArgumentError(
                f"energy matrix has shape {np.shape(matrix)}, expected {(q.shape[0],) * 2}"
            )
        self.model = model
        self.configurations = q
        self.max_cached = int(max_cached)
        self.matrix = matrix
        self.store: RowStore | None = None
        self._cache: OrderedDict[tuple[str, int], FloatArray] = OrderedDict()
        self.hits = 0
        self.loaded = 0
        self.misses = 0

    @property
    def size(self) -> int:
        """Number of nodes."""
        return int(self.configurations.shape[0])

    def _check(self, index: int) -> int:
        if not 0 <= int(index) < self.size:
            raise ArgumentError(f"node index {index} is outside 0..{self.size - 1}")
        return int(index)

    def _remember(self, key: tuple[str, int], energy: FloatArray) -> FloatArray:
        self._cache[key] = energy
        if len(self._cache) > self.max_cached:
            self._cache.popitem(last=False)
        return energy

    def _compute(self, kind: str, index: int) -> EnergyBatch:
        q = self.configurations
        with stage("energy"):
            if kind == "row":
                batch = self.model.energies(q[index], q)
            else:
                batch = self.model.energies(q, np.broadcast_to(q[index], q.shape))
        if np.isnan(batch.energy_J).any():  # checked before any policy or budget uses it
            raise ScenarioError(
                f"the energy model gives NaN energies for the moves {kind} {index}: the energy "
                "and motor parameters (energy.tau_in, energy.motors) are outside what the "
                "model can compute",
                field="energy",
            )
        return batch

    def _lookup(self, kind: str, index: int) -> FloatArray:
        key = (kind, self._check(index))
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            self.hits += 1
            return hit
        axis = "r" if kind == "row" else "c"
        if self.store is not None:
            with stage("energy"):
                stored = self.store.read(axis, key[1])
            if stored is not None:
                self.loaded += 1
                return self._remember(key, stored)
        self.misses += 1
        energy = self._compute(kind, key[1]).energy_J
        if self.store is not None:
            self.store.write(axis, key[1], energy[None, :])
        return self._remember(key, energy)

    def row_batch(self, source: int) -> EnergyBatch:
        """All moves from ``source`` to every node, computed now, with settling and feasibility.

        The row's energies are remembered (and written to an attached cache folder) as
        :meth:`row` would.
        """
        index = self._check(source)
        self.misses += 1
        batch = self._compute("row", index)
        if self.store is not None:
            self.store.write("r", index, batch.energy_J[None, :])
        self._remember(("row", index), batch.energy_J)
        return batch

    def row(self, source: int) -> FloatArray:
        """E(P_source, P_j) for every node j, shape (n,), in [J]; 0 at j = source."""
        if self.matrix is not None:
            return np.asarray(self.matrix[self._check(source)])
        return self._lookup("row", source)

    def column(self, target: int) -> FloatArray:
        """E(P_i, P_target) for every node i, shape (n,), in [J] (moves back to ``target``)."""
        if self.matrix is not None:
            return np.asarray(self.matrix[:, self._check(target)])
        return self._lookup("column", target)

    def clear(self) -> None:
        """Forget every row and column held in memory (the cache folder keeps its files)."""
        self._cache.clear()

    def cache_key(self) -> str:
        """A hash of everything the energies depend on: settings, motors, arm and nodes."""
        h = hashlib.sha256()
        h.update(repr(self.model.settings).encode())
        h.update(json.dumps(self.model.motors.to_dict(), sort_keys=True).encode())
        h.update(repr((self.model.robot, self.model.payload)).encode())
        if self.model.extra_payload_kg != 0.0 or self.model.link_mass_scale != 1.0:
            h.update(repr((self.model.extra_payload_kg, self.model.link_mass_scale)).encode())
        if self.model.arm != RobotModel.IRB4600:  # (the IRB 4600's keys stay as they were)
            h.update(f"arm={self.model.arm}".encode())
        h.update(np.ascontiguousarray(self.configurations).tobytes())
        return h.hexdigest()[:20]

    def cache_file(self, cache_dir: str | Path) -> Path:
        """The file of this matrix in ``cache_dir``: ``energy-<key>.cache``."""
        return cache_path(cache_dir, "energy", self.cache_key())

    def attach(self, cache_dir: str | Path) -> RowStore:
        """Read and write this key's rows and columns in ``cache_dir`` from now on."""
        if self.store is None or self.store.cache_dir != Path(cache_dir):
            self.store = RowStore(cache_dir, self.cache_key(), self.size)
            self.store.scan()
        return self.store

    def load_cached(self, cache_dir: str | Path) -> bool:
        """Attach ``cache_dir`` (:meth:`attach`); serve rows from its whole matrix if it has one.

        The matrix file must carry this key, the shape (n, n) and a matching checksum
        (:func:`etsearch.cachefile.read_cache`). A file that fails any check is never used: a
        :class:`~etsearch.errors.CacheWarning` says why, the file is removed and False is
        returned, so that the rows are computed (and :meth:`precompute` writes a good file).
        Without a matrix the rows already cached one by one are still read on demand.

        Returns:
            Whether the whole matrix was loaded.
        """
        self.attach(cache_dir)
        path = self.cache_file(cache_dir)
        if not (path.exists() or path.is_symlink()):
            return False
        key = self.cache_key()
        try:
            arrays, _ = read_cache(path, "energy", key)
            matrix = arrays.get("matrix")
            if matrix is None or matrix.shape != (self.size, self.size):
                shape = None if matrix is None else matrix.shape
                raise CacheError(
                    f"cache file {str(path)!r} holds a matrix of shape {shape}, "
                    f"expected {(self.size, self.size)}"
                )
            if matrix.dtype != np.float64 or not np.isfinite(matrix).all():
                raise CacheError(f"cache file {str(path)!r} holds non-finite energies")
        except CacheError as exc:
            try:  # never used, so never read again: the next precompute writes a good one
                path.unlink(missing_ok=True)
                what = "removed it"
            except OSError:
                what = "could not remove it"
            warnings.warn(
                f"{exc}; {what}, computing the energy matrix again", CacheWarning, stacklevel=2
            )
            return False
        self.matrix = matrix
        return True

    def precompute(
        self,
        cache_dir: str | Path | None = None,
        progress: Callable[[int, int], None] | None = None,
        chunk_rows: int = DEFAULT_CHUNK_ROWS,
    ) -> NDArray[np.float64]:
        """Compute (or load) the whole matrix E[i, j] here, and serve rows from it from now on.

        With a cache folder the rows already there (a matrix file, or rows and chunks written
        by earlier runs) are reused; the missing ones are computed in chunks of ``chunk_rows``
        rows, each written as it finishes (an interrupted precompute resumes), and the whole is
        assembled into ``energy-<key>.cache``. A corrupt or foreign file is reported and
        replaced. :func:`etsearch.experiments.energy_matrix.compute_matrix` does the same on
        an executor (process pool, Ray).

        Args:
            cache_dir: Folder of the cache files. ``None``: no disk.
            progress: Called as ``progress(done, total)`` after each row, in rows.
            chunk_rows: Rows per chunk file, >= 1.

        Returns:
            The matrix, shape (n, n), in [J].
        """
        if cache_dir is not None and self.load_cached(cache_dir) and self.matrix is not None:
            return self.matrix
        n = self.size
        if cache_dir is None or self.store is None:
            out = np.empty((n, n))
            for i in range(n):
                out[i] = energy_rows_block(self.model, self.configurations, i, i + 1)[0]
                if progress is not None:
                    progress(i + 1, n)
            self.matrix = out
            return out
        for attempt in range(2):  # a second pass only when parts went away meanwhile
            if attempt and self.load_cached(cache_dir) and self.matrix is not None:
                return self.matrix  # another process assembled the matrix from the parts
            missing = self.store.missing("r")
            done = n - missing.size
            for start, stop in plan_chunks(missing, chunk_rows):
                block = np.empty((stop - start, n))
                for k, i in enumerate(range(start, stop)):
                    block[k] = energy_rows_block(self.model, self.configurations, i, i + 1)[0]
                    done += 1
                    if progress is not None:
                        progress(done, n)
                self.store.write("r", start, block)
            matrix = self.store.assemble()
            if matrix is not None:
                break
        else:
            raise CacheError(f"the energy rows in {str(self.store.cache_dir)!r} keep failing")
        self.matrix = matrix
        return matrix


class EnergyCorrection:
    """Online correction of the planner's energy model from measured moves (beyond the paper).

    The corrected price of a move is θ E_model, with θ the least-squares fit through the origin
    of the measured energies on the model's over the moves so far,
    θ = Σ E_model,k E_measured,k / Σ E_model,k² (1 before the first move). One factor for the
    whole drive train: the mismatches of a plant (a payload, friction, a warm winding, weak
    magnets) each raise most moves' energy by a similar fraction (docs/cell.md, the validation
    table), so one factor removes the bulk of the bias; what it cannot remove is the spread of
    that fraction from move to move.

    Attributes:
        scale: θ, the factor on the model's energies now.
        moves: How many measured moves it has seen.
    """

    def __init__(self) -> None:
        self._sxy = 0.0
        self._sxx = 0.0
        self.scale = 1.0
        self.moves = 0

    def update(self, model_J: float, measured_J: float) -> None:
        """Take one measured move: the nominal model's energy and the measured one, in [J]."""
        if not (np.isfinite(model_J) and np.isfinite(measured_J)) or model_J <= 0.0:
            return
        self._sxy += model_J * measured_J
        self._sxx += model_J * model_J
        self.moves += 1
        self.scale = self._sxy / self._sxx


class CorrectedRows(EnergyRows):
    """Energy rows priced by a corrected model: every energy is θ times the model's.

    Shares the rows, columns and matrix of ``base`` (no energy is computed twice); only what
    :meth:`row` and :meth:`column` return is scaled, by the correction's current θ.

    Args:
        base: The model's energy rows.
        correction: The online correction whose ``scale`` is applied.
    """

    def __init__(self, base: EnergyRows, correction: EnergyCorrection) -> None:
        super().__init__(base.model, base.configurations, base.max_cached, base.matrix)
        self._cache = base._cache
        self.store = base.store
        self.base = base
        self.correction = correction

    def row(self, source: int) -> FloatArray:
        """θ E(P_source, P_j) for every node j, shape (n,), in [J]."""
        return self.base.row(source) * self.correction.scale

    def column(self, target: int) -> FloatArray:
        """θ E(P_i, P_target) for every node i, shape (n,), in [J]."""
        return self.base.column(target) * self.correction.scale
