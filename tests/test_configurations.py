"""The IK solution each node gets (``space.configuration``) and the wrist flips it leaves."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from etsearch import scenario_path
from etsearch.config.scenario import load_scenario
from etsearch.errors import EtsearchError
from etsearch.robot.configurations import wrist_family, wrist_flip_moves
from etsearch.robot.kinematics import IRB4600, ik_batch
from etsearch.robot.space import camera_configurations, camera_flange_pose, flipped_nodes
from etsearch.search.report import RunReport

FIG22 = str(scenario_path("paper_fig22"))


@pytest.fixture(scope="module")
def grid():
    """paper_fig22's 18 mm grid: node positions, and whether each has an unflipped solution."""
    scenario = load_scenario(FIG22)
    pos = scenario.nodes().realistic_positions
    p, rot = camera_flange_pose(pos, scenario.camera())
    sols = ik_batch(p, rot, IRB4600(), all_turns=True)
    return scenario, pos, sols


def _families(scenario, pos, rule: str) -> np.ndarray:
    return wrist_family(camera_configurations(pos, camera=scenario.camera(), rule=rule))


def _bad_neighbours(pos, family, has_seed_family, spacing) -> int:
    """Neighbouring nodes that both have a seed-family solution but differ in family."""
    pairs = np.array(sorted(cKDTree(pos).query_pairs(1.01 * spacing)))
    both = has_seed_family[pairs[:, 0]] & has_seed_family[pairs[:, 1]]
    return int(np.sum(both & (family[pairs[:, 0]] != family[pairs[:, 1]])))


def test_continuous_never_flips_between_neighbours_that_both_have_an_unflipped_solution(
    grid,
) -> None:
    scenario, pos, sols = grid
    seed = int(np.argmin(np.linalg.norm(pos - pos.mean(axis=0), axis=1)))
    counts = {}
    for rule in ("continuous", "paper"):
        family = _families(scenario, pos, rule)
        ok = sols.valid & (wrist_family(np.nan_to_num(sols.q)) == family[seed])
        counts[rule] = _bad_neighbours(pos, family, ok.any(axis=1), 0.018)
    assert counts["continuous"] == 0
    assert counts["paper"] > 0  # the check can fail: the former rule spreads the flip


def test_flipped_nodes_count_the_needless_flips(grid) -> None:
    scenario, pos, _ = grid
    for rule, expected in (("continuous", 0), ("paper", 27)):
        q = camera_configurations(pos, camera=scenario.camera(), rule=rule)
        assert int(flipped_nodes(pos, q, camera=scenario.camera()).sum()) == expected, rule
    out = subprocess.run(
        [sys.executable, "-m", "etsearch", "space", FIG22, "--json"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    report = json.loads(out.stdout)
    assert report["configuration"] == "continuous" and report["flipped_nodes"] == 0


def test_the_wrist_turns_over_only_where_q5s_limit_leaves_no_other_solution(grid) -> None:
    """Ablation: with q5 allowed to 135° instead of Table A2's 120°, no node needs the flipped
    wrist; with the table's limit, 238 nodes (z ≥ 1.836 m) have nothing else."""
    scenario, pos, _ = grid
    wide = IRB4600()
    upper = np.array(wide.upper)
    upper[4] = np.radians(135.0)
    wide = replace(wide, upper=tuple(upper))
    counts = {}
    for name, robot in (("table_a2", IRB4600()), ("q5_135", wide)):
        family = wrist_family(camera_configurations(pos, robot=robot, camera=scenario.camera()))
        counts[name] = int(np.sum(family != np.bincount(family).argmax()))
    assert counts == {"table_a2": 238, "q5_135": 0}


def test_a_flip_move_is_a_wrist_turn_over_90_degrees() -> None:
    a = np.zeros((3, 6))
    b = np.zeros((3, 6))
    b[0, 3] = np.radians(179.0)  # joint 4 over
    b[1, 5] = np.radians(-91.0)  # joint 6 over
    b[2, :3] = 2.0  # the arm moves, the wrist does not turn
    b[2, 3] = np.radians(89.0)
    assert wrist_flip_moves(a, b).tolist() == [True, True, False]


def test_space_configuration_is_a_choice() -> None:
    with pytest.raises(EtsearchError, match=r"space\.configuration.*continuous"):
        load_scenario(FIG22, ["space.configuration=sideways"])


def test_every_run_reports_its_wrist_flips(tmp_path: Path) -> None:
    """``wrist_flip_moves`` and ``wrist_flip_energy_J``: per run and, so far, per path entry."""
    sets = ["space.grid_resolution=0.036", "energy.e_bound=3000", "energy.samples=32"]
    args = [a for s in sets for a in ("--set", s)]
    out = tmp_path / "run"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "etsearch",
            "-q",
            "run",
            FIG22,
            "--backend",
            "analytic",
            *args,
            "--out",
            str(out),
            "--no-plot",
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    data = json.loads((out / "result.json").read_text())
    path = data["path"]
    flips = [p for p in path if p["wrist_flip"]]
    assert flips, "this grid's run turns the wrist over (the checks below need a flip)"
    assert data["wrist_flip_moves"] == len(flips) == path[-1]["wrist_flip_moves"]
    assert data["wrist_flip_energy_J"] == pytest.approx(sum(p["move_energy_J"] for p in flips))
    assert path[-1]["wrist_flip_energy_J"] == pytest.approx(data["wrist_flip_energy_J"])
    assert 0.0 < data["wrist_flip_energy_J"] < data["energy_used_J"]
    assert data["parameters"]["configuration"] == "continuous"
    report = RunReport.from_dict(data)  # read back
    assert report.result.wrist_flip_moves == len(flips)
    assert sum(p.wrist_flip for p in report.result.path) == len(flips)
