"""Inputs that used to end in a traceback or in unbounded work: one line and exit 2 instead.

YAML 1.1 surprises (sexagesimal numbers, ``yes``/``no``, tags outside the core schema, complex
keys) in scenarios, sweeps, suites and ``--set``; sweep seeds that are empty, repeated or hidden
in ``vary``; limits on the runs a sweep, a suite or ``bench invariants`` expands to and on the
loaded size of a noise field; structured arrays in a field file; an image whose header claims
60 000 x 60 000 pixels; a path longer than the file system allows. A hypothesis property feeds
random YAML structure (complex keys, tags, anchors, aliases, merge keys) to the loader.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from etsearch import scenario_path
from etsearch.config.yaml_files import parse_override, parse_yaml
from etsearch.errors import ArgumentError, LimitError, ScenarioError
from etsearch.experiments.sweep import load_sweep
from etsearch.limits import LIMITS, MAX_FIELD_BYTES, MAX_RUNS
from etsearch.vision.fields import load_grid_field
from helpers import cli, one_error_line

FIG22 = str(scenario_path("paper_fig22"))

# --- YAML 1.2, not 1.1 ---------------------------------------------------------------------------

#: A YAML 1.1 form, and what the one-line error must say about it.
YAML11 = {
    "seed: 1:30": "'1:30' is a YAML 1.1 base-60 number",
    "seed: -1:30:00.5": "base-60 number",
    "regeneration: yes": "'yes' is a YAML 1.1 boolean",
    "flag: Off": "'Off' is a YAML 1.1 boolean",
    "name: !!binary aGVsbG8=": "the tag 'tag:yaml.org,2002:binary' is not in YAML 1.2's core",
    "when: !!timestamp 2001-12-14": "tag:yaml.org,2002:timestamp",
    "s: !!set {a, b}": "tag:yaml.org,2002:set",
    "x: !local 3": "the tag '!local'",
    "? [a, b]: 1": "a complex key",
    "? {a: 1}: 1": "a complex key",
    "top: {? [1]: 2}": "a complex key",
}


@pytest.mark.parametrize("text", list(YAML11))
def test_yaml11_forms_are_refused_in_one_line(text: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_yaml(text + "\n", "f.yaml")
    message = str(info.value)
    assert "\n" not in message and message.startswith("f.yaml: not plain YAML 1.2 at line 1")
    assert YAML11[text] in message


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("a: true", True),
        ("a: FALSE", False),
        ("a: 017", 17),  # YAML 1.1 read 15 (octal)
        ("a: 0o17", 15),
        ("a: 0x1f", 31),
        ("a: -12", -12),
        ("a: 1e6", 1e6),
        ("a: .5", 0.5),
        ("a: -.inf", float("-inf")),
        ("a: 2001-12-14", "2001-12-14"),  # no implicit timestamps: text
        ("a: 'yes'", "yes"),  # quoted: text, as YAML 1.2 reads it
        ("a: '1:30'", "1:30"),
        ("a: y", "y"),
        ("a: ~", None),
        ("a: !!str 3", "3"),
        ("a: !!float 3", 3.0),
        ("base: &b {k: 1}\na: {<<: *b, j: 2}", {"k": 1, "j": 2}),
    ],
)
def test_yaml12_core_forms_read_as_yaml12_does(text: str, value: Any) -> None:
    assert parse_yaml(text, "f.yaml")["a"] == value


def test_the_yaml11_forms_are_refused_in_scenarios_sweeps_suites_and_set(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_search: None
) -> None:
    scenario = tmp_path / "s.yaml"
    scenario.write_text(Path(FIG22).read_text() + "\nseed: 1:30\n")
    sweep = tmp_path / "w.yaml"
    sweep.write_text(f"scenario: {FIG22}\nseeds: 2\n? [a, b]: 1\n")
    suite = tmp_path / "u.yaml"
    suite.write_text(f"scenarios:\n  - {{name: a, scenario: {FIG22}, set: {{x: !!binary aA==}}}}\n")
    out = str(tmp_path / "out")
    cases = [
        (["validate", str(scenario)], "base-60"),
        (["sweep", str(sweep), "--out", out], "complex key"),
        (["bench", "policies", str(suite), "--out", out], "core schema"),
        (["validate", FIG22, "--set", "energy.regeneration=yes"], "YAML 1.1 boolean"),
        (["validate", FIG22, "--set", "policy.k_est={? [1]: 2}"], "complex key"),
    ]
    for args, expected in cases:
        code, _, err = cli(capsys, *args)
        assert code == 2, args
        assert expected in one_error_line(err), args


# random YAML structure: complex keys, tags, anchors, aliases, merge keys, flow and block forms
scalars = st.one_of(
    st.sampled_from(
        ["yes", "no", "on", "1:30", "017", "0o7", "0x1F", "1e6", ".inf", "~", "'q'", "2001-12-14"]
    ),
    st.integers(-5, 5).map(str),
    st.text(alphabet="abxyz_", min_size=1, max_size=4),
)
tags = st.sampled_from(["", "!!str ", "!!int ", "!!binary ", "!!set ", "!!python/none ", "!t "])


@st.composite
def yaml_node(draw: st.DrawFn, depth: int = 0) -> str:
    kind = draw(st.sampled_from(["scalar", "seq", "map", "complex"] if depth < 3 else ["scalar"]))
    tag = draw(tags)
    if kind == "scalar":
        return tag + draw(scalars)
    children = draw(st.lists(yaml_node(depth + 1), max_size=3))
    if kind == "seq":
        return tag + "[" + ", ".join(children) + "]"
    keys = draw(st.lists(scalars, max_size=len(children), min_size=len(children), unique=True))
    if kind == "complex":
        keys = [f"? {c}" for c in children]
    pairs = [f"{k}: {v}" for k, v in zip(keys, children, strict=True)]
    return tag + "{" + ", ".join(pairs) + "}"


@st.composite
def yaml_document(draw: st.DrawFn) -> str:
    anchor = draw(yaml_node())
    body = draw(yaml_node())
    use = draw(st.sampled_from(["*a", "{<<: *a}", body, "[*a, *a]"]))
    return f"base: &a {anchor}\nvalue: {use}\nother: {body}\n"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=yaml_document())
def test_any_yaml_structure_is_data_or_one_line(text: str) -> None:
    try:
        data = parse_yaml(text, "f.yaml")
    except ScenarioError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("f.yaml: ")
        return
    assert isinstance(data, dict) and set(data) == {"base", "value", "other"}


# --- sweeps and suites --------------------------------------------------------------------------


def _sweep(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "w.yaml"
    path.write_text(f"scenario: {FIG22}\n{text}")
    return path


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("seeds: []\n", "seeds: give a number of seeds or a non-empty list"),
        ("seeds: [3, 1, 3]\n", "seeds: [3] appear more than once"),
        ("seeds: 2\nvary: {seed: [7, 8]}\n", "vary.seed: the seeds of a sweep are its 'seeds'"),
        ("seeds: 2\nset: {seed: 7}\n", "set.seed"),
        (
            "seeds: 2\nset: {policy.k_est: 3}\nvary: {policy.k_est: [1, 2]}\n",
            "policy.k_est is both in 'set' and in 'vary'",
        ),
    ],
)
def test_sweep_seed_and_field_rules(tmp_path: Path, text: str, expected: str) -> None:
    with pytest.raises(ScenarioError, match=expected.replace("[", r"\[").replace("]", r"\]")):
        load_sweep(_sweep(tmp_path, text))


def test_a_sweep_of_a_billion_runs_is_refused_by_arithmetic(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_search: None
) -> None:
    values = ", ".join(str(v) for v in range(1, 1001))
    vary = "".join(f"  {k}: [{values}]\n" for k in ("policy.k_est", "policy.k_sd", "seed_x"))
    path = _sweep(tmp_path, f"seeds: 2\nvary:\n{vary}")
    assert path.stat().st_size < 20_000
    code, _, err = cli(capsys, "sweep", str(path), "--out", str(tmp_path / "o"))
    assert code == 2
    line = one_error_line(err)
    assert "asks for 2000000000 runs, more than the limit of 100000 runs" in line
    assert "set ETSEARCH_MAX_RUNS=2000000000" in line


def test_the_run_limit_can_be_raised_and_is_checked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = _sweep(tmp_path, "seeds: 50\nvary: {policy.k_est: [1, 2, 3]}\n")
    monkeypatch.setenv("ETSEARCH_MAX_RUNS", "149")
    with pytest.raises(LimitError, match="asks for 150 runs, more than the limit of 149"):
        load_sweep(path)
    monkeypatch.setenv("ETSEARCH_MAX_RUNS", "150")
    assert load_sweep(path)[0].seed_list() == list(range(50))
    monkeypatch.setenv("ETSEARCH_MAX_RUNS", "many")
    with pytest.raises(ArgumentError, match="ETSEARCH_MAX_RUNS='many': need a positive"):
        MAX_RUNS.value()
    assert all(limit.variable.startswith("ETSEARCH_MAX_") for limit in LIMITS)


def test_bench_invariants_runs_are_bounded(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = cli(capsys, "bench", "invariants", "--runs", "1000000000000")
    assert code == 2
    assert "--runs asks for 1000000000000 runs" in one_error_line(err)


def test_an_empty_suite_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_search: None
) -> None:
    suite = tmp_path / "u.yaml"
    for text, expected in (
        ("scenarios: []\n", "scenarios: a suite needs at least one"),
        (f"policies: []\nscenarios: [{{name: a, scenario: {FIG22}}}]\n", "policies: a suite"),
    ):
        suite.write_text(text)
        code, _, err = cli(capsys, "bench", "policies", str(suite), "--out", str(tmp_path / "o"))
        assert code == 2
        assert expected in one_error_line(err)


# --- field files, images, paths -----------------------------------------------------------------


def _field(path: Path, sigma: Any, n: int = 3) -> Path:
    axis = np.linspace(-1.0, 1.0, n)
    np.savez_compressed(path, x=axis, y=axis, z=axis, sigma=sigma)
    return path


def test_a_structured_field_is_refused(tmp_path: Path) -> None:
    path = _field(tmp_path / "f.npz", np.ones((3, 3, 3), dtype=[("a", "f8"), ("b", "i4")]))
    with pytest.raises(ScenarioError, match=r"array sigma has dtype .*plain integers or floats"):
        load_grid_field(path)
    good = _field(tmp_path / "g.npz", np.full((3, 3, 3), 2.0))
    assert load_grid_field(good).sigma([[0.0, 0.0, 0.0]])[0] == pytest.approx(2.0)


def test_a_small_field_file_that_expands_past_the_limit_is_refused_before_loading(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = _field(tmp_path / "f.npz", np.ones((100, 100, 100), dtype=np.uint8), n=100)
    assert path.stat().st_size < 100_000  # 1 MB of ones compresses to a few kB
    monkeypatch.setenv(MAX_FIELD_BYTES.variable, str(4_000_000))
    with pytest.raises(LimitError, match="8002400 bytes, more than the limit of 4000000"):
        load_grid_field(path)
    monkeypatch.setenv(MAX_FIELD_BYTES.variable, str(9_000_000))
    assert load_grid_field(path).values.shape == (100, 100, 100)


def _png_header_only(path: Path, width: int, height: int) -> Path:
    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    body = chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0" * 100)) + chunk(b"IEND", b"")
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + body)
    return path


@pytest.mark.parametrize("side", [20_000, 60_000])
def test_an_image_whose_header_claims_too_many_pixels_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], side: int
) -> None:
    path = _png_header_only(tmp_path / "bomb.png", side, side)
    code, _, err = cli(capsys, "estimate", str(path))
    assert code == 2
    assert "more than the 100000000 pixels an image may have" in one_error_line(err)


def test_an_input_path_longer_than_the_file_system_allows_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    long = tmp_path / ("x" * 300 + ".yaml")
    for args in (["validate", str(long)], ["run", FIG22, "--out", str(long)]):
        code, _, err = cli(capsys, *args)
        assert code == 2
        assert "File name too long" in one_error_line(err)


def test_set_values_follow_yaml12_too() -> None:
    assert parse_override("a.b=017") == ("a.b", 17)
    assert parse_override("a.b=true") == ("a.b", True)
    with pytest.raises(ScenarioError, match=r"YAML 1\.1 boolean"):
        parse_override("a.b=no")


def test_the_strict_loader_still_refuses_what_safe_load_accepts() -> None:
    text = "a: 1:30\nb: yes\n"
    assert yaml.safe_load(text) == {"a": 90, "b": True}  # what PyYAML's YAML 1.1 makes of it
    with pytest.raises(ScenarioError):
        parse_yaml(text, "f.yaml")


# --- legal numbers, meaningless answers ---------------------------------------------------------


@pytest.mark.parametrize(
    ("override", "field", "expected"),
    [
        ("energy.e_bound=1e300", "energy.e_bound", "less than or equal to 1000000000"),
        ("energy.e_threshold=2e9", "energy.e_threshold", "less than or equal to 1000000000"),
        ("energy.tau_in=1e-300", "energy.tau_in", "greater than or equal to 0.0001"),
        ("energy.tau_delay=1e6", "energy.tau_delay", "less than or equal to 1000"),
        ("energy.motors.K_m=1e300", "energy.motors.K_m", "[0.001, 100], the range a real"),
        ("energy.motors.R=1e-9", "energy.motors.R", "[0.0001, 1000]"),
        ("noise.sigma_target=1e300", "noise.sigma_target", "less than or equal to 255"),
        ("noise.sigma_target=1e-9", "noise.sigma_target", "greater than or equal to 0.001"),
    ],
)
def test_numbers_no_real_cell_has_are_refused(
    capsys: pytest.CaptureFixture[str], no_search: None, override: str, field: str, expected: str
) -> None:
    code, _, err = cli(capsys, "validate", FIG22, "--set", override)
    assert code == 2
    line = one_error_line(err)
    assert field in line and expected in line


def test_every_motor_preset_lies_in_the_physical_ranges() -> None:
    from etsearch.robot.motors import MOTOR_PRESETS, PHYSICAL_RANGES

    for name, preset in MOTOR_PRESETS.items():
        params = preset()
        for field, (low, high) in PHYSICAL_RANGES.items():
            values = np.asarray(getattr(params, field))
            finite = values[np.isfinite(values)]
            assert ((finite >= low) & (finite <= high)).all(), (name, field, values)


def test_energy_json_is_json_at_the_edges_of_the_ranges(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import json

    for tau in ("1e-4", "100"):
        code, out, err = cli(
            capsys, "energy", "--from", "-0.30", "0.05", "1.20", "--to", "-0.45", "0.45", "1.20",
            "--json", "--set", f"energy.tau_in={tau}",
        )  # fmt: skip
        assert code == 0, err
        assert "NaN" not in out and "Infinity" not in out
        assert json.loads(out)["energy_J"] >= 0.0


def test_strict_json_names_the_value_that_is_not_a_number() -> None:
    from etsearch.cli._common import strict_json

    assert strict_json({"a": [1.0, 2]}, "x") == '{\n  "a": [\n    1.0,\n    2\n  ]\n}'
    with pytest.raises(ArgumentError, match=r"energy --json: move\.energy_J\.1 is nan"):
        strict_json({"move": {"energy_J": [1.0, float("nan")]}}, "energy --json")


def test_a_start_centre_outside_the_space_is_refused(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, _, err = cli(capsys, "validate", FIG22, "--set", "policy.start.center=[-0.3, 0.05, 1.2]")
    assert code == 2
    line = one_error_line(err)
    assert "policy.start.center [-0.3, 0.05, 1.2] m lies outside the operational space" in line
    assert "the nearest is 1.59 m away" in line
    code, _, err = cli(capsys, "validate", FIG22, "--set", "policy.start.center=[1.4, 0.0, 1.6]")
    assert code == 0, err


@pytest.mark.parametrize("args", [["--out", ""], ["--out="], ["--record", ""]])
def test_an_empty_output_path_is_refused(
    capsys: pytest.CaptureFixture[str], no_search: None, args: list[str]
) -> None:
    code, _, err = cli(capsys, "run", FIG22, *args)
    assert code == 2
    assert f"{args[0].rstrip('=')} '': give a file or folder name" in one_error_line(err)


def test_the_schema_carries_the_motor_ranges() -> None:
    from etsearch.config.schema import scenario_json_schema

    defs = scenario_json_schema()["$defs"]
    motors = next(v for k, v in defs.items() if k.startswith("Motors"))
    one = motors["properties"]["K_m"]["anyOf"][0]
    assert one == {"type": "number", "minimum": 1e-3, "maximum": 100.0}
    per_joint = motors["properties"]["K_m"]["anyOf"][1]["prefixItems"][0]
    assert per_joint["maximum"] == 100.0
    rating = motors["properties"]["T_peak"]["anyOf"][0]
    assert "maximum" not in rating  # .inf (no rating) is allowed
