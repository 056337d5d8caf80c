"""Policies from outside the package, found by the name a scenario gives (``policy.name``).

Three kinds of name are accepted:

- a built-in policy (:class:`~etsearch.choices.PolicyName`, ``paper``, ``gp_ei``, ...);
- the name of an entry point of the group :data:`POLICY_GROUP` (``etsearch.policies``) of an
  installed distribution, declared in its ``pyproject.toml`` as
  ``[project.entry-points."etsearch.policies"] my_policy = "my_package.policies:MyPolicy"``;
- a reference ``module:attribute`` (``my_package.policies:MyPolicy``), the module importable
  from Python's path or, failing that, from the working folder.

This module checks names and loads the objects they name; what such an object must be (a
:class:`~etsearch.search.policy.BasePolicy` subclass or a factory of one) is checked where the
policy is built, :func:`etsearch.search.baselines.make_policy`.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from dataclasses import asdict, dataclass
from importlib.metadata import entry_points
from typing import Any

from etsearch.choices import PolicyName
from etsearch.errors import PolicyError

__all__ = [
    "POLICY_GROUP",
    "PolicyPlugin",
    "available_policies",
    "check_policy_name",
    "load_policy_object",
    "policy_plugins",
]

#: The entry-point group an installed distribution declares its policies in.
POLICY_GROUP = "etsearch.policies"

#: ``module:attribute``: dotted identifiers either side of one colon.
_REFERENCE = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


@dataclass(frozen=True)
class PolicyPlugin:
    """A policy ``policy.name`` can give: built in, or an installed distribution's entry point.

    Attributes:
        name: What ``policy.name`` gives.
        value: What an entry point points at, ``module:attribute``; None for a built-in one.
        distribution: The distribution that declares it (``etsearch`` for a built-in one).
    """

    name: str
    value: str | None
    distribution: str | None

    @property
    def built_in(self) -> bool:
        """Whether etsearch itself has it (:class:`PolicyName`)."""
        return self.value is None

    def to_dict(self) -> dict[str, Any]:
        """The policy as plain JSON: its fields and ``built_in``."""
        return {**asdict(self), "built_in": self.built_in}


def policy_plugins() -> tuple[PolicyPlugin, ...]:
    """The entry points of :data:`POLICY_GROUP` installed now, by name (the first of a name).

    Read afresh on every call, so a distribution installed while the process runs is seen.
    """
    found: dict[str, PolicyPlugin] = {}
    for ep in sorted(entry_points(group=POLICY_GROUP), key=lambda e: e.name):
        dist = ep.dist.name if ep.dist is not None else None
        found.setdefault(ep.name, PolicyPlugin(ep.name, ep.value, dist))
    return tuple(found[name] for name in sorted(found))


def available_policies() -> tuple[PolicyPlugin, ...]:
    """Every policy a name reaches: the built-in ones, then the installed entry points.

    An entry point that has a built-in policy's name is left out (the built-in one wins).
    """
    built = tuple(PolicyPlugin(p.value, None, "etsearch") for p in PolicyName)
    names = {p.name for p in built}
    return built + tuple(p for p in policy_plugins() if p.name not in names)


def _choices() -> str:
    names = [p.value for p in PolicyName] + [p.name for p in policy_plugins()]
    return f"{', '.join(names)}, or module:attribute"


def check_policy_name(name: str) -> PolicyName | str:
    """``name`` as a :class:`PolicyName` when built in, else checked and returned as it is.

    A reference is checked for its form only (its module is imported when the policy is built);
    any other name must be an installed entry point of :data:`POLICY_GROUP`.

    Raises:
        PolicyError: Not a built-in name, an installed entry point or a ``module:attribute``.
    """
    try:
        return PolicyName(name)
    except ValueError:
        pass
    if ":" in name:
        if not _REFERENCE.match(name):
            raise PolicyError(
                f"policy {name!r} is not a module:attribute reference "
                "(dotted names either side of one colon, e.g. my_package.policies:MyPolicy)"
            )
        return name
    if any(p.name == name for p in policy_plugins()):
        return name
    raise PolicyError(f"unknown policy {name!r}; choose one of {_choices()}")


def load_policy_object(name: str) -> object:
    """The object an entry point's name or a ``module:attribute`` reference names.

    Raises:
        PolicyError: No such entry point, or its module or attribute cannot be loaded.
    """
    checked = check_policy_name(name)
    if isinstance(checked, PolicyName):
        raise PolicyError(f"policy {name!r} is built in: make_policy builds it")
    if ":" in checked:
        return _resolve(name, name)
    (plugin,) = [p for p in policy_plugins() if p.name == name]
    value = str(plugin.value)
    return _resolve(value, f"{name} (entry point {value} of {plugin.distribution})")


def _resolve(reference: str, label: str) -> object:
    """Import ``module:attribute``; the working folder is tried when the module is not found."""
    module_name, _, attribute = reference.partition(":")
    try:
        module = _import(module_name)
    except Exception as exc:  # the user's module: anything it raises is reported in one line
        raise PolicyError(
            f"policy {label}: cannot import {module_name!r} (from Python's path or the "
            f"working folder): {exc}"
        ) from exc
    obj: object = module
    for part in attribute.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PolicyError(
                f"policy {label}: module {module_name!r} has no attribute {attribute!r}"
            ) from None
    return obj


def _import(module_name: str) -> Any:
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        here = os.getcwd()
        if exc.name != module_name.split(".")[0] or here in sys.path:
            raise
        sys.path.append(here)
        return importlib.import_module(module_name)
