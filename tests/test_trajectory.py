"""Tests of etsearch.dynamics.trajectory against simulation, high precision and Table 1."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import integrate, signal

from etsearch.dynamics import trajectory
from etsearch.dynamics.energy import EnergySettings
from etsearch.dynamics.trajectory import (
    DEFAULT_SETTLING_BAND,
    DEFAULT_TAU_DELAY,
    DEFAULT_TAU_IN,
    JointResponse,
    delayed_reference,
    joint_response,
    move_duration,
    settling_time,
    time_grid,
)
from etsearch.errors import ScenarioError

# (tau_in, tau_delay) in [s]: the default, the step, equality, both orders, extremes of ratio.
CASES = [
    (0.01, 0.2),
    (0.01, 0.0),
    (0.01, 0.01),
    (0.05, 0.01),
    (0.002, 0.3),
    (0.1, 0.1),
    (0.01, 0.03),  # tau_delay = 3 tau_in: the boundary of overshoot
    (0.02, 0.021),
]
CASE_IDS = [f"tau_in={a}-tau_delay={b}" for a, b in CASES]

# Table 1 of the paper: tau_delay [s] -> settling time t_s [s].
TABLE_1_SETTLING = {0.0: 0.07, 0.2: 0.73, 0.4: 1.42, 0.6: 2.11, 0.8: 2.80, 1.0: 3.49}


def _closed_loop(tau_in: float) -> tuple[np.ndarray, np.ndarray]:
    """T(s) = G_c G_p / (1 + G_c G_p) from erratum 1's G_c and G_p = 1/s², as (num, den)."""
    num_c = np.array([3.0 * tau_in, 1.0])
    den_c = np.array([tau_in**3, 3.0 * tau_in**2])
    den_p = np.array([1.0, 0.0, 0.0])
    return num_c, np.polyadd(np.polymul(den_c, den_p), num_c)


def _simulate(t: np.ndarray, tau_in: float, tau_delay: float, order: int) -> np.ndarray:
    """d^order q/dt^order for a unit step, as the step response of s^order T(s)/(τ_d s + 1).

    The input is a constant, so lsim's zero-order hold is exact and the only error is the
    matrix exponential's.
    """
    num, den = _closed_loop(tau_in)
    num = np.polymul(num, [1.0] + [0.0] * order)
    den = np.polymul(den, [tau_delay, 1.0])
    _, y, _ = signal.lsim((num, den), U=np.ones_like(t), T=t)
    return y


def _uniform_grid(tau_in: float, tau_delay: float, n: int = 4001) -> np.ndarray:
    return np.linspace(0.0, 12.0 * max(tau_in, tau_delay) + 10.0 * tau_in, n)


def _paper_delayed(t: np.ndarray, tau_in: float, tau_delay: float, *, literal_47: bool = False):
    """Eqs. (47)-(49) as printed for a unit step (with erratum 3 unless literal_47).

    Works with floats or mpmath numbers; it is 0/0 at tau_in == tau_delay.
    """
    exp = np.exp if isinstance(t, np.ndarray) else __import__("mpmath").exp
    ti, td = tau_in, tau_delay
    d = ti - td
    ei, ed = exp(-t / ti), exp(-t / td)
    a_q = ti + ti * td / d
    b_q = -ti - (3 * ti**2 * td - ti * td**2) / d**2
    c_q = -ti - (-3 * ti**2 * td**2 + ti * td**3) / d**3
    d_q = -(3 * ti * td**3 - td**4) / d**3
    q = a_q / ti**3 * t**2 * ei + b_q / ti**2 * t * ei + c_q / ti * ei + d_q / td * ed + 1
    qd = (
        -a_q / ti**4 * t**2 * ei
        + (2 * a_q - b_q) / ti**3 * t * ei
        + (b_q - c_q) / ti**2 * ei
        - d_q / td**2 * ed
    )
    a_v = 1 / ti - (-td) / (ti * d)
    b_v = -5 / ti - (7 * ti * td - 5 * td**2) / (ti * d**2)
    c_v = 3 / ti - td * (-8 * ti**2 + 9 * ti * td - 3 * td**2) / (ti * d**3)
    d_v = -(3 * ti * td - td**2) / d**3
    b_term = b_v * b_v if literal_47 else b_v
    v = a_v / ti**3 * t**2 * ei + b_term / ti**2 * t * ei + c_v / ti * ei + d_v / td * ed
    return q, qd, v


