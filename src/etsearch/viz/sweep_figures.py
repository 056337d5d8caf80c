"""Figures of a sweep: its table, as lines (one varied field) or heat maps (two).

The table is read back from ``sweep.json``, or summarised from ``runs.jsonl`` when the sweep
was stopped; lines carry the 95 % interval over each row's seeds.
"""

from __future__ import annotations

import json
import statistics
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from etsearch.errors import PlotInputError
from etsearch.search.report import read_json
from etsearch.viz.canvas import DEFAULT_DPI, new_figure, save_png

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from etsearch.experiments.intervals import Interval

__all__ = ["SweepSummary", "load_sweep_result", "plot_sweep", "sweep_figure"]

#: Sweep metrics drawn by :func:`plot_sweep`: row key -> axis label.
_SWEEP_METRICS: dict[str, str] = {
    "reached_fraction": "reached global min [fraction of seeds]",
    "iterations": "iterations [mean]",
    "avg_dis_new_m": "Avg_Dis_new, eq. (87) [m]",
    "energy_used_J": "energy used [J, mean]",
}


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep's figure reads: its rows and runs (``sweep.json``, or rebuilt from its runs).

    Attributes:
        name: The sweep's name; None when the summary names none.
        vary: Varied field -> its values.
        rows: One per combination of the varied values: the varied values, ``runs`` and the
            metrics (:class:`~etsearch.experiments.sweep.SweepRow`'s ``to_dict``).
        runs: One per run: the run's figures with its row's varied values (empty: no intervals).
        source: The ``runs.jsonl`` the rows were rebuilt from (a stopped sweep); None when read
            from ``sweep.json``.
    """

    name: str | None
    vary: Mapping[str, Sequence[Any]]
    rows: Sequence[Mapping[str, Any]]
    runs: Sequence[Mapping[str, Any]] = field(default_factory=list)
    source: str | None = None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SweepSummary:
        """A summary of ``sweep.json``'s object, or of any mapping with some of its keys."""
        return cls(
            name=data.get("name"),
            vary=dict(data.get("vary") or {}),
            rows=list(data.get("rows") or []),
            runs=list(data.get("runs") or []),
            source=data.get("source"),
        )

    def to_dict(self) -> dict[str, Any]:
        """``name``, ``vary``, ``rows``, ``runs`` and, when rebuilt from runs, ``source``."""
        out: dict[str, Any] = {
            "name": self.name,
            "vary": {k: list(v) for k, v in self.vary.items()},
            "rows": [dict(r) for r in self.rows],
            "runs": [dict(r) for r in self.runs],
        }
        if self.source is not None:
            out["source"] = self.source
        return out


def _summary(sweep: SweepSummary | Mapping[str, Any]) -> SweepSummary:
    return sweep if isinstance(sweep, SweepSummary) else SweepSummary.from_dict(sweep)


def _rows_from_runs(
    entries: Sequence[dict[str, Any]],
) -> tuple[dict[str, list[Any]], list[Any], list[dict[str, Any]]]:
    """Group ``runs.jsonl`` lines by their overrides: (vary, rows, runs) as :func:`run_sweep`."""
    groups: dict[str, list[dict[str, Any]]] = {}
    overrides: dict[str, dict[str, Any]] = {}
    for entry in entries:
        key = json.dumps(entry.get("overrides", {}), sort_keys=True, default=str)
        groups.setdefault(key, []).append(entry["run"])
        overrides[key] = dict(entry.get("overrides", {}))
    names = sorted({name for o in overrides.values() for name in o})
    vary = {
        name: sorted({json.dumps(o.get(name)) for o in overrides.values()})
        for name in names
        if len({json.dumps(o.get(name)) for o in overrides.values()}) > 1
    }
    rows = []
    per_run = [
        {**{name: overrides[key].get(name) for name in vary}, **run}
        for key, runs in groups.items()
        for run in runs
    ]
    for key, runs in groups.items():
        rows.append(
            {
                **{name: overrides[key].get(name) for name in vary},
                "runs": len(runs),
                "iterations": statistics.fmean(r["iterations"] for r in runs),
                "avg_dis_new_m": statistics.fmean(r["avg_dis_new_m"] for r in runs),
                "reached_fraction": sum(bool(r["reached_global_min"]) for r in runs) / len(runs),
                "energy_used_J": statistics.fmean(r["energy_used_J"] for r in runs),
                "stop_reasons": dict(Counter(r["stop_reason"] for r in runs)),
            }
        )
    return (
        {name: _axis_values(json.loads(v) for v in values) for name, values in vary.items()},
        rows,
        per_run,
    )


def load_sweep_result(path: str | Path) -> SweepSummary:
    """Read a sweep's output: ``sweep.json``, or the folder of ``etsearch sweep``.

    A folder with ``sweep.json`` is read from it; a folder with only ``runs.jsonl`` (a sweep
    that was stopped) is summarised from its finished runs, one row per set of overrides.

    Args:
        path: ``sweep.json``, ``runs.jsonl`` or the sweep's output folder.

    Returns:
        The rows and runs as :func:`etsearch.experiments.sweep.run_sweep` wrote them.

    Raises:
        PlotInputError: Nothing readable there, or the JSON is not a sweep summary.
    """
    from etsearch.experiments.sweep import RUNS_FILE, read_runs

    path = Path(path)
    folder = path if path.is_dir() else path.parent
    if path.is_dir() and (path / "sweep.json").is_file():
        path = path / "sweep.json"
    elif path.is_dir() or path.name == RUNS_FILE:
        runs = folder / RUNS_FILE
        entries = list(read_runs(runs).values())
        if not entries:
            raise PlotInputError(
                f"{folder}: no sweep.json and no finished runs in {RUNS_FILE} "
                "(give the output folder of etsearch sweep, or its sweep.json)"
            )
        vary, rows, per_run = _rows_from_runs(entries)
        return SweepSummary(folder.name, vary, rows, per_run, source=str(runs))
    data = read_json(path)
    if not (isinstance(data, dict) and isinstance(data.get("rows"), list) and "vary" in data):
        raise PlotInputError(f"{path}: not a sweep summary (sweep.json of etsearch sweep)")
    return SweepSummary.from_dict(data)


def _axis_values(values: Iterable[Any]) -> list[Any]:
    """Distinct values in order of appearance, sorted when they are all numbers."""
    distinct = list(dict.fromkeys(values))
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in distinct):
        return sorted(distinct)
    return distinct


