"""Execute the notebooks and write them as Markdown with their figures into docs/notebooks/.

Usage (from the repository root, with the test extra installed)::

    python scripts/notebooks_to_docs.py            # every notebook, full settings
    python scripts/notebooks_to_docs.py --quick    # reduced settings, as CI runs them
    python scripts/notebooks_to_docs.py notebooks/04_search_fig22.ipynb

Each ``notebooks/NAME.ipynb`` becomes ``docs/notebooks/NAME.md``: the Markdown cells as they
are, each code cell in a ``python`` block, its printed output in a ``text`` block and each image
it displays as ``docs/notebooks/NAME_files/NAME_<cell>_<k>.png``. A temporary folder named in
a printout (the notebooks write their figures into one) is shown as ``<temporary folder>``, so
the copies do not change with every build and name no path of the build machine. The stored
notebooks stay without outputs (tests/test_notebooks.py checks that); a code host shows the
Markdown copies.
"""

from __future__ import annotations

import argparse
import base64
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import nbformat
from nbclient import NotebookClient

REPO = Path(__file__).resolve().parents[1]
QUICK_ENV = "ETSEARCH_NOTEBOOK_QUICK"
ANSI = re.compile(r"\x1b\[[0-9;]*m")
#: A path inside the system's temporary folder, as a notebook prints it.
TEMPORARY = re.compile(re.escape(tempfile.gettempdir()) + r"/[\w.-]+(?:/[\w.-]+)*")
TEMPORARY_SHOWN = "<temporary folder>"


def execute(path: Path, *, quick: bool, timeout: int = 1800) -> Any:
    """Run a notebook top to bottom in a fresh kernel (in its own folder); returns it."""
    nb = nbformat.read(path, as_version=4)
    previous = os.environ.get(QUICK_ENV)
    os.environ[QUICK_ENV] = "1" if quick else "0"
    try:
        NotebookClient(
            nb,
            timeout=timeout,
            kernel_name="python3",
            resources={"metadata": {"path": str(path.parent)}},
        ).execute()
    finally:
        if previous is None:
            os.environ.pop(QUICK_ENV, None)
        else:
            os.environ[QUICK_ENV] = previous
    return nb


def _text(output: Any) -> str | None:
    """The printed text of one output, temporary folders replaced; None for an image."""
    if output.output_type == "stream":
        text = str(output.text)
    elif output.output_type == "error":
        text = ANSI.sub("", "\n".join(output.traceback))
    else:
        data = output.get("data", {})
        if "image/png" in data or "text/plain" not in data:
            return None
        text = str(data["text/plain"])
    return TEMPORARY.sub(TEMPORARY_SHOWN, text)


def to_markdown(nb: Any, name: str, out_dir: Path) -> Path:
    """Write an executed notebook as ``out_dir/name.md`` with its images in ``name_files/``.

    Returns:
        The Markdown file written.
    """
    files = out_dir / f"{name}_files"
    if files.exists():
        shutil.rmtree(files)
    parts: list[str] = [
        f"<!-- Written by scripts/notebooks_to_docs.py from notebooks/{name}.ipynb; "
        "do not edit. -->\n"
    ]
    for index, cell in enumerate(nb.cells):
        if cell.cell_type == "markdown":
            parts.append(cell.source.strip() + "\n")
            continue
        if cell.cell_type != "code" or not cell.source.strip():
            continue
        parts.append(f"```python\n{cell.source.rstrip()}\n```\n")
        text: list[str] = []
        images = 0
        for output in cell.get("outputs", []):
            png = output.get("data", {}).get("image/png") if "data" in output else None
            if png is not None:
                files.mkdir(parents=True, exist_ok=True)
                target = files / f"{name}_{index:02d}_{images}.png"
                target.write_bytes(base64.b64decode(png))
                images += 1
                if text:
                    parts.append("```text\n" + "".join(text).rstrip() + "\n```\n")
                    text = []
                parts.append(f"![cell {index} output {images}]({files.name}/{target.name})\n")
                continue
            shown = _text(output)
            if shown:
                text.append(shown if shown.endswith("\n") else shown + "\n")
        if text:
            parts.append("```text\n" + "".join(text).rstrip() + "\n```\n")
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{name}.md"
    target.write_text("\n".join(parts), encoding="utf-8")
    return target


def main(argv: list[str] | None = None) -> int:
    """Build docs/notebooks/ from the given notebooks (all by default); returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", type=Path, help="notebooks (default: all)")
    parser.add_argument("--quick", action="store_true", help=f"reduced settings ({QUICK_ENV}=1)")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "notebooks")
    args = parser.parse_args(argv)
    paths = args.notebooks or sorted((REPO / "notebooks").glob("*.ipynb"))
    for path in paths:
        print(f"running {path.name} ({'quick' if args.quick else 'full'} settings)", flush=True)
        written = to_markdown(execute(path.resolve(), quick=args.quick), path.stem, args.out)
        print(f"wrote {written}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
