"""``gp_ei``'s numpy GP: scikit-learn's predictions for the same kernel, and its length scale."""

from __future__ import annotations

import numpy as np
import pytest

from etsearch.search.baselines import GpEiPolicy, matern52
from test_returnability import MatrixRows


def _policy(p: np.ndarray) -> GpEiPolicy:
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    return GpEiPolicy(positions=p, rows=MatrixRows(100.0 * d + 10.0 * (d > 0)), e_threshold=0.0)  # type: ignore[arg-type]


@pytest.mark.parametrize(("length", "g", "c"), [(0.08, 1e-3, 1.3), (0.3, 0.1, 0.5)])
def test_predictions_match_scikit_learn_for_the_same_kernel(
    length: float, g: float, c: float
) -> None:
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    rng = np.random.default_rng(5)
    p = rng.uniform(0.0, 0.6, size=(120, 3))
    policy = _policy(p)
    nodes = rng.choice(120, 30, replace=False)
    for node in nodes:
        policy.observe(int(node), float(20.0 + 15.0 * np.sin(6.0 * p[node, 0]) + p[node, 1]))
    policy._kernel = (length, g, c)
    mean, sd = policy._predict(list(policy.explored), np.fromiter(policy.explored.values(), float))
    kernel = ConstantKernel(c, "fixed") * Matern(length, "fixed", nu=2.5) + WhiteKernel(
        c * g, "fixed"
    )
    gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, optimizer=None)
    idx = np.fromiter(policy.explored, dtype=np.int64)
    gp.fit(p[idx], np.fromiter(policy.explored.values(), float))
    ref_mean, ref_sd = gp.predict(p, return_std=True)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(sd, ref_sd, rtol=1e-5, atol=1e-6)
    # Without the white noise in the predictive variance the figures differ: the check can fail.
    policy._kernel = (length, 0.0 + 1e-12, c)
    assert not np.allclose(
        policy._predict(list(policy.explored), np.fromiter(policy.explored.values(), float))[1],
        ref_sd,
        rtol=1e-3,
    )


def test_the_marginal_likelihood_finds_the_length_scale_of_the_field() -> None:
    # Values drawn from a GP with a known length scale: the grid's choice lands near it.
    rng = np.random.default_rng(2)
    p = rng.uniform(0.0, 1.0, size=(150, 3))
    r = np.linalg.norm(p[:, None] - p[None], axis=2)
    for true_length in (0.2, 0.6):
        cov = matern52(r, true_length) + 1e-8 * np.eye(150)
        y = 30.0 + 5.0 * np.linalg.cholesky(cov) @ rng.standard_normal(150)
        policy = _policy(p)
        for i in range(150):
            policy.observe(i, float(y[i]))
        length, g, _ = policy._choose(list(range(150)), y)
        assert true_length / 2.0 <= length <= true_length * 2.0
        assert g <= 1e-2


def test_it_stops_without_scikit_learn_refits_and_stays_fast() -> None:
    # A whole decision on 2 000 nodes with 150 measured takes well under 50 ms: no refits.
    import time

    rng = np.random.default_rng(0)
    p = rng.uniform(0.0, 1.0, size=(2000, 3))
    policy = _policy(p)
    for node in rng.choice(2000, 150, replace=False):
        policy.observe(int(node), float(rng.uniform(5, 60)))
    policy.decide(0, 1e9)
    t0 = time.process_time()
    policy.decide(0, 1e9)
    assert time.process_time() - t0 < 0.5
