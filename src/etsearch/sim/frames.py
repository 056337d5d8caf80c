"""Frames in the loop: render both eyes, corrupt them, estimate σ, turn it into N.

A :class:`FrameTaker` renders the cell's stereo camera offscreen at the scenario's resolution,
applies the noise of the scenario's ``noise.source``:

* ``sensor``: the sensor model of :mod:`etsearch.vision.sensor` (auto-exposure from the rendered
  luminance, shot, dark, read and interference noise, quantisation), so σ depends on the scene;
* ``field``: white Gaussian noise whose σ on the measured channel is the analytic field's σ(p)
  at the camera's optical centre (then rounding and clipping to 8 bit),

then runs the scenario's single-image estimator (:mod:`etsearch.vision.noise`) on the left eye, the
right eye or both, and returns N = ⌈(σ̂ / σ_target)²⌉, the frames a camera would average there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.choices import EstimatorName, MeasuredEye, NoiseSource
from etsearch.config.scenario import Scenario
from etsearch.sim.cell import Cell
from etsearch.sim.eye_render import EyeRenderer
from etsearch.sim.marker_windows import MarkerWindows
from etsearch.sim.node_frames import (
    EYES,
    FrameCount,
    NodeFrames,
    Window,
    combine_sigmas,
    frames_for,
    frames_needed,
    to_local,
)
from etsearch.sim.render import Canvas
from etsearch.stages import stage
from etsearch.vision.fields import NoiseField
from etsearch.vision.fixed_pattern import PatternView
from etsearch.vision.sensor import CHANNELS, Exposure, Sensor

__all__ = ["EYES", "FrameTaker", "NodeFrames", "frames_needed", "render_cell", "to_local"]

FloatArray = NDArray[np.float64]
Image = NDArray[np.uint8]


def render_cell(scenario: Scenario) -> Cell:
    """The scenario's cell, built for taking pictures (the arm is placed, not simulated)."""
    from etsearch.sim.cell import build_cell

    scene = scenario.scene
    return build_cell(
        scenario.cell_layout(),
        scenario.motors(),
        resolution=scenario.robot.resolution,
        light_rig=scene.light_rig,
        light_scale=scene.light_scale,
        headlight=scene.headlight,
        headroom=scenario.render_headroom,
        payload_kg=scenario.simulation.mismatch.payload_kg,
    )


@dataclass
class _Taken:
    """What :meth:`FrameTaker.measure` has taken so far, per eye (see :class:`NodeFrames`)."""

    clean: dict[str, Image] = field(default_factory=dict)
    noisy: dict[str, Image] = field(default_factory=dict)
    truths: dict[str, float] = field(default_factory=dict)
    estimates: dict[str, float] = field(default_factory=dict)
    exposures: dict[str, Exposure] = field(default_factory=dict)
    offsets: dict[str, tuple[int, int]] = field(default_factory=dict)
    regions: dict[str, Window] = field(default_factory=dict)
    floors: dict[str, float] = field(default_factory=dict)
    patches: int = 0
    has_patches: bool = False


