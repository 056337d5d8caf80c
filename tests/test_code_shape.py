"""The shape of the code: module and function sizes, the module list, enums and typed returns.

These are the rules of ``docs/architecture.md`` ("Size, choices and results") as tests, each
read from the source with :mod:`ast` and :mod:`tokenize`, so that a new engineer can hold any
module in their head: no module over :data:`MAX_MODULE_LINES` lines, no function over
:data:`MAX_FUNCTION_CODE_LINES` lines of code, every module listed in the architecture doc, no
bare string compared where a :class:`~enum.StrEnum` value is meant, no public function that
returns an untyped ``dict[str, Any]`` (``to_dict`` is the one place JSON is made), and no
reference to a work tracker that is not in the repository. Each checker is also run on a
snippet that breaks its rule, so a checker that sees nothing fails.
"""

from __future__ import annotations

import ast
import enum
import io
import re
import tokenize
from pathlib import Path

import pytest

import etsearch.choices as choices

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "src" / "etsearch"
ARCHITECTURE = REPO / "docs" / "architecture.md"

#: Longest module, in physical lines (docstrings and comments included).
MAX_MODULE_LINES = 600
#: Longest function, in lines of code (no blank lines, comments or docstrings).
MAX_FUNCTION_CODE_LINES = 80
#: The only public methods that may return ``dict[str, Any]``: JSON made from a typed object.
DICT_RETURNING = frozenset({"to_dict", "to_json_dict", "model_dump"})


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _ids(paths: list[Path]) -> list[str]:
    return [str(p.relative_to(PACKAGE)) for p in paths]


def _code_lines(source: str) -> set[int]:
    """Line numbers that hold code: tokens other than comments, and not docstrings."""
    lines: set[int] = set()
    skip = {
        tokenize.COMMENT,
        tokenize.NL,
        tokenize.NEWLINE,
        tokenize.INDENT,
        tokenize.DEDENT,
        tokenize.ENDMARKER,
    }
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in skip:
            lines.update(range(tok.start[0], tok.end[0] + 1))
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Module | ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            first = node.body[0] if node.body else None
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
                lines.difference_update(range(first.lineno, (first.end_lineno or 0) + 1))
    return lines


def long_functions(source: str, limit: int = MAX_FUNCTION_CODE_LINES) -> list[tuple[str, int]]:
    """(name, code lines) of every function of ``source`` longer than ``limit``."""
    code = _code_lines(source)
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            end = node.end_lineno or node.lineno
            n = sum(1 for line in code if node.lineno <= line <= end)
            if n > limit:
                found.append((node.name, n))
    return found


@pytest.mark.parametrize("path", _modules(), ids=_ids(_modules()))
def test_no_module_is_over_the_limit(path: Path) -> None:
    n = len(path.read_text().splitlines())
    assert n <= MAX_MODULE_LINES, f"{path.relative_to(REPO)} has {n} lines (> {MAX_MODULE_LINES})"


@pytest.mark.parametrize("path", _modules(), ids=_ids(_modules()))
def test_no_function_is_over_the_limit(path: Path) -> None:
    assert long_functions(path.read_text()) == []


def test_the_function_length_checker_counts_code_only() -> None:
    # the ``def`` line counts: 80 statements make 81 lines of code
    body = "\n".join(f"    x{i} = {i}  # a comment" for i in range(80))
    long = f'def f():\n    """A docstring.\n\n    Two lines more.\n    """\n\n{body}\n'
    assert long_functions(long) == [("f", 81)]
    short = f'def f():\n    """Doc."""\n    # only a comment\n\n{body[: body.rfind(chr(10))]}\n'
    assert long_functions(short) == []


def _listed_modules() -> set[str]:
    """Module paths named in the architecture doc's tree, e.g. ``search/loop.py``."""
    text = ARCHITECTURE.read_text()
    tree = text.split("## The tree", 1)[1].split("```", 2)[1]
    listed: set[str] = set()
    folders: list[tuple[int, str]] = []
    for line in tree.splitlines():
        m = re.match(r"^( *)(\S+)", line)
        if not m or m.group(2) == "src/etsearch/":
            continue
        indent, name = len(m.group(1)), m.group(2)
        while folders and folders[-1][0] >= indent:
            folders.pop()
        if name.endswith("/"):
            folders.append((indent, name.rstrip("/")))
        elif name.endswith(".py"):
            listed.add("/".join([f for _, f in folders] + [name]))
    return listed


