"""The ``noise`` section: where a node's noise comes from, the sensor and the interference."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, field_validator

from etsearch.choices import Channel, EstimatorName, MeasuredEye, NoiseSource, NRule, Objective
from etsearch.config.noise_fields import FieldConfig, GaussiansField
from etsearch.config.section import Section
from etsearch.vision.sensor import Interferer, Sensor, SensorParameters
from etsearch.vision.view_terms import DEFAULT_DEPTH_EXPONENT

__all__ = ["ESTIMATOR_SCALES", "InterfererConfig", "NoiseConfig", "SensorConfig"]

#: The fractions of the resolution the estimator's frame may be rendered at
#: (``noise.estimator_scale``).
ESTIMATOR_SCALES: tuple[float, ...] = (1.0, 0.5, 0.25)


#: The σ_target a camera can be asked for, in [DN] on the 0–255 scale: 10⁻³ (far below one
#: level) to 255 (the whole scale; above it every node needs N < 1 frame and "reaches the
#: global minimum" without measuring anything, as 10³⁰⁰ did).
SIGMA_TARGET_RANGE = (1.0e-3, 255.0)


class SensorConfig(SensorParameters):
    """The camera sensor (EMVA 1288 linear model, :mod:`etsearch.vision.sensor`).

    Attributes:
        bits: Bit depth [-]: 8, 10 or 12.
        quantum_efficiency: Electrons per photon [-], in (0, 1].
        full_well_e: Saturation capacity at unit gain, in [e⁻].
        read_noise_e: Read noise, in [e⁻].
        dark_current_e_s: Dark current, in [e⁻/s].
        photon_flux: Photons per pixel per second at a rendered value of 1, in [1/s].
        exposure_min_s, exposure_max_s: Exposure-time range, in [s].
        max_gain_db: Largest analogue gain, in [dB].
        ae_target: Metered mean grey level the auto-exposure aims at, a fraction of full scale
            [-].
        metering: ``"mean"`` (whole frame), ``"centre"`` (central half of each side) or
            ``"marker"`` (a square around the marker's image, ``roi_fraction`` of the frame
            height on a side).
        spatial_noise: ``"fixed_pattern"`` (the default): the sensor's DSNU, PRNU, row and
            column offsets and dark-current non-uniformity below, the same in every frame of an
            eye; ``"none"``: temporal noise only.
        dsnu_e: Pixel DSNU, in [e⁻] (0 turns it off).
        prnu: PRNU, a fraction of the signal [-] (0 turns it off).
        row_noise_e: Fixed row offsets' σ, in [e⁻] (0 turns them off).
        column_noise_e: Fixed column offsets' σ, in [e⁻] (0 turns them off).
        dark_current_nonuniformity: The dark current's σ over the pixels, a fraction of its
            mean [-] (0 turns it off).
        pattern_seed: Seed of the camera's fixed pattern [-] (each eye draws its own).
        roi_fraction: Side of the marker metering region, a fraction of the frame height [-].
        max_saturated_fraction: The auto-exposure's highlight limit: at most this share [-] of
            the metering region's pixels may reach full scale on average, in [0, 1] (1: off;
            :class:`etsearch.vision.exposure.HighlightProtectingSensor`).
    """

    # The sensor's own fields and rules are SensorParameters'; these two are the scenario's.

    roi_fraction: Annotated[float, Field(gt=0.0, le=1.0)] = 0.2
    max_saturated_fraction: Annotated[float, Field(ge=0.0, le=1.0)] = 0.01

    def parameters(self) -> SensorParameters:
        """The sensor parameters (this section without the metering region and the limit)."""
        return SensorParameters(**{k: getattr(self, k) for k in SensorParameters.model_fields})


class InterfererConfig(Interferer):
    """An interference source: a machine that adds image noise falling off with distance.

    Attributes:
        name: A label.
        position: Where the source is, (x, y, z) in [m], visual-system frame.
        sigma: Noise it adds at distance 0, in [DN] on the 0–255 scale, >= 0.
        falloff_m: Distance at which its noise has halved, in [m], > 0.
    """

    # The fields and their rules are Interferer's; the schema's name and text are the section's.


class NoiseConfig(Section):
    """The image-noise side of the search.

    Attributes:
        source: Where a node's noise comes from. ``"field"``: the analytic field σ(p) (in the
            MuJoCo backend, rendered frames get Gaussian noise of that σ). ``"sensor"``: the
            rendered scene through the sensor model (lighting, shade, gain, interference); the
            true N map then comes from ``etsearch truth``.
        sigma_target: Noise level σ_noise_reduced the averaged image must reach, in [DN] on the
            0–255 scale of ``channel``, in [10⁻³, 255]; a node needs N = ⌈(σ / σ_target)²⌉
            frames (``n_rule``).
        n_rule: How σ becomes N. ``"floor"`` (the default): the sensor's fixed pattern σ_floor
            stays in every average, so N = ⌈(σ² − σ_floor²) / (σ_target² − σ_floor²)⌉ and a
            node where σ_target ≤ σ_floor gets ``infeasible_N`` (errata 20). ``"paper"``:
            eq. (1), N = ⌈(σ / σ_target)²⌉. They agree without a fixed pattern
            (``sensor.spatial_noise: none``, or ``source: field``).
        infeasible_N: N, in frames [-], given to a node where no average reaches σ_target
            (``n_rule: floor``), >= 1.
        field: The spatial noise field σ(p) (``source: field``).
        estimator_noise: Relative standard deviation [-] of a single-frame σ estimate (the analytic
            world's estimator-noise model), >= 0.
        global_min_tolerance: A run "reaches the global minimum" when the true N at its final
            node is within this relative margin [-] of the smallest true N, >= 0.
        estimator: The estimator the MuJoCo backend runs on every frame
            (:mod:`etsearch.vision.noise`).
        estimator_scale: The measured eye's frame that the estimator reads is rendered at this
            fraction [-] of ``robot.resolution`` (MuJoCo backend): 1 (the whole frame), 0.5 (the
            default: a measurement's render, noise and estimate cost 0.64 of the whole frame's
            CPU, the truth ranking kept, ρ 0.999) or 0.25. The marker is still observed at full
            resolution, in a window around it (``etsearch bench render``, docs/frames.md).
            Sensor noise metered on the whole frame (``metering: mean`` or ``centre``) needs
            the whole frame, so there the estimator reads it at full resolution.
        eye: Which eye's frame is measured: ``"left"``, ``"right"`` or ``"both"`` (the RMS of the
            two estimates).
        channel: The colour channel σ is measured on: ``"grey"``, ``"red"``, ``"green"``,
            ``"blue"``.
        sensor: The sensor model (``source: sensor``).
        interference: Interference sources (``source: sensor``).
        objective: What N reaches (MuJoCo backend). ``"sigma"`` (the paper's): the image noise
            σ_target, N = ⌈(σ̂ / σ_target)²⌉. ``"precision"``: the marker's 3D precision
            ``precision_target_m``, N = ⌈(p₁ / precision_target_m)²⌉ with p₁ the measured
            single-frame precision at the node (beyond the paper; docs/precision.md).
        precision_target_m: The 3D precision the averaged frames must reach, in [m], > 0
            (``objective: precision``).
        precision_repeats: Independent captures per measured node for its precision, a count
            [-], >= 2.
        precision_whole_frames: Under ``objective: precision`` a node's N is the whole frames
            ⌈(precision / precision_target_m)²⌉ (true, the default); false keeps the ratio
            (precision / precision_target_m)² unrounded, as eq. (1) does for σ, so that nodes
            under the target still rank by their precision (the final node still takes ⌈N⌉
            frames, at least one; docs/poses.md).
        node_precision: Also measure ``precision_m`` at every measured node under
            ``objective: sigma``, where no decision reads it (it is always measured under
            ``objective: precision`` and at the final node). Off by default: the captures
            cost about a sixth of a measurement's CPU; a node's ``precision_m`` is then null.
        unobservable_N: N, in frames [-], given to a node where the marker is not observable
            (MuJoCo backend): no precision reaches a target there, and it is not a valid final
            node, >= 1.
        reject_unobservable: Under ``objective: sigma``, also give an unobservable node
            ``unobservable_N`` (so it is never a valid final node). Off by default: the paper's
            N from σ̂ alone, because the large N spreads through the paper's inverse-distance
            estimate (with it on, README command 1 reached the global minimum in 1 of 10
            seeds instead of 10 of 10; docs/precision.md). Under ``objective: precision`` an
            unobservable node always gets ``unobservable_N``.
        final_needs_marker: A node where the marker is not observable may not be the final
            node (MuJoCo backend): its N still informs the search's estimates, but the home
            node (the best measured node, where a run ends) is chosen among the others. True
            by default; false gives the paper's rule, where any measured node may be final.
        view_depth_exponent: k of the analytic world's depth term over poses, (z / z_down)^k
            with z the marker's depth along the optical axis (:mod:`etsearch.vision.view_terms`),
            [-], in [0, 4]; 1 by default, measured in the MuJoCo cell (with the default
            vignetting the view terms then cancel). The MuJoCo world renders each pose instead.
    """

    source: NoiseSource = NoiseSource.FIELD
    sigma_target: Annotated[float, Field(ge=SIGMA_TARGET_RANGE[0], le=SIGMA_TARGET_RANGE[1])] = 1.0
    n_rule: NRule = NRule.FLOOR
    infeasible_N: Annotated[float, Field(ge=1.0)] = 1.0e4
    field: FieldConfig = GaussiansField()
    estimator_noise: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    global_min_tolerance: Annotated[float, Field(ge=0.0)] = 0.05
    estimator: EstimatorName = EstimatorName.LIU2013
    estimator_scale: Annotated[
        float, Field(gt=0.0, le=1.0, json_schema_extra={"enum": list(ESTIMATOR_SCALES)})
    ] = 0.5
    eye: MeasuredEye = MeasuredEye.LEFT
    channel: Channel = Channel.GREY
    sensor: SensorConfig = SensorConfig()
    interference: tuple[InterfererConfig, ...] = ()
    objective: Objective = Objective.SIGMA
    precision_whole_frames: bool = True
    precision_target_m: Annotated[float, Field(gt=0.0, le=1.0)] = 0.002
    precision_repeats: Annotated[int, Field(ge=2, le=1000)] = 16
    node_precision: bool = False
    unobservable_N: Annotated[float, Field(ge=1.0)] = 1.0e4
    reject_unobservable: bool = False
    final_needs_marker: bool = True
    view_depth_exponent: Annotated[float, Field(ge=0.0, le=4.0)] = DEFAULT_DEPTH_EXPONENT

    @field_validator("estimator_scale")
    @classmethod
    def _known_scale(cls, value: float) -> float:
        if value not in ESTIMATOR_SCALES:
            choices = ", ".join(f"{v:g}" for v in ESTIMATOR_SCALES)
            raise ValueError(f"{value:g} is not a rendered scale; choose one of {choices}")
        return float(value)

    def sensor_model(self, *, headroom: float = 1.0) -> Sensor:
        """The sensor with the scenario's interference sources and highlight limit.

        Args:
            headroom: The factor the cell's lights were divided by for rendering
                (:attr:`etsearch.config.scenario.Scenario.render_headroom`), >= 1.
        """
        from etsearch.vision.exposure import HighlightProtectingSensor

        return HighlightProtectingSensor(
            self.sensor.parameters(),
            tuple(Interferer(**dict(i)) for i in self.interference),
            headroom=headroom,
            max_saturated_fraction=self.sensor.max_saturated_fraction,
        )
