"""What a run's seed draws: the start node, the noise field's jitter, the random streams.

Each comes from its own stream of ``numpy.random.SeedSequence(seed)`` (:func:`seed_streams`), so
tools that need one of them (the oracle's start node, the truth map's field) draw it exactly as
:func:`etsearch.search.loop.run_search` does. :func:`check_field` refuses a field that gives no
usable N at the realistic nodes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import LensModel, NoiseSource
from etsearch.config.scenario import Scenario
from etsearch.errors import ScenarioError
from etsearch.robot.node_grid import NodeGrid
from etsearch.robot.space import CAMERA_DOWN_ROTATION
from etsearch.search.setup import SearchSetup
from etsearch.search.world import AnalyticWorld
from etsearch.vision.fields import SIGMA_FLOOR, NoiseField
from etsearch.vision.view_terms import view_factor

__all__ = [
    "analytic_world",
    "check_field",
    "draw_start_node",
    "pose_view_factor",
    "scenario_field",
    "seed_streams",
    "start_node",
]

FloatArray = NDArray[np.float64]


def check_field(scenario: Scenario, positions: FloatArray) -> None:
    """Refuse a noise field that gives no usable N at the realistic nodes.

    With ``noise.source: field`` every node's σ must be finite and above
    :data:`~etsearch.vision.fields.SIGMA_FLOOR` (a well deeper than the base would make N = 0
    there, a global minimum of nothing), and N = (σ / σ_target)² finite. ``etsearch validate``
    runs the same check, so it accepts exactly what ``etsearch run`` accepts.

    Args:
        scenario: The scenario (its seed draws the field's jitter).
        positions: Realistic node positions, shape (n, 3), in [m].

    Raises:
        ScenarioError: Naming ``noise.field``, how many nodes are affected and the σ range.
    """
    if scenario.noise.source != NoiseSource.FIELD:
        return
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        sigma = np.asarray(scenario_field(scenario).sigma(positions), dtype=float)
        n = (sigma / scenario.noise.sigma_target) ** 2
    bad = ~np.isfinite(n) | ~(sigma > SIGMA_FLOOR)
    if bad.any():
        raise ScenarioError(
            f"noise.field gives sigma outside ({SIGMA_FLOOR}, finite) or a non-finite N at "
            f"{int(bad.sum())} of {sigma.size} realistic nodes (sigma from {np.nanmin(sigma):.4g} "
            f"to {np.nanmax(sigma):.4g}); keep every well shallower than the base and the "
            "amplitudes moderate",
            field="noise.field",
        )


def seed_streams(seed: int) -> list[np.random.Generator]:
    """Independent generators: start node, measurements, field jitter, sampled evaluation."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]


def scenario_field(scenario: Scenario) -> NoiseField:
    """The scenario's noise field σ(p) for its seed (the field jitter comes from the seed)."""
    return scenario.noise.field.build(seed_streams(scenario.seed)[2])


def analytic_world(scenario: Scenario, setup: SearchSetup) -> AnalyticWorld:
    """The scenario's analytic world for its seed (the field jitter comes from the seed).

    Over a pose grid the field's σ is scaled by each pose's view terms
    (:func:`pose_view_factor`).
    """
    return AnalyticWorld(
        positions=setup.positions,
        field=scenario_field(scenario),
        sigma_target=scenario.noise.sigma_target,
        rows=setup.rows,
        estimator_noise=scenario.noise.estimator_noise,
        view_factor=pose_view_factor(scenario, setup.nodes),
    )


def pose_view_factor(scenario: Scenario, nodes: NodeGrid) -> FloatArray | None:
    """The analytic world's factor on σ at each realistic pose, shape (n,); None without poses.

    :func:`etsearch.vision.view_terms.view_factor` with the scenario's marker, lens vignetting
    (none under ``lens.model: none``) and ``noise.view_depth_exponent``.
    """
    rotations = nodes.realistic_rotations
    if rotations is None:
        return None
    lens = scenario.lens
    return view_factor(
        nodes.realistic_positions,
        rotations,
        CAMERA_DOWN_ROTATION,
        scenario.marker_position(),
        None if lens.model == LensModel.NONE else lens.fall_off(),
        scenario.noise.view_depth_exponent,
    )


def draw_start_node(scenario: Scenario, positions: FloatArray, rng: np.random.Generator) -> int:
    """The start node: uniform over all nodes, or over the nodes in ``policy.start``'s ball."""
    start = scenario.policy.start
    if start.center is None:
        return int(rng.integers(positions.shape[0]))
    d = np.linalg.norm(positions - np.asarray(start.center), axis=1)
    inside = np.flatnonzero(d <= start.radius)
    if inside.size == 0:
        return int(np.argmin(d))
    return int(inside[rng.integers(inside.size)])


def start_node(scenario: Scenario, setup: SearchSetup) -> int:
    """The start node of a run of ``scenario``, drawn as :func:`run_search` draws it."""
    return draw_start_node(scenario, setup.positions, seed_streams(scenario.seed)[0])