def test_every_module_is_in_the_architecture_doc() -> None:
    modules = {str(p.relative_to(PACKAGE)) for p in _modules()}
    # a package's __init__.py is listed by its folder
    wanted = {m for m in modules if not m.endswith("__init__.py") or m == "__init__.py"}
    listed = _listed_modules()
    assert sorted(wanted - listed) == [], "modules missing from docs/architecture.md's tree"
    assert sorted(listed - modules) == [], "docs/architecture.md lists modules that do not exist"


def _enum_values() -> dict[str, list[str]]:
    values: dict[str, list[str]] = {}
    for name in dir(choices):
        obj = getattr(choices, name)
        if (
            isinstance(obj, type)
            and issubclass(obj, enum.Enum)
            and obj.__module__ == choices.__name__
        ):
            for member in obj:
                values.setdefault(str(member.value), []).append(f"{name}.{member.name}")
    return values


def bare_enum_strings(source: str, values: dict[str, list[str]]) -> list[tuple[int, str]]:
    """(line, string) of every bare string that is compared with, or matched as, an enum value.

    Seen: ``x == "ray"``, ``"ray" != x``, ``x in ("left", "right")`` and ``case "ray":``.
    """
    found: list[tuple[int, str]] = []

    def strings(node: ast.AST, membership: bool) -> list[str]:
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            return [node.value]
        if membership and isinstance(node, ast.Tuple | ast.List | ast.Set):
            return [e.value for e in node.elts if isinstance(e, ast.Constant)]
        return []

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            left = node.left
            for op, right in zip(node.ops, node.comparators, strict=True):
                membership = isinstance(op, ast.In | ast.NotIn)
                for side in (left, right):
                    found += [(node.lineno, s) for s in strings(side, membership) if s in values]
                left = right
        elif isinstance(node, ast.MatchValue):
            found += [(node.lineno, s) for s in strings(node.value, False) if s in values]
    return found


@pytest.mark.parametrize("path", _modules(), ids=_ids(_modules()))
def test_enum_values_are_compared_as_members(path: Path) -> None:
    values = _enum_values()
    found = bare_enum_strings(path.read_text(), values)
    assert found == [], "compare with the enum member: " + ", ".join(
        f"line {line}: {s!r} is {' or '.join(values[s])}" for line, s in found
    )


def test_the_enum_checker_sees_every_form() -> None:
    values = {"ray": ["Executor.RAY"], "left": ["Eye.LEFT"]}
    source = (
        'a = x == "ray"\nb = "ray" != x\nc = x in ("left", "other")\n'
        'match x:\n    case "ray":\n        pass\nd = x == Executor.RAY\ne = x == "other"\n'
    )
    assert bare_enum_strings(source, values) == [(1, "ray"), (2, "ray"), (3, "left"), (5, "ray")]


def _is_any_dict(annotation: ast.expr | None) -> bool:
    return annotation is not None and ast.unparse(annotation).replace(" ", "") in {
        "dict[str,Any]",
        "Dict[str,Any]",
        "dict[str,typing.Any]",
    }


def dict_returning_functions(source: str) -> list[str]:
    """Public functions and methods of ``source`` annotated to return ``dict[str, Any]``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if (
            isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
            and not node.name.startswith("_")
            and node.name not in DICT_RETURNING
            and _is_any_dict(node.returns)
        ):
            found.append(node.name)
    return found


@pytest.mark.parametrize("path", _modules(), ids=_ids(_modules()))
def test_no_public_function_returns_an_untyped_dict(path: Path) -> None:
    assert dict_returning_functions(path.read_text()) == []


def test_the_dict_checker_sees_a_public_function() -> None:
    source = (
        "def report() -> dict[str, Any]: ...\n"
        "def _helper() -> dict[str, Any]: ...\n"
        "class R:\n    def to_dict(self) -> dict[str, Any]: ...\n"
        "    def summary(self) -> dict[str, Any]: ...\n"
    )
    assert dict_returning_functions(source) == ["report", "summary"]


TRACKER = re.compile(r"\bissues? \d+", re.IGNORECASE)


def _project_text_files() -> list[Path]:
    roots = [REPO / "src", REPO / "tests", REPO / "notebooks", REPO / "scenarios", REPO / "models"]
    found = [p for root in roots for p in root.rglob("*") if p.is_file()]
    found += [REPO / "pyproject.toml", REPO / ".ci" / "run"]
    return sorted(
        p
        for p in found
        if p.suffix in {".py", ".ipynb", ".yaml", ".xml", ".json", ".toml", ""}
        and "__pycache__" not in p.parts
    )


def test_no_reference_to_an_outside_tracker() -> None:
    found = []
    for path in _project_text_files():
        if path == Path(__file__).resolve():
            continue
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if TRACKER.search(line):
                found.append(f"{path.relative_to(REPO)}:{number}")
    assert found == [], "say what is meant instead of naming a tracker's issue"
