"""Accuracy and speed of the noise estimators: ``etsearch bench noise``.

Gaussian noise of known σ (0–255 scale) is added to clean grey images, kept as float
(unclipped) or clipped and rounded to uint8, and every estimator of :mod:`etsearch.vision.noise` is
scored against the σ it was given. The clean images are the testbed's own renders (the MuJoCo
cell from a few spread-out nodes of a scenario, at 1920 × 1080) and ``skimage.data`` images:
the textured ``brick``, ``grass`` and ``gravel``, and the other ones (``camera``, ``moon``,
``coins``, ``astronaut`` and ``chelsea`` in grey). ``two_frame`` is scored too, on a second,
independent noisy draw of the same clean image. See ``docs/noise.md`` for a measured table.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from etsearch.bench.noise_metrics import NoiseMetrics, noise_metrics
from etsearch.choices import Channel, EstimatorName
from etsearch.config.scenario import Scenario
from etsearch.errors import ImageError
from etsearch.vision.noise import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES, ESTIMATORS, to_channel

__all__ = [
    "GROUPS",
    "MODES",
    "SIGMAS",
    "SKIMAGE_GROUPS",
    "NoiseBenchReport",
    "NoiseMetrics",
    "bench_noise",
    "noise_metrics",
    "noise_table_markdown",
    "skimage_images",
    "spread_nodes",
    "testbed_renders",
]

#: Injected noise levels, σ on the 0–255 scale.
SIGMAS: tuple[float, ...] = (1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 50.0)
#: ``float``: clean + σ z, unclipped; ``uint8``: the same, clipped to [0, 255] and rounded.
MODES: tuple[str, ...] = ("float", "uint8")
#: Image groups of the breakdown.
GROUPS: tuple[str, ...] = ("renders", "textured", "other")
#: The ``skimage.data`` images and their group.
SKIMAGE_GROUPS: dict[str, str] = {
    "camera": "other",
    "moon": "other",
    "coins": "other",
    "astronaut": "other",
    "chelsea": "other",
    "brick": "textured",
    "grass": "textured",
    "gravel": "textured",
}
#: The images of ``--quick``.
QUICK_SKIMAGE: tuple[str, ...] = ("camera", "brick", "gravel")
#: Targets: the default estimator's median relative error on the renders for σ >= 5 ...
TARGET_RENDER_REL_ERROR = 0.05
TARGET_RENDER_MIN_SIGMA = 5.0
#: ... and its median time on a 1920 × 1080 frame, in [ms].
TARGET_MS_1080P = 250.0

_BASE_SEED = 20131201  # the noise draws: default_rng((_BASE_SEED, image, seed))

Progress = Callable[[str, int, int], None]


def skimage_images(names: Sequence[str] | None = None) -> dict[str, NDArray[np.float64]]:
    """Clean grey ``skimage.data`` images, float64 on the 0–255 scale.

    Args:
        names: Keys of :data:`SKIMAGE_GROUPS` (default: all of them). Colour images are turned
            to grey with :data:`etsearch.vision.noise.GREY_WEIGHTS` (as ``skimage.color.rgb2gray``).

    Returns:
        Image by name, each shape (H, W).

    Raises:
        ImageError: An unknown name.
    """
    import skimage.data

    chosen = tuple(SKIMAGE_GROUPS) if names is None else tuple(names)
    unknown = [n for n in chosen if n not in SKIMAGE_GROUPS]
    if unknown:
        raise ImageError(
            f"skimage image {unknown[0]!r} is unknown; choose from {', '.join(SKIMAGE_GROUPS)}"
        )
    return {name: to_channel(getattr(skimage.data, name)(), Channel.GREY) for name in chosen}


def spread_nodes(positions: NDArray[np.float64], count: int) -> NDArray[np.int64]:
    """``count`` nodes spread over the space: farthest-point sampling from the first node.

    Args:
        positions: Node positions, shape (n, 3), in [m].
        count: How many nodes, in [1, n].

    Returns:
        Node indices, shape (count,), deterministic.
    """
    pts = np.asarray(positions, dtype=np.float64)
    if not 1 <= count <= pts.shape[0]:
        raise ImageError(f"nodes: {count} must be in [1, {pts.shape[0]}]")
    chosen = [0]
    dist = np.linalg.norm(pts - pts[0], axis=1)
    for _ in range(count - 1):  # a loop over the few chosen nodes, not over the grid
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(pts - pts[nxt], axis=1))
    return np.array(chosen, dtype=np.int64)


def testbed_renders(
    scenario: Scenario | None = None,
    *,
    nodes: int = 4,
    resolution: tuple[int, int] = (1920, 1080),
    camera: str = "cam_zed2_left",
) -> list[NDArray[np.uint8]]:
    """Clean frames of the MuJoCo cell, seen from spread-out nodes of a scenario.

    Args:
        scenario: The scenario (default: ``scenarios/paper.yaml``); its grid gives the nodes and
            its scene section the lights.
        nodes: How many nodes (:func:`spread_nodes` over the realistic nodes).
        resolution: Frame size (width, height), in [px].
        camera: ``"cam_zed2_left"`` or ``"cam_zed2_right"``.

    Returns:
        RGB frames, each shape (height, width, 3), uint8, noiseless (MuJoCo renders no noise).

    Raises:
        RenderError: No offscreen OpenGL context could be made.
        ImageError: An unknown camera.
    """
    import mujoco

    from etsearch.search.loop import setup_search
    from etsearch.sim.cell import build_cell
    from etsearch.sim.render import make_renderer, render_camera

    if camera not in ("cam_zed2_left", "cam_zed2_right"):
        raise ImageError(f"camera {camera!r} is unknown; choose cam_zed2_left or cam_zed2_right")
    scenario = scenario or _default_scenario()
    setup = setup_search(scenario)
    index = spread_nodes(setup.positions, nodes)
    scene = scenario.scene
    cell = build_cell(
        scenario.cell_layout(),
        scenario.motors(),
        resolution=resolution,
        light_rig=scene.light_rig,
        light_scale=scene.light_scale,
        headlight=scene.headlight,
    )
    data = mujoco.MjData(cell.model)
    renderer = make_renderer(cell.model, *resolution)
    try:
        frames = []
        for node in index:
            cell.reset(data, setup.configurations[node])
            frames.append(np.array(render_camera(renderer, data, camera), dtype=np.uint8))
    finally:
        renderer.close()
    return frames


def _default_scenario() -> Scenario:
    from etsearch.assets import scenario_path
    from etsearch.config.scenario import load_scenario

    return load_scenario(str(scenario_path("paper")))


def _noisy(clean: NDArray[np.float64], z: NDArray[np.float64], sigma: float, mode: str) -> Any:
    noisy = clean + sigma * z
    if mode == "uint8":
        return np.clip(np.rint(noisy), 0.0, 255.0).astype(np.uint8)
    return noisy


def _time_1080p(
    frame: NDArray[np.uint8], names: Sequence[str], repeats: int, seed: int
) -> dict[str, float]:
    """Median wall time of each estimator on a noisy (σ = 10) RGB uint8 frame, in [ms]."""
    rng = np.random.default_rng((_BASE_SEED, 1080, seed))
    noisy = np.clip(np.rint(frame + 10.0 * rng.standard_normal(frame.shape)), 0, 255)
    noisy = noisy.astype(np.uint8)
    second = np.clip(np.rint(frame + 10.0 * rng.standard_normal(frame.shape)), 0, 255)
    second = second.astype(np.uint8)
    out = {}
    for name in names:
        fn = ESTIMATORS[EstimatorName(name)]
        fn(noisy, second)  # warm-up (imports, page faults)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn(noisy, second)
            times.append(time.perf_counter() - start)
        out[name] = 1000.0 * float(np.median(times))
    return out


@dataclass(frozen=True)
class NoiseBenchReport:
    """What :func:`bench_noise` measured; :meth:`to_dict` is the ``--json`` object.

    Attributes:
        estimators: Per estimator: ``mae``, ``median_rel_error``, ``n_error``, ``median_bias``
            and ``n`` over every image (σ̂ and σ on the 0–255 scale), ``clean_floor`` (median σ̂
            of the clean images) and ``ms_1080p`` (median time on a 1080p frame, in [ms]).
        groups: Per group (``renders``, ``textured``, ``other``) and estimator: the same errors,
            ``clean_floor``, ``clean_floor_by_image`` and ``by_sigma`` (per σ: per mode and
            ``all``).
        targets: Pass/fail of each target and ``all_pass``.
        config: What ran, and on which machine.
    """

    estimators: dict[str, dict[str, Any]]
    groups: dict[str, dict[str, Any]]
    targets: dict[str, Any]
    config: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view (the ``etsearch bench noise --json`` contract)."""
        return {
            "estimators": self.estimators,
            "groups": self.groups,
            "targets": self.targets,
            "config": self.config,
        }


