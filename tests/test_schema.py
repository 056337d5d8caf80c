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
from etsearch.config.yaml_files import _StrictLoader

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
