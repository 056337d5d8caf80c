"""Frames in the loop: rendering, the noise shaders, the truth map, averaging, the MuJoCo run."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from etsearch import scenario_path
from etsearch.config.scenario import load_scenario
from etsearch.errors import CacheError, EtsearchError
from etsearch.experiments.averaging import average_at_node
from etsearch.robot.space import camera_configurations
from etsearch.search.loop import scenario_field
from etsearch.sim.frames import FrameTaker, _Taken, frames_needed, render_cell
from etsearch.sim.node_frames import frames_for
from etsearch.sim.truth import TruthMap, compute_truth, local_minima, truth_key

# A coarse grid and the Zed 2's VGA mode keep rendering cheap. The estimator reads the whole
# frame here (tests/test_estimator_scale.py covers the default, a half-resolution frame).
SMALL = ["space.grid_resolution=0.08", "robot.resolution=[672, 376]", "noise.estimator_scale=1"]
CELL = str(scenario_path("cell_lighting"))
FIG22 = str(scenario_path("paper_fig22"))


@pytest.fixture(scope="module")
def cell_scenario():
    return load_scenario(CELL, SMALL)


@pytest.fixture(scope="module")
def nodes(cell_scenario):
    pos = cell_scenario.nodes().realistic_positions
    return pos, camera_configurations(pos, camera=cell_scenario.camera())


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("etsearch-cache")


@pytest.fixture(scope="module")
def truth(cell_scenario, nodes, cache) -> TruthMap:
    pos, q = nodes
    return compute_truth(cell_scenario, pos, q, cache_dir=cache)


def test_frames_needed() -> None:
    assert frames_needed(3.0, 1.0) == 9
    assert frames_needed(3.01, 1.0) == 10
    assert frames_needed(0.2, 1.0) == 1


def test_taker_renders_both_eyes_and_finds_the_marker(cell_scenario, nodes) -> None:
    _, q = nodes
    cell = render_cell(cell_scenario)
    data = mujoco.MjData(cell.model)
    taker = FrameTaker(cell_scenario, cell.model)
    try:
        for k in range(q.shape[0]):  # a node that sees the marker well inside the frame
            cell.reset(data, q[k])
            px = taker.marker_pixel(data, "left")
            if px is not None and 20 < px[0] < 650 and 20 < px[1] < 356:
                break
        frames = taker.render(data)
        assert set(frames) == {"left", "right"}
        assert frames["left"].shape == (376, 672, 3) and frames["left"].dtype == np.uint8
        assert not np.array_equal(frames["left"], frames["right"])  # a stereo pair
        # the marker projects onto its red dot
        u, v = taker.marker_pixel(data, "left")
        img = frames["left"].astype(int)
        red = (img[..., 0] > img[..., 1] + 40) & (img[..., 0] > img[..., 2] + 40)
        # near the prediction: under the 0.5 fill light other red surfaces of the cell pass
        # this crude threshold too, elsewhere in the frame
        near = np.zeros_like(red)
        r, c = int(v), int(u)
        near[max(r - 25, 0) : r + 26, max(c - 25, 0) : c + 26] = True
        rows, cols = np.nonzero(red & near)
        assert rows.size > 0
        assert np.hypot(cols.mean() - u, rows.mean() - v) < 6.0
        r0, r1, c0, c1 = taker.metering_roi(data, "left")
        assert r0 <= v <= r1 and c0 <= u <= c1
        # a measurement: σ̂ near the model's σ, N from σ̂
        m = taker.measure(data, np.random.default_rng(0), node=0)
        assert m.noisy["left"].shape == frames["left"].shape
        assert m.sigma_estimate == pytest.approx(m.sigma_true, rel=0.25)
        assert taker.frames_for(m.sigma_estimate, m.sigma_floor).N == m.N
        assert m.N == frames_for(m.sigma_estimate, 1.0, m.sigma_floor).N
        assert m.exposures["left"].gain >= 1.0
        assert m.to_dict()["exposure"]["left"]["gain_db"] >= 0.0
    finally:
        taker.close()


def test_truth_map_has_structure_and_shade_matters(truth, nodes, cell_scenario) -> None:
    pos, _ = nodes
    assert truth.source == "sensor" and truth.sigma.shape == (pos.shape[0],)
    assert np.all(truth.N >= 1) and np.all(np.ceil(truth.N) == truth.N)
    # the gain the auto-exposure needs varies across the space: shade on the marker
    assert np.ptp(truth.gain_db_left) > 3.0
    assert np.corrcoef(truth.gain_db_left, truth.sigma_left)[0, 1] > 0.8
    assert truth.N.max() >= 2 * truth.N.min()
    assert len(local_minima(pos, truth.sigma, cell_scenario.space.grid_resolution)) >= 2
    summary = truth.summary(cell_scenario.space.grid_resolution)
    assert summary.nodes == pos.shape[0] and summary.N_min == truth.N.min()
    assert summary.local_minima is not None and "local_minima" in summary.to_dict()
    assert "local_minima" not in truth.summary().to_dict()


def test_truth_is_cached_and_keyed(truth, nodes, cell_scenario, cache) -> None:
    pos, q = nodes
    files = list(cache.glob("truth-*.cache"))
    assert [f.name for f in files] == [f"truth-{truth.key}.cache"]
    again = compute_truth(cell_scenario, pos, q, cache_dir=cache)  # no rendering: loaded
    np.testing.assert_array_equal(again.sigma, truth.sigma)
    brighter = load_scenario(CELL, [*SMALL, "scene.light_scale=1.5"])
    assert truth_key(brighter) != truth.key
    assert truth_key(load_scenario(CELL, [*SMALL, "noise.estimator_noise=0.1"])) == truth.key


def test_field_truth_is_the_field() -> None:
    sc = load_scenario(FIG22, SMALL)
    pos = sc.nodes().realistic_positions
    field = scenario_field(sc)
    tm = compute_truth(sc, pos, np.zeros((pos.shape[0], 6)), field=field)
    np.testing.assert_allclose(tm.sigma, field.sigma(pos))
    assert tm.source == "field"


def test_an_unreadable_truth_map_is_one_readable_error(tmp_path: Path) -> None:
    path = tmp_path / "truth-x.npz"
    path.write_bytes(b"not a zip file")
    with pytest.raises(CacheError, match=r"truth map .*delete it"):
        TruthMap.load(path)


def test_local_minima_on_a_lattice() -> None:
    x = np.arange(5) * 0.1
    pos = np.array([[a, 0.0, 0.0] for a in x])
    vals = np.array([1.0, 2.0, 0.5, 3.0, 2.5])
    assert local_minima(pos, vals, 0.1).tolist() == [2, 0, 4]


@pytest.mark.parametrize(
    "scenario",
    [pytest.param(CELL, id="sensor", marks=pytest.mark.slow), pytest.param(FIG22, id="field")],
)
def test_averaging_achieves_sigma_over_sqrt_n(scenario: str) -> None:
    sc = load_scenario(scenario, SMALL)
    result = average_at_node(sc, node=2, ns=(1, 4, 16, 64))
    assert [p.n for p in result.points] == [1, 4, 16, 64]
    for p in result.points:
        assert p.sigma_two_frame == pytest.approx(p.sigma_expected, rel=0.10)
        assert p.sigma_expected == pytest.approx(result.sigma_true / np.sqrt(p.n))
    floor = result.sigma_floor_dn
    expected_n = frames_for(result.sigma_estimate, sc.noise.sigma_target, floor).N
    assert result.N_needed == expected_n
    assert json.loads(json.dumps(result.to_dict()))["points"][3]["n"] == 64
    if sc.noise.source == "field":
        assert floor == 0.0 and result.N_needed == frames_needed(result.sigma_estimate, 1.0)
        return
    # the sensor's fixed pattern: two_frame cannot see it, the error against the noise-free
    # frame stops at it
    assert 0.3 < floor < 1.0
    for p in result.points:
        assert p.sigma_vs_clean == pytest.approx(p.sigma_vs_clean_expected, rel=0.12)
    last = result.points[-1]
    assert last.sigma_vs_clean > 2.0 * last.sigma_two_frame
    # the floor the 64-frame average shows; sigma_floor reads it a little low where a share of
    # the frame's channels clips (measured: 0.756 against 0.839 DN at this VGA node)
    shown = np.sqrt(last.sigma_vs_clean**2 - last.sigma_expected**2)
    assert 0.8 * shown < floor <= 1.05 * shown


@pytest.mark.slow
def test_without_a_fixed_pattern_averaging_reaches_sigma_over_sqrt_n() -> None:
    """``spatial_noise: none``: the error against the noise-free frame falls as σ / √N."""
    sc = load_scenario(CELL, [*SMALL, "noise.sensor.spatial_noise=none"])
    result = average_at_node(sc, node=2, ns=(1, 16, 64))
    assert result.sigma_floor_dn == 0.0
    for p in result.points:
        assert p.sigma_vs_clean == pytest.approx(p.sigma_expected, rel=0.15)
    assert result.N_needed == frames_needed(result.sigma_estimate, sc.noise.sigma_target)
    paper = load_scenario(CELL, [*SMALL, "noise.n_rule=paper"])
    on_paper = average_at_node(paper, node=2, ns=(1,))
    assert on_paper.N_needed == frames_needed(on_paper.sigma_estimate, 1.0)


def test_averaging_errors(cell_scenario) -> None:
    with pytest.raises(EtsearchError, match="does not exist"):
        average_at_node(cell_scenario, node=10_000)
    with pytest.raises(EtsearchError, match=">= 1"):
        average_at_node(cell_scenario, ns=(0,))
    with pytest.raises(EtsearchError, match="eye"):
        average_at_node(cell_scenario, eye="middle")


def _cli(*args: str, cache: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, ETSEARCH_CACHE=str(cache))
    return subprocess.run(
        [sys.executable, "-m", "etsearch", *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env=env,
    )


def _sets() -> list[str]:
    out = []
    for s in SMALL:
        out += ["--set", s]
    return out


def test_cli_truth_json(truth, cache, tmp_path: Path) -> None:
    proc = _cli("truth", CELL, *_sets(), "--json", "--out", str(tmp_path), cache=cache)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    for key in ("nodes", "sigma_min", "N_min", "N_max", "global_min_node", "local_minima"):
        assert key in report
    assert report["key"] == truth.key
    assert TruthMap.load(tmp_path / "truth.npz").N.tolist() == truth.N.tolist()


@pytest.mark.slow
def test_cli_average_json(cache) -> None:
    proc = _cli("average", CELL, *_sets(), "--frames", "1,4", "--node", "1", "--json", cache=cache)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert [p["n"] for p in report["points"]] == [1, 4]
    bad = _cli("average", CELL, *_sets(), "--frames", "one", cache=cache)
    assert bad.returncode == 2 and "--frames" in bad.stderr


@pytest.mark.slow
def test_mujoco_run_from_rendered_frames_to_regret(truth, cache, tmp_path: Path) -> None:
    """cell_lighting end to end: rendered noisy frames → σ̂ → N → decisions → final node."""
    proc = _cli(
        "run",
        CELL,
        *_sets(),
        "--set",
        "policy.max_iterations=3",
        "--set",
        "backend=mujoco",  # the scenario chooses its backend
        "--no-plot",
        "--out",
        str(tmp_path),
        cache=cache,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "result.json").read_text())
    assert report["noise_source"] == "sensor" and report["backend"] == "mujoco"
    # regret against the rendered truth
    assert report["final_true_N"] == truth.N[report["final_node"]]
    assert report["global_min_N"] == truth.N.min()
    assert report["regret_N"] == report["final_true_N"] - truth.N.min()
    assert report["truth"]["key"] == truth.key
    # every first visit was measured from frames: σ̂ next to the ground truth
    measured = [p for p in report["path"] if p["sigma_estimate"] is not None]
    assert len(measured) == len(report["frames"]) == report["explored_nodes"]
    floors = {f["node"]: f["sigma_floor"] for f in report["frames"]}
    for p in measured:
        # liu2013 reads signal-dependent noise low (docs/frames.md): within 40 %; σ̂ reads
        # the fixed pattern too
        total = np.hypot(p["sigma_true"], floors[p["index"]])
        assert p["sigma_estimate"] == pytest.approx(total, rel=0.4)
        assert p["N"] == frames_for(p["sigma_estimate"], 1.0, floors[p["index"]]).N
    # the marker in every measurement and at the final node (docs/precision.md)
    for entry in report["frames"]:
        assert {"marker_detected", "marker_error_m", "precision_m"} <= set(entry)
        if not entry["marker_detected"]:
            assert entry["marker_position"] is None and entry["marker_error_m"] is None
    final = report["final_observation"]
    assert final["node"] == report["final_node"] and final["frames_averaged"] >= 1


@pytest.mark.slow
def test_analytic_run_on_the_rendered_truth(truth, cache, tmp_path: Path) -> None:
    proc = _cli("run", CELL, *_sets(), "--no-plot", "--out", str(tmp_path), cache=cache)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "result.json").read_text())
    assert report["backend"] == "analytic" and report["global_min_N"] == truth.N.min()
    assert all(p["N"] == truth.N[p["index"]] for p in report["path"])  # no estimator noise


def test_rendering_works_when_mujoco_is_imported_first() -> None:
    """mujoco picks its GL backend at import; etsearch still renders through EGL."""
    code = (
        "import mujoco\n"
        "import etsearch\n"
        "from etsearch.sim.render import make_renderer\n"
        "m = mujoco.MjModel.from_xml_string("
        "'<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>')\n"
        "r = make_renderer(m, 64, 48)\n"
        "d = mujoco.MjData(m)\n"
        "mujoco.mj_forward(m, d)\n"
        "r.update_scene(d)\n"
        "print(r.render().shape)\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "(48, 64, 3)"


def test_plot_finds_the_rendered_truth_in_the_cache(
    truth, nodes, cache, monkeypatch: pytest.MonkeyPatch
) -> None:
    from etsearch.viz.figures import _cached_truth

    pos, _ = nodes
    monkeypatch.setenv("ETSEARCH_CACHE", str(cache))
    np.testing.assert_array_equal(_cached_truth({"key": truth.key}, pos), truth.N)
    assert _cached_truth({"key": "0000"}, pos) is None
    assert _cached_truth(None, pos) is None


def test_measurements_are_deterministic(cell_scenario, nodes) -> None:
    """Same state and seed: the same noisy frames, σ̂ and N (rendering included)."""
    _, q = nodes
    cell = render_cell(cell_scenario)
    data = mujoco.MjData(cell.model)
    cell.reset(data, q[1])
    taker = FrameTaker(cell_scenario, cell.model)
    try:
        a = taker.measure(data, np.random.default_rng(5), node=1)
        b = taker.measure(data, np.random.default_rng(5), node=1)
        c = taker.measure(data, np.random.default_rng(6), node=1)
    finally:
        taker.close()
    np.testing.assert_array_equal(a.noisy["left"], b.noisy["left"])
    assert (a.sigma_estimate, a.N) == (b.sigma_estimate, b.N)
    assert not np.array_equal(a.noisy["left"], c.noisy["left"])


def test_only_the_measured_eye_is_rendered_and_both_eyes_change_nothing(
    cell_scenario, nodes
) -> None:
    """The estimator reads the left eye, so only it is rendered; rendering both (a recording
    shows them) gives the very same left frame, σ̂ and N, and the same next measurement."""
    _, q = nodes
    cell = render_cell(cell_scenario)
    data = mujoco.MjData(cell.model)
    cell.reset(data, q[1])
    taker = FrameTaker(cell_scenario, cell.model)
    try:
        assert cell_scenario.noise.eye == "left" and taker.rendered_eyes == ("left",)
        rng = np.random.default_rng(5)
        one = [taker.measure(data, rng, node=1) for _ in range(2)]
        taker.rendered_eyes = ("left", "right")
        rng = np.random.default_rng(5)
        both = [taker.measure(data, rng, node=1) for _ in range(2)]
    finally:
        taker.close()
    assert set(one[0].clean) == {"left"} and set(both[0].clean) == {"left", "right"}
    for a, b in zip(one, both, strict=True):
        np.testing.assert_array_equal(a.noisy["left"], b.noisy["left"])
        assert (a.sigma_estimate, a.N) == (b.sigma_estimate, b.N)
    assert not np.array_equal(one[0].noisy["left"], one[1].noisy["left"])


def test_scene_sets_the_shadow_map_and_msaa(cell_scenario) -> None:
    assert (cell_scenario.scene.shadow_size, cell_scenario.scene.msaa_samples) == (512, 4)
    scenario = load_scenario(CELL, [*SMALL, "scene.shadow_size=2048", "scene.msaa_samples=0"])
    cell = render_cell(scenario)
    taker = FrameTaker(scenario, cell.model)
    try:
        assert cell.model.vis.quality.shadowsize == 2048
        assert taker.renderer._mjr_context.offSamples == 0
    finally:
        taker.close()
    # the default: the marker's frames anti-aliased, the estimator's reduced frame not
    cell = render_cell(cell_scenario)
    taker = FrameTaker(cell_scenario, cell.model)
    try:
        data = mujoco.MjData(cell.model)
        taker.render_window(data, "left", (0, 16, 0, 16))
        rng = np.random.default_rng(0)
        taker._take_scaled(data, "left", taker.optical_centre(data), rng, _Taken())
        assert taker.renderer._mjr_context.offSamples == 4
        samples = {key: r._mjr_context.offSamples for key, r in taker.eye_renderer.canvases.items()}
        assert samples == {0: 0, 4: 4}  # the window anti-aliased, the reduced frame not
    finally:
        taker.close()
    with pytest.raises(EtsearchError, match=r"scene\.shadow_size"):
        load_scenario(CELL, [*SMALL, "scene.shadow_size=1000"])


# --- the truth map renders only the measured eye, exactly, and its cost (a printout) -------


def test_truth_renders_only_the_measured_eye(truth, cell_scenario) -> None:
    assert cell_scenario.noise.eye == "left"
    np.testing.assert_array_equal(truth.sigma, truth.sigma_left)
    for name in ("sigma_right", "gain_db_right", "metered_right"):
        assert np.isnan(getattr(truth, name)).all(), name
    assert np.isfinite(truth.gain_db_left).all() and np.isfinite(truth.interference).all()
    summary = truth.summary(cell_scenario.space.grid_resolution).to_dict()
    json.dumps(summary, allow_nan=False)  # no NaN reaches the JSON
    assert summary["gain_db_range"] == [truth.gain_db_left.min(), truth.gain_db_left.max()]


def test_truth_of_both_eyes_fills_both_columns(nodes) -> None:
    pos, q = nodes
    both = load_scenario(CELL, [*SMALL, "noise.eye=both"])
    tm = compute_truth(both, pos[:2], q[:2], cache_dir=None)
    assert np.isfinite(tm.sigma_right).all() and np.isfinite(tm.gain_db_right).all()
    np.testing.assert_allclose(tm.sigma, np.sqrt((tm.sigma_left**2 + tm.sigma_right**2) / 2))


def test_truth_cost_per_node_at_720p_printout(cell_scenario, nodes) -> None:
    """Benchmark printout (not a timed test): CPU per node of the truth map at 1280×720.

    Run with ``-s`` to see it. The main job's target is 0.3 s CPU a node on a 2-core CPU.
    """
    from etsearch.stages import StageClock

    pos, q = nodes
    scenario = load_scenario(CELL, ["space.grid_resolution=0.08"])  # the scenario's 1280×720
    assert tuple(scenario.robot.resolution) == (1280, 720)
    k = 6
    clock = StageClock()
    with clock.activate():
        compute_truth(scenario, pos[:1], q[:1], cache_dir=None)  # GL context, first frame
        clock.times.clear()
        cpu0 = time.process_time()
        compute_truth(scenario, pos[1 : k + 1], q[1 : k + 1], cache_dir=None)
        cpu = time.process_time() - cpu0
    stages = clock.to_dict()
    assert stages["render"]["calls"] == k  # one frame a node: the measured eye only
    render, sensor = (stages[s]["cpu_s"] / k for s in ("render", "sensor"))
    print(
        f"\ntruth map at 1280x720: {cpu / k:.3f} s CPU a node "
        f"(render {render:.3f} s, sensor {sensor:.3f} s)"
    )


def test_renders_are_new_arrays(cell_scenario, nodes) -> None:
    _, q = nodes
    cell = render_cell(cell_scenario)
    data = mujoco.MjData(cell.model)
    taker = FrameTaker(cell_scenario, cell.model)
    try:
        cell.reset(data, q[0])
        first = taker.render(data)
        kept = {eye: img.copy() for eye, img in first.items()}
        cell.reset(data, q[-1])
        taker.render(data)  # another view: must not overwrite the frames handed out before
    finally:
        taker.close()
    for eye in kept:
        np.testing.assert_array_equal(first[eye], kept[eye])
    assert not np.shares_memory(first["left"], first["right"])


@pytest.mark.slow
def test_shadow_map_size_keeps_the_truth_ranking(truth, nodes) -> None:
    """The default 1024² shadow maps rank the nodes as 2048² ones (Spearman ≥ 0.95)."""
    from scipy.stats import spearmanr

    pos, q = nodes
    finer = compute_truth(
        load_scenario(CELL, [*SMALL, "scene.shadow_size=2048"]), pos, q, cache_dir=None
    )
    rho = spearmanr(finer.sigma, truth.sigma)[0]
    assert rho >= 0.95
    assert np.max(np.abs(truth.sigma / finer.sigma - 1.0)) < 0.01
    # the check can fail: the shade of the work lamp is what ranks the nodes
    unshaded = compute_truth(
        load_scenario(CELL, [*SMALL, "scene.light_rig=workshop", "noise.interference=[]"]),
        pos,
        q,
        cache_dir=None,
    )
    assert spearmanr(unshaded.sigma, truth.sigma)[0] < 0.95


def _marker_node(taker: FrameTaker, cell, data, q) -> int:
    """A node whose marker is inside the right frame, 40 px from its edges (the cell's camera
    faces down, so the marker sits near the frame's right edge)."""
    for k in range(q.shape[0]):
        cell.reset(data, q[k])
        px = taker.marker_pixel(data, "right")
        if px is not None and 40 < px[0] < 630 and 40 < px[1] < 336:
            return k
    raise AssertionError("no node sees the marker inside the frame")


@contextlib.contextmanager
def _at_a_marker_node(scenario, q):
    """The cell, its data and a camera, placed at :func:`_marker_node`; the camera is closed."""
    cell = render_cell(scenario)
    data = mujoco.MjData(cell.model)
    taker = FrameTaker(scenario, cell.model)
    try:
        _marker_node(taker, cell, data, q)
        yield cell, data, taker
    finally:
        taker.close()


def test_a_window_render_has_the_whole_frames_pixels(cell_scenario, nodes) -> None:
    """The frustum cut to a window gives the whole frame's pixels there (to 1 DN on a few
    pixels), also for a window that reaches past the frame; a window one pixel off does not."""
    _, q = nodes
    with _at_a_marker_node(cell_scenario, q) as (_, data, taker):
        whole = taker.render(data, ("right",))["right"].astype(int)
        u, v = taker.marker_pixel(data, "right")
        for r0, c0 in ((int(v) - 40, int(u) - 40), (-30, -20), (330, 640)):
            crop, region = taker.render_window(data, "right", (r0, r0 + 81, c0, c0 + 81))
            assert region == (max(r0, 0), min(r0 + 81, 376), max(c0, 0), min(c0 + 81, 672))
            ref = whole[region[0] : region[1], region[2] : region[3]]
            assert crop.shape == ref.shape and crop.dtype == np.uint8
            diff = np.abs(crop.astype(int) - ref)
            assert diff.max() <= 1 and np.mean(diff > 0) < 0.005
        # the check can fail: the marker's window compared one pixel to the side
        r0, c0 = int(v) - 40, int(u) - 40
        crop, _ = taker.render_window(data, "right", (r0, r0 + 81, c0 + 1, c0 + 82))
        assert np.abs(crop.astype(int) - whole[r0 : r0 + 81, c0 : c0 + 81]).max() > 1
        with pytest.raises(ValueError, match="outside"):
            taker.render_window(data, "right", (400, 480, 0, 80))


def test_a_window_eye_is_measured_in_its_window_and_a_recording_changes_nothing(
    cell_scenario, nodes
) -> None:
    """The eye that is not measured is rendered around the marker only; a recording gets its
    whole frame with that window pasted in, and every figure stays the same."""
    from etsearch.sim.observe import MarkerObserver

    _, q = nodes
    with _at_a_marker_node(cell_scenario, q) as (cell, data, taker):
        windows = MarkerObserver(cell.model, cell_scenario.camera(), lenses=taker.lenses).windows(
            data
        )
        taker.window_eyes = ("right",)
        cut = taker.measure(data, np.random.default_rng(3), node=0, windows=windows)
        taker.rendered_eyes = ("left", "right")
        shown = taker.measure(data, np.random.default_rng(3), node=0, windows=windows)
        taker.window_eyes = ()
        plain = taker.measure(data, np.random.default_rng(3), node=0, windows=windows)
    r0, r1, c0, c1 = cut.regions["right"]
    assert cut.noisy["right"].shape == (r1 - r0, c1 - c0, 3) and cut.offset("right") == (r0, c0)
    w = windows["right"]
    assert r0 <= w[0] and w[1] <= r1 and c0 <= w[2] and w[3] <= c1  # the search window is in
    assert cut.regions["left"] == (0, 376, 0, 672) and cut.offset("left") == (0, 0)
    assert shown.noisy["right"].shape == (376, 672, 3) and shown.offset("right") == (0, 0)
    np.testing.assert_array_equal(shown.noisy["right"][r0:r1, c0:c1], cut.noisy["right"])
    np.testing.assert_array_equal(shown.clean["right"][r0:r1, c0:c1], cut.clean["right"])
    np.testing.assert_array_equal(shown.noisy["left"], cut.noisy["left"])
    assert (shown.sigma_estimate, shown.N, shown.regions) == (
        cut.sigma_estimate,
        cut.N,
        cut.regions,
    )
    assert shown.exposures["right"] == cut.exposures["right"]  # marker metering: the window's
    # the whole right frame, rendered without a window, is the other path: full region
    assert plain.regions["right"] == (0, 376, 0, 672)
    assert plain.sigma_estimate == cut.sigma_estimate


def test_mean_metering_needs_the_whole_frame(nodes) -> None:
    """Sensor noise metered on the whole frame: the window path is refused (None)."""
    from etsearch.sim.observe import MarkerObserver

    scenario = load_scenario(CELL, [*SMALL, "noise.sensor.metering=mean"])
    _, q = nodes
    with _at_a_marker_node(scenario, q) as (cell, data, taker):
        search = MarkerObserver(cell.model, scenario.camera(), lenses=taker.lenses).windows(data)[
            "right"
        ]
        assert search is not None
        assert taker.window_around(data, "right", search) is None
        assert taker.window_around(data, "right", None) is None


def test_a_camera_renders_no_site_markers(monkeypatch) -> None:
    # MuJoCo draws the sites of groups 0-2 by default; the marker's site sphere pokes through the
    # disk's face and biased its detected centre (docs/precision.md). A camera sees none.
    from etsearch.sim import render

    option = render.camera_option()
    assert not any(option.sitegroup)
    assert any(mujoco.MjvOption().sitegroup)  # what the renderer would draw otherwise
    seen = {}

    class Recorder:
        def update_scene(self, data, camera=None, scene_option=None):
            seen["sitegroup"] = list(scene_option.sitegroup)

        def render(self):
            return np.zeros((2, 2, 3), dtype=np.uint8)

    render.render_camera(Recorder(), None, "left")  # type: ignore[arg-type]
    assert seen["sitegroup"] == [0] * len(option.sitegroup)


def test_the_render_headroom_keeps_the_radiance_that_would_clip(cell_scenario, nodes) -> None:
    """Lights divided by 2 and the values doubled: the frame of lights at full strength, unclipped.

    MuJoCo's shading is linear in the lights' colours below full scale, so where the full-strength
    render does not clip, twice the halved render is that render (to the 8-bit rounding and half
    a DN of MuJoCo's own); where it clips, the halved render holds the radiance the sensor would
    otherwise never see.
    """
    assert cell_scenario.render_headroom == 2.0  # the default, for sensor noise
    frames = {}
    for headroom in (1.0, 2.0):  # pinhole frames: the lens's vignetting dims the spot
        scenario = load_scenario(
            CELL, [*SMALL, f"scene.render_headroom={headroom}", "lens.model=none"]
        )
        cell = render_cell(scenario)
        taker = FrameTaker(scenario, cell.model)
        data = mujoco.MjData(cell.model)
        try:
            cell.reset(data, nodes[1][3])
            frames[headroom] = taker.render(data, ("left",))["left"].astype(float)
            assert taker.sensor is not None and taker.sensor.headroom == headroom
        finally:
            taker.close()
    full, halved = frames[1.0], frames[2.0]
    unclipped = full.max(axis=-1) < 250
    clipped = full.max(axis=-1) >= 255
    assert clipped.mean() > 0.01  # the headlight's spot clips at full strength
    assert halved.max() < 255  # and not with the headroom
    err = (2.0 * halved - full)[unclipped]  # measured: mean 0.43 DN, mean |err| 1.18 DN
    assert abs(err.mean()) < 1.0 and np.abs(err).mean() < 1.5
    assert np.percentile(np.abs(err), 99) <= 4.0
    # the radiance kept above the old full scale
    assert (2.0 * halved.max(axis=-1))[clipped].mean() > 270.0
    field = load_scenario(CELL, [*SMALL, "noise.source=field"])
    assert field.render_headroom == 1.0  # field noise is added to the frame as rendered


@pytest.mark.slow
def test_the_widest_mode_renders_through_the_lens() -> None:
    """2208 × 1242 through the lens needs a render wider than the model's offscreen buffer."""
    scenario = load_scenario(CELL, ["space.grid_resolution=0.16", "robot.resolution=[2208, 1242]"])
    q = camera_configurations(scenario.nodes().realistic_positions, camera=scenario.camera())
    cell = render_cell(scenario)
    taker = FrameTaker(scenario, cell.model)
    data = mujoco.MjData(cell.model)
    try:
        cell.reset(data, q[0])
        wide = taker.lenses["left"].maps().wide_size
        assert wide[0] > 2208 and cell.model.vis.global_.offwidth >= wide[0]
        assert taker.render(data, ("left",))["left"].shape == (1242, 2208, 3)
    finally:
        taker.close()
