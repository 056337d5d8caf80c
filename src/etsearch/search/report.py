"""A run's report, ``result.json``: one typed owner that writes it and reads it back.

:class:`RunReport` is the whole file: the schema version, the :class:`SearchResult`, and what
``etsearch run`` adds about the world it ran in (backend, rendered truth and frames, the
scenario, the measured / model energy of the simulated moves). :meth:`RunReport.to_dict` is the
JSON object, key for key and in the order ``result.json`` has always had;
:meth:`RunReport.from_dict` and :func:`load_run_report` read one back and refuse a malformed one
with a one-line :class:`~etsearch.errors.PlotInputError` naming the bad field.

Positions are in [m] in the visual-system frame, energies in [J].
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from enum import StrEnum
from pathlib import Path
from typing import Any, TypeVar

from etsearch.choices import Backend, NoiseSource, StopReason
from etsearch.errors import PlotInputError
from etsearch.search.observation import FinalObservation, FrameSummary
from etsearch.search.result import PathRecord, SearchResult

__all__ = [
    "RESULT_SCHEMA_VERSION",
    "EnergyRatio",
    "RunReport",
    "load_run_report",
    "read_json",
]

#: The version of ``result.json``'s layout (its ``schema_version`` key). Raise it when a key is
#: removed, renamed or changes meaning; adding a key keeps the version.
RESULT_SCHEMA_VERSION = 1

#: Keys a ``result.json`` must hold, named first when missing (the figures need them).
_RESULT_KEYS = (
    "scenario",
    "seed",
    "path",
    "final_position",
    "global_min_node",
    "global_min_N",
    "energy_budget_J",
    "energy_used_J",
    "nodes",
)


@dataclass(frozen=True)
class EnergyRatio:
    """Measured / model energy over a run's simulated moves (``energy_ratio``).

    Attributes:
        moves: Number of simulated moves.
        min, median, max: The ratio's smallest, median and largest value.
    """

    moves: int
    min: float
    median: float
    max: float

    def to_dict(self) -> dict[str, Any]:
        """``{"moves", "min", "median", "max"}``."""
        return {"moves": self.moves, "min": self.min, "median": self.median, "max": self.max}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EnergyRatio:
        """Read ``energy_ratio``; raises KeyError naming a missing key."""
        return cls(data["moves"], data["min"], data["median"], data["max"])


@dataclass(frozen=True)
class RunReport:
    """The ``result.json`` of one run of ``etsearch run``.

    Attributes:
        result: The search's result.
        backend: The world it ran in (None in a file written without it).
        noise_source: The scenario's ``noise.source`` (None in a file written without it).
        truth: The rendered truth map's summary (rendered truth only), else None.
        frames: The summaries of the rendered measurements, in order (rendered worlds only).
        scenario_name: The bundled scenario's name when the command line named one
            (``etsearch run paper``), else None.
        scenario_file: The real path of the scenario file the run read (the bundled file's own
            path for a bundled name).
        scenario_config: The resolved scenario (``Scenario.model_dump(mode="json")``).
        energy_ratio: Measured / model energy over the simulated moves, else None.
        schema_version: :data:`RESULT_SCHEMA_VERSION` of the layout.
    """

    result: SearchResult
    backend: Backend | None = None
    noise_source: NoiseSource | None = None
    truth: Mapping[str, Any] | None = None
    frames: tuple[FrameSummary, ...] = ()
    scenario_name: str | None = None
    scenario_file: str | None = None
    scenario_config: Mapping[str, Any] | None = None
    energy_ratio: EnergyRatio | None = None
    schema_version: int = RESULT_SCHEMA_VERSION

    @property
    def simulated(self) -> bool:
        """Whether a move of the path was simulated (it has an ``energy_model_error``)."""
        return any(r.energy_model_error is not None for r in self.result.path)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``result.json``, in its order.

        ``schema_version``, the result's keys, then ``backend``, ``noise_source``, ``truth``,
        ``frames``, ``scenario_name``, ``scenario_file``, ``scenario_config`` and
        ``energy_ratio`` (each left out where it does not apply).
        """
        out = {"schema_version": self.schema_version, **self.result.to_dict()}
        extras: dict[str, Any] = {
            "backend": self.backend,
            "noise_source": self.noise_source,
            "truth": None if self.truth is None else dict(self.truth),
            "frames": [f.to_dict() for f in self.frames] or None,
            "scenario_name": self.scenario_name,
            "scenario_file": self.scenario_file,
            "scenario_config": None if self.scenario_config is None else dict(self.scenario_config),
            "energy_ratio": None if self.energy_ratio is None else self.energy_ratio.to_dict(),
        }
        return out | {key: value for key, value in extras.items() if value is not None}

    @classmethod
    def from_dict(cls, data: Any, source: str = "result") -> RunReport:
        """Read and check a ``result.json`` object.

        Args:
            data: The parsed JSON.
            source: What to name in an error (the file).

        Raises:
            PlotInputError: One line naming the missing or malformed field.
        """
        return _parse_report(data, source)


def read_json(path: Path) -> Any:
    """The parsed JSON of ``path``.

    Raises:
        PlotInputError: The file is missing or not JSON.
    """
    if not path.is_file():
        raise PlotInputError(f"{path}: file not found")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlotInputError(f"{path}: not a JSON file ({exc})") from exc


