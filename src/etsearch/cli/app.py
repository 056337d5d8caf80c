"""The ``etsearch`` command line.

Every deliberate error (:class:`~etsearch.errors.EtsearchError`) is printed as one line on
standard error and exits with code 2; usage errors also exit with 2. The commands live one group
a module (``space``, ``run``, ``energy``, ``bench``, ``sweep``, ``vision``); importing them
registers them on :data:`app` in the order ``etsearch --help`` lists them.
"""

from __future__ import annotations

import importlib
import sys

from etsearch.cli._common import app
from etsearch.errors import EtsearchError

__all__ = ["COMMAND_MODULES", "app", "main"]

#: The command modules, in the order ``etsearch --help`` lists their commands; importing one
#: registers its commands on :data:`app`.
COMMAND_MODULES: tuple[str, ...] = (
    "space",
    "run",
    "oracle",
    "sweep",
    "vision",
    "energy",
    "bench",
)
for _name in COMMAND_MODULES:
    importlib.import_module(f"etsearch.cli.{_name}")


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``etsearch`` console script.

    Usage errors are reported by the CLI library (exit code 2); etsearch's own errors are
    printed here as one line, also with exit code 2.
    """
    try:
        app(args=argv)
    except EtsearchError as exc:
        message = " ".join(str(exc).split())
        print(f"etsearch: error: {message}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
