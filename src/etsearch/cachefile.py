r"""Cache files that cannot lie: every file names its key and carries a checksum of its data.

The energy matrix (:mod:`etsearch.dynamics.energy_rows`) and the rendered truth map
(:mod:`etsearch.sim.truth`) are cached on disk in one format::

    ETSEARCH-CACHE 1\\n
    {"kind": "energy", "key": "...", "created": ..., "arrays": [...], "meta": {...},
     "payload_bytes": ..., "sha256": "..."}\\n
    <the arrays' bytes, C order, one after the other>

The header (one JSON line) gives each array's name, dtype, shape, offset and size, the key the
data was computed for and the SHA-256 of the payload. :func:`read_cache` checks all of it: the
magic line, the header, the kind and the key asked for, that the file is exactly as long as the
header says, and the checksum. A truncated, zeroed, garbage or foreign file (another scenario's
key under this name) is a :class:`~etsearch.errors.CacheError` in one line; the callers report
it as a :class:`~etsearch.errors.CacheWarning` and compute the data again. Files are written
atomically (:func:`etsearch.files.atomic_write_bytes`), so two processes filling one cache leave
one whole file, readable by others (0644 under umask 022).

Nothing is unpickled: the payload is read with :func:`numpy.frombuffer` of plain dtypes.

A base module: it imports only :mod:`etsearch.errors` and :mod:`etsearch.files`.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from etsearch.errors import ArgumentError, CacheError, FileError
from etsearch.files import atomic_write_bytes, open_regular, read_regular_bytes

__all__ = [
    "CACHE_KINDS",
    "CACHE_MAGIC",
    "CACHE_SUFFIX",
    "MAX_CACHE_BYTES",
    "CacheEntry",
    "CacheHeader",
    "cache_path",
    "clean_cache",
    "list_cache",
    "read_cache",
    "read_header",
    "write_cache",
]

#: First line of every cache file (the trailing number is the format version).
CACHE_MAGIC = b"ETSEARCH-CACHE 1\n"

#: Suffix of cache files: ``<kind>-<key>.cache``.
CACHE_SUFFIX = ".cache"

#: The kinds of cached data: the energy matrix and the rendered truth map.
CACHE_KINDS = ("energy", "truth")

#: Largest cache file read, in [bytes]: 4 GiB, the energy matrix of about 23 000 nodes (the
#: paper grid's is 38 MB). A larger file, like one that is not a regular file (a FIFO, a
#: device, a folder), is refused before it is read.
MAX_CACHE_BYTES = 1 << 32

#: Longest header line read, in [bytes] (a header is a few hundred bytes).
_MAX_HEADER = 1 << 20

#: dtypes a cache may hold (no object arrays, so nothing is ever unpickled).
_DTYPES = frozenset({"<f8", "<f4", "<i8", "<i4", "|b1", "|u1"})


@dataclass(frozen=True)
class CacheHeader:
    """What a cache file says about itself (:func:`read_header`).

    Attributes:
        path: The file.
        kind: ``"energy"`` or ``"truth"``.
        key: The key the data was computed for (a hash of everything it depends on).
        created: When it was written, in [s] since the epoch.
        arrays: Per array: ``name``, ``dtype``, ``shape``, ``offset`` and ``nbytes``.
        meta: Free JSON metadata (the scenario name, the node count, ...).
        payload_bytes: Size of the data after the header, in [bytes].
        sha256: Checksum of the payload.
        header_bytes: Size of the magic line and the header, in [bytes].
    """

    path: Path
    kind: str
    key: str
    created: float
    arrays: tuple[dict[str, Any], ...]
    meta: dict[str, Any]
    payload_bytes: int
    sha256: str
    header_bytes: int

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view (``etsearch cache info --json`` entries build on it)."""
        return {
            "path": str(self.path),
            "kind": self.kind,
            "key": self.key,
            "created": self.created,
            "arrays": [dict(a) for a in self.arrays],
            "meta": dict(self.meta),
            "payload_bytes": self.payload_bytes,
            "sha256": self.sha256,
        }


def cache_path(cache_dir: str | Path, kind: str, key: str) -> Path:
    """``cache_dir/<kind>-<key>.cache``."""
    return Path(cache_dir) / f"{kind}-{key}{CACHE_SUFFIX}"