def load_run_report(path: str | Path) -> RunReport:
    """Read a ``result.json`` written by ``etsearch run``.

    Args:
        path: The file, or a run's output folder holding ``result.json``.

    Raises:
        PlotInputError: The file is missing, not JSON, or not a valid result.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "result.json"
    return RunReport.from_dict(read_json(path), str(path))


# --- checking ----------------------------------------------------------------------------------


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _is_point(x: Any) -> bool:
    return isinstance(x, list) and len(x) == 3 and all(_is_number(v) for v in x)


def _is_index(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= 0


def path_entry_problem(rec: Any) -> str:
    """What is wrong with one entry of a result's ``path`` ("" when nothing is)."""
    if not isinstance(rec, dict):
        return f"is {rec!r}, not an object with index, position, N and energy_left_J"
    idx = rec.get("index")
    if not _is_index(idx):
        return f"has index {idx!r}; need a node index >= 0"
    if not _is_point(rec.get("position")):
        return f"has position {rec.get('position')!r}; need [x, y, z] in m"
    for key in ("N", "energy_left_J", "move_energy_J"):
        if not _is_number(rec.get(key)):
            return f"has {key} = {rec.get(key)!r}; need a finite number"
    if not isinstance(rec.get("phase"), str):
        return f"has phase {rec.get('phase')!r}; need start, initial, search or return"
    return ""


def _path_record(rec: dict[str, Any]) -> PathRecord:
    names = {f.name for f in fields(PathRecord)}
    values = {key: value for key, value in rec.items() if key in names}
    values["position"] = tuple(rec["position"])
    if rec.get("peak_current_A") is not None:
        values["peak_current_A"] = tuple(rec["peak_current_A"])
    if rec.get("optical_axis") is not None:
        values["optical_axis"] = tuple(rec["optical_axis"])
    return PathRecord(**values)


_Choice = TypeVar("_Choice", bound=StrEnum)
_Read = TypeVar("_Read")


def _member(choice: type[_Choice], key: str, value: Any, source: str) -> _Choice:
    """``value`` as a member of ``choice``; a PlotInputError names ``key`` and the valid ones."""
    try:
        return choice(value)
    except ValueError:
        valid = ", ".join(repr(r.value) for r in choice)
        raise PlotInputError(f"{source}: {key} = {value!r} is not one of {valid}") from None


def _optional_member(
    choice: type[_Choice], data: Mapping[str, Any], key: str, source: str
) -> _Choice | None:
    """``data[key]`` as a member of ``choice``, or None when the key is missing or null."""
    value = data.get(key)
    return None if value is None else _member(choice, key, value, source)


def _check_top(data: Any, source: str) -> dict[str, Any]:
    """The checks of the whole object and its path (the figures' inputs)."""
    if not isinstance(data, dict):
        raise PlotInputError(f"{source}: not a result.json (expected a JSON object)")
    required = [f.name for f in fields(SearchResult) if f.default is f.default_factory]
    keys = [*_RESULT_KEYS, *(k for k in required if k not in _RESULT_KEYS)]
    missing = [key for key in keys if key not in data]
    if missing:
        raise PlotInputError(
            f"{source}: not a result.json of etsearch run (missing {', '.join(missing)})"
        )
    if not isinstance(data["path"], list) or not data["path"]:
        raise PlotInputError(f"{source}: result.json has an empty or invalid 'path'")
    for i, rec in enumerate(data["path"]):
        problem = path_entry_problem(rec)
        if problem:
            raise PlotInputError(f"{source}: path[{i}] {problem}")
    for key in ("global_min_N", "final_position"):
        if not _is_number(data[key]) and not _is_point(data[key]):
            raise PlotInputError(f"{source}: {key} = {data[key]!r} is not a number or a point")
    nodes, g = data["nodes"], data["global_min_node"]
    if not _is_index(nodes) or not _is_index(g) or not g < nodes:
        raise PlotInputError(
            f"{source}: global_min_node = {g!r} is not a node of the result's {nodes!r} nodes"
        )
    return data


def _optional(
    data: Mapping[str, Any], key: str, read: Callable[[Any], _Read], source: str
) -> _Read | None:
    """``read(data[key])`` when the key is there and not null, else None."""
    value = data.get(key)
    if value is None:
        return None
    try:
        return read(value)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise PlotInputError(f"{source}: {key} is malformed ({exc!s})") from None


def _search_result(data: dict[str, Any], source: str) -> SearchResult:
    names = {f.name for f in fields(SearchResult)}
    values = {key: value for key, value in data.items() if key in names}
    values["path"] = tuple(_path_record(rec) for rec in data["path"])
    values["final_position"] = tuple(data["final_position"])
    values["stop_reason"] = _member(StopReason, "stop_reason", data["stop_reason"], source)
    values["unfit_nodes"] = tuple(data.get("unfit_nodes", ()))
    values["final_observation"] = _optional(
        data, "final_observation", FinalObservation.from_dict, source
    )
    return SearchResult(**values)


def _frames(value: Sequence[Any]) -> tuple[FrameSummary, ...]:
    return tuple(FrameSummary.from_dict(entry) for entry in value)


def _parse_report(data: Any, source: str) -> RunReport:
    data = _check_top(data, source)
    return RunReport(
        result=_search_result(data, source),
        backend=_optional_member(Backend, data, "backend", source),
        noise_source=_optional_member(NoiseSource, data, "noise_source", source),
        truth=_optional(data, "truth", dict, source),
        frames=_optional(data, "frames", _frames, source) or (),
        scenario_name=data.get("scenario_name"),
        scenario_file=data.get("scenario_file"),
        scenario_config=_optional(data, "scenario_config", dict, source),
        energy_ratio=_optional(data, "energy_ratio", EnergyRatio.from_dict, source),
        schema_version=data.get("schema_version", RESULT_SCHEMA_VERSION),
    )
