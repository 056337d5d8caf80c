"""The numerical operational space: batched kinematics, DLS IK, and the IRB 4600's closed form."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from etsearch.assets import scenario_path
from etsearch.errors import ModelError, ScenarioError, UnreachableError
from etsearch.robot.arms import ROBOT_MODELS, load_arm_pinocchio
from etsearch.robot.numerical_space import (
    IKSettings,
    SerialChain,
    ToolArmEnvelope,
    ViewCone,
    agreement,
    build_numerical_nodes,
    solve_ik,
)
from etsearch.robot.space import (
    CAMERA_DOWN_ROTATION,
    SpaceParameters,
    build_nodes,
    compute_geometry,
)


def _random_q(chain: SerialChain, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(
        np.maximum(chain.lower, -np.pi), np.minimum(chain.upper, np.pi), (n, chain.nq)
    )


@pytest.mark.parametrize("name", ROBOT_MODELS)
def test_batched_kinematics_match_pinocchio(name: str) -> None:
    model = load_arm_pinocchio(name)
    data = model.createData()
    chain = SerialChain.from_pinocchio(model)
    frame = model.getFrameId("optical_center")
    q = _random_q(chain, 6, seed=1)
    pos, rot, jac = chain.jacobian(q)
    for i, qi in enumerate(q):
        pin.computeJointJacobians(model, data, qi)
        pin.updateFramePlacements(model, data)
        np.testing.assert_allclose(pos[i], data.oMf[frame].translation, atol=1e-12)
        np.testing.assert_allclose(rot[i], data.oMf[frame].rotation, atol=1e-12)
        ref = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(jac[i], ref, atol=1e-12)


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_dls_solves_reachable_poses_and_refuses_far_ones(name: str) -> None:
    chain = SerialChain.from_pinocchio(load_arm_pinocchio(name))
    q_true = _random_q(chain, 40, seed=2)
    pos, rot = chain.fk(q_true)
    seeds = np.clip(
        q_true + np.random.default_rng(3).normal(0.0, 0.3, q_true.shape), chain.lower, chain.upper
    )
    q, ok = solve_ik(chain, pos, rotations=rot, seeds=seeds, settings=IKSettings(iterations=200))
    assert ok.mean() >= 0.95
    got, _ = chain.fk(q[ok])
    np.testing.assert_allclose(got, pos[ok], atol=1e-4)
    far = pos * 0.0 + np.array([5.0, 0.0, 1.0])
    _, ok_far = solve_ik(chain, far, rotations=rot, seeds=seeds)
    assert not ok_far.any()


def test_ik_settings_are_validated() -> None:
    with pytest.raises(ScenarioError, match="seeds"):
        IKSettings(seeds=0)


def test_direction_only_ik_leaves_the_roll_free() -> None:
    chain = SerialChain.from_pinocchio(load_arm_pinocchio("ur10"))
    target = np.array([[0.6, 0.2, 0.5]])
    down = -np.array([[0.0, 0.0, 1.0]])
    q, ok = solve_ik(chain, target, directions=down, seeds=np.zeros((1, 6)) + 0.3, limits=False)
    assert ok.all()
    _, rot = chain.fk(q)
    np.testing.assert_allclose(rot[0, :, 0], down[0], atol=1e-3)


def test_the_irb4600_reproduces_the_closed_form_realistic_set() -> None:
    """The headline check of the numerical space, on a coarse grid to stay fast."""
    geometry = compute_geometry(SpaceParameters(chain="table_a1", L_M=2.83))
    h = 0.08
    closed = build_nodes(geometry, h)
    grid = build_numerical_nodes(
        "irb4600",
        ViewCone.from_geometry(geometry),
        h,
        tool_arm=ToolArmEnvelope.from_geometry(geometry),
    )
    numeric = grid.lattice[grid.realistic]
    assert closed.nodes_realistic > 20
    assert agreement(numeric, closed.lattice[closed.realistic]) >= 0.99
    # The looking-down configurations really put C on the node, facing down.
    chain = SerialChain.from_pinocchio(load_arm_pinocchio("irb4600"))
    pos, rot = chain.fk(grid.q[grid.realistic])
    np.testing.assert_allclose(pos, grid.positions[grid.realistic], atol=1e-4)
    np.testing.assert_allclose(rot, np.broadcast_to(CAMERA_DOWN_ROTATION, rot.shape), atol=2e-3)
    # The dexterity test is what the sphere (80) does: without it the set would be larger.
    assert np.count_nonzero(grid.reachable) > 1.5 * grid.nodes_realistic


def test_the_difference_is_the_shoulder_that_axis_1_turns() -> None:
    """Eq. (80) centres the sphere on the shoulder at q1 = 0; the arm's shoulder turns with q1.

    With the sphere about the turned shoulder, (ρ − a1)² + (Z − L1)² ≤ r_V², and the closed-form
    IK, the closed form gives exactly the numerical set (at 18 mm the fixed sphere leaves out
    52 of 2 742 nodes, docs/arms.md).
    """
    from etsearch.robot.kinematics import ik_batch
    from etsearch.robot.space import camera_flange_pose

    geometry = compute_geometry(SpaceParameters(chain="table_a1", L_M=2.83))
    h = 0.075  # a grid where the two spheres differ by two nodes (38 and 40 realistic)
    grid = build_numerical_nodes(
        "irb4600",
        ViewCone.from_geometry(geometry),
        h,
        tool_arm=ToolArmEnvelope.from_geometry(geometry),
    )
    lattice = grid.lattice
    p = grid.positions
    rho = np.hypot(p[:, 0], p[:, 1])
    turned = (rho - geometry.a1) ** 2 + (p[:, 2] - geometry.L1) ** 2 <= geometry.r_V**2
    flange, rotation = camera_flange_pose(p)
    closed = turned & ik_batch(flange, rotation).valid.any(axis=1)
    assert agreement(lattice[grid.realistic], lattice[closed]) == 1.0
    fixed = build_nodes(geometry, h)
    assert (fixed.nodes_realistic, grid.nodes_realistic) == (38, 40)
    assert agreement(lattice[grid.realistic], fixed.lattice[fixed.realistic]) == 38 / 40


def test_a_marker_out_of_reach_empties_the_set_with_a_reason() -> None:
    cone = ViewCone.from_camera(L_M=4.0)
    with pytest.raises(
        UnreachableError, match=r"'ur5' has no realistic node .* L_M = 4.0 m: \d+ candidates"
    ):
        build_numerical_nodes("ur5", cone, 0.1)


def test_an_unknown_arm_is_refused() -> None:
    with pytest.raises(ModelError, match="available: irb4600, ur5, ur10, panda"):
        build_numerical_nodes("kuka", ViewCone.from_camera(L_M=1.0), 0.1)


def test_the_tool_arm_envelope_removes_nodes() -> None:
    cone = ViewCone.from_camera(L_M=1.25)
    free = build_numerical_nodes("ur10", cone, 0.15)
    assert free.nodes_realistic > 0
    near = ToolArmEnvelope(centre=(1.6, 0.0, 0.5), radius=0.75)
    blocked = build_numerical_nodes("ur10", cone, 0.15, tool_arm=near)
    assert 0 < blocked.nodes_realistic < free.nodes_realistic
    counts = blocked.counts
    assert counts.tool_interference > 0
    assert counts.nodes_realistic == blocked.nodes_realistic
    assert counts.candidates == blocked.positions.shape[0]
    ideal = blocked.dexterous & blocked.reachable
    assert counts.tool_interference == np.count_nonzero(ideal & ~blocked.clear_of_tool)
    assert blocked.to_dict() == {
        "robot": "ur10",
        "grid_resolution": 0.15,
        "candidates": counts.candidates,
        "dexterous": counts.dexterous,
        "reachable_looking_down": counts.reachable_looking_down,
        "self_collision": counts.self_collision,
        "tool_interference": counts.tool_interference,
        "nodes_realistic": counts.nodes_realistic,
    }


def test_agreement() -> None:
    a = np.array([[0, 0, 0], [1, 0, 0]])
    assert agreement(a, a) == 1.0
    assert agreement(a, a[:1]) == 0.5
    assert agreement(np.empty((0, 3)), np.empty((0, 3))) == 1.0


def test_space_numerical_command() -> None:
    import json
    import subprocess
    import sys

    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "etsearch",
            "space",
            str(scenario_path("paper")),
            "--set",
            "space.chain=table_a1",
            "--set",
            "space.grid_resolution=0.1",
            "--numerical",
            "--json",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)["numerical"]
    assert report["robot"] == "irb4600" and report["chain"] == "table_a1"
    assert report["closed_form_realistic"] == json.loads(done.stdout)["nodes_realistic"]
    assert report["agreement"] >= 0.99 and report["nodes_realistic"] > 0
