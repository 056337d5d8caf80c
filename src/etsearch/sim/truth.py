"""The rendered ground truth: the true N at every realistic node (``etsearch truth``).

For ``noise.source: sensor`` nothing but the scene decides the noise, so the true N map has to be
rendered: the camera arm is put at every realistic node (statically, at its IK configuration),
the measured eye(s) are rendered, the auto-exposure runs and the sensor model gives the exact
expected σ of each frame without drawing noise (:meth:`etsearch.sim.frames.FrameTaker.expected`).
N_true = ⌈(σ_true / σ_target)²⌉ over the scenario's measured eye(s) and channel.

The map is cached on disk under a key of everything it depends on (scene, sensor, space, robot,
the bundled model files and :data:`TRUTH_VERSION`), so a scenario's truth is rendered once.
For ``noise.source: field`` the truth is the field itself and nothing is rendered.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from etsearch.assets import models_dir
from etsearch.cachefile import cache_path, read_cache, write_cache
from etsearch.choices import NoiseSource
from etsearch.config.scenario import Scenario
from etsearch.errors import CacheError, CacheWarning
from etsearch.files import atomic_write_bytes
from etsearch.sim.frames import FrameTaker, render_cell
from etsearch.vision.fields import NoiseField

__all__ = [
    "TRUTH_VERSION",
    "TruthMap",
    "TruthSummary",
    "compute_truth",
    "load_cached_truth",
    "local_minima",
    "truth_key",
]

FloatArray = NDArray[np.float64]

#: Bumped whenever the sensor model or the rendering of the truth changes (2: only the measured
#: eye(s) rendered, σ_true exact over every pixel instead of every second one).
TRUTH_VERSION = 3


@dataclass(frozen=True)
class TruthSummary:
    """The figures of a :class:`TruthMap` (``etsearch truth``'s ``truth.json``, a run's ``truth``).

    Attributes:
        source: Where the noise came from (``noise.source``).
        nodes: Realistic nodes of the map.
        sigma_min: Smallest true σ, in [DN] on the 0–255 scale; ``sigma_median``, ``sigma_max``
            likewise.
        N_min: Fewest frames needed; ``N_median``, ``N_max`` likewise.
        global_min_node: The node of the least N (ties: the least σ).
        global_min_position: Its position (X, Y, Z), in [m].
        gain_db_range: [min, max] sensor gain over the rendered eyes, in [dB] (NaN: none).
        interference_range: [min, max] interference σ, in [DN].
        key: The cache key of the map.
        local_minima: The nodes that are local minima of σ on the lattice, when a lattice step
            was given (otherwise left out of the JSON).
    """

    source: NoiseSource
    nodes: int
    sigma_min: float
    sigma_median: float
    sigma_max: float
    N_min: float
    N_median: float
    N_max: float
    global_min_node: int
    global_min_position: list[float]
    gain_db_range: list[float]
    interference_range: list[float]
    key: str
    local_minima: list[int] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The figures as plain JSON, in the order above (``local_minima`` only when known)."""
        out = asdict(self)
        if self.local_minima is None:
            del out["local_minima"]
        return out


