"""YAML files: the strict loader, its size limits, and ``--set section.field=value`` overrides.

The loader refuses duplicate keys, nesting deeper than :data:`MAX_YAML_DEPTH`, documents that
expand to more than :data:`MAX_YAML_NODES` nodes and files larger than :data:`MAX_YAML_BYTES`.
It reads YAML 1.2's core schema, not PyYAML's YAML 1.1: ``1e6`` is a number, ``017`` is 17,
``2001-12-14`` is text; the YAML 1.1 forms that 1.2 reads otherwise (``yes``/``no``/``on``/``off``
booleans, base-60 numbers such as ``1:30``), tags outside the core schema (``!!binary``,
``!!timestamp``, ``!!set``, local tags) and complex keys (``? [a, b]: 1``) are refused. Every
problem is a one-line :class:`~etsearch.errors.ScenarioError`.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from etsearch.errors import FileError, ScenarioError
from etsearch.files import read_regular_bytes

__all__ = [
    "MAX_YAML_BYTES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "NOT_YAML12",
    "apply_overrides",
    "parse_override",
    "parse_yaml",
    "read_yaml_file",
]


#: Largest YAML file or ``--set`` value read, in [bytes] (scenarios are a few kB).
MAX_YAML_BYTES = 1 << 20

#: Deepest nesting of lists and mappings a YAML document may have.
MAX_YAML_DEPTH = 64

#: Most nodes a YAML document may hold once its aliases are expanded (an alias bomb of nine
#: nested levels expands to about 10⁹).
MAX_YAML_NODES = 100_000


#: The tags of YAML 1.2's core schema (and the merge key ``<<``); any other is refused.
_CORE_TAGS = frozenset(
    f"tag:yaml.org,2002:{name}"
    for name in ("str", "int", "float", "bool", "null", "seq", "map", "merge")
)
#: Tags the resolver gives the YAML 1.1 forms that YAML 1.2 reads otherwise (then refused).
_YAML11_BOOL = "tag:etsearch,2026:yaml11-bool"
_YAML11_SEXAGESIMAL = "tag:etsearch,2026:yaml11-sexagesimal"
_DIGITS = list("-+0123456789")


#: The ``context`` of the loader's errors for a YAML 1.1 form, a tag outside the core schema or
#: a complex key, so the message says so instead of "malformed YAML".
NOT_YAML12 = "not plain YAML 1.2"


def _not_yaml12(problem: str, mark: yaml.Mark | None) -> yaml.MarkedYAMLError:
    return yaml.constructor.ConstructorError(NOT_YAML12, None, problem, mark)


def _refuse(node: yaml.Node) -> None:
    """Refuse a node that YAML 1.2's core schema would not read as PyYAML's YAML 1.1 does."""
    value = node.value if isinstance(node, yaml.ScalarNode) else None
    if node.tag == _YAML11_BOOL:
        problem = f"{value!r} is a YAML 1.1 boolean; write true or false, or quote it for text"
    elif node.tag == _YAML11_SEXAGESIMAL:
        problem = (
            f"{value!r} is a YAML 1.1 base-60 number; write the number itself, or quote it for text"
        )
    elif node.tag not in _CORE_TAGS:
        problem = (
            f"the tag {node.tag!r} is not in YAML 1.2's core schema (str, int, float, bool, "
            "null, seq, map)"
        )
    else:
        return
    raise _not_yaml12(problem, node.start_mark)


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys, deep nesting and alias bombs.

    Nesting deeper than :data:`MAX_YAML_DEPTH` and documents that expand to more than
    :data:`MAX_YAML_NODES` nodes (aliases counted as often as they are used) are a
    ``yaml.composer.ComposerError`` before anything is constructed.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: yaml.Node | int | None) -> yaml.Node:
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                # types-PyYAML leaves Parser.peek_event untyped
                event = self.peek_event()  # type: ignore[no-untyped-call]
                raise yaml.composer.ComposerError(
                    None, None, f"nesting deeper than {MAX_YAML_DEPTH} levels", event.start_mark
                )
            node = super().compose_node(parent, index)
            _refuse(node)
            return node
        finally:
            self._depth -= 1

    def get_single_node(self) -> yaml.Node | None:
        node = super().get_single_node()
        if node is not None and _expanded_nodes(node, {}, set()) > MAX_YAML_NODES:
            raise yaml.composer.ComposerError(
                None,
                None,
                f"the document expands to more than {MAX_YAML_NODES} nodes (aliases counted "
                "each time they are used)",
                node.start_mark,
            )
        return node


def _expanded_nodes(node: yaml.Node, memo: dict[int, int], busy: set[int]) -> int:
    """How many nodes ``node`` stands for once every alias is expanded (memoised per node)."""
    known = memo.get(id(node))
    if known is not None:
        return known
    if id(node) in busy:  # a recursive alias: infinite once expanded
        return MAX_YAML_NODES + 1
    busy.add(id(node))
    count = 1
    if isinstance(node, yaml.SequenceNode):
        for child in node.value:
            count += _expanded_nodes(child, memo, busy)
            if count > MAX_YAML_NODES:
                break
    elif isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            count += _expanded_nodes(key, memo, busy) + _expanded_nodes(value, memo, busy)
            if count > MAX_YAML_NODES:
                break
    busy.discard(id(node))
    memo[id(node)] = count
    return count


def _construct_int(loader: _StrictLoader, node: yaml.ScalarNode) -> int:
    """A YAML 1.2 integer: decimal (leading zeros allowed), ``0o`` octal or ``0x`` hex."""
    text = str(loader.construct_scalar(node))
    sign, digits = (-1, text[1:]) if text.startswith("-") else (1, text.lstrip("+"))
    base = {"0o": 8, "0x": 16}.get(digits[:2], 10)
    try:
        return sign * int(digits[2:] if base != 10 else digits, base)
    except ValueError as exc:
        raise _not_yaml12(f"{text!r} is not a YAML 1.2 integer", node.start_mark) from exc


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    out: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        if not isinstance(key_node, yaml.ScalarNode):
            raise _not_yaml12(
                "a complex key (a list or a mapping used as a key); keys are plain names",
                key_node.start_mark,
            )
        key = loader.construct_object(key_node, deep=True)
        if key in out:
            mark = key_node.start_mark
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (line {mark.line + 1})", mark
            )
        out[key] = loader.construct_object(value_node, deep=True)
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_StrictLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)

# YAML 1.2's core schema, not PyYAML's YAML 1.1 resolvers: true/false only, decimal, 0o and 0x
# integers (017 is 17, not 15), 1e6 a number, no implicit timestamps; the YAML 1.1 forms that
# would mean something else under 1.2 are refused (_YAML11), not silently read.
_StrictLoader.yaml_implicit_resolvers = {}
for _tag, _pattern, _first in (
    ("null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    ("bool", r"^(?:true|True|TRUE|false|False|FALSE)$", list("tTfF")),
    (_YAML11_BOOL, r"^(?:yes|Yes|YES|no|No|NO|on|On|ON|off|Off|OFF)$", list("yYnNoO")),
    (_YAML11_SEXAGESIMAL, r"^[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?$", _DIGITS),
    ("int", r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", _DIGITS),
    (
        "float",
        r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
        r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
        [*_DIGITS, "."],
    ),
    ("merge", r"^(?:<<)$", ["<"]),
):
    _StrictLoader.add_implicit_resolver(
        _tag if ":" in _tag else f"tag:yaml.org,2002:{_tag}", re.compile(_pattern), _first
    )


def _set_path(data: dict[str, object], dotted: str, value: object) -> None:
    parts = dotted.split(".")
    if not all(parts):
        raise ScenarioError(f"--set {dotted!r}: a key looks like section.field, e.g. policy.k_est")
    node: Any = data
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = {}
            node[part] = child
        if not isinstance(child, dict):
            raise ScenarioError(f"--set {dotted!r}: {part!r} is a value, not a section")
        node = child
    node[parts[-1]] = value


def apply_overrides(data: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, object]:
    """Apply ``section.field=value`` overrides to raw scenario data.

    Values are parsed as YAML scalars or lists (``3``, ``0.5``, ``true``, ``[1920, 1080]``).

    Returns:
        A copy of ``data`` (through JSON) with the overrides set: raw data, not yet validated
        (:func:`etsearch.config.scenario.parse_scenario` does that), hence ``object`` values.

    Raises:
        ScenarioError: An override is not of the form ``key=value``.
    """
    out: dict[str, object] = json.loads(json.dumps(data, default=str))
    for item in overrides:
        key, value = parse_override(item)
        _set_path(out, key, value)
    return out


def parse_override(item: str) -> tuple[str, object]:
    """Split one ``section.field=value`` override into its key and its parsed value.

    Values are parsed as YAML scalars or lists (``3``, ``0.5``, ``true``, ``[1920, 1080]``).

    Raises:
        ScenarioError: ``item`` is not of the form ``key=value`` or its value is not YAML.
    """
    key, sep, raw = item.partition("=")
    if not sep or not key.strip():
        raise ScenarioError(f"--set {item!r}: expected section.field=value")
    if len(raw) > MAX_YAML_BYTES:
        raise ScenarioError(
            f"--set {key.strip()!r}: the value is longer than {MAX_YAML_BYTES} bytes"
        )
    try:
        value = yaml.load(raw, Loader=_StrictLoader)
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioError(f"--set {key.strip()!r}: cannot parse the value: {problem}") from exc
    return key.strip(), value


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text with the strict loader: no duplicate keys; bounded size, depth, aliases.

    The limits are :data:`MAX_YAML_BYTES`, :data:`MAX_YAML_DEPTH` and :data:`MAX_YAML_NODES`.

    Args:
        text: The YAML document.
        source: Name used in error messages (usually the file path).

    Raises:
        ScenarioError: The text is too long or not valid YAML within those limits.
    """
    if len(text) > MAX_YAML_BYTES:
        raise ScenarioError(f"{source}: the file is larger than {MAX_YAML_BYTES} bytes")
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        what = NOT_YAML12 if getattr(exc, "context", None) == NOT_YAML12 else "malformed YAML"
        raise ScenarioError(f"{source}: {what}{where}: {problem}") from exc
    except RecursionError as exc:  # a safety net below MAX_YAML_DEPTH's own check
        raise ScenarioError(f"{source}: malformed YAML: nested too deeply") from exc


