"""Rows of one Rerun entity buffered for one ``send_columns``: the recorder's column buffer."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import rerun as rr

__all__ = ["ColumnRows"]


class ColumnRows:
    """Rows of one entity and archetype, buffered for one ``send_columns``.

    Each row carries its times (``iteration`` as a sequence, ``sim_time`` as a duration in
    [s]) and a batch of ``length`` instances per field: an array (rows are concatenated) or a
    list (rows are joined); variable batch sizes are sent as partitions.
    """

    def __init__(self, entity: str, archetype: Any, timelines: tuple[str, ...]) -> None:
        self.entity = entity
        self.archetype = archetype
        self.timelines = timelines
        self.times: dict[str, list[float]] = {t: [] for t in timelines}
        self.fields: dict[str, list[Any]] = {}
        self.lengths: list[int] = []

    def add(self, times: dict[str, float], length: int = 1, **fields: Any) -> None:
        """Buffer one row: its times (by timeline), ``length`` instances and its fields."""
        for t in self.timelines:
            self.times[t].append(times[t])
        for key, value in fields.items():
            self.fields.setdefault(key, []).append(value)
        self.lengths.append(int(length))

    def send(self, rec: rr.RecordingStream) -> None:
        """Send the buffered rows in one ``send_columns`` (nothing when empty) and clear them."""
        import rerun as rr

        if not self.lengths:
            return
        indexes = [
            rr.TimeColumn(t, sequence=np.asarray(v, dtype=np.int64))
            if t == "iteration"
            else rr.TimeColumn(t, duration=np.asarray(v, dtype=float))
            for t, v in self.times.items()
        ]
        values = {
            key: np.concatenate([np.atleast_1d(v) for v in parts], axis=0)
            if isinstance(parts[0], np.ndarray)
            else [item for part in parts for item in part]
            for key, parts in self.fields.items()
        }
        columns = self.archetype.columns(**values)
        if any(n != 1 for n in self.lengths):
            columns = columns.partition(self.lengths)
        rec.send_columns(self.entity, indexes=indexes, columns=columns)
        self.times = {t: [] for t in self.timelines}
        self.fields = {}
        self.lengths = []
