"""The base of every frozen, validated settings object of the domain packages.

A domain package (:mod:`etsearch.robot`, :mod:`etsearch.dynamics`, ...) declares its settings
once, as a subclass of :class:`Settings`: the fields, their defaults, their units and their
rules. The scenario schema (:mod:`etsearch.config.scenario`) embeds those classes as its
sections, so that a rule is written once; the scenario layer only adds the YAML path
(``energy.tau_delay``) to the messages. Built directly, a settings object reports a bad value as
a :class:`~etsearch.errors.ScenarioError` that names the class and the field, not a YAML path.

This is a base module: it imports nothing from etsearch but :mod:`etsearch.errors`.
"""

from __future__ import annotations

import inspect
import re
from collections.abc import Iterator
from enum import Enum
from typing import Any, Self

from pydantic import BaseModel, ConfigDict, ValidationError
from pydantic_core import ErrorDetails

from etsearch.errors import ScenarioError

__all__ = [
    "SETTINGS_CONFIG",
    "UNIT_KEY",
    "Settings",
    "describe_fields",
    "error_text",
    "field_docs",
    "in_section",
    "unit_of",
]

#: The JSON Schema keyword that carries a field's unit (``"s"``, ``"m"``, ``"J"``; ``"1"`` for
#: a dimensionless number), beside its ``description``.
UNIT_KEY = "x-unit"

_ENTRY = re.compile(r"^    ([A-Za-z_][\w, ]*?)(?: \([^)]*\))?: (.*)$")
_UNIT = re.compile(r"\[([^\[\],]+)\]")


def _attributes(doc: str) -> dict[str, str]:
    """The entries of a Google-style ``Attributes:`` section: field name -> its text."""
    entries: dict[str, str] = {}
    names: list[str] = []
    inside = False
    for line in doc.splitlines():
        if line.strip() == "Attributes:" and not line.startswith(" "):
            inside = True
            continue
        if not inside or not line.strip():
            continue
        if not line.startswith(" "):  # the next section
            break
        entry = _ENTRY.match(line)
        if entry:
            names = [n.strip() for n in entry.group(1).split(",")]
            entries.update(dict.fromkeys(names, entry.group(2).strip()))
        elif line.startswith("        "):
            for name in names:
                entries[name] += " " + line.strip()
    return entries


def field_docs(cls: type) -> dict[str, str]:
    """Each field's text in the ``Attributes:`` sections of ``cls`` and its bases.

    The docstring of a settings type is the one place its fields are described (with their
    units, ``in [s]``); the scenario schema's descriptions come from here. A subclass's entry
    replaces its base's. A section whose fields are another type's (``energy.motors``, the
    fields of ``MotorParameters``) names that type in its ``field_docs_from`` class variable,
    and its own entries come after that type's.
    """
    docs: dict[str, str] = {}
    for source in getattr(cls, "field_docs_from", ()):
        docs.update(field_docs(source))
    for klass in reversed(cls.__mro__):
        own = klass.__dict__.get("__doc__")
        if isinstance(own, str) and not klass.__module__.startswith("pydantic"):
            docs.update(_attributes(inspect.cleandoc(own)))
    return docs


def unit_of(text: str) -> str | None:
    """The unit a field's text names: its first bracket without a comma, ``in [s]`` -> ``"s"``.

    An interval (``[0, 1]``) is no unit; ``[-]``, the docstrings' mark of a dimensionless
    number, gives ``"1"``. None when the text names no unit.
    """
    found = _UNIT.search(text)
    if not found:
        return None
    unit = found.group(1).strip()
    return "1" if unit == "-" else unit


def describe_fields(schema: dict[str, Any], cls: type) -> None:
    """Give each property of a model's JSON Schema its description and unit (:func:`field_docs`).

    Pydantic calls it for every settings type and section (``json_schema_extra``).
    """
    docs = field_docs(cls)
    for name, prop in schema.get("properties", {}).items():
        text = docs.get(name)
        if text is None or not isinstance(prop, dict):
            continue
        prop["description"] = " ".join(text.split())
        unit = unit_of(text)
        if unit is not None:
            prop[UNIT_KEY] = unit


#: Strict (no "1.0" for a number, no 1 for a flag), frozen, no unknown keys, no NaN or inf;
#: the JSON Schema describes every field from the docstrings (:func:`field_docs`).
SETTINGS_CONFIG = ConfigDict(
    strict=True,
    frozen=True,
    extra="forbid",
    allow_inf_nan=False,
    json_schema_extra=describe_fields,
)


def error_text(error: ErrorDetails, where: str) -> str:
    """One line for one pydantic error: ``where = value: rule`` (or ``where: ... missing``).

    Args:
        error: One entry of :meth:`pydantic.ValidationError.errors`.
        where: The name of the field, as the reader should see it.
    """
    if error["type"] == "missing":
        return f"{where}: required field is missing"
    text = str(error["msg"]).removeprefix("Value error, ")
    return f"{where} = {error.get('input')!r}: {text}"


def in_section(section: str, exc: ScenarioError) -> ScenarioError:
    """A domain object's error about one of its fields, with the YAML path of its section added.

    Args:
        section: Dotted YAML path of the section that built the object (``"energy.motors"``).
        exc: The domain's error; its ``field`` names the field within the object.
    """
    text = str(exc)
    if exc.field and text.startswith(exc.field):
        return ScenarioError(f"{section}.{text}", field=f"{section}.{exc.field}")
    return ScenarioError(f"{section}: {text}", field=section)


class Settings(BaseModel):
    """Frozen, strictly validated settings; see the module docstring.

    Raises:
        ScenarioError: On construction, for the first bad field (``field`` is its name).
    """

    model_config = SETTINGS_CONFIG

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:
            errors = exc.errors(include_url=False)
            field = ".".join(str(p) for p in errors[0]["loc"])
            where = f"{type(self).__name__}.{field}" if field else type(self).__name__
            more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
            raise ScenarioError(error_text(errors[0], where) + more, field=field or None) from None

    # Marks this __init__ as pydantic's own, so that pydantic keeps validating a nested section
    # (a scenario's ``energy``) itself and reports the full path of a bad field.
    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]

    def with_overrides(self, **changes: Any) -> Self:
        """A validated copy with some fields replaced.

        Raises:
            ScenarioError: A replaced value breaks a rule, or names no field.
        """
        return type(self)(**{**dict(self), **changes})

    def __repr_args__(self) -> Iterator[tuple[str | None, Any]]:
        # Choices as their plain values: the repr is part of cache keys.
        for name, value in super().__repr_args__():
            yield name, value.value if isinstance(value, Enum) else value
