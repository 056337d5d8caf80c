"""The scenario JSON Schema: generated from the models, shipped up to date, agreeing with them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import yaml

from etsearch import ScenarioError, scenarios_dir
from etsearch.cli import main
from etsearch.config.bundled import FileKind, bundled_files
from etsearch.config.scenario import parse_scenario
from etsearch.config.schema import JSON_SCHEMA_DIALECT, scenario_json_schema
from etsearch.config.section import Section
from etsearch.config.yaml_files import _StrictLoader
from etsearch.settings import UNIT_KEY, field_docs, unit_of

SCHEMA_FILE = scenarios_dir() / "scenario.schema.json"
SCENARIOS = [f.path for f in bundled_files(FileKind.SCENARIO)]  # not the sweeps and suites
VALIDATOR = jsonschema.Draft202012Validator(scenario_json_schema())


def _read(path: Path) -> dict[str, Any]:
    data: dict[str, Any] = yaml.load(path.read_text(encoding="utf-8"), Loader=_StrictLoader)
    return data


def test_the_schema_is_a_valid_draft_2020_12_schema() -> None:
    schema = scenario_json_schema()
    assert schema["$schema"] == JSON_SCHEMA_DIALECT
    jsonschema.Draft202012Validator.check_schema(schema)
    sections = {"robot", "space", "energy", "noise", "policy", "scene", "simulation"}
    assert sections <= set(schema["properties"])
    assert schema["additionalProperties"] is False


def test_the_shipped_schema_file_is_up_to_date() -> None:
    shipped = json.loads(SCHEMA_FILE.read_text(encoding="utf-8"))
    assert shipped == scenario_json_schema(), (
        "regenerate it: etsearch schema scenario --out scenarios/scenario.schema.json"
    )


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_shipped_scenario_fits_the_schema(path: Path) -> None:
    errors = [e.message for e in VALIDATOR.iter_errors(_read(path))]
    assert errors == []


@pytest.mark.parametrize(
    ("section", "patch"),
    [
        ("policy", {"k_estt": 3}),  # unknown key
        ("policy", {"k_est": "ten"}),  # wrong type
        ("energy", {"motors": {"preset": "nope"}}),  # not one of the presets
        ("noise", {"field": {"kind": "nope"}}),  # unknown field kind
        ("energy", {"reference": "jerky"}),  # not one of the references
    ],
)
def test_the_schema_and_the_loader_refuse_the_same_mistakes(
    section: str, patch: dict[str, Any]
) -> None:
    data = _read(scenarios_dir() / "paper.yaml")
    data[section] = {**data.get(section, {}), **patch}
    assert list(VALIDATOR.iter_errors(data)), f"the schema accepts {patch}"
    with pytest.raises(ScenarioError):
        parse_scenario(data)


def test_schema_command_prints_or_writes_the_schema(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["schema", "scenario"])
    assert info.value.code == 0
    assert json.loads(capsys.readouterr().out) == scenario_json_schema()
    target = tmp_path / "sub" / "scenario.schema.json"
    with pytest.raises(SystemExit):
        main(["schema", "scenario", "--out", str(target)])
    assert json.loads(target.read_text(encoding="utf-8")) == scenario_json_schema()


def _types(prop: dict[str, Any]) -> set[str]:
    """Every JSON type a property may take, its alternatives and items included."""
    found: set[str] = set()
    kind = prop.get("type")
    found |= {kind} if isinstance(kind, str) else set(kind or ())
    for key in ("anyOf", "oneOf", "allOf", "prefixItems"):
        for sub in prop.get(key, []):
            found |= _types(sub)
    if isinstance(prop.get("items"), dict):
        found |= _types(prop["items"])
    return found


def undocumented(schema: dict[str, Any]) -> list[str]:
    """``Model.field`` of each property without a description, or numeric and without a unit."""
    models = [(str(schema.get("title", "")), schema), *schema.get("$defs", {}).items()]
    missing = []
    for name, model in models:
        for field, prop in model.get("properties", {}).items():
            if not str(prop.get("description", "")).strip():
                missing.append(f"{name}.{field}: no description")
            elif _types(prop) & {"number", "integer"} and not prop.get(UNIT_KEY):
                missing.append(f"{name}.{field}: no unit")
    return missing


def test_every_field_has_a_description_and_a_number_its_unit() -> None:
    schema = scenario_json_schema()
    assert undocumented(schema) == []
    fields = sum(len(m.get("properties", {})) for m in [schema, *schema["$defs"].values()])
    assert fields > 150
    energy = schema["$defs"]["EnergyConfig"]["properties"]
    assert energy["tau_in"][UNIT_KEY] == "s" and energy["e_bound"][UNIT_KEY] == "J"
    assert "τ_in" in energy["tau_in"]["description"]
    motors = schema["$defs"]["MotorsConfig"]["properties"]  # from MotorParameters' docstring
    assert motors["K_m"][UNIT_KEY] == "N·m/A" and motors["r"][UNIT_KEY] == "1"


def test_a_field_without_its_text_or_unit_is_found() -> None:
    class Bare(Section):
        """A section whose docstring forgets a field and a unit.

        Attributes:
            length: How long it is.
        """

        length: float = 1.0
        count: int = 2
        flag: bool = False

    schema = Bare.model_json_schema()
    assert undocumented(schema) == [
        "Bare.length: no unit",
        "Bare.count: no description",
        "Bare.flag: no description",
    ]


def test_field_docs_read_the_attributes_and_units() -> None:
    class Doc(Section):
        """Text.

        Attributes:
            a, b: Two lengths, in [m], > 0; the second
                line goes on.
            c (int): A count [-], in [1, 10].

        Raises:
            ScenarioError: never.
        """

    docs = field_docs(Doc)
    assert docs == {
        "a": "Two lengths, in [m], > 0; the second line goes on.",
        "b": "Two lengths, in [m], > 0; the second line goes on.",
        "c": "A count [-], in [1, 10].",
    }
    assert [unit_of(docs[k]) for k in "ac"] == ["m", "1"]
    assert unit_of("a fraction, in [0, 1]") is None


#: The JSON Schema keywords that bound a value (a range, or the list of the values allowed).
_BOUNDS = ('"minimum"', '"maximum"', '"exclusiveMinimum"', '"exclusiveMaximum"', '"enum"')


def unbounded(schema: dict[str, Any]) -> list[str]:
    """``Model.field`` of each property with a unit whose schema bounds none of its numbers."""
    models = [(str(schema.get("title", "")), schema), *schema.get("$defs", {}).items()]
    return [
        f"{name}.{field}"
        for name, model in models
        for field, prop in model.get("properties", {}).items()
        if prop.get(UNIT_KEY) and not any(key in json.dumps(prop) for key in _BOUNDS)
    ]


def test_every_field_with_a_unit_has_a_range_in_the_schema() -> None:
    schema = scenario_json_schema()
    assert unbounded(schema) == []
    mismatch = schema["$defs"]["MismatchConfig"]["properties"]["J_m_scale"]
    assert {"exclusiveMinimum": 0.0, "maximum": 10.0, "type": "number"} in mismatch["anyOf"]
    # a field with a unit and no bound is found
    bare = {"$defs": {"M": {"properties": {"t": {"type": "number", UNIT_KEY: "s"}}}}}
    assert unbounded(bare) == ["M.t"]