def _label(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


#: The per-run key of each sweep metric (``runs`` entries of ``sweep.json``, ``runs.jsonl``).
_RUN_KEYS: dict[str, str] = {
    "reached_fraction": "reached_global_min",
    "iterations": "iterations",
    "avg_dis_new_m": "avg_dis_new_m",
    "energy_used_J": "energy_used_J",
}


def _row_runs(
    sweep: SweepSummary, row: Mapping[str, Any], varied: Sequence[str]
) -> list[Mapping[str, Any]]:
    """The runs of one sweep row: the entries of ``sweep.runs`` with the row's values."""
    return [run for run in sweep.runs if all(run.get(name) == row.get(name) for name in varied)]


def _row_interval(metric: str, runs: Sequence[Mapping[str, Any]]) -> Interval | None:
    """The 95 % interval of a row's metric over its runs (Wilson for the fraction of seeds)."""
    from etsearch.experiments.intervals import mean_interval, wilson_interval

    key = _RUN_KEYS[metric]
    values = [r[key] for r in runs if key in r]
    if not values or len(values) != len(runs):
        return None
    if metric == "reached_fraction":
        return wilson_interval(sum(bool(v) for v in values), len(values))
    return mean_interval([float(v) for v in values])


def plot_sweep(
    sweep: SweepSummary | Mapping[str, Any], out_dir: str | Path, *, dpi: int = DEFAULT_DPI
) -> list[Path]:
    """Draw a sweep's table into ``OUT/sweep_<name>.png`` (see :func:`sweep_figure`).

    Args:
        sweep: A sweep summary (:func:`load_sweep_result`), or the object of ``sweep.json``
            (:meth:`etsearch.experiments.sweep.SweepReport.to_dict`).
        out_dir: Output folder; the file is ``sweep_<name>.png``.
        dpi: Resolution, in [dots per inch].

    Returns:
        The written paths (one).

    Raises:
        PlotInputError: The sweep has no rows.
    """
    summary = _summary(sweep)
    name = str(summary.name or "sweep").replace("/", "_")
    return [save_png(sweep_figure(summary), Path(out_dir) / f"sweep_{name}.png", dpi)]


def sweep_figure(sweep: SweepSummary | Mapping[str, Any]) -> Figure:
    """A sweep's table as a figure: lines for one varied field, heat maps for two.

    Each panel is one metric of the rows: the fraction of seeds that reached the global
    minimum, the mean iterations, the mean Avg_Dis_new (eq. (87)) and the mean energy used.
    With more than two varied fields, the rows are drawn in order along one axis. Lines carry
    the 95 % interval over the row's seeds when the sweep has its runs (Wilson for the
    fraction, Student t for the means), and every axis but the fraction's starts at zero.

    Args:
        sweep: A sweep summary (:func:`load_sweep_result`), or the object of ``sweep.json``
            (:meth:`etsearch.experiments.sweep.SweepReport.to_dict`).

    Returns:
        The figure (10 x 7 in), one panel a metric.

    Raises:
        PlotInputError: The sweep has no rows.
    """
    summary = _summary(sweep)
    rows = summary.rows
    if not rows:
        name = "?" if summary.name is None else summary.name
        raise PlotInputError(f"sweep {name!r} has no rows to plot")
    varied = list(summary.vary)
    metrics = [m for m in _SWEEP_METRICS if all(m in r for r in rows)]
    fig = new_figure(10, 7)
    axes = fig.subplots(2, 2).ravel()
    if len(varied) == 2:
        xs = _axis_values(r[varied[0]] for r in rows)
        ys = _axis_values(r[varied[1]] for r in rows)
        for ax, metric in zip(axes, metrics, strict=False):
            grid = np.full((len(ys), len(xs)), np.nan)
            for r in rows:
                grid[ys.index(r[varied[1]]), xs.index(r[varied[0]])] = float(r[metric])
            limits = (0.0, 1.0) if metric == "reached_fraction" else (None, None)
            im = ax.imshow(
                grid, origin="lower", aspect="auto", cmap="viridis", vmin=limits[0], vmax=limits[1]
            )
            for (i, j), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7, color="w")
            ax.set_xticks(range(len(xs)), [_label(x) for x in xs], fontsize=7)
            ax.set_yticks(range(len(ys)), [_label(y) for y in ys], fontsize=7)
            ax.set(xlabel=varied[0], ylabel=varied[1], title=_SWEEP_METRICS[metric])
            fig.colorbar(im, ax=ax)
    else:
        numeric = len(varied) == 1 and all(
            isinstance(r[varied[0]], int | float) and not isinstance(r[varied[0]], bool)
            for r in rows
        )
        order = sorted(range(len(rows)), key=lambda i: rows[i][varied[0]]) if numeric else None
        order = order or list(range(len(rows)))
        if numeric:
            x = np.array([float(rows[i][varied[0]]) for i in order])
        else:
            x = np.arange(len(order), dtype=float)
        ticks = [", ".join(_label(rows[i].get(k)) for k in varied) or "all" for i in order]
        runs = [_row_runs(summary, rows[i], varied) for i in order]
        for ax, metric in zip(axes, metrics, strict=False):
            y = np.array([float(rows[i][metric]) for i in order])
            ax.plot(x, y, "-o", ms=4)
            bands = [_row_interval(metric, r) for r in runs]
            if all(b is not None for b in bands):
                low = np.array([b.low for b in bands if b is not None])
                high = np.array([b.high for b in bands if b is not None])
                ax.fill_between(x, low, high, alpha=0.2, linewidth=0, label="95 % interval")
                ax.legend(fontsize=7, loc="best")
            if not numeric:
                ax.set_xticks(x, ticks, fontsize=7, rotation=30)
            ax.set(xlabel=", ".join(varied) or "row", ylabel=_SWEEP_METRICS[metric])
            ax.grid(alpha=0.3)
            if metric == "reached_fraction":
                ax.set_ylim(-0.05, 1.05)
            else:  # from zero, so that a difference of a few per cent looks like one
                ax.set_ylim(bottom=0.0)
    for ax in axes[len(metrics) :]:
        ax.set_visible(False)
    counts = sorted({int(r.get("runs", 0)) for r in rows})
    per_row = (
        f"{counts[0]} runs a row" if len(counts) == 1 else f"{counts[0]}-{counts[-1]} runs a row"
    )
    fig.suptitle(f"sweep {'' if summary.name is None else summary.name}: {per_row}", fontsize=10)
    fig.tight_layout()
    return fig
