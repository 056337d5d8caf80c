"""A policy from outside the package, built and held to the loop's rules.

``policy.name`` may name an installed entry point of the group ``etsearch.policies`` or a
``module:attribute`` (:mod:`etsearch.plugins`). What it names is either a subclass of
:class:`~etsearch.search.policy.BasePolicy` or a callable that returns an instance of one; it is
called with the keyword arguments every policy gets (:data:`POLICY_INPUTS`). Every decision of
such a policy is checked against the explorable set
(:meth:`~etsearch.search.policy.BasePolicy.explorable`): a move the budget or the return rule
forbids raises :class:`~etsearch.errors.PolicyError` instead of being made.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from etsearch.errors import PolicyError
from etsearch.plugins import load_policy_object
from etsearch.search.policy import BasePolicy, Decision

__all__ = ["POLICY_INPUTS", "build_external_policy"]

#: The keyword arguments a policy from outside is built with (:class:`BasePolicy`'s fields).
POLICY_INPUTS = (
    "positions",
    "rows",
    "e_threshold",
    "rng",
    "return_reserve",
    "estimator_noise",
    "frame_energy_J",
)


def build_external_policy(name: str, inputs: dict[str, Any]) -> BasePolicy:
    """The policy ``name`` names, built from ``inputs`` (:data:`POLICY_INPUTS`) and checked.

    Raises:
        PolicyError: It cannot be loaded, is not a policy or a factory of one, or its
            constructor refuses the inputs.
    """
    target = load_policy_object(name)
    if isinstance(target, type) and not issubclass(target, BasePolicy):
        raise PolicyError(
            f"policy {name}: {target.__qualname__} does not derive from "
            "etsearch.search.policy.BasePolicy"
        )
    if not callable(target):
        raise PolicyError(f"policy {name}: {type(target).__name__} is neither a class nor callable")
    try:
        policy = target(**inputs)
    except TypeError as exc:
        raise PolicyError(
            f"policy {name}: cannot build it with the keyword arguments {', '.join(inputs)}: {exc}"
        ) from exc
    if not isinstance(policy, BasePolicy):
        raise PolicyError(
            f"policy {name}: the factory returned {type(policy).__name__}, not a BasePolicy"
        )
    policy.__dict__["decide"] = _checked(policy, policy.decide, name)
    return policy


def _checked(
    policy: BasePolicy, decide: Callable[[int, float], Decision], name: str
) -> Callable[[int, float], Decision]:
    """``decide`` that refuses a move outside the explorable set."""

    def checked_decide(current: int, energy_left: float) -> Decision:
        decision = decide(current, energy_left)
        node = decision.next_node
        mask, _, _ = policy.explorable(current, energy_left)
        if not isinstance(node, int | np.integer):
            raise PolicyError(f"policy {name} chose {node!r}: next_node must be a node index")
        if node != current and not (0 <= node < mask.size and mask[node]):
            raise PolicyError(
                f"policy {name} chose node {node} from node {current} with {energy_left:.6g} J "
                "to spend, outside the explorable set (the budget or the return rule forbids "
                "it); choose from BasePolicy.explorable()"
            )
        return decision

    return checked_decide
