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
    assert sorted(classes) == sorted(etsearch.errors.__all__)
    for name, exc in classes.items():
        assert issubclass(exc, etsearch.EtsearchError), name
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
    assert Path(models) == site / "etsearch" / "models"
    assert Path(scenarios) == site / "etsearch" / "scenarios"
    assert name == "paper"


def test_wheel_ships_the_license_and_the_metadata(wheel: Path) -> None:
    archive = zipfile.ZipFile(wheel)
    names = archive.namelist()
    (license_file,) = [n for n in names if n.endswith(".dist-info/licenses/LICENSE")]
    assert archive.read(license_file).decode().startswith("MIT License")
    (metadata_file,) = [n for n in names if n.endswith(".dist-info/METADATA")]
    metadata = archive.read(metadata_file).decode()
    assert "License-Expression: MIT" in metadata
    for label in ("Homepage", "Documentation", "Repository", "Issues", "Changelog"):
        assert f"Project-URL: {label}, https://" in metadata
    assert "Classifier: Programming Language :: Python :: 3.11" in metadata
    assert "Requires-Python: >=3.11" in metadata


def test_every_dependency_has_a_lower_bound() -> None:
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    extras = project["optional-dependencies"]
    for requirement in [*project["dependencies"], *extras["test"], *extras["ray"]]:
        assert ">=" in requirement, f"{requirement}: give the oldest version that works"
