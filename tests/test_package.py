"""Packaging: the public API, the installed console script, and assets inside a built wheel."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import etsearch
import etsearch.errors

REPO = Path(__file__).resolve().parents[1]


def test_every_public_name_imports() -> None:
    for name in etsearch.__all__:
        assert getattr(etsearch, name) is not None, name
    assert len(set(etsearch.__all__)) == len(etsearch.__all__)


def test_version() -> None:
    assert etsearch.__version__.count(".") >= 2


def test_py_typed_ships() -> None:
    assert (Path(etsearch.__file__).parent / "py.typed").is_file()


def test_errors_share_one_root() -> None:
    for exc in (etsearch.ScenarioError, etsearch.UnreachableError, etsearch.ModelError):
        assert issubclass(exc, etsearch.EtsearchError)


def test_every_error_class_is_rooted_and_exported() -> None:
    classes = {
        name: obj
        for name, obj in vars(etsearch.errors).items()
        if isinstance(obj, type)
        and issubclass(obj, BaseException)
        and obj.__module__ == "etsearch.errors"
    }
    assert len(classes) >= 13
    assert not issubclass(etsearch.Interrupted, Exception | KeyboardInterrupt)
    assert sorted(classes) == sorted(etsearch.errors.__all__)
    for name, exc in classes.items():
        # errors under EtsearchError, warnings under EtsearchWarning; Interrupted (Ctrl-C) and
        # its run's form are the BaseExceptions that must not be caught by `except Exception`
        root = etsearch.EtsearchWarning if issubclass(exc, Warning) else etsearch.EtsearchError
        if not issubclass(exc, etsearch.Interrupted):
            assert issubclass(exc, root), name
        assert name in etsearch.__all__, name
        assert getattr(etsearch, name) is exc, name


def test_moved_errors_are_still_importable_from_their_modules() -> None:
    from etsearch.vision.denoise import DenoiseError
    from etsearch.viz.figures import PlotInputError
    from etsearch.viz.recording import RecordingError

    assert DenoiseError is etsearch.DenoiseError
    assert PlotInputError is etsearch.PlotInputError
    assert RecordingError is etsearch.RecordingError
    for exc in (DenoiseError, PlotInputError, RecordingError, etsearch.ArgumentError):
        assert issubclass(exc, ValueError)  # callers that catch ValueError keep working


def _python(
    code: str, env: dict[str, str], cwd: Path | None = None
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        check=False,
        timeout=120,
    )


def test_mujoco_gl_defaults_to_egl_without_a_display() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MUJOCO_GL")}
    out = _python("import os, etsearch; print(os.environ['MUJOCO_GL'])", env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "egl"
    env["MUJOCO_GL"] = "osmesa"
    out = _python("import os, etsearch; print(os.environ['MUJOCO_GL'])", env)
    assert out.stdout.strip() == "osmesa"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not (REPO / "pyproject.toml").is_file():
        pytest.fail("the tests must run from a source checkout")
    out_dir = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run(
        [sys.executable, "-m", "hatchling", "build", "-t", "wheel", "-d", str(out_dir)],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    (path,) = out_dir.glob("etsearch-*.whl")
    return path


def test_wheel_carries_models_and_scenarios(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    for model in (REPO / "models").glob("*.xml"):
        assert f"etsearch/models/{model.name}" in names
    for scenario in (REPO / "scenarios").glob("*.yaml"):
        assert f"etsearch/scenarios/{scenario.name}" in names
    assert "etsearch/py.typed" in names


def test_assets_resolve_from_an_unpacked_wheel(wheel: Path, tmp_path: Path) -> None:
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    env = dict(os.environ, PYTHONPATH=str(site))
    code = (
        "import etsearch, pathlib;"
        "m = etsearch.models_dir(); s = etsearch.scenarios_dir();"
        "print(m); print(s);"
        "etsearch.load_mujoco_arm('camera'); etsearch.load_pinocchio_arm('tool');"
        "print(etsearch.load_scenario(etsearch.scenario_path('paper')).name)"
    )
    out = _python(code, env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    models, scenarios, name = out.stdout.strip().splitlines()
    # bundled files by name, from a folder that holds no scenarios
    by_name = (
        "from etsearch.config.scenario import load_scenario;"
        "from etsearch.experiments.sweep import load_sweep;"
        "from etsearch.experiments.policy_benchmark import load_suite;"
        "print(load_scenario('paper_fig22').name); print(load_sweep('fig22_e_threshold')[1]);"
        "print(load_suite('policy_suite')[0].name)"
    )
    out = _python(by_name, env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    scenario_name, sweep_scenario, suite_name = out.stdout.strip().splitlines()
    assert scenario_name == "paper_fig22"
    assert Path(sweep_scenario) == site / "etsearch" / "scenarios" / "paper_fig22.yaml"
    assert suite_name == "policy_suite"
    assert Path(models) == site / "etsearch" / "models"
    assert Path(scenarios) == site / "etsearch" / "scenarios"
    assert name == "paper"


def test_import_and_help_do_not_load_the_heavy_libraries() -> None:
    """``import etsearch`` and ``etsearch --help`` stay fast: SciPy's big subpackages, Pinocchio,
    MuJoCo, OpenCV, Matplotlib and Rerun are imported where they are used, not up front."""
    heavy = ("scipy", "pinocchio", "mujoco", "cv2", "matplotlib", "rerun", "pydantic")
    code = (
        "import sys, etsearch;"
        "first = set(sys.modules);"
        "import etsearch.cli.app;"
        f"heavy = {heavy!r};"
        "print(','.join(h for h in heavy if h in first));"
        "print(','.join(h for h in heavy[:-1] if h in sys.modules))"
    )
    out = _python(code, dict(os.environ))
    assert out.returncode == 0, out.stderr
    after_import, after_cli = [*out.stdout.splitlines(), "", ""][:2]
    assert after_import == "", f"import etsearch loads {after_import}"
    assert after_cli == "", f"the CLI loads {after_cli} before any command runs"
    # the lazy names still resolve
    assert etsearch.load_scenario is not None and "load_scenario" in dir(etsearch)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = etsearch.nope  # type: ignore[attr-defined]


def test_import_does_not_load_gymnasium() -> None:
    """The Gymnasium environment is an extra: ``import etsearch`` (and the CLI's start) leaves
    gymnasium unloaded; ``import etsearch.env`` loads it."""
    code = (
        "import sys, etsearch, etsearch.cli.app;"
        "print('gymnasium' in sys.modules);"
        "import etsearch.env;"
        "print('gymnasium' in sys.modules)"
    )
    out = _python(code, dict(os.environ))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True"]


def test_wheel_ships_the_license_and_the_metadata(wheel: Path) -> None:
    archive = zipfile.ZipFile(wheel)
    names = archive.namelist()
    (license_file,) = [n for n in names if n.endswith(".dist-info/licenses/LICENSE")]
    assert archive.read(license_file).decode().startswith("MIT License")
    (metadata_file,) = [n for n in names if n.endswith(".dist-info/METADATA")]
    metadata = archive.read(metadata_file).decode()
    assert "License-Expression: MIT" in metadata
    assert "Classifier: Programming Language :: Python :: 3.11" in metadata
    assert "Requires-Python: >=3.11" in metadata
    assert "Project-URL: Paper, https://doi.org/10.3390/app14199140" in metadata


def test_every_dependency_has_a_lower_bound() -> None:
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    extras = project["optional-dependencies"]
    for requirement in [*project["dependencies"], *extras["test"], *extras["ray"]]:
        assert ">=" in requirement, f"{requirement}: give the oldest version that works"


def test_the_floors_constraints_pin_every_runtime_dependency_at_its_floor() -> None:
    """scripts/floors-constraints.txt (how the floors are tested, README) matches pyproject."""
    import re
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    declared = {}
    for requirement in project["dependencies"]:
        name, floor = re.fullmatch(r"([A-Za-z0-9_.-]+)>=([0-9.]+)", requirement).groups()
        declared[name.lower()] = floor
    pinned = {}
    for line in (REPO / "scripts" / "floors-constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            pinned[name.lower()] = version.rstrip(".*")
    for name, floor in declared.items():
        assert name in pinned, f"{name} has no pin in scripts/floors-constraints.txt"
        got = pinned[name].split(".")
        assert got[: len(floor.split("."))] == floor.split("."), (name, floor, pinned[name])
