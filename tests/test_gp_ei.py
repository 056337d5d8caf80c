"""``gp_ei``'s numpy GP: scikit-learn's predictions for the same kernel, and its length scale."""

from __future__ import annotations

import numpy as np
import pytest

from etsearch.search.baselines import GpEiPolicy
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
    policy._kernel = (length, 1e-12, c)
    assert not np.allclose(
        policy._predict(list(policy.explored), np.fromiter(policy.explored.values(), float))[1],
        ref_sd,
        rtol=1e-3,
    )


class _SklearnEachDecision(GpEiPolicy):
    """``gp_ei`` before its numpy posterior: scikit-learn refits the GP at every decision."""

    def _fit(self):  # type: ignore[no-untyped-def]
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        idx = np.fromiter(self.explored, dtype=np.int64)
        y = np.fromiter(self.explored.values(), dtype=float)
        optimise = self._sk is None or self._fits % self.refit_every == 0
        self._fits += 1
        if optimise:
            kernel = ConstantKernel(1.0, (1e-3, 1e3)) * Matern(
                length_scale=0.1, length_scale_bounds=(1e-2, 2.0), nu=2.5
            ) + WhiteKernel(1e-2, (1e-6, 1.0))
            gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, random_state=0)
        else:
            gp = GaussianProcessRegressor(kernel=self._sk, normalize_y=True, optimizer=None)
        gp.fit(self.positions[idx], y)
        self._sk = gp.kernel_
        return gp.predict(self.positions, return_std=True)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_the_decisions_are_those_of_scikit_learn_refits() -> None:
    p = np.array([[x, y, 0.0] for x in np.arange(10) * 0.04 for y in np.arange(10) * 0.04])
    field_n = 40.0 - 25.0 * np.exp(-np.sum((p - [0.25, 0.1, 0.0]) ** 2, axis=1) / 0.005)
    field_n += 5.0 * np.sin(20.0 * p[:, 1])
    runs = []
    for cls in (GpEiPolicy, _SklearnEachDecision):
        policy = (
            _policy(p)
            if cls is GpEiPolicy
            else _SklearnEachDecision(positions=p, rows=_policy(p).rows, e_threshold=0.0)
        )
        policy._sk = None  # type: ignore[attr-defined]
        current, energy, visited = 0, 2500.0, [0]
        for node in (0, 9, 90, 99, 45):  # the corners and the middle, as an initial tour
            policy.observe(node, float(field_n[node]))
        for _ in range(100):
            nxt = policy.decide(current, energy).next_node
            if nxt == current:
                break
            energy -= policy.rows.row(current)[nxt]
            current = nxt
            visited.append(current)
            policy.observe(current, float(field_n[current]))
        runs.append(visited)
    assert len(runs[0]) > 12
    assert runs[0] == runs[1]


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