#: One image of the bench: (label, group, grey image (H, W), 0–255 scale).
_Image = tuple[str, str, NDArray[np.float64]]


@dataclass
class _Scores:
    """The raw σ̂ of a bench and the clean floors, with the metrics of any slice of them.

    Attributes:
        images: The bench's images.
        estimates: (image index, σ, mode, estimator) -> σ̂ over the seeds, 0–255 scale.
        floors: Estimator -> image label -> mode -> σ̂ of the clean image.
    """

    images: list[_Image]
    estimates: dict[tuple[int, float, str, str], list[float]]
    floors: dict[str, dict[str, dict[str, float]]]

    def select(
        self, name: str, group: str | None, sigma: float | None, mode: str | None
    ) -> dict[str, Any] | None:
        """:func:`noise_metrics` of one estimator over a slice (None: every value of that key)."""
        est, truth = [], []
        for (i, s, m, n), values in self.estimates.items():
            if n != name or (group is not None and self.images[i][1] != group):
                continue
            if (sigma is not None and s != sigma) or (mode is not None and m != mode):
                continue
            est.extend(values)
            truth.extend([s] * len(values))
        return noise_metrics(np.array(est), np.array(truth)).to_dict() if est else None

    def floor_of(self, name: str, group: str | None) -> float:
        """Median clean-image σ̂ of an estimator over a group (None: every image)."""
        values = [
            v
            for label, modes in self.floors[name].items()
            for v in modes.values()
            if group is None or _group_of(self.images, label) == group
        ]
        return float(np.median(values)) if values else float("nan")