def _scales(tau_in: float, tau_delay: float) -> tuple[float, float, float]:
    """Magnitudes of q, q̇ and q̈ for a unit step, to make tolerances relative."""
    fast = min(tau_in, tau_delay) if tau_delay > 0 else tau_in
    slow = max(tau_in, tau_delay)
    return 1.0, 1.0 / slow, 1.0 / (tau_in * slow) + 1.0 / (tau_in * fast)


# --- the closed loop --------------------------------------------------------------------------


@pytest.mark.parametrize("tau_in", [0.001, 0.01, 0.3])
def test_corrected_controller_gives_triple_pole(tau_in: float) -> None:
    num, den = _closed_loop(tau_in)
    scale = den[0]
    np.testing.assert_allclose(num / scale, np.array([3 * tau_in, 1]) / tau_in**3, rtol=1e-13)
    expected = np.polymul(np.polymul([tau_in, 1], [tau_in, 1]), [tau_in, 1]) / tau_in**3
    np.testing.assert_allclose(den / scale, expected, rtol=1e-13)
    # Erratum 1: the printed G_c, (3τ²s + 1)/(τ³s + 3τ²), does not give a triple pole.
    printed = np.polyadd(np.polymul([tau_in**3, 3 * tau_in**2], [1, 0, 0]), [3 * tau_in**2, 1])
    poles = np.roots(printed)
    assert np.ptp(np.abs(poles)) > 0.1 * np.max(np.abs(poles))


# --- against simulation -----------------------------------------------------------------------


@pytest.mark.parametrize(("tau_in", "tau_delay"), CASES, ids=CASE_IDS)
def test_matches_lsim_of_cascade(tau_in: float, tau_delay: float) -> None:
    t = _uniform_grid(tau_in, tau_delay)
    delta_q = 0.6
    resp = joint_response(t, delta_q, tau_in, tau_delay)
    for order, (values, scale) in enumerate(
        zip((resp.q, resp.qd, resp.qdd), _scales(tau_in, tau_delay), strict=True)
    ):
        sim = delta_q * _simulate(t, tau_in, tau_delay, order)
        err = np.max(np.abs(values - sim)) / (delta_q * scale)
        assert err < 1e-11, f"derivative order {order}: relative error {err:.2e}"


@pytest.mark.parametrize(("tau_in", "tau_delay"), CASES, ids=CASE_IDS)
def test_matches_lsim_driven_by_delayed_reference(tau_in: float, tau_delay: float) -> None:
    # T(s) alone, driven by the sampled reference of eq. (45) (linear interpolation in lsim).
    fast = min(tau_in, tau_delay) if tau_delay > 0 else tau_in
    t = np.arange(0.0, 12.0 * max(tau_in, tau_delay) + 10.0 * tau_in, fast / 200.0)
    delta_q = -0.35
    ref = delayed_reference(t, delta_q, tau_delay)
    _, sim, _ = signal.lsim(_closed_loop(tau_in), U=ref, T=t)
    q = joint_response(t, delta_q, tau_in, tau_delay).q
    # Linear interpolation of the input between samples costs O(dt²): about 1e-6 here.
    assert np.max(np.abs(q - sim)) < 1e-5 * abs(delta_q)


@pytest.mark.parametrize(
    ("tau_in", "tau_delay"),
    [*CASES, (0.01, 0.01 * (1 + 1e-9)), (0.01, 0.01 * (1 - 1e-7))],
    ids=[*CASE_IDS, "near-equal-above", "near-equal-below"],
)
def test_derivatives_match_finite_differences(tau_in: float, tau_delay: float) -> None:
    rng = np.random.default_rng(12345)
    fast = min(tau_in, tau_delay) if tau_delay > 0 else tau_in
    t = np.sort(rng.uniform(0.05 * fast, 8.0 * max(tau_in, tau_delay), 200))
    h = 1e-4 * fast
    plus = joint_response(t + h, 1.0, tau_in, tau_delay)
    minus = joint_response(t - h, 1.0, tau_in, tau_delay)
    mid = joint_response(t, 1.0, tau_in, tau_delay)
    _, qd_scale, qdd_scale = _scales(tau_in, tau_delay)
    qd_fd = (plus.q - minus.q) / (2 * h)
    qdd_fd = (plus.qd - minus.qd) / (2 * h)
    assert np.max(np.abs(qd_fd - mid.qd)) < 1e-6 * qd_scale
    assert np.max(np.abs(qdd_fd - mid.qdd)) < 1e-6 * qdd_scale