class FrameTaker:
    """Renders, corrupts and measures the stereo camera's frames.

    Args:
        scenario: The scenario (robot.resolution, noise section).
        model: The compiled cell (from :func:`etsearch.sim.cell.build_cell`).
        field: The analytic noise field (``noise.source: field``).

    Raises:
        RenderError: No OpenGL context could be made.
    """

    def __init__(self, scenario: Scenario, model: mujoco.MjModel, field: NoiseField | None = None):
        noise = scenario.noise
        if noise.source == NoiseSource.FIELD and field is None:
            raise ValueError("noise.source is 'field' but no field was given")
        self.model = model
        self.source = noise.source
        self.field = field
        self.sensor: Sensor | None = (
            noise.sensor_model(headroom=scenario.render_headroom)
            if noise.source == NoiseSource.SENSOR
            else None
        )
        self.estimator = noise.estimator
        self.channel = noise.channel
        self.sigma_target = noise.sigma_target
        self.n_rule = noise.n_rule
        self.infeasible_N = noise.infeasible_N
        self.eyes: tuple[str, ...] = tuple(EYES) if noise.eye == MeasuredEye.BOTH else (noise.eye,)
        width, height = scenario.robot.resolution
        self.width, self.height = int(width), int(height)
        #: The estimator reads the measured eye(s) rendered at this fraction of the resolution
        #: (``noise.estimator_scale``; 1: the whole frame at full resolution).
        self.estimator_scale = float(noise.estimator_scale)
        #: (width, height) of that frame, in [px].
        self.estimator_size = (
            max(round(self.width * self.estimator_scale), 1),
            max(round(self.height * self.estimator_scale), 1),
        )
        #: The eyes :meth:`measure` renders whole at full resolution: the measured ones (unless
        #: the estimator reads them at a lower resolution), or both when a recording shows them
        #: (each eye's noise has its own random stream, so this never changes a result).
        self.rendered_eyes: tuple[str, ...] = self.eyes if self.estimator_scale == 1.0 else ()
        #: Eyes whose marker is observed but whose whole frame no estimator reads at full
        #: resolution (not measured, or measured at ``estimator_scale`` < 1): :meth:`measure`
        #: renders them only in a window around the marker's image (a MuJoCo frustum cut to that
        #: window: the same pixels as the whole frame's, to 1 DN), when ``windows`` are given
        #: and the noise needs nothing outside the window (``source: field``, or ``marker``
        #: metering). A recording that wants such an eye's whole frame gets it as well, with
        #: the measured window pasted in, so recording never changes a result.
        self.window_eyes: tuple[str, ...] = ()
        # The shadow-map size and MSAA are read when a GL context is made (scene section); the
        # frames the marker is found in are anti-aliased, the estimator's reduced frame is not.
        model.vis.quality.shadowsize = int(scenario.scene.shadow_size)
        #: MSAA samples of the full-resolution renders (``scene.msaa_samples``).
        self.msaa_samples = int(scenario.scene.msaa_samples)
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, "floor_mat")
        if floor >= 0:  # read at every render
            model.mat_reflectance[floor] = float(scenario.scene.floor_reflectance)
        #: The eyes' renderer (whole frames, windows, the reduced frame; the lens).
        self.eye_renderer = EyeRenderer(
            model,
            self.width,
            self.height,
            msaa_samples=self.msaa_samples,
            reduced_size=self.estimator_size,
            lenses=scenario.lenses(),
            reduced_lenses=scenario.lenses(self.estimator_scale),
        )
        #: Each eye's lens (none: pinhole frames).
        self.lenses = self.eye_renderer.lenses
        self._site = model.site("cam_optical_center").id
        self.metering = noise.sensor.metering
        self.roi_fraction = noise.sensor.roi_fraction
        #: The marker's image and the windows around it.
        self.marker_windows = MarkerWindows(
            model,
            self.width,
            self.height,
            lenses=self.lenses,
            metering=self.metering,
            roi_fraction=self.roi_fraction,
            sensor_noise=self.sensor is not None,
        )

    @property
    def renderer(self) -> Canvas:
        """The canvas of the full-resolution frames (:attr:`EyeRenderer.renderer`)."""
        return self.eye_renderer.renderer

    def close(self) -> None:
        """Free the renderers' GL contexts."""
        self.eye_renderer.close()

    def optical_centre(self, data: mujoco.MjData) -> FloatArray:
        """The camera's optical centre, shape (3,), in [m]."""
        return np.array(data.site_xpos[self._site])

    def pattern_view(
        self, eye: str, region: Window | None = None, *, scale: float = 1.0
    ) -> PatternView | None:
        """The sensor's fixed pattern under a frame of ``eye`` (None without one).

        Args:
            eye: ``"left"`` or ``"right"``.
            region: (row0, row1, col0, col1) of the frame, in [px]; the whole frame when None.
            scale: The frame's resolution as a fraction of the eye's (the estimator's frame at
                ``estimator_scale``): it sees every (1 / scale)-th pixel's pattern.
        """
        if self.sensor is None:
            return None
        pattern = self.sensor.pattern(eye, self.width, self.height)
        if pattern is None:
            return None
        if scale == 1.0:
            return pattern.view(region)
        step = round(1.0 / scale)
        view = pattern.view(None, step)
        w, h = self.estimator_size
        return PatternView(view.offset_e[:h, :w], view.prnu[:h, :w], view.dcnu[:h, :w])

    def marker_pixel(self, data: mujoco.MjData, eye: str) -> tuple[float, float] | None:
        """The marker's image (column, row) in [px] (:meth:`MarkerWindows.marker_pixel`)."""
        return self.marker_windows.marker_pixel(data, eye)

    def metering_roi(self, data: mujoco.MjData, eye: str) -> tuple[int, int, int, int] | None:
        """The ``marker`` metering region (:meth:`MarkerWindows.metering_roi`)."""
        return self.marker_windows.metering_roi(data, eye)

    def render(
        self, data: mujoco.MjData, eyes: tuple[str, ...] = ("left", "right")
    ) -> dict[str, Image]:
        """Frames of ``eyes`` (default both) at the current state, uint8 RGB (H, W, 3).

        Through each eye's lens when the scenario has one (:class:`EyeRenderer`).
        """
        return self.eye_renderer.render(data, eyes)

    def render_window(self, data: mujoco.MjData, eye: str, window: Window) -> tuple[Image, Window]:
        """The frame of one eye in ``window`` only, and the part of it inside the frame.

        See :meth:`EyeRenderer.render_window` (41 ms instead of 102 ms wall at 1080p on this
        cell without a lens).
        """
        return self.eye_renderer.render_window(data, eye, window)

    def window_around(self, data: mujoco.MjData, eye: str, search: Window | None) -> Window | None:
        """The window to render for a :attr:`window_eyes` eye (:meth:`MarkerWindows.around`)."""
        return self.marker_windows.around(data, eye, search)

    def _field_sigma(self, position: FloatArray) -> float:
        if self.field is None:
            raise ValueError("no field")
        return float(self.field.sigma(position[None, :])[0])

    def corrupt(
        self,
        clean: Image,
        position: ArrayLike,
        rng: np.random.Generator,
        roi: tuple[int, int, int, int] | None = None,
        exposure: Exposure | None = None,
        pattern: PatternView | None = None,
    ) -> tuple[NDArray[np.generic], Image, float, Exposure | None]:
        """One noisy frame of a clean view (``roi``: the sensor's metering region).

        ``exposure``: a fixed exposure (``source: sensor``); None: auto-exposure from ``clean``.
        ``pattern``: the sensor's fixed pattern under the frame (:meth:`pattern_view`).

        Returns:
            The frame for the estimator, shape (H, W, 3) on the 0–255 scale (uint8 for 8-bit
            frames, float64 for 10 and 12 bit), its 8-bit view, its expected σ on the channel
            in [DN] (0–255 scale), and the sensor's exposure (None for ``field``).
        """
        with stage("sensor"):
            return self._corrupt(
                clean, np.asarray(position, dtype=float), rng, roi, exposure, pattern
            )

    def _corrupt(
        self,
        clean: Image,
        position: FloatArray,
        rng: np.random.Generator,
        roi: tuple[int, int, int, int] | None,
        exposure: Exposure | None = None,
        pattern: PatternView | None = None,
    ) -> tuple[NDArray[np.generic], Image, float, Exposure | None]:
        if self.sensor is not None:
            frame = self.sensor.capture(
                clean,
                position,
                rng,
                channel=self.channel,
                roi=roi,
                exposure=exposure,
                pattern=pattern,
            )
            # 8-bit frames go to the estimator as integers, so it can tell clipped pixels
            image = frame.dn if frame.bits == 8 else frame.image_255
            return image, frame.display, frame.sigma_true, frame.exposure
        sigma = self._field_sigma(position)
        per_channel = sigma / float(np.linalg.norm(CHANNELS[self.channel]))
        # float32 draws: half the CPU time of float64 on a 1080p frame, and far finer than the
        # 8-bit rounding that follows
        noisy = rng.standard_normal(size=clean.shape, dtype=np.float32)
        noisy *= np.float32(per_channel)
        noisy += clean
        np.rint(noisy, out=noisy)
        np.clip(noisy, 0.0, 255.0, out=noisy)
        out = noisy.astype(np.uint8)
        return out, out, sigma, None

    def average(
        self,
        clean: Image,
        position: ArrayLike,
        rng: np.random.Generator,
        n: int,
        roi: tuple[int, int, int, int] | None = None,
        pattern: PatternView | None = None,
    ) -> tuple[NDArray[np.float64], float]:
        """The mean of ``n`` noisy frames of one view (one exposure), and one frame's expected σ.

        ``pattern``: the sensor's fixed pattern under the frame (:meth:`pattern_view`).

        Returns:
            The averaged frame on the 0–255 scale, shape (H, W, 3), and the expected σ of a
            single frame on the channel, in [DN] (the average's is that / √n).
        """
        position = np.asarray(position, dtype=float)
        if self.sensor is not None:
            mean, exposure = self.sensor.average(
                clean, position, rng, n, channel=self.channel, roi=roi, pattern=pattern
            )
            return mean, self.sensor.sigma_true(clean, exposure, self.channel)
        total = np.zeros(clean.shape, dtype=np.float64)
        sigma = 0.0
        for _ in range(n):
            frame, _, sigma, _ = self.corrupt(clean, position, rng)
            total += frame.astype(np.float64)
        return total / n, sigma

    def measure(
        self,
        data: mujoco.MjData,
        rng: np.random.Generator,
        node: int = -1,
        windows: Mapping[str, Window | None] | None = None,
    ) -> NodeFrames:
        """Render :attr:`rendered_eyes`, corrupt them, and estimate σ on the measured eye(s).

        Args:
            data: The cell's state (the camera arm where the frame is taken).
            rng: The random generator of the measurement noise. Two seeds are drawn from it
                on every call, one noise stream per eye, so which eyes are rendered never
                changes the noise of another eye or of a later measurement.
            node: The node index, for the record.
            windows: The marker's search window per eye (frame pixels), for the eyes of
                :attr:`window_eyes`: those are rendered only around it (see
                :meth:`window_around`). Without it they are rendered whole.
        """
        seeds = rng.integers(0, 2**63, size=len(EYES))
        streams = {eye: np.random.default_rng(int(s)) for eye, s in zip(EYES, seeds, strict=True)}
        position = self.optical_centre(data)
        whole, cut = self._plan_eyes(data, windows)
        taken = _Taken()
        full = self.render(data, tuple(whole)) if whole else {}
        for eye in EYES:
            if eye in cut and eye in self.eyes:  # the estimator's frame at a lower resolution
                self._take_scaled(data, eye, position, streams[eye], taken)
                exposure = taken.exposures.get(eye)
                self._take_window(data, eye, cut[eye], position, streams[eye], taken, exposure)
            elif eye in cut:
                self._take_window(data, eye, cut[eye], position, streams[eye], taken)
            elif eye in full:
                self._take_whole(data, eye, full[eye], position, streams[eye], taken)
        return self._node_frames(node, taken)

    def _plan_eyes(
        self, data: mujoco.MjData, windows: Mapping[str, Window | None] | None
    ) -> tuple[list[str], dict[str, Window]]:
        """Which eyes :meth:`measure` renders whole, and the windows of those it renders cut."""
        whole: list[str] = []
        cut: dict[str, Window] = {}
        scaled = self.estimator_scale < 1.0
        for eye in EYES:
            if eye in self.eyes and not (scaled and eye in self.window_eyes):
                whole.append(eye)
            elif eye in self.window_eyes:
                win = self.window_around(data, eye, (windows or {}).get(eye))
                if win is None:
                    whole.append(eye)
                else:
                    cut[eye] = win
            elif eye in self.rendered_eyes:
                whole.append(eye)
        return whole, cut

    def _take_window(
        self,
        data: mujoco.MjData,
        eye: str,
        window: Window,
        position: FloatArray,
        eye_rng: np.random.Generator,
        taken: _Taken,
        exposure: Exposure | None = None,
    ) -> None:
        """Render ``eye`` around ``window`` and corrupt it (the whole frame too for a recording).

        ``exposure``: the measured frame's (:meth:`_take_scaled`), kept as that eye's exposure
        and σ_true; None: metered on the window, and recorded.
        """
        crop, region = self.render_window(data, eye, window)
        roi = self.metering_roi(data, eye)
        if roi is not None:
            roi = to_local(roi, (region[0], region[2]))
        _, view, truth, metered = self.corrupt(
            crop, position, eye_rng, roi, exposure, self.pattern_view(eye, region)
        )
        if exposure is None:
            taken.truths[eye] = truth
            if metered is not None:
                taken.exposures[eye] = metered
        taken.regions[eye] = region
        if eye in self.rendered_eyes:  # a recording wants the whole frame: paste
            whole_clean = self.render(data, (eye,))[eye]
            whole_noisy = self.corrupt(
                whole_clean,
                position,
                eye_rng,
                self.metering_roi(data, eye),
                exposure,
                self.pattern_view(eye),
            )[1].copy()
            rows, cols = slice(region[0], region[1]), slice(region[2], region[3])
            whole_clean[rows, cols] = crop
            whole_noisy[rows, cols] = view
            taken.clean[eye], taken.noisy[eye] = whole_clean, whole_noisy
        else:
            taken.clean[eye], taken.noisy[eye] = crop, view
            taken.offsets[eye] = (region[0], region[2])

    def _take_whole(
        self,
        data: mujoco.MjData,
        eye: str,
        img: Image,
        position: FloatArray,
        eye_rng: np.random.Generator,
        taken: _Taken,
    ) -> None:
        """Corrupt the whole frame ``img`` of ``eye``; estimate σ on it when ``eye`` is measured."""
        taken.clean[eye] = img
        taken.regions[eye] = (0, self.height, 0, self.width)
        roi = self.metering_roi(data, eye)
        pattern = self.pattern_view(eye)
        frame, view, truth, exposure = self.corrupt(img, position, eye_rng, roi, None, pattern)
        taken.noisy[eye] = view
        taken.truths[eye] = truth
        if exposure is not None:
            taken.exposures[eye] = exposure
        if eye in self.eyes:
            self._estimate(eye, frame, img, position, eye_rng, roi, taken, pattern)

    def _take_scaled(
        self,
        data: mujoco.MjData,
        eye: str,
        position: FloatArray,
        eye_rng: np.random.Generator,
        taken: _Taken,
    ) -> None:
        """Render the measured ``eye`` at :attr:`estimator_size`, corrupt it, estimate σ on it.

        Its σ_true and exposure are the eye's (the marker's window is then corrupted at that
        exposure); its pixels are not kept (the marker's full-resolution window is).
        """
        img = self.eye_renderer.render_reduced(data, eye)
        roi = self.metering_roi(data, eye)
        if roi is not None:
            k = self.estimator_scale
            r0, r1, c0, c1 = roi
            roi = (
                int(r0 * k),
                max(math.ceil(r1 * k), int(r0 * k) + 1),
                int(c0 * k),
                max(math.ceil(c1 * k), int(c0 * k) + 1),
            )
        pattern = self.pattern_view(eye, scale=self.estimator_scale)
        frame, _, truth, exposure = self.corrupt(img, position, eye_rng, roi, None, pattern)
        taken.truths[eye] = truth
        if exposure is not None:
            taken.exposures[eye] = exposure
        self._estimate(eye, frame, img, position, eye_rng, roi, taken, pattern)

    def _estimate(
        self,
        eye: str,
        frame: NDArray[np.generic],
        img: Image,
        position: FloatArray,
        eye_rng: np.random.Generator,
        roi: tuple[int, int, int, int] | None,
        taken: _Taken,
        pattern: PatternView | None = None,
    ) -> None:
        """σ̂ of one noisy ``frame`` of the clean ``img`` (a second frame for ``two_frame``).

        Also the sensor's spatial floor σ_floor of that frame at its exposure.
        """
        from etsearch.vision.noise import estimate_sigma

        second = None
        if self.estimator == EstimatorName.TWO_FRAME:
            exposure = taken.exposures.get(eye)
            second = self.corrupt(img, position, eye_rng, roi, exposure, pattern)[0]
        exposure = taken.exposures.get(eye)
        if self.sensor is not None and exposure is not None:
            with stage("sensor"):
                taken.floors[eye] = self.sensor.sigma_floor(img, exposure, self.channel)
        with stage("estimate"):
            est = estimate_sigma(frame, self.estimator, second=second, channel=self.channel)
        taken.estimates[eye] = float(est.sigma)
        if est.patches is not None:
            taken.patches += int(est.patches)
            taken.has_patches = True

    def _node_frames(self, node: int, taken: _Taken) -> NodeFrames:
        """The record of one measurement: σ and N over the measured eye(s), and every frame."""
        sigma_hat = combine_sigmas([taken.estimates[e] for e in self.eyes])
        sigma_true = combine_sigmas([taken.truths[e] for e in self.eyes])
        floor = combine_sigmas([taken.floors.get(e, 0.0) for e in self.eyes])
        count = self.frames_for(sigma_hat, floor)
        single_true = math.hypot(sigma_true, floor)  # a single frame's σ: temporal and fixed
        return NodeFrames(
            node=int(node),
            clean=taken.clean,
            noisy=taken.noisy,
            sigma_estimate=sigma_hat,
            sigma_true=sigma_true,
            N=count.N,
            N_true=self.frames_for(single_true, floor).N,
            sigma_floor=floor,
            N_infeasible=count.infeasible,
            estimates=taken.estimates,
            truths=taken.truths,
            exposures=taken.exposures,
            patches=taken.patches if taken.has_patches else None,
            estimator=self.estimator,
            offsets=taken.offsets,
            regions=taken.regions,
        )

    def frames_for(self, sigma: float, sigma_floor: float) -> FrameCount:
        """N from a single frame's σ and the spatial floor, under ``noise.n_rule``, in [DN]."""
        return frames_for(sigma, self.sigma_target, sigma_floor, self.n_rule, self.infeasible_N)

    def expected(
        self, data: mujoco.MjData, *, stride: int = 1
    ) -> tuple[dict[str, float], dict[str, Exposure], dict[str, float]]:
        """The expected σ of the measured eye(s) at the current state, without drawing noise.

        Only the measured eye(s) (``noise.eye``) are rendered: nothing else enters σ_true.

        Args:
            data: The cell's state.
            stride: Evaluate the sensor's per-pixel variance on every ``stride``-th pixel
                (default every pixel: exact, from the frame's histogram,
                :meth:`~etsearch.vision.sensor.Sensor.sigma_true`).

        Returns:
            σ_true (temporal) per measured eye in [DN] (0–255 scale), the exposures and the
            spatial floors σ_floor in [DN] (``sensor`` only).
        """
        position = self.optical_centre(data)
        if self.sensor is None:
            sigma = self._field_sigma(position)
            return {eye: sigma for eye in self.eyes}, {}, {}
        sigmas: dict[str, float] = {}
        exposures: dict[str, Exposure] = {}
        floors: dict[str, float] = {}
        for eye, img in self.render(data, self.eyes).items():
            with stage("sensor"):
                exposure = self.sensor.auto_exposure(img, position, self.metering_roi(data, eye))
                exposures[eye] = exposure
                sigmas[eye] = self.sensor.sigma_true(img, exposure, self.channel, stride=stride)
                floors[eye] = self.sensor.sigma_floor(img, exposure, self.channel)
        return sigmas, exposures, floors

    def combined(self, per_eye: dict[str, float]) -> float:
        """Combine per-eye σ over the measured eye(s) (their RMS)."""
        return combine_sigmas([per_eye[e] for e in self.eyes])
