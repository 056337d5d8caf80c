"""A run's checkpoint: every world outcome written as it happens, replayed to resume the run.

A search run is a deterministic function of its scenario, its seed and what its world answers.
So the checkpoint stores the world's answers, not the loop's state: after every measurement and
every move, :class:`CheckpointWorld` appends one record to ``checkpoint.pkl`` with the world's
answer (the :class:`~etsearch.search.world.Measurement` or
:class:`~etsearch.search.world.MoveOutcome`, pixel arrays dropped), the state of the
measurement stream after it, and the simulated arm's state where the world has one
(:meth:`etsearch.sim.world.MujocoWorld.snapshot`). To resume, the run starts again from the
beginning with the same scenario and seed: the policy takes the same decisions, and the world's
answers come from the checkpoint instead of being rendered and simulated, until the records run
out. Then the measurement stream and the arm are put back where the last record left them, and
the run goes on live, to the same result as a run that was never stopped.

The file is a header record (format, version, the resolved scenario, the backend) followed by
one pickled record per answer, each written with one ``write`` and flushed. A record cut short
by a kill is dropped when the file is read, and the file is truncated to its last whole record
before the resumed run appends to it. Like any pickle, a checkpoint is for the machine and the
etsearch version that wrote it: read only checkpoints you wrote.
"""

from __future__ import annotations

import dataclasses
import io
import pickle
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from etsearch.errors import CheckpointError
from etsearch.search.observation import FinalObservation
from etsearch.search.world import MeasuredMove, Measurement, MoveOutcome, World

__all__ = [
    "CHECKPOINT_FILE",
    "Checkpoint",
    "CheckpointWorld",
    "Step",
    "read_checkpoint",
]

#: The checkpoint's file name in a run's output folder.
CHECKPOINT_FILE = "checkpoint.pkl"
#: The header's ``format`` and ``version``.
_FORMAT = "etsearch-checkpoint"
_VERSION = 1


@dataclass(frozen=True)
class Step:
    """One answer of the world, as the checkpoint keeps it.

    Attributes:
        kind: ``"measure"`` or ``"move"``.
        nodes: The node measured, or (source, target) of the move.
        answer: The :class:`Measurement` (without pixel arrays) or :class:`MoveOutcome`.
        rng_state: The measurement stream's ``bit_generator.state`` after the answer.
        world_state: The world's :meth:`snapshot` after the answer, or None (analytic world).
    """

    kind: str
    nodes: tuple[int, ...]
    answer: Measurement | MoveOutcome
    rng_state: Mapping[str, Any]
    world_state: Any = None


@dataclass(frozen=True)
class Checkpoint:
    """A checkpoint file: what it was written for and the answers it holds.

    Attributes:
        path: The file.
        scenario: The resolved scenario it was written for (``model_dump(mode="json")``).
        backend: The world it was written in (``"analytic"`` or ``"mujoco"``).
        steps: The whole records, in order.
        size: Bytes up to the end of the last whole record (the rest is cut off on resume).
    """

    path: Path
    scenario: Mapping[str, Any]
    backend: str
    steps: tuple[Step, ...]
    size: int

    def check(self, scenario: Mapping[str, Any], backend: str) -> None:
        """Refuse to resume a run of another scenario or world.

        Raises:
            CheckpointError: The backend differs, or a field of the resolved scenario (the
                first one is named).
        """
        if backend != self.backend:
            raise CheckpointError(
                f"{self.path}: written by a run in the {self.backend} world, not {backend}"
            )
        where = _first_difference(self.scenario, scenario)
        if where is not None:
            raise CheckpointError(
                f"{self.path}: written for another scenario ({where} differs); resume with the "
                "scenario, --set and --seed of the run that wrote it"
            )


def _first_difference(a: Any, b: Any, where: str = "") -> str | None:
    """The dotted path of the first value that differs between two JSON-like trees, or None."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for key in sorted(set(a) | set(b), key=str):
            found = _first_difference(a.get(key), b.get(key), f"{where}.{key}" if where else key)
            if found is not None:
                return found
        return None
    return None if a == b else (where or "(top level)")


def read_checkpoint(path: str | Path) -> Checkpoint:
    """Read a checkpoint file, dropping a last record cut short.

    Raises:
        CheckpointError: Missing, not a regular file, or not an etsearch checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint there (a run writes one as it goes)")
    data = path.read_bytes()
    stream = io.BytesIO(data)
    try:
        header = pickle.load(stream)
    except Exception as exc:
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(exc).__name__})") from exc
    if not (
        isinstance(header, dict)
        and header.get("format") == _FORMAT
        and header.get("version") == _VERSION
    ):
        raise CheckpointError(f"{path}: not an etsearch checkpoint of version {_VERSION}")
    steps: list[Step] = []
    size = stream.tell()
    while stream.tell() < len(data):
        try:
            step = pickle.load(stream)
        except Exception:  # a record cut short by a kill: the run goes on from the one before
            break
        if not isinstance(step, Step):
            break
        steps.append(step)
        size = stream.tell()
    return Checkpoint(path, header["scenario"], str(header["backend"]), tuple(steps), size)