# --- initial and final values -----------------------------------------------------------------


@pytest.mark.parametrize(("tau_in", "tau_delay"), CASES, ids=CASE_IDS)
def test_initial_and_final_values(tau_in: float, tau_delay: float) -> None:
    delta_q = np.array([0.6, -0.2, 0.0, 1.5])
    resp = joint_response(np.array([0.0, 1e4 * max(tau_in, tau_delay)]), delta_q, tau_in, tau_delay)
    np.testing.assert_allclose(resp.q[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(resp.qd[0], 0.0, atol=1e-15)
    # v(0) = q̈(0): 3Δq/τ_in² for the step (eq. (37)), 0 for a delayed reference.
    v0 = 3.0 * delta_q / tau_in**2 if tau_delay == 0.0 else np.zeros_like(delta_q)
    np.testing.assert_allclose(resp.v[0], v0, rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(resp.q[1], delta_q, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(resp.qd[1], 0.0, atol=1e-15)
    np.testing.assert_allclose(resp.qdd[1], 0.0, atol=1e-15)


def test_step_is_eqs_37_to_39_and_tiny_delay_is_continuous() -> None:
    tau_in = 0.01
    t = np.linspace(0.0, 0.2, 401)
    x = t / tau_in
    e = np.exp(-x)
    q = x**2 * e - x * e - e + 1
    qd = 3 / tau_in * x * e - 1 / tau_in * x**2 * e
    v = (x**2 * e - 5 * x * e + 3 * e) / tau_in**2
    step = joint_response(t, 1.0, tau_in, 0.0)
    np.testing.assert_allclose(step.q, q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(step.qd * tau_in, qd * tau_in, rtol=0, atol=1e-14)
    np.testing.assert_allclose(step.qdd * tau_in**2, v * tau_in**2, rtol=0, atol=1e-14)
    # tau_delay -> 0 approaches the step, with a difference of order tau_delay/tau_in.
    for ratio in (1e-4, 1e-8, 1e-12):
        near = joint_response(t[1:], 1.0, tau_in, ratio * tau_in)
        assert np.max(np.abs(near.q - step.q[1:])) < 10 * ratio
        assert np.max(np.abs(near.qd - step.qd[1:])) * tau_in < 10 * ratio


# --- the printed formulas and the equality tau_in == tau_delay --------------------------------


@pytest.mark.parametrize("tau_delay", [0.003, 0.02, 0.2, 1.0])
def test_paper_eqs_47_to_49_with_erratum_3(tau_delay: float) -> None:
    tau_in = 0.01
    t = np.linspace(0.0, 10 * tau_delay + 10 * tau_in, 500)
    q, qd, v = _paper_delayed(t, tau_in, tau_delay)
    resp = joint_response(t, 1.0, tau_in, tau_delay)
    _, qd_scale, qdd_scale = _scales(tau_in, tau_delay)
    assert np.max(np.abs(resp.q - q)) < 1e-11
    assert np.max(np.abs(resp.qd - qd)) < 1e-11 * qd_scale
    assert np.max(np.abs(resp.qdd - v)) < 1e-11 * qdd_scale
    # As printed, (47) squares B_v and is wrong (erratum 3).
    _, _, v_printed = _paper_delayed(t, tau_in, tau_delay, literal_47=True)
    assert np.max(np.abs(v_printed - v)) > 1e-3 * qdd_scale


def _mp_reference(t: np.ndarray, tau_in: float, tau_delay: float) -> np.ndarray:
    """(q, q̇, q̈) for a unit step from eqs. (47)-(49) in 150-digit arithmetic, shape (3, n).

    At tau_in == tau_delay exactly, tau_delay is moved by 1e-40 relative (the error that adds
    is of that order); near equality the 0/0 costs ~3·log10(1/|rel. gap|) digits, far fewer
    than 150.
    """
    import mpmath

    with mpmath.workdps(150):
        ti, td = mpmath.mpf(tau_in), mpmath.mpf(tau_delay)
        if td == ti:
            td = ti * (1 + mpmath.mpf(10) ** -40)
        rows = [_paper_delayed(mpmath.mpf(float(s)), ti, td) for s in t]
        return np.array([[float(v) for v in row] for row in rows]).T


def test_mp_reference_agrees_with_convolution_quadrature() -> None:
    # Check the reference at equality itself against an independent definition: the step
    # response (38) filtered by the lag of eq. (45), q(t) = ∫₀ᵗ b e^{−b(t−u)} q_step(u) du.
    import mpmath

    tau = 0.01
    times = np.array([0.004, 0.02, 0.05, 0.11])
    ref = _mp_reference(times, tau, tau)[0]
    with mpmath.workdps(40):
        a = b = 1 / mpmath.mpf(tau)

        def q_step(u):
            return 1 - mpmath.exp(-a * u) * (1 + a * u - (a * u) ** 2)

        for s, expected in zip(times, ref, strict=True):
            s_mp = mpmath.mpf(float(s))
            val = mpmath.quad(
                lambda u, s_mp=s_mp: b * mpmath.exp(-b * (s_mp - u)) * q_step(u), [0, s_mp]
            )
            assert abs(float(val) - expected) < 1e-15


@pytest.mark.parametrize("tau_in", [1e-3, 0.01, 0.3])
@pytest.mark.parametrize("gap", [-1e-3, -1e-6, -1e-9, -1e-12, 0.0, 1e-12, 1e-9, 1e-6, 1e-3])
def test_precise_across_tau_in_equal_tau_delay(tau_in: float, gap: float) -> None:
    tau_delay = tau_in * (1.0 + gap)
    t = np.concatenate([[0.0], np.geomspace(1e-3 * tau_in, 60 * tau_in, 80)])
    resp = joint_response(t, 1.0, tau_in, tau_delay)
    ref = _mp_reference(t, tau_in, tau_delay)
    for values, expected in zip((resp.q, resp.qd, resp.qdd), ref, strict=True):
        err = np.max(np.abs(values - expected)) / np.max(np.abs(expected))
        assert err < 5e-15, f"relative error {err:.2e}"


def test_continuous_across_equality_and_naive_formula_is_not() -> None:
    tau_in = 0.01
    t = np.linspace(0.0, 0.3, 301)
    at = joint_response(t, 1.0, tau_in, tau_in)
    for gap in (1e-12, 1e-9, 1e-6):
        for sign in (-1.0, 1.0):
            near = joint_response(t, 1.0, tau_in, tau_in * (1 + sign * gap))
            # dq/dτ_delay is O(1/τ_in), so the step across the boundary is O(gap) in q.
            assert np.max(np.abs(near.q - at.q)) < 2 * gap
            assert np.max(np.abs(near.qd - at.qd)) * tau_in < 2 * gap
            assert np.max(np.abs(near.qdd - at.qdd)) * tau_in**2 < 5 * gap
    # The printed (48) in double precision loses about 3·log10(1/gap) digits near equality.
    q_naive, _, _ = _paper_delayed(t, tau_in, tau_in * (1 + 1e-6))
    q_good = joint_response(t, 1.0, tau_in, tau_in * (1 + 1e-6)).q
    assert np.max(np.abs(q_naive - q_good)) > 1e-6


# --- settling ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("tau_delay", "paper_ts"), sorted(TABLE_1_SETTLING.items()))
def test_settling_time_matches_table_1(tau_delay: float, paper_ts: float) -> None:
    ts = settling_time(DEFAULT_TAU_IN, tau_delay, DEFAULT_SETTLING_BAND)
    assert abs(ts - paper_ts) < 0.05


def test_default_constants() -> None:
    assert math.isclose(DEFAULT_TAU_IN, 0.01)
    assert math.isclose(DEFAULT_SETTLING_BAND, 0.03)
    assert math.isclose(DEFAULT_TAU_DELAY, 0.2)
    defaults = EnergySettings()
    assert (defaults.tau_in, defaults.tau_delay, defaults.settling_band) == (
        DEFAULT_TAU_IN,
        DEFAULT_TAU_DELAY,
        DEFAULT_SETTLING_BAND,
    )


def test_two_percent_band_gives_a_steeper_slope() -> None:
    # Erratum 5: a 2 % band gives ~3.9 s per second of tau_delay, the paper's table ~3.45.
    slope_2 = settling_time(0.01, 1.0, 0.02) - settling_time(0.01, 0.0, 0.02)
    slope_3 = settling_time(0.01, 1.0, 0.03) - settling_time(0.01, 0.0, 0.03)
    assert 3.8 < slope_2 < 4.0
    assert 3.3 < slope_3 < 3.6


@pytest.mark.parametrize(("tau_in", "tau_delay"), CASES, ids=CASE_IDS)
@pytest.mark.parametrize("band", [0.3, 0.03, 0.02, 1e-6])
def test_settling_time_is_the_last_exit_from_the_band(
    tau_in: float, tau_delay: float, band: float
) -> None:
    ts = settling_time(tau_in, tau_delay, band)
    err = trajectory._unit_response(np.array([ts]), tau_in, tau_delay)[0][0]
    assert abs(abs(err) - band) < 1e-12
    # On a dense grid, the error is inside the band after ts and outside just before it.
    after = np.linspace(ts, ts + 30 * max(tau_in, tau_delay), 20001)[1:]
    q_after = joint_response(after, 1.0, tau_in, tau_delay).q
    assert np.all(np.abs(q_after - 1.0) <= band * (1 + 1e-9))
    before = ts * (1.0 - np.geomspace(1e-9, 1e-6, 5))
    q_before = joint_response(before, 1.0, tau_in, tau_delay).q
    assert np.all(np.abs(q_before - 1.0) > band)
    # A brute-force grid estimate over the whole move agrees.
    grid = np.linspace(0.0, ts + 30 * max(tau_in, tau_delay), 200001)
    outside = np.abs(joint_response(grid, 1.0, tau_in, tau_delay).q - 1.0) > band
    ts_grid = grid[np.flatnonzero(outside)[-1]]
    assert abs(ts_grid - ts) <= 2 * (grid[1] - grid[0])


def test_settling_time_is_independent_of_delta_q_and_scales_with_time() -> None:
    # Time scaling: t_s(k τ_in, k τ_delay) = k t_s(τ_in, τ_delay).
    base = settling_time(0.01, 0.2, 0.03)
    assert math.isclose(settling_time(0.1, 2.0, 0.03), 10 * base, rel_tol=1e-12)
    # Δq only scales the response, so the band (a fraction of |Δq|) is crossed at the same time.
    t = np.array([base])
    q = joint_response(t, np.array([0.6, -2.0, 1e-3]), 0.01, 0.2).q[0]
    np.testing.assert_allclose(np.abs(q - [0.6, -2.0, 1e-3]) / [0.6, 2.0, 1e-3], 0.03, rtol=1e-9)


# --- horizon and grid -------------------------------------------------------------------------


@pytest.mark.parametrize(("tau_in", "tau_delay"), CASES, ids=CASE_IDS)
def test_time_grid_and_move_duration(tau_in: float, tau_delay: float) -> None:
    rtol = 1e-6
    grid = time_grid(tau_in, tau_delay, n=2001, rtol=rtol)
    duration = move_duration(tau_in, tau_delay, rtol)
    assert grid.shape == (2001,)
    assert grid[0] == 0.0
    assert math.isclose(grid[-1], duration, rel_tol=1e-15)
    assert np.all(np.diff(grid) > 0)
    resp = joint_response(grid, 1.0, tau_in, tau_delay)
    assert abs(resp.q[-1] - 1.0) <= rtol * (1 + 1e-9)
    # The graded grid integrates the move accurately: ∫q̇ dt = q(T) and ∫q̈ dt = q̇(T).
    assert abs(integrate.simpson(resp.qd, x=grid) - resp.q[-1]) < 1e-7
    _, qd_scale, _ = _scales(tau_in, tau_delay)
    assert abs(integrate.simpson(resp.qdd, x=grid) - resp.qd[-1]) < 1e-6 * qd_scale


# --- API, shapes and validation ---------------------------------------------------------------


def test_all_is_importable() -> None:
    for name in trajectory.__all__:
        assert hasattr(trajectory, name), name


def test_shapes_broadcast_over_joints_and_moves() -> None:
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 51)
    unit = joint_response(t)
    assert isinstance(unit, JointResponse)
    assert unit.q.shape == unit.qd.shape == unit.qdd.shape == (51,)
    dq = rng.normal(size=6)
    joints = joint_response(t, dq)
    assert joints.q.shape == (51, 6)
    np.testing.assert_allclose(joints.qd, unit.qd[:, None] * dq, rtol=1e-15)
    moves = rng.normal(size=(4, 6))
    many = joint_response(t, moves)
    assert many.qdd.shape == (51, 4, 6)
    np.testing.assert_allclose(many.q[:, 2, :], joint_response(t, moves[2]).q, rtol=1e-15)
    assert joint_response(0.5, 0.3).q.shape == ()
    assert delayed_reference(t, dq).shape == (51, 6)
    np.testing.assert_allclose(delayed_reference(t, 1.0, 0.2), -np.expm1(-t / 0.2), rtol=1e-15)
    np.testing.assert_allclose(delayed_reference(t, 1.0, 0.0), 1.0, rtol=0)


def test_energy_settings_drive_the_controller() -> None:
    """The controller's three values come from EnergySettings, the one type that holds them."""
    cfg = EnergySettings(tau_in=0.02, tau_delay=0.1, settling_band=0.05)
    with pytest.raises(ValidationError):
        cfg.tau_in = 0.1  # type: ignore[misc]
    t = time_grid(cfg.tau_in, cfg.tau_delay, n=101)
    np.testing.assert_allclose(
        joint_response(t, 0.4, cfg.tau_in, cfg.tau_delay).q, joint_response(t, 0.4, 0.02, 0.1).q
    )
    assert settling_time(cfg.tau_in, cfg.tau_delay, cfg.settling_band) == settling_time(
        0.02, 0.1, 0.05
    )
    assert isinstance(EnergySettings(tau_in=1, tau_delay=0).tau_in, float)


@pytest.mark.parametrize(
    ("kwargs", "field", "fragment"),
    [
        ({"tau_in": 0.0}, "tau_in", "> 0"),
        ({"tau_in": -0.01}, "tau_in", "-0.01"),
        ({"tau_in": math.nan}, "tau_in", "finite"),
        ({"tau_in": math.inf}, "tau_in", "finite"),
        ({"tau_in": "0.01"}, "tau_in", "'0.01'"),
        ({"tau_in": True}, "tau_in", "real number"),
        ({"tau_delay": -0.2}, "tau_delay", ">= 0"),
        ({"tau_delay": math.inf}, "tau_delay", "finite"),
        ({"tau_delay": None}, "tau_delay", "None"),
        ({"band": 0.0}, "band", "(0, 1)"),
        ({"band": 1.0}, "band", "(0, 1)"),
        ({"band": 3.0}, "band", "3.0"),
    ],
)
def test_functions_reject_bad_values(kwargs: dict, field: str, fragment: str) -> None:
    with pytest.raises(ScenarioError) as info:
        settling_time(**kwargs)
    assert info.value.field == field
    assert field in str(info.value)
    assert fragment in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: joint_response([0.0, -0.1], 1.0), "t"),
        (lambda: joint_response([0.0, math.nan], 1.0), "t"),
        (lambda: joint_response("soon", 1.0), "t"),
        (lambda: joint_response([0.0, 0.1], [0.1, math.inf]), "delta_q"),
        (lambda: joint_response([0.0], 1.0, tau_in=0.0), "tau_in"),
        (lambda: joint_response([0.0], 1.0, tau_delay=-1.0), "tau_delay"),
        (lambda: settling_time(0.01, 0.2, band=0.0), "band"),
        (lambda: move_duration(0.01, 0.2, rtol=1.0), "rtol"),
        (lambda: time_grid(0.01, 0.2, n=1), "n"),
        (lambda: time_grid(0.01, 0.2, n=10.5), "n"),
        (lambda: delayed_reference([-1.0], 1.0, 0.2), "t"),
        (lambda: delayed_reference([1.0], "far", 0.2), "delta_q"),
    ],
)
def test_functions_reject_bad_inputs(call, field: str) -> None:
    with pytest.raises(ScenarioError) as info:
        call()
    assert info.value.field == field
    assert str(info.value).startswith(field)


def test_extreme_time_constants_stay_finite() -> None:
    t = np.concatenate([[0.0], np.geomspace(1e-12, 1e6, 300)])
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        for tau_delay in (1e-300, 1e-19, 1e-6, 1e3, 1e30):
            resp = joint_response(t, 1.0, 0.01, tau_delay)
            for values in (resp.q, resp.qd, resp.qdd):
                assert np.all(np.isfinite(values))