def _estimate_all(
    images: list[_Image],
    names: tuple[str, ...],
    n_seeds: int,
    sigma_values: tuple[float, ...],
    report: Progress,
) -> _Scores:
    """Run every estimator on every image, σ, mode and seed (and on the clean images)."""
    estimates: dict[tuple[int, float, str, str], list[float]] = {}
    floors: dict[str, dict[str, dict[str, float]]] = {name: {} for name in names}
    for i, (label, _, clean) in enumerate(images):
        for mode in MODES:
            clean_input = _noisy(clean, np.zeros_like(clean), 0.0, mode)
            for name in names:
                floor = ESTIMATORS[EstimatorName(name)](clean_input, clean_input).sigma
                floors[name].setdefault(label, {})[mode] = floor
        for seed in range(n_seeds):
            rng = np.random.default_rng((_BASE_SEED, i, seed))
            z = rng.standard_normal(clean.shape)
            z2 = rng.standard_normal(clean.shape) if EstimatorName.TWO_FRAME in names else None
            for sigma in sigma_values:
                for mode in MODES:
                    noisy = _noisy(clean, z, sigma, mode)
                    second = _noisy(clean, z2, sigma, mode) if z2 is not None else None
                    for name in names:
                        value = ESTIMATORS[EstimatorName(name)](noisy, second).sigma
                        estimates.setdefault((i, sigma, mode, name), []).append(value)
        report("images", i + 1, len(images))
    return _Scores(images, estimates, floors)


def _summary(
    scores: _Scores, names: tuple[str, ...], timing: dict[str, float]
) -> dict[str, dict[str, Any]]:
    """The ``estimators`` section: each estimator over every image, with its 1080p time."""
    summary = {}
    for name in names:
        row = scores.select(name, None, None, None)
        if row is None:  # every estimator scores every image: not reached
            raise ImageError(f"estimator {name!r} gave no estimate")
        row["clean_floor"] = scores.floor_of(name, None)
        row["ms_1080p"] = timing[name]
        summary[name] = row
    return summary


def _breakdown(
    scores: _Scores, names: tuple[str, ...], sigma_values: tuple[float, ...]
) -> dict[str, Any]:
    """The ``groups`` section: per group and estimator, overall, per σ and mode, clean floors."""
    groups: dict[str, Any] = {}
    for group in GROUPS:
        if not any(img[1] == group for img in scores.images):
            continue
        groups[group] = {}
        for name in names:
            entry = scores.select(name, group, None, None)
            if entry is None:  # the group has images, so every estimator scored them
                raise ImageError(f"estimator {name!r} gave no estimate on {group}")
            entry["clean_floor"] = scores.floor_of(name, group)
            entry["clean_floor_by_image"] = {
                label: modes
                for label, modes in scores.floors[name].items()
                if _group_of(scores.images, label) == group
            }
            entry["by_sigma"] = {
                _key(s): {
                    **{m: scores.select(name, group, s, m) for m in MODES},
                    "all": scores.select(name, group, s, None),
                }
                for s in sigma_values
            }
            groups[group][name] = entry
    return groups