class _Writer:
    """Appends records to a checkpoint file, each with one ``write``, flushed."""

    def __init__(self, path: Path, header: dict[str, Any] | None, keep: int) -> None:
        self.path = path
        self._file: BinaryIO
        if header is not None:
            self._file = path.open("wb")
            self.append(header)
        else:
            self._file = path.open("r+b")
            self._file.truncate(keep)
            self._file.seek(keep)

    def append(self, record: Any) -> None:
        self._file.write(pickle.dumps(record, protocol=pickle.HIGHEST_PROTOCOL))
        self._file.flush()

    def close(self) -> None:
        self._file.close()


class CheckpointWorld:
    """A :class:`~etsearch.search.world.World` that checkpoints the world it wraps, or replays.

    Args:
        world: The world the run happens in.
        path: The checkpoint file to write.
        scenario: The resolved scenario (``model_dump(mode="json")``), for the header.
        backend: ``"analytic"`` or ``"mujoco"``, for the header.
        resume: A checkpoint read from ``path`` to replay first, or None for a new run.

    The run's measurement stream is the generator the loop hands to :meth:`measure` (its first
    call, at the start node, comes before any move); on resume it is put back where the last
    record left it.
    """

    def __init__(
        self,
        world: World,
        path: str | Path,
        *,
        scenario: Mapping[str, Any],
        backend: str,
        resume: Checkpoint | None = None,
    ) -> None:
        self.world = world
        self.path = Path(path)
        self._rng: np.random.Generator | None = None
        #: How many answers came from the checkpoint so far.
        self.replayed = 0
        replay = resume.steps if resume is not None else ()
        self._replay: deque[Step] = deque(replay)
        self._last: Step | None = replay[-1] if replay else None
        self._live = not replay
        self._moves = [s.answer.measured for s in replay if isinstance(s.answer, MoveOutcome)]
        self._measurements = [s.answer for s in replay if isinstance(s.answer, Measurement)]
        header = None
        if resume is None:
            header = {
                "format": _FORMAT,
                "version": _VERSION,
                "scenario": dict(scenario),
                "backend": backend,
            }
        self._writer = _Writer(self.path, header, resume.size if resume is not None else 0)

    @property
    def moves(self) -> Sequence[MeasuredMove]:
        """The replayed moves' figures, then the live ones'."""
        replayed = [m for m in self._moves if m is not None]
        return [*replayed, *self.world.moves]

    @property
    def measurements(self) -> Sequence[Measurement]:
        """The replayed measurements, then the live ones."""
        return [*self._measurements, *self.world.measurements]

    def __getattr__(self, name: str) -> Any:
        """Anything else a consumer reads of the world (``truth``, ``seed``, …) is the world's."""
        return getattr(self.world, name)

    def _next(self, kind: str, nodes: tuple[int, ...]) -> Step | None:
        """The next recorded answer, checked against the call; None once the records are used."""
        if not self._replay:
            self._go_live()
            return None
        step = self._replay.popleft()
        if step.kind != kind or step.nodes != nodes:
            raise CheckpointError(
                f"{self.path}: the run asked to {kind} {nodes} where the checkpoint has "
                f"{step.kind} {step.nodes}; it was written by other code or settings"
            )
        self.replayed += 1
        return step

    def _go_live(self) -> None:
        """Put the stream and the arm back where the last record left them (once)."""
        if self._live:
            return
        self._live = True
        last = self._last
        if last is None:
            return
        if self._rng is None:
            raise CheckpointError(f"{self.path}: the run moved before its first measurement")
        self._rng.bit_generator.state = dict(last.rng_state)
        if last.world_state is not None:
            restore = getattr(self.world, "restore", None)
            if restore is None:
                raise CheckpointError(f"{self.path}: this world cannot be put back in a state")
            restore(last.world_state)

    def _record(self, kind: str, nodes: tuple[int, ...], answer: Any) -> None:
        assert self._rng is not None  # the start node's measurement came first
        snapshot = getattr(self.world, "snapshot", None)
        state = self._rng.bit_generator.state
        self._writer.append(
            Step(kind, nodes, answer, state, None if snapshot is None else snapshot())
        )

    def begin(self, node: int) -> None:
        """Put the arm at the start node (replayed or not: it is cheap and sets the world up)."""
        self.world.begin(node)

    def measure(self, node: int, rng: np.random.Generator) -> Measurement:
        """The recorded measurement while there is one, else the world's (recorded)."""
        self._rng = rng
        step = self._next("measure", (int(node),))
        if step is not None:
            assert isinstance(step.answer, Measurement)
            return step.answer
        measurement = self.world.measure(node, rng)
        self._record("measure", (int(node),), dataclasses.replace(measurement, frames=None))
        return measurement

    def move(self, source: int, target: int) -> MoveOutcome:
        """The recorded move while there is one, else the world's (recorded)."""
        nodes = (int(source), int(target))
        step = self._next("move", nodes)
        if step is not None:
            assert isinstance(step.answer, MoveOutcome)
            return step.answer
        outcome = self.world.move(source, target)
        self._record("move", nodes, outcome)
        return outcome

    def keep_frames(self, count: int = 1) -> None:
        """As the world's."""
        self.world.keep_frames(count)

    def observe_final(self, node: int, n_frames: float) -> FinalObservation | None:
        """The world's final observation, from where the arm really is."""
        self._go_live()
        return self.world.observe_final(node, n_frames)

    def close(self) -> None:
        """Close the checkpoint file and the world."""
        self._writer.close()
        self.world.close()