@dataclass(frozen=True)
class TruthMap:
    """The true noise at every realistic node.

    Attributes:
        positions: Node positions, shape (n, 3), in [m].
        sigma: σ_true over the measured eye(s), shape (n,), in [DN] on the 0–255 scale.
        N: The frames a single frame of σ √(σ_true² + σ_floor²) needs under ``noise.n_rule``
            (:func:`etsearch.sim.node_frames.frames_for`; ⌈(σ_true / σ_target)²⌉ without a
            fixed pattern), shape (n,).
        sigma_left, sigma_right: σ_true per eye, shape (n,), in [DN]. Only the measured eye(s)
            (``noise.eye``) are rendered: an eye that is not measured has NaN here and in its
            gain and metered columns (``source: sensor``).
        gain_db_left, gain_db_right: The auto-exposure's analogue gain, shape (n,), in [dB]
            (zeros for ``source: field``).
        metered_left, metered_right: Metered mean rendered grey level, shape (n,), in [0, 1].
        interference: Interference σ at the camera, shape (n,), in [DN].
        source: ``"sensor"`` (rendered) or ``"field"``.
        key: The cache key.
        sigma_floor: The sensor's spatial floor over the measured eye(s), shape (n,), in [DN]
            (zeros without a fixed pattern; a map exported before it existed reads as zeros).
    """

    positions: FloatArray
    sigma: FloatArray
    N: FloatArray
    sigma_left: FloatArray
    sigma_right: FloatArray
    gain_db_left: FloatArray
    gain_db_right: FloatArray
    metered_left: FloatArray
    metered_right: FloatArray
    interference: FloatArray
    source: NoiseSource
    key: str
    sigma_floor: FloatArray | None = None

    _ARRAYS = (
        "positions",
        "sigma",
        "N",
        "sigma_left",
        "sigma_right",
        "gain_db_left",
        "gain_db_right",
        "metered_left",
        "metered_right",
        "interference",
    )

    def save(self, path: str | Path) -> Path:
        """Export the map to an ``.npz`` file (atomically, 0644 under umask 022).

        The export is for people and other tools (``etsearch truth --out``); the cache uses
        :meth:`write_cache`, whose file carries the key and a checksum.
        """
        arrays = {name: getattr(self, name) for name in self._ARRAYS}
        arrays["sigma_floor"] = self.floor
        buffer = io.BytesIO()
        np.savez(buffer, source=np.array(self.source), key=np.array(self.key), **arrays)
        return atomic_write_bytes(path, buffer.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> TruthMap:
        """Read a map exported by :meth:`save` (never unpickling anything).

        Raises:
            CacheError: The file cannot be read, lacks an array of the map, or its arrays do not
                have one value per node.
        """
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {name: np.asarray(z[name], dtype=float) for name in cls._ARRAYS}
                if "sigma_floor" in z.files:
                    arrays["sigma_floor"] = np.asarray(z["sigma_floor"], dtype=float)
                out = cls(**arrays, source=NoiseSource(str(z["source"])), key=str(z["key"]))
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
            raise CacheError(
                f"truth map {str(path)!r} cannot be read ({exc}); delete it to render again"
            ) from exc
        out._check_shapes(str(path))
        return out

    def _check_shapes(self, source: str) -> None:
        n = self.positions.shape[0] if self.positions.ndim == 2 else -1
        if self.positions.shape != (n, 3) or any(
            getattr(self, name).shape != (n,) for name in self._ARRAYS[1:]
        ):
            raise CacheError(f"truth map {source!r} has arrays of inconsistent shapes")
        if self.floor.shape != (n,):
            raise CacheError(f"truth map {source!r} has arrays of inconsistent shapes")

    @property
    def floor(self) -> FloatArray:
        """:attr:`sigma_floor`, zeros where it was not recorded, shape (n,), in [DN]."""
        if self.sigma_floor is None:
            return np.zeros(self.sigma.shape)
        return np.asarray(self.sigma_floor, dtype=float)

    def write_cache(self, path: str | Path) -> Path:
        """Write the map as a checksummed cache file under its key (:mod:`etsearch.cachefile`)."""
        arrays = {name: np.asarray(getattr(self, name), dtype=float) for name in self._ARRAYS}
        arrays["sigma_floor"] = self.floor
        meta = {"source": self.source, "nodes": int(self.sigma.size)}
        return write_cache(path, "truth", self.key, arrays, meta=meta)

    @classmethod
    def read_cache(cls, path: str | Path, key: str) -> TruthMap:
        """Read a map from a cache file written by :meth:`write_cache` for ``key``.

        Raises:
            CacheError: The file is not a valid cache file for ``key`` (missing, truncated,
                corrupt, foreign), or lacks an array of the map.
        """
        arrays, header = read_cache(path, "truth", key)
        missing = [name for name in cls._ARRAYS if name not in arrays]
        if missing:
            raise CacheError(f"cache file {str(path)!r} lacks the arrays {', '.join(missing)}")
        out = cls(
            **{name: arrays[name] for name in cls._ARRAYS},
            source=NoiseSource(str(header.meta.get("source", NoiseSource.SENSOR))),
            key=header.key,
            sigma_floor=arrays.get("sigma_floor"),
        )
        out._check_shapes(str(path))
        return out

    def summary(self, lattice_step: float | None = None) -> TruthSummary:
        """The figures of the map (the local minima too when ``lattice_step``, in [m], is given)."""
        i = int(np.argmin(self.N + 1e-9 * self.sigma))
        minima = None
        if lattice_step is not None:
            minima = [int(m) for m in local_minima(self.positions, self.sigma, lattice_step)]
        return TruthSummary(
            source=self.source,
            nodes=int(self.sigma.size),
            sigma_min=float(self.sigma.min()),
            sigma_median=float(np.median(self.sigma)),
            sigma_max=float(self.sigma.max()),
            N_min=float(self.N.min()),
            N_median=float(np.median(self.N)),
            N_max=float(self.N.max()),
            global_min_node=i,
            global_min_position=self.positions[i].tolist(),
            gain_db_range=_measured_range(self.gain_db_left, self.gain_db_right),
            interference_range=[float(self.interference.min()), float(self.interference.max())],
            key=self.key,
            local_minima=minima,
        )


def _measured_range(*columns: FloatArray) -> list[float]:
    """[min, max] over the columns' finite values (an eye that was not rendered is NaN)."""
    values = np.concatenate(columns)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return [math.nan, math.nan]
    return [float(values.min()), float(values.max())]


def local_minima(positions: FloatArray, values: FloatArray, step: float) -> NDArray[np.int64]:
    """Nodes whose value is below that of every lattice neighbour (26-neighbourhood).

    Args:
        positions: Node positions on a lattice of spacing ``step``, shape (n, 3), in [m].
        values: A value per node, shape (n,).
        step: The lattice spacing, in [m].

    Returns:
        Indices of the strict local minima, sorted by value.
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(positions)
    neighbours = tree.query_ball_point(positions, r=step * np.sqrt(3.0) * 1.01)
    minima = [
        i
        for i, nb in enumerate(neighbours)
        if all(values[i] < values[j] for j in nb if j != i) and len(nb) > 1
    ]
    return np.array(sorted(minima, key=lambda i: values[i]), dtype=np.int64)


#: Noise fields the rendered truth does not depend on (the truth is the full-resolution
#: frame's, whatever the estimator reads; the per-node precision is not part of it).
_NOT_IN_TRUTH = frozenset({"estimator_noise", "estimator_scale", "node_precision"})


def truth_key(scenario: Scenario) -> str:
    """A key of everything the rendered truth depends on."""
    dump = scenario.model_dump(mode="json")
    relevant = {
        "version": TRUTH_VERSION,
        "robot": dump["robot"],
        "space": dump["space"],
        "scene": dump["scene"],
        "noise": {k: v for k, v in dump["noise"].items() if k not in _NOT_IN_TRUTH},
        "mismatch": dump["simulation"]["mismatch"],  # the camera's extra payload is rendered
    }
    h = hashlib.sha256(json.dumps(relevant, sort_keys=True).encode())
    for path in sorted(models_dir().glob("*.xml")):
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def compute_truth(
    scenario: Scenario,
    positions: FloatArray,
    configurations: FloatArray,
    *,
    field: NoiseField | None = None,
    cache_dir: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    stride: int = 1,
) -> TruthMap:
    """The true N map of a scenario over its realistic nodes.

    Args:
        scenario: The scenario.
        positions: Realistic node positions, shape (n, 3), in [m].
        configurations: Their joint configurations, shape (n, n_joints), in [rad].
        field: The analytic field (``noise.source: field``; the truth is then the field).
        cache_dir: Where cached maps live (``truth-<key>.cache``); None disables the cache. A
            cached map that fails its checks (corrupt, truncated, another key, other nodes) is
            reported as a :class:`~etsearch.errors.CacheWarning`, rendered again and replaced.
        progress: Called as ``progress(done, total)`` while rendering.
        stride: The sensor's per-pixel variance is evaluated on every ``stride``-th pixel
            (default 1: every pixel, exactly, from each frame's histogram).

    Returns:
        The map.
    """
    n = positions.shape[0]
    key = truth_key(scenario)
    if scenario.noise.source == NoiseSource.FIELD:
        if field is None:
            raise ValueError("noise.source is 'field': pass the field")
        sigma = np.asarray(field.sigma(positions), dtype=float)
        zeros = np.zeros(n)
        return TruthMap(
            positions=np.asarray(positions, dtype=float),
            sigma=sigma,
            N=(sigma / scenario.noise.sigma_target) ** 2,
            sigma_left=sigma,
            sigma_right=sigma,
            gain_db_left=zeros,
            gain_db_right=zeros,
            metered_left=zeros,
            metered_right=zeros,
            interference=zeros,
            source=NoiseSource.FIELD,
            key=key,
        )
    cache = None if cache_dir is None else cache_path(cache_dir, "truth", key)
    if cache is not None and cache.exists():
        cached = load_cached_truth(cache, key, positions)
        if cached is not None:
            return cached
    a = _render_columns(scenario, configurations, progress, stride)
    truth = TruthMap(
        positions=np.asarray(positions, dtype=float),
        sigma=a["s"],
        N=a["N"],
        sigma_left=a["sl"],
        sigma_right=a["sr"],
        gain_db_left=a["gl"],
        gain_db_right=a["gr"],
        metered_left=a["ml"],
        metered_right=a["mr"],
        interference=a["i"],
        source=NoiseSource.SENSOR,
        key=key,
        sigma_floor=a["f"],
    )
    if cache is not None:
        try:
            truth.write_cache(cache)
        except CacheError as exc:  # a folder in its place, a full disk: rendered, not kept
            warnings.warn(f"{exc}; the truth map is not cached", CacheWarning, stacklevel=2)
    return truth


def _render_columns(
    scenario: Scenario,
    configurations: FloatArray,
    progress: Callable[[int, int], None] | None,
    stride: int,
) -> dict[str, FloatArray]:
    """The rendered truth's columns, shape (n,) each, keyed as :func:`compute_truth` reads them.

    ``s{l,r}``: σ_true per eye; ``g{l,r}``: gain [dB]; ``m{l,r}``: metered level; ``i``: the
    interference; ``s``: σ_true over the measured eye(s); ``f``: σ_floor; ``N``: the frames.
    """
    n = configurations.shape[0]
    cell = render_cell(scenario)
    data = mujoco.MjData(cell.model)
    taker = FrameTaker(scenario, cell.model)
    eyes = taker.eyes  # only the measured eye(s) are rendered; the other's columns are NaN
    cols: dict[str, list[float]] = {
        k: [] for k in ("sl", "sr", "gl", "gr", "ml", "mr", "i", "s", "N", "f")
    }
    try:
        for k in range(n):
            cell.reset(data, configurations[k])
            sig, exp, floors = taker.expected(data, stride=stride)
            s = taker.combined(sig)
            floor = taker.combined(floors) if floors else 0.0
            for eye, tag in (("left", "l"), ("right", "r")):
                measured = eye in sig
                cols["s" + tag].append(sig[eye] if measured else np.nan)
                cols["g" + tag].append(exp[eye].gain_db if measured else np.nan)
                cols["m" + tag].append(exp[eye].metered if measured else np.nan)
            cols["i"].append(exp[eyes[0]].interference_sigma)
            cols["s"].append(s)
            cols["f"].append(floor)
            cols["N"].append(taker.frames_for(math.hypot(s, floor), floor).N)
            if progress is not None:
                progress(k + 1, n)
    finally:
        taker.close()
    return {k: np.asarray(v, dtype=float) for k, v in cols.items()}


def load_cached_truth(path: Path, key: str, positions: FloatArray) -> TruthMap | None:
    """The cached map at ``path`` if it is valid for ``key`` and these node positions.

    A file that fails any check is reported as a :class:`~etsearch.errors.CacheWarning` and
    None is returned (the caller renders the map again).

    Args:
        path: The cache file.
        key: The expected :func:`truth_key`.
        positions: The node positions the map must cover, shape (n, 3), in [m].
    """
    try:
        cached = TruthMap.read_cache(path, key)
        if cached.positions.shape != positions.shape or not np.allclose(
            cached.positions, positions
        ):
            raise CacheError(f"cache file {str(path)!r} holds a map of other nodes")
        if not (np.isfinite(cached.N).all() and (cached.N > 0).all()):
            raise CacheError(f"cache file {str(path)!r} holds non-positive or non-finite N")
    except CacheError as exc:
        warnings.warn(f"{exc}; rendering the truth map again", CacheWarning, stacklevel=2)
        return None
    return cached
