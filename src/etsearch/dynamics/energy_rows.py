"""Energy rows: E(P_i, P_j) from one node to every node of the operational space, cached.

Each iteration of the search needs the energy of the move from the current node to every node
(eq. 8), and below E_T also from every node to the best explored node (eq. 13). Both are one
batched call of :meth:`etsearch.dynamics.energy.EnergyModel.energies`; this class adds the node
configurations and a least-recently-used cache, so a node visited twice costs nothing.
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

from etsearch.cachefile import cache_path, read_cache, write_cache
from etsearch.dynamics.energy import EnergyBatch, EnergyModel
from etsearch.errors import ArgumentError, CacheError, CacheWarning
from etsearch.stages import stage

__all__ = ["CorrectedRows", "EnergyCorrection", "EnergyRows", "default_cache_dir"]


def default_cache_dir() -> Path:
    """``$ETSEARCH_CACHE``, else ``$XDG_CACHE_HOME/etsearch``, else ``~/.cache/etsearch``."""
    env = os.environ.get("ETSEARCH_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME")
    return (Path(base) if base else Path.home() / ".cache") / "etsearch"


FloatArray = NDArray[np.float64]


class EnergyRows:
    """Cached energy rows and columns over a fixed set of node configurations.

    Args:
        model: The energy model.
        configurations: One joint configuration per node, shape (n, nq) (nq: the model's
            joints), in [rad]
            (see :func:`etsearch.robot.space.camera_configurations`).
        max_cached: How many rows and columns to keep.
        matrix: A precomputed matrix E[i, j] = E(P_i, P_j), shape (n, n), in [J]
            (:meth:`precompute`); rows and columns are then read from it.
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
        self._cache: OrderedDict[tuple[str, int], EnergyBatch] = OrderedDict()
        self.hits = 0
        self.misses = 0

    @property
    def size(self) -> int:
        """Number of nodes."""
        return int(self.configurations.shape[0])

    def _check(self, index: int) -> int:
        if not 0 <= int(index) < self.size:
            raise ArgumentError(f"node index {index} is outside 0..{self.size - 1}")
        return int(index)

    def _lookup(self, kind: str, index: int) -> EnergyBatch:
        key = (kind, self._check(index))
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            self.hits += 1
            return hit
        self.misses += 1
        q = self.configurations
        with stage("energy"):
            if kind == "row":
                batch = self.model.energies(q[key[1]], q)
            else:
                batch = self.model.energies(q, np.broadcast_to(q[key[1]], q.shape))
        self._cache[key] = batch
        if len(self._cache) > self.max_cached:
            self._cache.popitem(last=False)
        return batch

    def row_batch(self, source: int) -> EnergyBatch:
        """All moves from ``source`` to every node, with settling times and feasibility."""
        return self._lookup("row", source)

    def row(self, source: int) -> FloatArray:
        """E(P_source, P_j) for every node j, shape (n,), in [J]; 0 at j = source."""
        if self.matrix is not None:
            return np.asarray(self.matrix[self._check(source)])
        return self.row_batch(source).energy_J

    def column(self, target: int) -> FloatArray:
        """E(P_i, P_target) for every node i, shape (n,), in [J] (moves back to ``target``)."""
        if self.matrix is not None:
            return np.asarray(self.matrix[:, self._check(target)])
        return self._lookup("column", target).energy_J

    def clear(self) -> None:
        """Forget every cached row and column."""
        self._cache.clear()

    def cache_key(self) -> str:
        """A hash of everything the energies depend on: settings, motors, arm and nodes."""
        h = hashlib.sha256()
        h.update(repr(self.model.settings).encode())
        h.update(json.dumps(self.model.motors.to_dict(), sort_keys=True).encode())
        h.update(repr((self.model.robot, self.model.payload)).encode())
        if self.model.extra_payload_kg != 0.0 or self.model.link_mass_scale != 1.0:
            h.update(repr((self.model.extra_payload_kg, self.model.link_mass_scale)).encode())
        if self.model.arm != "irb4600":  # (the IRB 4600's keys stay as they were)
            h.update(f"arm={self.model.arm}".encode())
        h.update(np.ascontiguousarray(self.configurations).tobytes())
        return h.hexdigest()[:20]

    def cache_file(self, cache_dir: str | Path) -> Path:
        """The file of this matrix in ``cache_dir``: ``energy-<key>.cache``."""
        return cache_path(cache_dir, "energy", self.cache_key())

    def load_cached(self, cache_dir: str | Path) -> bool:
        """Serve rows from a matrix saved by :meth:`precompute`, if one exists for this key.

        The file must carry this key, the shape (n, n) and a matching checksum
        (:func:`etsearch.cachefile.read_cache`). A file that fails any check is never used: a
        :class:`~etsearch.errors.CacheWarning` says why, the file is removed and False is
        returned, so that the rows are computed (and :meth:`precompute` writes a good file).

        Returns:
            Whether the matrix was loaded.
        """
        path = self.cache_file(cache_dir)
        if not path.is_file():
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
    ) -> NDArray[np.float64]:
        """Compute (or load) the whole matrix E[i, j] and serve rows from it from now on.

        Args:
            cache_dir: Folder for ``energy-<key>.cache``; reused when present and valid (a
                corrupt or foreign file is reported and replaced). ``None``: no disk.
            progress: Called as ``progress(done, total)`` after each row.

        Returns:
            The matrix, shape (n, n), in [J].
        """
        if cache_dir is not None and self.load_cached(cache_dir) and self.matrix is not None:
            return self.matrix
        n = self.size
        out = np.empty((n, n))
        for i in range(n):
            with stage("energy"):
                out[i] = self.model.energies(self.configurations[i], self.configurations).energy_J
            if progress is not None:
                progress(i + 1, n)
        if cache_dir is not None:
            write_cache(
                self.cache_file(cache_dir),
                "energy",
                self.cache_key(),
                {"matrix": out},
                meta={"nodes": n, "what": "energy matrix E[i, j] in J"},
            )
        self.matrix = out
        return out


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
        self.base = base
        self.correction = correction

    def row(self, source: int) -> FloatArray:
        """θ E(P_source, P_j) for every node j, shape (n,), in [J]."""
        return self.base.row(source) * self.correction.scale

    def column(self, target: int) -> FloatArray:
        """θ E(P_i, P_target) for every node i, shape (n,), in [J]."""
        return self.base.column(target) * self.correction.scale
