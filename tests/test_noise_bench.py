"""The noise bench: renders of the cell, the metrics, and ``etsearch bench noise --quick``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from etsearch.bench.noise import (
    GROUPS,
    SIGMAS,
    bench_noise,
    noise_metrics,
    noise_table_markdown,
    skimage_images,
    spread_nodes,
)
from etsearch.bench.noise import testbed_renders as render_frames
from etsearch.cli.app import app
from etsearch.errors import ImageError
from etsearch.vision.noise import ESTIMATOR_NAMES

SUMMARY_KEYS = {"mae", "median_rel_error", "n_error", "clean_floor", "ms_1080p"}


def test_noise_metrics_against_hand_values() -> None:
    m = noise_metrics(np.array([11.0, 9.0, 10.0]), np.array([10.0, 10.0, 10.0]))
    assert m.mae == pytest.approx(2.0 / 3.0)
    assert m.median_rel_error == pytest.approx(0.1)
    assert m.n_error == pytest.approx(0.19)  # |0.81 - 1|, |1.21 - 1|, 0 -> median 0.19
    assert m.median_bias == pytest.approx(0.0)
    assert m.n == 3
    assert list(m.to_dict()) == ["mae", "median_rel_error", "n_error", "median_bias", "n"]


def test_spread_nodes_are_distinct_and_far_apart() -> None:
    pts = np.random.default_rng(0).uniform(size=(200, 3))
    idx = spread_nodes(pts, 4)
    assert idx.shape == (4,) and len(set(idx.tolist())) == 4 and idx[0] == 0
    gaps = np.linalg.norm(pts[idx][:, None] - pts[idx][None], axis=2)[np.triu_indices(4, 1)]
    assert gaps.min() > 0.3
    with pytest.raises(ImageError, match="nodes"):
        spread_nodes(pts, 0)


def test_skimage_images_are_grey_float() -> None:
    imgs = skimage_images(["astronaut", "brick"])
    assert set(imgs) == {"astronaut", "brick"}
    for img in imgs.values():
        assert (
            img.ndim == 2
            and img.dtype == np.float64
            and 0.0 <= img.min() <= img.max() <= 255 + 1e-9
        )
    with pytest.raises(ImageError, match="'lena' is unknown"):
        skimage_images(["lena"])


@pytest.mark.slow
def test_testbed_renders_are_clean_rgb_frames() -> None:
    frames = render_frames(nodes=2, resolution=(320, 180))
    assert len(frames) == 2
    for frame in frames:
        assert frame.shape == (180, 320, 3) and frame.dtype == np.uint8
        assert frame.std() > 5.0  # the cell is in view, not a blank frame
    again = render_frames(nodes=2, resolution=(320, 180))
    np.testing.assert_array_equal(frames[0], again[0])
    assert not np.array_equal(frames[0], frames[1])
    with pytest.raises(ImageError, match="camera"):
        render_frames(nodes=1, resolution=(32, 18), camera="cam_nope")


def test_bench_noise_rejects_bad_arguments() -> None:
    with pytest.raises(ImageError, match="estimator 'x'"):
        bench_noise(estimators=["x"])
    with pytest.raises(ImageError, match="seeds"):
        bench_noise(seeds=0)
    with pytest.raises(ImageError, match="sigmas"):
        bench_noise(sigmas=[0.0])


@pytest.fixture(scope="module")
def quick_report() -> dict:
    result = CliRunner().invoke(app, ["bench", "noise", "--quick", "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.output)


@pytest.mark.slow
def test_bench_noise_quick_json_contract(quick_report: dict) -> None:
    r = quick_report
    assert set(r) >= {"estimators", "groups", "targets", "config"}
    assert list(r["estimators"]) == list(ESTIMATOR_NAMES)
    for row in r["estimators"].values():
        assert set(row) >= SUMMARY_KEYS
        assert all(np.isfinite(row[k]) for k in SUMMARY_KEYS)
        assert row["ms_1080p"] > 0.0
    assert set(r["groups"]) == set(GROUPS)
    by_sigma = r["groups"]["renders"]["liu2013"]["by_sigma"]
    assert list(by_sigma) == [f"{s:g}" for s in SIGMAS]
    assert set(by_sigma["5"]) == {"float", "uint8", "all"}
    assert r["config"]["quick"] is True and r["config"]["seeds"] == 1
    assert [i["group"] for i in r["config"]["images"]].count("renders") == 1
    assert r["config"]["images"][0]["shape"] == [1080, 1920]


@pytest.mark.slow
def test_bench_noise_quick_targets_are_pass_fail(quick_report: dict) -> None:
    targets = quick_report["targets"]
    for key in ("renders_rel_error", "textured_vs_wavelet", "ms_1080p"):
        assert isinstance(targets[key]["pass"], bool)
    assert isinstance(targets["all_pass"], bool)
    # the two-frame reference is exact up to sampling, on every group
    assert quick_report["estimators"]["two_frame"]["median_rel_error"] < 0.01
    # accuracy of the default on the renders at σ >= 5 (the float cells have no clipping)
    cells = targets["renders_rel_error"]["cells"]
    assert all(v < 0.05 for k, v in cells.items() if k.endswith("float"))


@pytest.mark.slow
def test_bench_noise_table(quick_report: dict) -> None:
    text = noise_table_markdown(quick_report)
    assert "| liu2013 |" in text and "**textured**" in text and "pass" in text.lower()