def read_yaml_file(path: str | Path, what: str) -> Any:
    """Read a YAML file (a scenario, a sweep, a suite) with :func:`parse_yaml`'s limits.

    Args:
        path: The file.
        what: What the file is, for the messages (``"scenario"``, ``"sweep"``).

    Raises:
        ScenarioError: The file is missing, not a file, too large, not UTF-8 text (a binary
            file), unreadable or not valid YAML.
    """
    path = Path(path)
    source = str(path)
    try:
        if not path.exists():
            raise ScenarioError(f"{source}: {what} file not found")
        if not path.is_file():
            raise ScenarioError(f"{source}: not a file")
    except OSError as exc:  # a name longer than the file system allows, a loop of symlinks
        raise ScenarioError(f"{source}: cannot read the file: {exc.strerror or exc}") from exc
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise ScenarioError(
                f"{source}: the {what} file is {size} bytes, more than {MAX_YAML_BYTES}"
            )
        # read on the open file, with the bound: the file may have been swapped meanwhile
        text = read_regular_bytes(path, MAX_YAML_BYTES, f"{what} file").decode("utf-8")
    except FileError as exc:
        raise ScenarioError(f"{source}: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{source}: not a text file (not UTF-8 at byte {exc.start}); a {what} file is YAML"
        ) from exc
    except OSError as exc:
        raise ScenarioError(f"{source}: cannot read the file: {exc.strerror or exc}") from exc
    return parse_yaml(text, source)