def write_cache(
    path: str | Path,
    kind: str,
    key: str,
    arrays: dict[str, NDArray[Any]],
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write ``arrays`` under ``key`` into one checksummed cache file, atomically.

    Args:
        path: The file (usually :func:`cache_path`).
        kind: One of :data:`CACHE_KINDS`.
        key: The key the data belongs to.
        arrays: Name -> array; stored little-endian in C order.
        meta: JSON-serialisable metadata.

    Returns:
        The path.
    """
    if kind not in CACHE_KINDS:
        raise ValueError(f"cache kind {kind!r}; expected one of {CACHE_KINDS}")
    blobs: list[bytes] = []
    table: list[dict[str, Any]] = []
    offset = 0
    for name, value in arrays.items():
        a = np.ascontiguousarray(value)
        a = a.astype(a.dtype.newbyteorder("<")) if a.dtype.byteorder == ">" else a
        dtype = a.dtype.str
        if dtype not in _DTYPES:
            raise ValueError(f"cache array {name!r} has dtype {dtype}; allowed: {sorted(_DTYPES)}")
        blob = a.tobytes()
        table.append(
            {
                "name": name,
                "dtype": dtype,
                "shape": list(a.shape),
                "offset": offset,
                "nbytes": len(blob),
            }
        )
        blobs.append(blob)
        offset += len(blob)
    payload = b"".join(blobs)
    header = {
        "kind": kind,
        "key": key,
        "created": time.time(),
        "arrays": table,
        "meta": meta or {},
        "payload_bytes": len(payload),
        "sha256": hashlib.sha256(payload).hexdigest(),
    }
    line = json.dumps(header, sort_keys=True).encode("utf-8") + b"\n"
    try:
        return atomic_write_bytes(path, CACHE_MAGIC + line + payload)
    except OSError as exc:
        raise _bad(Path(path), f"cannot be written ({exc.strerror or exc})") from exc


def _bad(path: Path, why: str) -> CacheError:
    return CacheError(f"cache file {str(path)!r} {why}")


def _spec(entry: Any) -> dict[str, Any]:
    """One array's entry of a header, with its types checked (KeyError/TypeError/ValueError)."""
    return {
        "name": str(entry["name"]),
        "dtype": str(entry["dtype"]),
        "shape": [int(s) for s in entry["shape"]],
        "offset": int(entry["offset"]),
        "nbytes": int(entry["nbytes"]),
    }


def read_header(path: str | Path) -> CacheHeader:
    """Read and check the header of a cache file, not its data.

    Raises:
        CacheError: The file cannot be read, is not a cache file, or its header is malformed
            or disagrees with the file's size.
    """
    path = Path(path)
    try:
        fd, size = open_regular(path, MAX_CACHE_BYTES, "cache file")
    except FileError as exc:
        raise CacheError(str(exc)) from exc
    try:
        with os.fdopen(fd, "rb") as fh:
            magic = fh.read(len(CACHE_MAGIC))
            line = fh.readline(_MAX_HEADER)
    except OSError as exc:
        raise _bad(path, f"cannot be read ({exc.strerror or exc})") from exc
    return _parse_header(path, magic, line, size)


def _parse_header(path: Path, magic: bytes, line: bytes, size: int) -> CacheHeader:
    """Check the magic line and the header line of a file of ``size`` bytes."""
    if magic != CACHE_MAGIC:
        raise _bad(path, "is not an etsearch cache file (no ETSEARCH-CACHE header)")
    if not line.endswith(b"\n"):
        raise _bad(path, "has a truncated header")
    try:
        h = json.loads(line)
        arrays = tuple(_spec(a) for a in h["arrays"])
        header = CacheHeader(
            path=path,
            kind=str(h["kind"]),
            key=str(h["key"]),
            created=float(h["created"]),
            arrays=arrays,
            meta=dict(h["meta"]),
            payload_bytes=int(h["payload_bytes"]),
            sha256=str(h["sha256"]),
            header_bytes=len(CACHE_MAGIC) + len(line),
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise _bad(path, f"has a malformed header ({type(exc).__name__}: {exc})") from exc
    expected = header.header_bytes + header.payload_bytes
    if size != expected:
        raise _bad(path, f"is {size} bytes long; its header says {expected} (truncated?)")
    for a in arrays:
        if a["dtype"] not in _DTYPES:
            raise _bad(path, f"holds array {a['name']!r} of dtype {a['dtype']!r}")
        count = int(np.prod(a["shape"], dtype=np.int64))
        if count * np.dtype(a["dtype"]).itemsize != a["nbytes"] or min(a["shape"], default=0) < 0:
            raise _bad(path, f"has an array {a['name']!r} whose shape and size disagree")
        if a["offset"] < 0 or a["offset"] + a["nbytes"] > header.payload_bytes:
            raise _bad(path, f"has an array {a['name']!r} outside its data")
    return header


def read_cache(
    path: str | Path, kind: str, key: str
) -> tuple[dict[str, NDArray[Any]], CacheHeader]:
    """Read a cache file written by :func:`write_cache` and check that it is what was asked for.

    The file is read whole through one open file, so a writer replacing it meanwhile (another
    process filling the same cache) is never seen half old, half new.

    Args:
        path: The file.
        kind: The kind expected.
        key: The key expected; a file written for another key is refused.

    Returns:
        ``(arrays, header)``; the arrays are read-only.

    Raises:
        CacheError: The file is missing, unreadable, not a regular file (a FIFO, a device, a
            folder), larger than :data:`MAX_CACHE_BYTES`, not a cache file, truncated, of
            another kind or key, or its checksum does not match its data.
    """
    path = Path(path)
    try:
        data = read_regular_bytes(path, MAX_CACHE_BYTES, "cache file")
    except FileError as exc:
        raise CacheError(str(exc)) from exc
    end = data.find(b"\n", len(CACHE_MAGIC), len(CACHE_MAGIC) + _MAX_HEADER)
    line = data[len(CACHE_MAGIC) : end + 1] if end >= 0 else data[len(CACHE_MAGIC) :][:_MAX_HEADER]
    header = _parse_header(path, data[: len(CACHE_MAGIC)], line, len(data))
    if header.kind != kind:
        raise _bad(path, f"holds {header.kind!r} data, not {kind!r}")
    if header.key != key:
        raise _bad(path, f"was written for key {header.key!r}, not {key!r} (a foreign file)")
    payload = memoryview(data)[header.header_bytes :]
    if hashlib.sha256(payload).hexdigest() != header.sha256:
        raise _bad(path, "fails its checksum (corrupt data)")
    arrays = {
        a["name"]: np.frombuffer(
            payload,
            dtype=np.dtype(a["dtype"]),
            count=int(np.prod(a["shape"], dtype=np.int64)),
            offset=a["offset"],
        ).reshape(a["shape"])
        for a in header.arrays
    }
    return arrays, header


@dataclass(frozen=True)
class CacheEntry:
    """One file in a cache folder (:func:`list_cache`).

    Attributes:
        path: The file.
        kind: ``"energy"``, ``"truth"``, ``"legacy"`` (an ``.npy``/``.npz`` cache of etsearch
            before the checksummed format, never read again) or ``"temporary"`` (a write that
            did not finish).
        key: The key its header names ("" when there is no valid header).
        status: ``"ok"`` (header valid; the checksum is verified when the file is used),
            ``"corrupt"`` (the header or the size is wrong), ``"legacy"`` or ``"temporary"``.
        size_bytes: Size, in [bytes].
        age_s: Time since it was last written, in [s].
        meta: The header's metadata (``{}`` without a valid header).
        problem: What is wrong with a corrupt file ("" otherwise).
    """

    path: Path
    kind: str
    key: str
    status: str
    size_bytes: int
    age_s: float
    meta: dict[str, Any]
    problem: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view (an entry of ``etsearch cache info --json``)."""
        return {
            "path": str(self.path),
            "kind": self.kind,
            "key": self.key,
            "status": self.status,
            "size_bytes": self.size_bytes,
            "age_s": self.age_s,
            "meta": dict(self.meta),
            "problem": self.problem,
        }


#: The temporary name of an unfinished cache write (:func:`etsearch.files.temporary_name`).
_TEMPORARY = re.compile(r"\.(?:energy|truth)-[A-Za-z0-9_.-]+\.cache\.[0-9]+\.[0-9a-f]{12}\.tmp")
#: The names of the ``.npy``/``.npz`` caches of etsearch before this format.
_LEGACY = re.compile(r"(?:energy-[A-Za-z0-9_-]+\.npy|truth-[A-Za-z0-9_-]+\.npz)")
#: What a legacy file starts with: NumPy's ``.npy`` magic, a zip archive's (``.npz``).
_LEGACY_MAGIC = {".npy": b"\x93NUMPY", ".npz": b"PK\x03\x04"}


def _head(path: Path, count: int) -> bytes | None:
    """The first ``count`` bytes of a regular file; None when it is not one or cannot be read."""
    try:
        fd, _ = open_regular(path, MAX_CACHE_BYTES, "cache file")
    except FileError:
        return None
    try:
        return os.read(fd, count)
    except OSError:
        return None
    finally:
        os.close(fd)


def _classify(path: Path, now: float) -> CacheEntry | None:
    """The entry of an etsearch file; None for anything else (it is never listed or removed).

    A file is etsearch's only when its contents say so, not its name alone: a cache file starts
    with :data:`CACHE_MAGIC` (a file that does but whose header is bad is ``corrupt``), a
    temporary file has the exact name of an unfinished write and is empty or starts with the
    magic, a legacy file starts with NumPy's or zip's magic.
    """
    try:
        info = path.lstat()
    except OSError:
        return None  # removed meanwhile
    if not stat.S_ISREG(info.st_mode):
        return None  # symlinks, folders, FIFOs, devices: never ours to list or remove
    age = max(0.0, now - info.st_mtime)
    name = path.name
    if _TEMPORARY.fullmatch(name):
        head = _head(path, len(CACHE_MAGIC))
        if head is None or (head and head != CACHE_MAGIC[: len(head)]):
            return None
        return CacheEntry(path, "temporary", "", "temporary", info.st_size, age, {})
    if name.endswith(CACHE_SUFFIX):
        if _head(path, len(CACHE_MAGIC)) != CACHE_MAGIC:
            return None  # another program's .cache file
        try:
            h = read_header(path)
        except CacheError as exc:
            kind = name.split("-", 1)[0] if "-" in name else "unknown"
            return CacheEntry(path, kind, "", "corrupt", info.st_size, age, {}, str(exc))
        return CacheEntry(path, h.kind, h.key, "ok", info.st_size, age, dict(h.meta))
    if _LEGACY.fullmatch(name):
        magic = _LEGACY_MAGIC[path.suffix]
        if _head(path, len(magic)) != magic:
            return None
        key = name.split("-", 1)[1].rsplit(".", 1)[0]
        return CacheEntry(path, "legacy", key, "legacy", info.st_size, age, {})
    return None


def list_cache(cache_dir: str | Path, *, now: float | None = None) -> list[CacheEntry]:
    """Every etsearch file in ``cache_dir``, sorted by name; other files are left out.

    A file is etsearch's when its contents say so (see :func:`_classify`): another program's
    ``notes.cache`` or ``.tmp`` file, a symlink or a folder is never listed, so never cleaned.

    Args:
        cache_dir: The cache folder (missing: no entries).
        now: The time ages are measured from, in [s] since the epoch (default: now).
    """
    folder = Path(cache_dir)
    if not folder.is_dir():
        return []
    t = time.time() if now is None else now
    entries = (_classify(p, t) for p in sorted(folder.iterdir()))
    return [e for e in entries if e is not None]


def clean_cache(
    cache_dir: str | Path, *, older_than_s: float = 0.0, now: float | None = None
) -> list[CacheEntry]:
    """Delete the etsearch files of ``cache_dir`` last written more than ``older_than_s`` ago.

    Temporary files of a write still in progress (younger than a minute) are kept.

    Args:
        cache_dir: The cache folder.
        older_than_s: Minimum age of a deleted file, in [s], >= 0 (0: every file).
        now: The time ages are measured from, in [s] since the epoch (default: now).

    Returns:
        The entries deleted.
    """
    if not older_than_s >= 0.0:
        raise ArgumentError(f"older_than_s = {older_than_s} s; need a number >= 0")
    removed = []
    for entry in list_cache(cache_dir, now=now):
        if entry.age_s < older_than_s or (entry.status == "temporary" and entry.age_s < 60.0):
            continue
        try:
            entry.path.unlink()
        except FileNotFoundError:
            continue
        removed.append(entry)
    return removed
