"""The scenario, sweep and suite files that ship with etsearch, found by name.

The YAML files under the repository's ``scenarios/`` folder are force-included in the wheel
(:func:`etsearch.assets.scenarios_dir`), so after ``pip install`` a user can write
``etsearch run paper`` or ``etsearch sweep fig22_e_threshold`` from any folder. A reference that
names an existing file always wins over a bundled name, so a local ``paper.yaml`` is never
shadowed.

Kinds are told apart by their top-level keys: a *sweep* has ``vary``, a *suite* has
``scenarios``, anything else is a *scenario*.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

import yaml

from etsearch.assets import scenarios_dir
from etsearch.errors import ScenarioError

__all__ = [
    "BundledFile",
    "FileKind",
    "bundled_files",
    "bundled_name",
    "not_found_hint",
    "resolve_file",
]


class FileKind(StrEnum):
    """What a bundled YAML file describes."""

    SCENARIO = "scenario"
    SWEEP = "sweep"
    SUITE = "suite"


@dataclass(frozen=True)
class BundledFile:
    """One YAML file shipped with etsearch.

    Attributes:
        name: The name it is found by (the file's stem, e.g. ``"paper"``).
        kind: Scenario, sweep or suite.
        path: Absolute path of the file in the installed package or the checkout.
        description: The file's ``description`` (or its first comment line), one line.
    """

    name: str
    kind: FileKind
    path: Path
    description: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form, as ``etsearch scenarios --json`` prints it."""
        return {
            "name": self.name,
            "kind": self.kind.value,
            "path": str(self.path),
            "description": self.description,
        }


def _first_comment(text: str) -> str:
    """The first sentence of the file's leading comment block."""
    lines: list[str] = []
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped.startswith("#"):
            break
        lines.append(stripped.lstrip("#").strip())
    block = " ".join(" ".join(lines).split())
    end = block.find(". ")
    return block if end < 0 else block[: end + 1]


def _describe(path: Path) -> BundledFile:
    text = path.read_text(encoding="utf-8")
    data = yaml.safe_load(text)
    if not isinstance(data, dict):
        data = {}
    if "vary" in data:
        kind = FileKind.SWEEP
    elif "scenarios" in data:
        kind = FileKind.SUITE
    else:
        kind = FileKind.SCENARIO
    description = data.get("description")
    if not isinstance(description, str) or not description.strip():
        description = _first_comment(text)
    return BundledFile(path.stem, kind, path.resolve(), " ".join(description.split()))


def bundled_files(kind: FileKind | None = None) -> list[BundledFile]:
    """Every bundled YAML file (of ``kind``, when given), sorted by kind then name.

    Names are unique across kinds (a test checks it), so one name identifies one file.
    """
    root = scenarios_dir()
    paths = sorted(root.glob("*.yaml")) + sorted((root / "sweeps").glob("*.yaml"))
    files = [_describe(p) for p in paths]
    if kind is not None:
        files = [f for f in files if f.kind is kind]
    order = list(FileKind)
    return sorted(files, key=lambda f: (order.index(f.kind), f.name))


def resolve_file(ref: str | Path, kind: FileKind) -> Path:
    """The file ``ref`` refers to: an existing path, else a bundled file of ``kind`` by name.

    Args:
        ref: A path (absolute or relative to the working directory), or the name of a bundled
            file with or without ``.yaml`` (``"paper"``, ``"fig22_e_threshold.yaml"``).
        kind: What the caller expects; a bundled name of another kind is refused.

    Returns:
        The path to read. A ``ref`` that is neither an existing path nor a bundled name is
        returned unchanged, so the caller reports "not found" with the user's spelling.

    Raises:
        ScenarioError: ``ref`` names a bundled file of another kind (say, a sweep given to
            ``run``).
    """
    path = Path(ref)
    if path.exists() or len(path.parts) != 1:
        return path
    stem = path.name.removesuffix(".yaml").removesuffix(".yml")
    for bundled in bundled_files():
        if bundled.name == stem:
            if bundled.kind is not kind:
                raise ScenarioError(
                    f"{ref}: the bundled {stem!r} is a {bundled.kind.value} file, not a "
                    f"{kind.value}; see 'etsearch scenarios'"
                )
            return bundled.path
    return path


def not_found_hint(kind: FileKind, ref: str | Path | None = None) -> str:
    """The sentence a "not found" error ends with: the bundled names of ``kind``.

    Args:
        kind: The kind of file that was looked for.
        ref: What the user wrote; when its name is close to a bundled name of ``kind``
            (difflib's ratio ≥ 0.6: ``papr``, ``ur5cell``, ``paper_fig22.yml``), the sentence
            starts with "did you mean" and that name.
    """
    names = [f.name for f in bundled_files(kind)]
    if not names:
        return ""
    hint = f"; bundled {kind.value}s: {', '.join(names)}"
    if ref is None:
        return hint
    stem = Path(ref).name.removesuffix(".yaml").removesuffix(".yml")
    close = difflib.get_close_matches(stem, names, n=1)
    return f"; did you mean {close[0]!r}?{hint[1:]}" if close and close[0] != stem else hint


def bundled_name(ref: str | Path, kind: FileKind) -> str | None:
    """The bundled file's name when ``ref`` names one (and no existing path), else None.

    The same rule as :func:`resolve_file`: an existing path always wins.
    """
    path = Path(ref)
    if path.exists() or len(path.parts) != 1:
        return None
    stem = path.name.removesuffix(".yaml").removesuffix(".yml")
    return next((b.name for b in bundled_files() if b.name == stem and b.kind is kind), None)
