"""Drive-train presets of the UR arms and the checks of any arm's drive train."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from etsearch.dynamics.arm_drive_train import arm_worst_gravity, check_arm_drive_train
from etsearch.errors import ArgumentError
from etsearch.robot.arms import load_arm_mujoco, load_arm_pinocchio
from etsearch.robot.motors import MOTOR_PRESETS, UR_BUS_V, panda, ur5, ur10

PRESETS = {"ur5": ur5, "ur10": ur10}


def test_the_presets_are_registered() -> None:
    assert MOTOR_PRESETS["ur5"] is ur5 and MOTOR_PRESETS["ur10"] is ur10
    assert MOTOR_PRESETS["panda"] is panda


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_the_presets_move_and_hold_their_arm_with_the_rated_payload(name: str) -> None:
    check = check_arm_drive_train(name, PRESETS[name]())
    assert check.passed
    assert np.all(check.speed_over_max <= 0.9)
    loaded = check.gravity > 1.0
    assert np.all(check.holding_over_rated[loaded] <= 0.8)
    assert np.all(check.peak_margin[loaded] >= 2.0)
    # Geared cobot: the rotors add a tenth to a half of the big links' inertia, no more.
    assert np.all((check.inertia_ratio[:3] > 0.05) & (check.inertia_ratio[:3] < 1.0))


def test_the_panda_preset_moves_and_holds_its_arm_with_the_rated_payload() -> None:
    """Seven joints: the checks run on joints 2, 4, 6 (grid) and 3, 5 (rolls) of the Panda."""
    check = check_arm_drive_train("panda", panda())
    assert check.motors.joints == 7 and check.gravity.shape == (7,)
    assert check.passed
    assert np.all(check.speed_over_max <= 0.9)
    # Joint 2 holds 3 kg at full reach (about 79 N·m of its 87 N·m): above 0.8 of rated.
    assert 70.0 < check.gravity[1] < 87.0
    assert check.holding_over_rated[1] <= 1.0
    loaded = check.gravity > 1.0
    assert np.all(check.peak_margin[loaded] >= 2.0)


def test_the_pandas_torque_limits_are_not_its_peaks() -> None:
    """Franka's 87 N·m read as the peak, with half of it rated, cannot hold 3 kg continuously."""
    half = panda().with_overrides(T_rated=panda().T_rated / 2.0, T_peak=panda().T_rated)
    check = check_arm_drive_train("panda", half)
    assert not check.passed
    assert check.holding_over_rated[1] > 1.5


def test_worst_gravity_of_the_panda_agrees_with_mujoco() -> None:
    load = arm_worst_gravity("panda", 0.0)
    assert load.pose.shape == (7, 7)
    model = load_arm_mujoco("panda")
    data = mujoco.MjData(model)
    for joint in (1, 2, 3, 4, 5):
        data.qpos[:] = load.pose[joint]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        assert abs(data.qfrc_bias[joint]) == pytest.approx(load.torque[joint], rel=1e-9)


@pytest.mark.parametrize("name", ["panda", "ur10", "ur5"])
def test_the_windings_fit_the_48_v_bus(name: str) -> None:
    motors = {**PRESETS, "panda": panda}[name]()
    speed = np.asarray(load_arm_pinocchio(name).velocityLimit)
    line_to_line = math.sqrt(6.0) / 3.0 * motors.K_b * motors.r * speed
    assert np.all(line_to_line <= 0.8 * UR_BUS_V)
    at_rated = motors.K_b * motors.r * speed + motors.R * motors.I_rated
    assert np.all(at_rated <= math.sqrt(1.5) * UR_BUS_V)
    # The URDF's effort limits (the Panda's: Franka's published torque limits) are the rated
    # joint torques.
    np.testing.assert_allclose(
        motors.T_rated * motors.r, np.asarray(load_arm_pinocchio(name).effortLimit)
    )


def test_worst_gravity_agrees_with_mujoco() -> None:
    """MuJoCo's bias force at each worst pose gives the same torque (payload 0: the same model)."""
    load = arm_worst_gravity("ur10", 0.0)
    model = load_arm_mujoco("ur10")
    data = mujoco.MjData(model)
    for joint in (1, 2, 3, 4):
        data.qpos[:] = load.pose[joint]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        assert abs(data.qfrc_bias[joint]) == pytest.approx(load.torque[joint], rel=1e-9)
    # Full horizontal reach is on the grid: joint 2's worst is the arm stretched out.
    stretched = abs(math.cos(load.pose[1][1])) == pytest.approx(1.0, abs=1e-9)
    assert stretched


def test_a_heavier_payload_breaks_the_holding_check() -> None:
    check = check_arm_drive_train("ur5", ur5(), payload_kg=30.0)
    assert not check.passed
    assert 2 in check.cannot_hold  # joint 2 (numbered from 1)


def test_weak_motors_fail() -> None:
    weak = ur10().with_overrides(T_peak=0.5, T_rated=0.5)
    check = check_arm_drive_train("ur10", weak)
    assert not check.passed and check.cannot_hold


def test_bad_arguments() -> None:
    with pytest.raises(ArgumentError, match=r"payload_kg = -1\.0"):
        arm_worst_gravity("ur5", -1.0)
    with pytest.raises(ArgumentError, match="check_drive_train"):
        check_arm_drive_train("irb4600", ur5())


def test_the_energy_model_runs_on_a_ur10() -> None:
    """A move of the UR10 costs at least the work against gravity, which Pinocchio checks."""
    import dataclasses

    import pinocchio as pin

    from etsearch.dynamics.energy import EnergyModel
    from etsearch.robot.kinematics import IRB4600

    speed = tuple(float(v) for v in load_arm_pinocchio("ur10").velocityLimit)
    limits = dataclasses.replace(
        IRB4600(), max_speed=speed, max_accel=tuple(10.0 * v for v in speed)
    )
    model = EnergyModel(motors=ur10(), robot=limits, arm="ur10", threads=1)
    q_a = np.array([0.0, -1.2, 1.0, -1.4, -1.57, 0.0])
    q_b = q_a + np.array([0.3, -0.2, 0.2, 0.1, 0.0, 0.1])
    move = model.move(q_a, q_b)
    arm = load_arm_pinocchio("ur10")
    data = arm.createData()
    rise = pin.computePotentialEnergy(arm, data, q_b) - pin.computePotentialEnergy(arm, data, q_a)
    assert move.breakdown_J["gravity"] == pytest.approx(rise, rel=1e-2, abs=0.05)
    assert move.energy_J > max(rise, 0.0)
    with pytest.raises(ArgumentError, match="carries the camera"):
        EnergyModel(motors=ur10(), robot=limits, arm="ur10", payload="tool")
    with pytest.raises(ArgumentError, match="6 joint drives, but arm 'panda' has 7 joints"):
        EnergyModel(motors=ur10(), robot=limits, arm="panda")