def _bench_config(
    images: list[_Image],
    n_seeds: int,
    sigma_values: tuple[float, ...],
    quick: bool,
    n_repeats: int,
    wall_s: float,
) -> dict[str, Any]:
    """The ``config`` section: what ran, and on which machine."""
    return {
        "default_estimator": DEFAULT_ESTIMATOR,
        "seeds": n_seeds,
        "sigmas": list(sigma_values),
        "modes": list(MODES),
        "quick": bool(quick),
        "images": [
            {"name": label, "group": group, "shape": list(img.shape)}
            for label, group, img in images
        ],
        "noise": "grey channel + σ·N(0, 1); uint8 mode clipped to [0, 255] and rounded; "
        "two_frame gets a second independent draw",
        "timing": f"median of {n_repeats} runs on a 1920×1080 RGB uint8 render with σ = 10 "
        "noise per colour channel (clipped), grey conversion included",
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "sched_affinity": len(os.sched_getaffinity(0))
            if hasattr(os, "sched_getaffinity")
            else None,
            "numpy": np.__version__,
        },
        "wall_s": wall_s,
    }


def bench_noise(
    *,
    seeds: int | None = None,
    quick: bool = False,
    scenario: Scenario | None = None,
    estimators: Sequence[str] | None = None,
    sigmas: Sequence[float] = SIGMAS,
    repeats: int | None = None,
    progress: Progress | None = None,
) -> NoiseBenchReport:
    """Score every estimator on noisy renders and ``skimage.data`` images; time it at 1080p.

    Args:
        seeds: Noise draws per image and σ (default 10; 1 with ``quick``), >= 1.
        quick: One render and three ``skimage.data`` images (camera, brick, gravel), for tests.
        scenario: Scenario of the renders (default: ``scenarios/paper.yaml``).
        estimators: Names to score (default: all of :data:`etsearch.vision.noise.ESTIMATOR_NAMES`;
            ``two_frame`` gets a second, independent noisy draw).
        sigmas: Injected σ values, 0–255 scale, each > 0.
        repeats: Timed runs per estimator on the 1080p frame (default 7; 3 with ``quick``).
        progress: Called as ``progress(stage, done, total)`` after each image.

    Returns:
        The report (see :class:`NoiseBenchReport`; :meth:`~NoiseBenchReport.to_dict` is the
        JSON).

    Raises:
        ImageError: A bad argument (estimator name, seeds, σ).
        RenderError: No offscreen OpenGL context for the renders.
    """
    names = tuple(ESTIMATOR_NAMES if estimators is None else estimators)
    for name in names:
        if name not in ESTIMATORS:
            raise ImageError(
                f"estimator {name!r} is unknown; choose from {', '.join(ESTIMATOR_NAMES)}"
            )
    n_seeds = (1 if quick else 10) if seeds is None else int(seeds)
    if n_seeds < 1:
        raise ImageError(f"seeds: {n_seeds} must be >= 1")
    sigma_values = tuple(float(s) for s in sigmas)
    if not sigma_values or min(sigma_values) <= 0.0:
        raise ImageError(f"sigmas: {sigma_values} must be non-empty and every σ > 0")
    n_repeats = (3 if quick else 7) if repeats is None else max(1, int(repeats))
    report = progress or (lambda stage, done, total: None)

    started = time.perf_counter()
    frames = testbed_renders(scenario, nodes=1 if quick else 4)
    images: list[_Image] = [
        (f"render{k}", "renders", to_channel(frame, Channel.GREY)) for k, frame in enumerate(frames)
    ]
    for name, img in skimage_images(QUICK_SKIMAGE if quick else None).items():
        images.append((name, SKIMAGE_GROUPS[name], img))

    scores = _estimate_all(images, names, n_seeds, sigma_values, report)
    timing = _time_1080p(frames[0], names, n_repeats, 0)
    summary = _summary(scores, names, timing)
    groups = _breakdown(scores, names, sigma_values)
    targets = _targets(groups, summary, names)
    config = _bench_config(
        images, n_seeds, sigma_values, quick, n_repeats, time.perf_counter() - started
    )
    return NoiseBenchReport(estimators=summary, groups=groups, targets=targets, config=config)


def _group_of(images: list[tuple[str, str, Any]], label: str) -> str:
    return next(group for name, group, _ in images if name == label)


def _key(sigma: float) -> str:
    return f"{sigma:g}"


