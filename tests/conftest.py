"""Shared fixtures: models are loaded once per session."""

from __future__ import annotations

import numpy as np
import pytest

from etsearch import IRB4600, load_mujoco_arm, load_pinocchio_arm


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """Never let a run that executed no test look green."""
    if exitstatus == 0 and session.testscollected == 0:
        session.exitstatus = pytest.ExitCode.NO_TESTS_COLLECTED


@pytest.fixture(scope="session")
def robot() -> IRB4600:
    return IRB4600()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session", params=["none", "camera", "tool"])
def payload(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="session")
def mj_arm(payload: str):
    return load_mujoco_arm(payload)  # type: ignore[arg-type]


@pytest.fixture(scope="session")
def pin_arm(payload: str):
    return load_pinocchio_arm(payload)  # type: ignore[arg-type]


@pytest.fixture
def no_search(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a command starts the expensive part (the node grid and energy rows)."""
    import etsearch.search.loop

    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("the search setup ran before the input was refused")

    monkeypatch.setattr(etsearch.search.loop, "setup_search", forbidden)
