"""Property: for any scenario YAML, ``validate`` and ``run`` never raise a traceback, and
``validate`` accepts exactly what ``run`` accepts.

Hypothesis builds scenario files from Figure 22's scenario on small grids (a few nodes, so a run
takes well under a second), with fields set to valid values, values out of range, values of the
wrong type, unknown keys and broken YAML text. Both commands run in this process through the
CLI's ``main``; anything but exit code 0 or 2 with one line, or an exception escaping ``main``,
fails the property.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from etsearch import scenario_path
from etsearch.cli.app import main
from etsearch.search.baselines import POLICY_NAMES

BASE = yaml.safe_load(Path(scenario_path("paper_fig22")).read_text())

#: Examples per run of the property; ``ETSEARCH_FUZZ_EXAMPLES`` raises it for a longer hunt.
EXAMPLES = int(os.environ.get("ETSEARCH_FUZZ_EXAMPLES", "25"))

junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=5),
    st.just(float("nan")),
    st.just(float("inf")),
    st.just(-1e308),
    st.just(1e308),
    st.lists(st.integers(-3, 3), max_size=4),
    st.dictionaries(st.sampled_from(["a", "kind"]), st.integers(0, 2), max_size=2),
)


def number(lo: float, hi: float) -> st.SearchStrategy[Any]:
    """Mostly a valid number in [lo, hi], sometimes out of range or not a number at all."""
    valid = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    out = st.sampled_from([lo - 1.0, -abs(hi) - 1.0, 0.0, hi * 10 + 1.0, -0.0])
    return st.one_of(valid, valid, valid, out, junk)


point = st.tuples(*[st.floats(-3.0, 3.0, allow_nan=False)] * 3).map(list)

#: Dotted field -> strategy of its value (valid, invalid, or junk).
FIELDS: dict[str, st.SearchStrategy[Any]] = {
    "seed": st.one_of(st.integers(0, 2**31), st.integers(-5, -1), junk),
    "space.grid_resolution": st.one_of(
        st.sampled_from([0.06, 0.08, 0.1, 0.15, 0.3, 0.6, 1.0, 1e-9, 0.0, -0.1]), junk
    ),
    "space.L_M": number(2.7, 3.0),
    "space.chain": st.one_of(st.sampled_from(["paper", "table_a1", "nope"]), junk),
    "energy.e_bound": number(0.0, 2e4),
    "energy.e_threshold": number(0.0, 1e4),
    "energy.tau_in": number(1e-3, 0.05),
    "energy.samples": st.one_of(st.integers(-2, 64), junk),
    "noise.sigma_target": number(0.1, 5.0),
    "noise.estimator_noise": number(0.0, 1.0),
    "noise.global_min_tolerance": number(0.0, 1.0),
    "noise.field.base": number(0.5, 20.0),
    "noise.field.global_depth": number(0.5, 10.0),
    "noise.field.local_depth": number(0.5, 10.0),
    "noise.field.global_width": number(0.01, 0.5),
    "noise.field.jitter": number(0.0, 0.2),
    "noise.field.global_center": st.one_of(point, junk),
    "policy.name": st.one_of(st.sampled_from([*POLICY_NAMES, "nope"]), junk),
    "policy.k_est": number(0.1, 90.0),
    "policy.k_sd": number(0.0, 200.0),
    "policy.evaluation": st.one_of(st.sampled_from(["expected", "sampled", "x"]), junk),
    "policy.max_iterations": st.one_of(st.integers(-1, 50), junk),
    "policy.start.center": st.one_of(st.none(), point, junk),
    "policy.start.radius": number(0.01, 1.0),
    "robot.resolution": st.one_of(st.sampled_from([[1920, 1080], [672, 376], [1, 1]]), junk),
    "noise.unknown_key": st.integers(),
}

gaussians = st.fixed_dictionaries(
    {
        "kind": st.just("gaussians"),
        "base": number(0.5, 20.0),
        "terms": st.lists(
            st.fixed_dictionaries(
                {"center": point, "amplitude": number(-20.0, 20.0), "width": number(0.01, 0.5)}
            ),
            max_size=3,
        ),
    }
)


def _set(data: dict[str, Any], dotted: str, value: Any) -> None:
    node = data
    *parents, leaf = dotted.split(".")
    for part in parents:
        child = node.get(part)
        if not isinstance(child, dict):
            child = {}
            node[part] = child
        node = child
    node[leaf] = value


@st.composite
def scenario_text(draw: st.DrawFn) -> str:
    data = yaml.safe_load(yaml.safe_dump(BASE))
    _set(data, "space.grid_resolution", 0.1)
    _set(data, "energy.samples", 32)
    for key in draw(st.lists(st.sampled_from(sorted(FIELDS)), max_size=4, unique=True)):
        _set(data, key, draw(FIELDS[key]))
    if draw(st.integers(0, 5)) == 0:
        _set(data, "noise.field", draw(gaussians))
    text = yaml.safe_dump(data, allow_unicode=True)
    damage = draw(st.integers(0, 9))
    if damage == 0:  # cut the file anywhere
        text = text[: draw(st.integers(0, len(text)))]
    elif damage == 1:  # a stray character
        at = draw(st.integers(0, len(text)))
        text = (
            text[:at] + draw(st.sampled_from(["[", "{", ":", "&a", "*a", "\t", "- "])) + text[at:]
        )
    elif damage == 2:  # YAML structure: complex keys, tags, anchors, YAML 1.1 forms
        text += draw(st.sampled_from(YAML_STRUCTURE))
    return text


#: Lines of YAML structure added to a scenario: complex keys, tags outside the core schema,
#: anchors, aliases and merge keys, and the YAML 1.1 forms that YAML 1.2 reads otherwise.
YAML_STRUCTURE = (
    "? [a, b]: 1\n",
    "? {k: 1}: x\n",
    "extra: !!binary aGVsbG8=\n",
    "extra: !!set {a, b}\n",
    "extra: !local 3\n",
    "extra: yes\n",
    "extra: 1:30\n",
    "base_: &anchor {k: 1}\nmerged_: {<<: *anchor}\n",
    "seed_alias_: *undefined\n",
)


def _cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    try:
        main(list(args))
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 0
    else:  # pragma: no cover - main always exits
        code = 0
    err = capsys.readouterr().err
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err, err
    if code == 2:
        lines = [line for line in err.strip().splitlines() if "warning:" not in line]
        assert len(lines) == 1 and lines[0].startswith("etsearch: error: "), err
    return code, err


@pytest.mark.slow
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(text=scenario_text())
def test_validate_accepts_exactly_what_run_accepts(
    text: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "fuzz.yaml"
    file.write_text(text, encoding="utf-8")
    v_code, v_err = _cli(capsys, "validate", str(file))
    r_code, r_err = _cli(
        capsys, "-q", "run", str(file), "--no-plot", "--out", str(tmp_path / "out")
    )
    assert v_code == r_code, (text, v_err, r_err)
    if v_code == 2:
        assert v_err.strip().splitlines()[-1] == r_err.strip().splitlines()[-1]
    else:
        assert (tmp_path / "out" / "result.json").is_file()


def test_the_generator_makes_both_valid_and_invalid_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The property is only worth something if both outcomes occur among its examples."""
    seen: set[int] = set()

    @settings(max_examples=40, deadline=None, derandomize=True, database=None)
    @given(text=scenario_text())
    def collect(text: str) -> None:
        file = tmp_path / "g.yaml"
        file.write_text(text, encoding="utf-8")
        seen.add(_cli(capsys, "validate", str(file))[0])

    collect()
    assert seen == {0, 2}
    assert math.isfinite(EXAMPLES)
