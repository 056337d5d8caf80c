"""scripts/notebooks_to_docs.py: an executed notebook becomes Markdown with its figures."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import nbformat
from PIL import Image

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "notebooks_to_docs.py"


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("notebooks_to_docs", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_notebook_becomes_markdown_with_its_printout_and_figure(tmp_path: Path) -> None:
    cells = [
        nbformat.v4.new_markdown_cell("# Tiny\n\nOne figure."),
        nbformat.v4.new_code_cell(
            "import os\nprint('quick', os.environ.get('ETSEARCH_NOTEBOOK_QUICK'))"
        ),
        nbformat.v4.new_code_cell(
            "import tempfile\nout = tempfile.mkdtemp(prefix='etsearch-notebook-')\n"
            "print(f'figures go to {out}/a.png')"
        ),
        nbformat.v4.new_code_cell(
            "import io\nfrom IPython.display import Image, display\nfrom matplotlib.figure import "
            "Figure\nfig = Figure(figsize=(2, 1))\nfig.subplots().plot([0, 1])\n"
            "buffer = io.BytesIO()\nfig.savefig(buffer, format='png', dpi=100)\n"
            "display(Image(data=buffer.getvalue()))"
        ),
    ]
    cells.append(
        nbformat.v4.new_code_cell(
            "from IPython.display import Markdown\nprint('before')\n"
            "display(Markdown('| a | b |\\n|---|---|\\n| 1 | 2 |'))"
        )
    )
    source = tmp_path / "tiny.ipynb"
    notebook = nbformat.v4.new_notebook(cells=cells)
    notebook.metadata["etsearch"] = {"quick": "a 2 × 1 figure instead of 4 × 2"}
    nbformat.write(notebook, source)
    script = _script()
    out = tmp_path / "docs"
    assert script.main([str(source), "--quick", "--out", str(out)]) == 0
    text = (out / "tiny.md").read_text(encoding="utf-8")
    assert "# Tiny" in text and "```python\nimport os" in text
    assert "```text\nquick 1\n```" in text
    # The copy says which settings built it, in the notebook's own words.
    note = "> **Quick settings** (`ETSEARCH_NOTEBOOK_QUICK=1`, as CI runs it): a 2 × 1 figure"
    assert note in text
    # Displayed Markdown is Markdown in the copy, not the repr of IPython's Markdown object.
    assert "```text\nbefore\n```\n\n| a | b |\n|---|---|\n| 1 | 2 |\n" in text
    assert "IPython.core.display" not in text
    # The temporary folder of the build is not named: the copy is the same on every build.
    assert "```text\nfigures go to <temporary folder>\n```" in text
    (png,) = sorted((out / "tiny_files").glob("*.png"))
    assert f"](tiny_files/{png.name})" in text
    with Image.open(png) as image:
        assert image.size == (200, 100)
    assert nbformat.read(source, as_version=4).cells[1].outputs == []  # the source stays clean


def test_every_notebook_has_its_executed_copy_with_working_image_links() -> None:
    import re

    repo = SCRIPT.parents[1]
    for notebook in sorted((repo / "notebooks").glob("*.ipynb")):
        copy = repo / "docs" / "notebooks" / f"{notebook.stem}.md"
        assert copy.is_file(), f"run: python scripts/notebooks_to_docs.py {notebook}"
        text = copy.read_text(encoding="utf-8")
        assert not re.search(r"etsearch-notebook-\w", text), f"{copy.name} names a temporary folder"
        first_heading = next(
            line for line in nbformat.read(notebook, as_version=4).cells[0].source.splitlines()
        )
        assert first_heading in text
        for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
            assert (copy.parent / link).is_file(), f"{copy.name}: {link} is missing"


def test_every_copy_states_its_settings() -> None:
    """Each notebook says what quick mode reduces, and its copy which settings built it."""
    repo = SCRIPT.parents[1]
    for notebook in sorted((repo / "notebooks").glob("*.ipynb")):
        metadata = nbformat.read(notebook, as_version=4).metadata
        assert isinstance(metadata.get("etsearch", {}).get("quick"), str), (
            f"{notebook.name}: no metadata.etsearch.quick (what quick mode reduces, or '')"
        )
        text = (repo / "docs" / "notebooks" / f"{notebook.stem}.md").read_text(encoding="utf-8")
        note = text.splitlines()[2]
        assert note.startswith(("> **Quick settings**", "> **Full settings.**")), notebook.stem
        assert metadata["etsearch"]["quick"].rstrip(".") in note, notebook.stem
        assert "IPython.core.display" not in text, f"{notebook.stem}: a display object's repr"


def test_the_settings_note_of_a_full_and_of_an_unreduced_copy() -> None:
    script = _script()
    reduced = nbformat.v4.new_notebook(metadata={"etsearch": {"quick": "2 seeds instead of 20."}})
    full = script.settings_note(reduced, "x", quick=False)
    assert full.startswith("> **Full settings.**") and "quick mode" in full
    assert "2 seeds instead of 20." in full
    plain = nbformat.v4.new_notebook(metadata={"etsearch": {"quick": ""}})
    assert "no reduced settings" in script.settings_note(plain, "x", quick=True)
