"""Execute the notebooks and write them as Markdown with their figures into docs/notebooks/.

Usage (from the repository root, with the test extra installed)::

    python scripts/notebooks_to_docs.py            # every notebook, full settings
    python scripts/notebooks_to_docs.py --quick    # reduced settings, as CI runs them
    python scripts/notebooks_to_docs.py notebooks/04_search_fig22.ipynb

Each ``notebooks/NAME.ipynb`` becomes ``docs/notebooks/NAME.md``: the Markdown cells as they
are, each code cell in a ``python`` block, its printed output in a ``text`` block and each image
it displays as ``docs/notebooks/NAME_files/NAME_<cell>_<k>.png``. A temporary folder named in
a printout (the notebooks write their figures into one) is shown as ``<temporary folder>``, so
the copies do not change with every build and name no path of the build machine. Markdown a
cell displays (``display(Markdown(...))``) goes into the copy as Markdown, a table as a table.
Each copy opens with the settings it was built with: the full ones, or quick mode's reductions
as the notebook's ``metadata.etsearch.quick`` states them. The stored notebooks stay without
outputs (tests/test_notebooks.py checks that); a code host shows the Markdown copies.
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
    """The printed text of one output, temporary folders replaced; None for an image or Markdown."""
    if output.output_type == "stream":
        text = str(output.text)
    elif output.output_type == "error":
        text = ANSI.sub("", "\n".join(output.traceback))
    else:
        data = output.get("data", {})
        if "image/png" in data or "text/markdown" in data or "text/plain" not in data:
            return None
        text = str(data["text/plain"])
    return TEMPORARY.sub(TEMPORARY_SHOWN, text)


def _markdown(output: Any) -> str | None:
    """The Markdown an output displays (``display(Markdown(...))``), or None."""
    data = output.get("data", {}) if "data" in output else {}
    if "text/markdown" not in data:
        return None
    return TEMPORARY.sub(TEMPORARY_SHOWN, str(data["text/markdown"]).strip()) + "\n"


def settings_note(nb: Any, name: str, *, quick: bool) -> str:
    """The copy's opening note: which settings built it and what quick mode reduces.

    Raises:
        KeyError: The notebook's metadata has no ``etsearch.quick`` statement.
    """
    reduced = str(nb.metadata["etsearch"]["quick"]).strip().rstrip(".")
    rebuild = f"`python scripts/notebooks_to_docs.py notebooks/{name}.ipynb`"
    if not reduced:
        return "> **Full settings.** The notebook has no reduced settings: CI runs it as it is.\n"
    if not quick:
        return (
            f"> **Full settings.** Built with the notebook's own settings ({rebuild}). CI runs it "
            f"in quick mode (`{QUICK_ENV}=1`): {reduced}.\n"
        )
    return (
        f"> **Quick settings** (`{QUICK_ENV}=1`, as CI runs it): {reduced}. The figures and "
        f"numbers below come from these reduced settings; {rebuild} builds the full ones.\n"
    )


def to_markdown(nb: Any, name: str, out_dir: Path, *, quick: bool) -> Path:
    """Write an executed notebook as ``out_dir/name.md`` with its images in ``name_files/``.

    Args:
        nb: The executed notebook.
        name: Its stem (``07_arms``).
        out_dir: The folder of the copies.
        quick: Whether it ran with quick mode's reduced settings (the copy's opening note).

    Returns:
        The Markdown file written.
    """
    files = out_dir / f"{name}_files"
    if files.exists():
        shutil.rmtree(files)
    parts: list[str] = [
        f"<!-- Written by scripts/notebooks_to_docs.py from notebooks/{name}.ipynb; "
        "do not edit. -->\n",
        settings_note(nb, name, quick=quick),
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
            markdown = _markdown(output)
            if markdown is not None:
                if text:
                    parts.append("```text\n" + "".join(text).rstrip() + "\n```\n")
                    text = []
                parts.append(markdown)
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
        executed = execute(path.resolve(), quick=args.quick)
        written = to_markdown(executed, path.stem, args.out, quick=args.quick)
        print(f"wrote {written}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
