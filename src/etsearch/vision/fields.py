"""Spatial noise fields σ(p): how noisy one frame is with the camera's optical centre at p.

A field maps optical-centre positions (visual-system frame, [m]) to the single-frame noise
standard deviation σ in image-intensity units. A node then needs N = (σ / σ_target)² frames
(section 3 of the paper). Three kinds are declared in scenarios:

* ``two_minimum``: the paper's Figure 22 setting, a base level with two Gaussian wells, the
  deeper one the global minimum; the wells can be jittered by the seed;
* ``gaussians``: any sum of Gaussian wells (negative amplitude) and bumps (positive);
* ``grid``: values on a regular 3-D grid, interpolated trilinearly (``scipy``).

Every field is floored at a small positive σ so N stays positive.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.errors import EtsearchError, ScenarioError
from etsearch.limits import MAX_FIELD_BYTES

__all__ = [
    "SIGMA_FLOOR",
    "GaussianMixtureField",
    "GridField",
    "NodeField",
    "NoiseField",
    "load_grid_field",
]

FloatArray = NDArray[np.float64]

#: Smallest σ a field returns, in intensity units.
SIGMA_FLOOR = 1e-3


class NoiseField(Protocol):
    """Anything that gives σ at positions."""

    def sigma(self, positions: ArrayLike) -> FloatArray:
        """Single-frame noise σ at positions of shape (n, 3), in [m]; shape (n,)."""
        ...


@dataclass(frozen=True)
class GaussianMixtureField:
    """σ(p) = base + Σ_k a_k exp(−|p − c_k|² / (2 w_k²)), floored at :data:`SIGMA_FLOOR`.

    Attributes:
        base: Level far from every term, in intensity units.
        centers: Term centres, shape (k, 3), in [m].
        amplitudes: Term amplitudes, shape (k,), in intensity units (negative: a well).
        widths: Term standard deviations, shape (k,), in [m].
    """

    base: float
    centers: FloatArray
    amplitudes: FloatArray
    widths: FloatArray

    def sigma(self, positions: ArrayLike) -> FloatArray:
        """σ at positions, shape (n, 3) in [m] -> (n,)."""
        p = np.atleast_2d(np.asarray(positions, dtype=float))
        out = np.full(p.shape[0], float(self.base))
        for c, a, w in zip(self.centers, self.amplitudes, self.widths, strict=True):
            d2 = np.sum((p - c) ** 2, axis=1)
            out += a * np.exp(-0.5 * d2 / (w * w))
        return np.maximum(out, SIGMA_FLOOR)


@dataclass(frozen=True)
class GridField:
    """σ given on a regular grid, interpolated trilinearly; outside the grid, the nearest edge.

    Attributes:
        x, y, z: Strictly increasing grid coordinates, in [m].
        values: σ on the grid, shape (len(x), len(y), len(z)).
    """

    x: FloatArray
    y: FloatArray
    z: FloatArray
    values: FloatArray

    def __post_init__(self) -> None:
        shape = (len(self.x), len(self.y), len(self.z))
        if np.shape(self.values) != shape:
            raise ScenarioError(
                f"noise.field grid values have shape {np.shape(self.values)}, expected {shape}",
                field="noise.field",
            )
        for name in ("x", "y", "z"):
            axis = np.asarray(getattr(self, name))
            if axis.size < 2 or not np.all(np.diff(axis) > 0):
                raise ScenarioError(
                    f"noise.field grid axis {name} must hold >= 2 strictly increasing values",
                    field="noise.field",
                )
        if not np.all(np.isfinite(self.values)) or np.any(np.asarray(self.values) <= 0):
            raise ScenarioError(
                "noise.field grid values must be finite and > 0", field="noise.field"
            )

    def sigma(self, positions: ArrayLike) -> FloatArray:
        """σ at positions, shape (n, 3) in [m] -> (n,)."""
        p = np.atleast_2d(np.asarray(positions, dtype=float)).copy()
        for k, axis in enumerate((self.x, self.y, self.z)):
            p[:, k] = np.clip(p[:, k], axis[0], axis[-1])
        from scipy.interpolate import RegularGridInterpolator  # 0.34 s of CPU to import

        interp = RegularGridInterpolator((self.x, self.y, self.z), self.values, method="linear")
        return np.maximum(interp(p), SIGMA_FLOOR)


def _npz_spec(data: Any, name: str) -> tuple[tuple[int, ...], np.dtype[Any]]:
    """Shape and dtype of one ``.npy`` member of an open ``.npz``, read from its header only."""
    with data.zip.open(f"{name}.npy") as member:
        version = np.lib.format.read_magic(member)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(member)
        else:
            shape, _, dtype = np.lib.format.read_array_header_2_0(member)
    return tuple(shape), np.dtype(dtype)


def load_grid_field(path: str | Path) -> GridField:
    """Read a grid field from an ``.npz`` file with arrays ``x``, ``y``, ``z`` and ``sigma``.

    Each array's header is read before its data: the arrays must be plain numbers (no structured
    or object dtype) and hold at most :data:`etsearch.limits.MAX_FIELD_BYTES` together once
    loaded, so a small compressed file cannot expand to gigabytes.

    Raises:
        ScenarioError: The file is missing, not a regular file, lacks an array, or holds an array
            that is not plain numbers.
        LimitError: The arrays hold more than the limit once loaded.
    """
    path = Path(path)
    where = f"noise.field.file {str(path)!r}"
    if not path.is_file():
        raise ScenarioError(f"{where}: file not found", field="noise.field")
    names = ("x", "y", "z", "sigma")
    try:
        with np.load(path, allow_pickle=False) as data:
            specs = {k: _npz_spec(data, k) for k in names}
            for k, (_, dtype) in specs.items():
                if dtype.kind not in "iuf" or dtype.fields is not None:
                    raise ScenarioError(
                        f"{where}: array {k} has dtype {dtype}; give plain integers or floats",
                        field="noise.field",
                    )
            loaded = sum(8 * int(np.prod(shape, dtype=np.int64)) for shape, _ in specs.values())
            MAX_FIELD_BYTES.check(loaded, where)
            arrays = {k: np.asarray(data[k], dtype=float) for k in names}
    except EtsearchError:
        raise
    except KeyError as exc:
        raise ScenarioError(
            f"{where} needs arrays x, y, z and sigma: missing {exc}", field="noise.field"
        ) from exc
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ScenarioError(
            f"{where} is not a readable .npz file: {exc}", field="noise.field"
        ) from exc
    return GridField(arrays["x"], arrays["y"], arrays["z"], arrays["sigma"])


@dataclass(frozen=True)
class NodeField:
    """σ given at the nodes themselves (a rendered truth map); elsewhere, the nearest node's σ.

    Attributes:
        positions: Node positions, shape (n, 3), in [m].
        values: σ at each node, shape (n,).
    """

    positions: FloatArray
    values: FloatArray

    def __post_init__(self) -> None:
        if np.shape(self.values) != (np.shape(self.positions)[0],):
            raise ScenarioError(
                f"a node field needs one σ per node: {np.shape(self.values)[0]} values for "
                f"{np.shape(self.positions)[0]} nodes",
                field="noise",
            )

    def sigma(self, positions: ArrayLike) -> FloatArray:
        """σ at positions, shape (n, 3) in [m] -> (n,): the nearest node's value."""
        from scipy.spatial import cKDTree

        p = np.atleast_2d(np.asarray(positions, dtype=float))
        _, idx = cKDTree(self.positions).query(p)
        return np.maximum(np.asarray(self.values, dtype=float)[idx], SIGMA_FLOOR)
