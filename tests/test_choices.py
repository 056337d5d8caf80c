"""Every registry of named choices has exactly its enum's members as keys, and the layers agree."""

from __future__ import annotations

from dataclasses import fields
from enum import StrEnum
from typing import Any, get_args

import pytest

from etsearch import choices
from etsearch.choices import (
    Backend,
    Channel,
    EstimatorName,
    Executor,
    FieldKind,
    LightRig,
    Metering,
    MotorPreset,
    PolicyName,
)
from etsearch.config.scenario import FIELDS, EnergyConfig, MotorsConfig
from etsearch.dynamics.energy import EnergySettings
from etsearch.experiments.executors import EXECUTORS
from etsearch.robot.motors import MOTOR_PRESETS, MotorParameters
from etsearch.search.baselines import POLICIES, POLICY_NAMES
from etsearch.sim.backends import BACKENDS
from etsearch.sim.cell import LIGHT_RIGS
from etsearch.vision.noise import ESTIMATOR_NAMES, ESTIMATORS
from etsearch.vision.noise.channels import CHANNELS as ESTIMATE_CHANNELS
from etsearch.vision.sensor import CHANNELS, METERING

REGISTRIES: list[tuple[str, Any, type[StrEnum]]] = [
    ("POLICIES", POLICIES, PolicyName),
    ("POLICY_NAMES", POLICY_NAMES, PolicyName),
    ("ESTIMATORS", ESTIMATORS, EstimatorName),
    ("ESTIMATOR_NAMES", ESTIMATOR_NAMES, EstimatorName),
    ("FIELDS", FIELDS, FieldKind),
    ("MOTOR_PRESETS", MOTOR_PRESETS, MotorPreset),
    ("BACKENDS", BACKENDS, Backend),
    ("EXECUTORS", EXECUTORS, Executor),
    ("LIGHT_RIGS", LIGHT_RIGS, LightRig),
    ("sensor.CHANNELS", CHANNELS, Channel),
    ("noise.CHANNELS", ESTIMATE_CHANNELS, Channel),
    ("METERING", METERING, Metering),
]


@pytest.mark.parametrize(("name", "registry", "enum"), REGISTRIES, ids=[r[0] for r in REGISTRIES])
def test_registry_keys_are_the_enum_members(name: str, registry: Any, enum: type[StrEnum]) -> None:
    # In the enum's order: the first member is the default wherever a default is listed first.
    assert [str(k) for k in registry] == [m.value for m in enum], name


def test_every_choice_is_a_str_enum_exported_once() -> None:
    exported = {getattr(choices, n) for n in choices.__all__}
    assert all(isinstance(e, type) and issubclass(e, StrEnum) for e in exported)
    assert len(exported) == len(choices.__all__)


@pytest.mark.parametrize("kind", list(FieldKind))
def test_each_field_section_is_tagged_with_its_key(kind: FieldKind) -> None:
    assert get_args(FIELDS[kind].model_fields["kind"].annotation) == (kind.value,)


def test_policies_build_the_policy_they_are_named_after() -> None:
    from etsearch.search.baselines import BruteForcePolicy, GpEiPolicy, RandomPolicy

    built = {
        name: factory({"positions": None, "rows": None, "e_threshold": 0.0, "rng": None}, 5, 5, "")
        for name, factory in POLICIES.items()
        if name in (PolicyName.RANDOM, PolicyName.BRUTE_FORCE, PolicyName.GP_EI)
    }
    assert type(built[PolicyName.RANDOM]) is RandomPolicy
    assert type(built[PolicyName.BRUTE_FORCE]) is BruteForcePolicy
    assert type(built[PolicyName.GP_EI]) is GpEiPolicy


def test_the_energy_section_embeds_the_domain_settings() -> None:
    # One definition of the fields, defaults and rules: the section is the domain's settings
    # plus the budget, the motors and the search-level online correction, in the key order of a
    # scenario file.
    assert issubclass(EnergyConfig, EnergySettings)
    for key, info in EnergySettings.model_fields.items():
        assert repr(EnergyConfig.model_fields[key]) == repr(info)
    assert list(EnergyConfig.model_fields) == [
        "e_bound",
        "e_threshold",
        *EnergySettings.model_fields,
        "motors",
        "online_correction",
    ]


def test_the_motors_section_overrides_exactly_the_motor_parameters() -> None:
    overrides = [k for k in MotorsConfig.model_fields if k != "preset"]
    assert overrides == [f.name for f in fields(MotorParameters)]