def _targets(groups: dict[str, Any], summary: dict[str, Any], names: tuple[str, ...]) -> dict:
    """Pass/fail of the issue's three targets for the default estimator."""
    out: dict[str, Any] = {}
    default = DEFAULT_ESTIMATOR
    if default not in names:
        return {"all_pass": None, "note": f"{default} was not benchmarked"}
    if "renders" in groups:
        cells = {}
        for key, per_mode in groups["renders"][default]["by_sigma"].items():
            if float(key) < TARGET_RENDER_MIN_SIGMA:
                continue
            for mode in MODES:
                cells[f"{key}/{mode}"] = per_mode[mode]["median_rel_error"]
        by_mode = {
            mode: all(v <= TARGET_RENDER_REL_ERROR for k, v in cells.items() if k.endswith(mode))
            for mode in MODES
        }
        out["renders_rel_error"] = {
            "what": f"{default} median_rel_error on the renders <= {TARGET_RENDER_REL_ERROR} "
            f"for every σ >= {TARGET_RENDER_MIN_SIGMA:g} (each σ and mode)",
            "limit": TARGET_RENDER_REL_ERROR,
            "worst": max(cells.values()) if cells else None,
            "cells": cells,
            "pass_by_mode": by_mode,
            "pass": all(by_mode.values()),
        }
    if "textured" in groups and EstimatorName.WAVELET_MAD in names:
        ours = groups["textured"][default]["by_sigma"]
        theirs = groups["textured"]["wavelet_mad"]["by_sigma"]
        cells = {
            f"{key}/{mode}": {
                default: ours[key][mode]["median_rel_error"],
                "wavelet_mad": theirs[key][mode]["median_rel_error"],
            }
            for key in ours
            for mode in MODES
        }
        out["textured_vs_wavelet"] = {
            "what": f"{default} median_rel_error on brick, grass, gravel <= wavelet_mad's "
            "(each σ and mode)",
            "cells": cells,
            "pass": all(c[default] <= c["wavelet_mad"] for c in cells.values()),
        }
    ms = summary[default]["ms_1080p"]
    out["ms_1080p"] = {
        "what": f"{default} median time on a 1920×1080 frame <= {TARGET_MS_1080P:g} ms",
        "limit": TARGET_MS_1080P,
        "value": ms,
        "pass": ms <= TARGET_MS_1080P,
    }
    out["all_pass"] = all(t["pass"] for t in out.values() if isinstance(t, dict))
    return out


def noise_table_markdown(result: dict[str, Any]) -> str:
    """The bench as Markdown: the summary, the breakdown by group and σ, and the targets.

    Args:
        result: What :func:`bench_noise` returned.

    Returns:
        Markdown text, ending with a newline.
    """
    names = list(result["estimators"])
    lines = [
        "| estimator | mae | median_rel_error | n_error | median_bias | clean floor | ms_1080p |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, row in result["estimators"].items():
        lines.append(
            f"| {name} | {row['mae']:.3f} | {row['median_rel_error']:.4f} | "
            f"{row['n_error']:.4f} | {row['median_bias']:+.4f} | {row['clean_floor']:.3f} | "
            f"{row['ms_1080p']:.0f} |"
        )
    for group, per_name in result["groups"].items():
        lines += [
            "",
            f"median_rel_error on **{group}**, float / uint8 (clean floor σ̂ last):",
            "",
            "| σ | " + " | ".join(names) + " |",
            "|---:|" + "---:|" * len(names),
        ]
        for key in per_name[names[0]]["by_sigma"]:
            cells = [
                f"{per_name[n]['by_sigma'][key]['float']['median_rel_error']:.3f} / "
                f"{per_name[n]['by_sigma'][key]['uint8']['median_rel_error']:.3f}"
                for n in names
            ]
            lines.append(f"| {key} | " + " | ".join(cells) + " |")
        floors = [f"{per_name[n]['clean_floor']:.3f}" for n in names]
        lines.append("| clean | " + " | ".join(floors) + " |")
    lines += ["", "| target | value | pass |", "|---|---|---|"]
    for target in result["targets"].values():
        if not isinstance(target, dict):
            continue
        if "value" in target:
            value = f"{target['value']:.0f} ms"
        elif "worst" in target:
            value = f"worst {target['worst']:.4f}"
        else:
            worse = [
                k for k, c in target["cells"].items() if c[DEFAULT_ESTIMATOR] > c["wavelet_mad"]
            ]
            value = "worse at " + ", ".join(worse) if worse else "never worse"
        lines.append(f"| {target['what']} | {value} | {'pass' if target['pass'] else 'FAIL'} |")
    return "\n".join(lines) + "\n"
