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

from collections.abc import Iterator
from enum import Enum
from typing import Any, Self

from pydantic import BaseModel, ConfigDict, ValidationError
from pydantic_core import ErrorDetails

from etsearch.errors import ScenarioError

__all__ = ["SETTINGS_CONFIG", "Settings", "error_text", "in_section"]

#: Strict (no "1.0" for a number, no 1 for a flag), frozen, no unknown keys, no NaN or inf.
SETTINGS_CONFIG = ConfigDict(strict=True, frozen=True, extra="forbid", allow_inf_nan=False)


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
