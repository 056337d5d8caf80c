"""Bounds on the work a small input can ask for, each named and each raisable.

A 20 kB sweep file can vary three fields over a thousand values each (10⁹ runs), ``bench
invariants --runs`` takes any integer, and a 2.5 MB ``.npz`` noise field can hold 1.7 GB once
decompressed. Each such count is checked against a :class:`Limit` before anything of its size
is built; past it, a :class:`~etsearch.errors.LimitError` names the count, the limit and the
environment variable that raises it (``ETSEARCH_MAX_RUNS=200000 etsearch sweep ...``).

A base module: it imports only :mod:`etsearch.errors`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from etsearch.errors import ArgumentError, LimitError

__all__ = ["LIMITS", "MAX_FIELD_BYTES", "MAX_RUNS", "Limit"]


@dataclass(frozen=True)
class Limit:
    """One bound: its default, its unit and the environment variable that overrides it.

    Attributes:
        variable: The environment variable that sets it (a positive integer).
        default: The bound when the variable is unset.
        unit: What is counted (``"runs"``, ``"bytes"``), for the messages.
        reason: Why the default is what it is, for the docs.
    """

    variable: str
    default: int
    unit: str
    reason: str

    def value(self) -> int:
        """The bound in force: the variable's value, else :attr:`default`.

        Raises:
            ArgumentError: The variable is set to something other than a positive integer.
        """
        raw = os.environ.get(self.variable, "").strip()
        if not raw:
            return self.default
        try:
            value = int(raw.replace("_", ""))
        except ValueError:
            value = 0
        if value < 1:
            raise ArgumentError(f"{self.variable}={raw!r}: need a positive whole number")
        return value

    def check(self, count: int, what: str) -> int:
        """``count`` if it is within the bound.

        Args:
            count: How many (runs, bytes) the input asks for.
            what: What asks for them, for the message (``"sweep 'a.yaml'"``, ``"--runs"``).

        Raises:
            LimitError: ``count`` is past the bound; the message says how to raise it.
        """
        bound = self.value()
        if count > bound:
            raise LimitError(
                f"{what} asks for {count} {self.unit}, more than the limit of {bound} "
                f"{self.unit}; to allow it, set {self.variable}={count}"
            )
        return count


#: Runs one sweep, suite or ``bench invariants`` may expand to.
MAX_RUNS = Limit(
    "ETSEARCH_MAX_RUNS",
    100_000,
    "runs",
    "the paper's largest sweep is 7 rows x 20 seeds and the tight suite 1 400 runs; 100 000 "
    "runs of a few seconds are days of CPU, and every run's job is built before the first runs",
)

#: Bytes a noise field file may hold once its arrays are loaded (decompressed).
MAX_FIELD_BYTES = Limit(
    "ETSEARCH_MAX_FIELD_BYTES",
    256 << 20,
    "bytes",
    "a 200 x 200 x 200 float64 grid is 64 MB; the cell is a few metres, so a finer grid "
    "adds nothing the interpolation can use",
)

#: Every limit, for the docs and the tests.
LIMITS: tuple[Limit, ...] = (MAX_RUNS, MAX_FIELD_BYTES)
