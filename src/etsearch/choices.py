"""Every named choice of etsearch, declared once as a :class:`~enum.StrEnum`.

The scenario schema, the registries that map a name to its implementation (``POLICIES``,
``ESTIMATORS``, ``FIELDS``, ``MOTOR_PRESETS``, ...) and the command-line options all take their
names from here, so that ``etsearch --help``, a scenario's error message and the docs list the
same values. A member is a ``str``: it compares equal to its value and serialises to it in JSON.

This is a base module: it imports nothing from etsearch.
"""

from __future__ import annotations

from enum import StrEnum

__all__ = [
    "Accounting",
    "Backend",
    "CameraRoll",
    "Chain",
    "Channel",
    "ConfigurationRule",
    "EnergyBus",
    "EstimatorName",
    "Evaluation",
    "Executor",
    "Eye",
    "FieldKind",
    "Gravity",
    "LensModel",
    "LightRig",
    "MeasuredEye",
    "Metering",
    "MotorModel",
    "MotorPreset",
    "NRule",
    "NoiseSource",
    "Objective",
    "OffMaskAction",
    "PolicyName",
    "Reference",
    "ReturnReserve",
    "RewardName",
    "RobotModel",
    "SpatialNoise",
    "SpeedLimit",
    "StopReason",
]


class CameraRoll(StrEnum):
    """How a tilted camera turns about its optical axis (``space.roll``, robot.orientations)."""

    MARKER_PLANE = "marker_plane"
    LEVEL_BASELINE = "level_baseline"


class PolicyName(StrEnum):
    """Search policies (``policy.name``; :data:`etsearch.search.baselines.POLICIES`)."""

    PAPER = "paper"
    GREEDY = "greedy"
    RANDOM = "random"
    BRUTE_FORCE = "brute_force"
    GP_EI = "gp_ei"
    SAFE_BO = "safe_bo"
    PAPER_ADAPTIVE = "paper_adaptive"
    PAPER_CONFIRM = "paper_confirm"


class RewardName(StrEnum):
    """Rewards of the Gymnasium environment (``CameraSearchEnv(reward=...)``)."""

    BEST_REDUCTION = "best_reduction"
    """Per step, how much the best measured N fell (the default): a dense signal."""
    FINAL_REGRET = "final_regret"
    """0 at every step but the last, minus the run's final regret (true N above the minimum)."""


class OffMaskAction(StrEnum):
    """What the Gymnasium environment does with a move its action mask forbids."""

    RAISE = "raise"
    """Refuse it with an :class:`~etsearch.errors.ArgumentError` (the default)."""
    END = "end"
    """End the episode there, as if the agent had chosen to stop."""


class EstimatorName(StrEnum):
    """Noise estimators (``noise.estimator``; :data:`etsearch.vision.noise.ESTIMATORS`)."""

    LIU2013 = "liu2013"
    IMMERKAER = "immerkaer"
    WAVELET_MAD = "wavelet_mad"
    CHEN2015 = "chen2015"
    TWO_FRAME = "two_frame"


class FieldKind(StrEnum):
    """Kinds of noise field (``noise.field.kind``; :data:`etsearch.config.scenario.FIELDS`)."""

    GAUSSIANS = "gaussians"
    TWO_MINIMUM = "two_minimum"
    GRID = "grid"


class RobotModel(StrEnum):
    """Camera arms (``robot.model``; :data:`etsearch.robot.arms.ARMS`)."""

    IRB4600 = "irb4600"
    UR5 = "ur5"
    UR10 = "ur10"
    PANDA = "panda"


class MotorPreset(StrEnum):
    """Motor parameter presets (``energy.motors.preset``; ``robot.motors.MOTOR_PRESETS``)."""

    TABLE_A4 = "table_a4"
    IRB4600 = "irb4600"
    UR5 = "ur5"
    UR10 = "ur10"
    PANDA = "panda"


class MotorModel(StrEnum):
    """Motor-energy models (``energy.motor_model``, ``--model``); see ``docs/energy.md``."""

    PHYSICAL = "physical"
    PAPER = "paper"


class Gravity(StrEnum):
    """Who holds the arm up (``energy.gravity``, ``--gravity``): the motors or a balancer."""

    FULL = "full"
    BALANCED = "balanced"


class EnergyBus(StrEnum):
    """How the drives' powers meet (``energy.bus``; :mod:`etsearch.dynamics.energy`).

    ``shared``: one DC link feeds every drive (as the IRB 4600's IRC5 does), so one axis's
    braking power drives another and only the surplus goes to the bleeder resistor; a move
    draws the positive part of the summed power. ``per_axis``: each drive draws its own positive
    part and burns what it returns (the paper's accounting).
    """

    SHARED = "shared"
    PER_AXIS = "per_axis"


class Accounting(StrEnum):
    """What the energy budget is debited with (``energy.accounting``).

    ``cell``: what a real cell draws, each part switchable (``energy.bus``,
    ``energy.gear_losses``, ``energy.standstill``). ``paper``: the paper's moves only, per axis,
    with ideal gears; it fixes those three fields.
    """

    CELL = "cell"
    PAPER = "paper"


class Reference(StrEnum):
    """The joint reference of a move (``energy.reference``; :mod:`etsearch.dynamics.reference`).

    ``smooth`` is a minimum-jerk move within the joint speed, acceleration, torque and current
    limits; ``delayed_step`` is the paper's eq. (45), kept to reproduce the paper.
    """

    SMOOTH = "smooth"
    DELAYED_STEP = "delayed_step"


class SpeedLimit(StrEnum):
    """What to do with a move over a limit (``energy.speed_limit``).

    With the ``smooth`` reference it covers every limit (joint speed and acceleration, motor
    torque, current, voltage and speed); with ``delayed_step`` the joint speed limits only.
    """

    TIME_SCALE = "time_scale"
    INFEASIBLE = "infeasible"
    IGNORE = "ignore"


class Chain(StrEnum):
    """Numeric chains of section 5 (``space.chain``, erratum 11)."""

    PAPER = "paper"
    TABLE_A1 = "table_a1"


class ConfigurationRule(StrEnum):
    """How each node's IK branch is chosen (``space.configuration``).

    See :mod:`etsearch.robot.configurations`.

    ``continuous``: every node that has a solution in the seed node's wrist family takes one, so
    the wrist turns over only where a node has no other solution. ``paper``: each node takes the
    solution nearest its nearest placed neighbour's, in time, whatever its family (the rule of
    the project's earlier releases, under which a flipped region spreads past where it must).
    """

    CONTINUOUS = "continuous"
    PAPER = "paper"


class Backend(StrEnum):
    """Worlds a run can use (``etsearch run --backend``; ``etsearch.sim.backends``)."""

    ANALYTIC = "analytic"
    MUJOCO = "mujoco"


class Executor(StrEnum):
    """Where parallel jobs run (``--executor``; ``etsearch.experiments.executors``)."""

    LOCAL = "local"
    RAY = "ray"


class Eye(StrEnum):
    """One eye of the stereo camera (``etsearch average --eye``)."""

    LEFT = "left"
    RIGHT = "right"


class MeasuredEye(StrEnum):
    """Which eye's frame is measured (``noise.eye``): one, or the RMS of ``both``."""

    LEFT = "left"
    RIGHT = "right"
    BOTH = "both"


class Channel(StrEnum):
    """Colour channels σ is measured on (``noise.channel``, ``--channel``)."""

    GREY = "grey"
    RED = "red"
    GREEN = "green"
    BLUE = "blue"


class NoiseSource(StrEnum):
    """Where a node's noise comes from (``noise.source``)."""

    FIELD = "field"
    SENSOR = "sensor"


class Objective(StrEnum):
    """What N is the frames to reach (``noise.objective``)."""

    SIGMA = "sigma"
    PRECISION = "precision"


class Evaluation(StrEnum):
    """How the paper's policy evaluates eq. (19) (``policy.evaluation``, erratum 9).

    ``expected`` (the default): N̂ = E[min(Z, c)], ranked by the log of the expected improvement
    below the cap (:func:`etsearch.search.improvement.log_improvement`), so an unexplored node
    always ranks below the cap, as in exact arithmetic. ``expected_direct``: the same closed
    form computed directly in double precision, where N̂ rounds to the cap once (μ − c)/σ
    exceeds about 8 and the search stops early (the rule before the log form; kept to
    reproduce those runs). ``sampled``: Z drawn once and capped (a Thompson-style variant).
    """

    EXPECTED = "expected"
    EXPECTED_DIRECT = "expected_direct"
    SAMPLED = "sampled"


class ReturnReserve(StrEnum):
    """When a policy keeps the energy to return to its best node (``policy.return_reserve``).

    ``always`` (the default): at every energy level, the initial tour included, no
    move is taken from which the camera could not still reach the best node measured so far.
    ``below_threshold``: the paper's rule, eqs. (10)–(13): only once the energy left is at or
    below E_T, and only to the best explored node still feasible.
    """

    ALWAYS = "always"
    BELOW_THRESHOLD = "below_threshold"


class Metering(StrEnum):
    """Auto-exposure metering regions (``noise.sensor.metering``)."""

    MEAN = "mean"
    CENTRE = "centre"
    MARKER = "marker"


class SpatialNoise(StrEnum):
    """The sensor's spatial non-uniformity (``noise.sensor.spatial_noise``)."""

    FIXED_PATTERN = "fixed_pattern"
    NONE = "none"


class NRule(StrEnum):
    """How σ becomes N (``noise.n_rule``): eq. (1), or with the sensor's spatial floor."""

    FLOOR = "floor"
    PAPER = "paper"


class LensModel(StrEnum):
    """The camera's lens (``lens.model``): Brown–Conrady distortion and vignetting, or none."""

    BROWN_CONRADY = "brown_conrady"
    NONE = "none"


class LightRig(StrEnum):
    """Light rigs of the cell (``scene.light_rig``; ``etsearch.sim.cell.LIGHT_RIGS``)."""

    WORKSHOP = "workshop"
    UNIFORM = "uniform"
    DIM = "dim"
    SHADED = "shaded"


class StopReason(StrEnum):
    """Why a search run stopped (``stop_reason`` of ``result.json``)."""

    CONVERGED = "converged"
    """The policy chose to stay although other nodes were affordable: only measured nodes
    were left to choose from (the paper's policy ranks any unexplored node first)."""
    NO_AFFORDABLE_MOVE = "no_affordable_move"
    """The energy left could pay for no further move."""
    MAX_ITERATIONS = "max_iterations"
    """The run reached ``policy.max_iterations``."""
    BUDGET_OVERRUN = "budget_overrun"
    """A simulated move drew more energy than the budget had left."""
    NOT_WORTH_ENERGY = "not_worth_energy"
    """No affordable move was expected to save frames worth its energy (the stop rule,
    ``policy.frame_value_J``)."""
    INTERRUPTED = "interrupted"
    """Ctrl-C or SIGTERM stopped the run: the path so far, with no way home and no final
    frames (``etsearch run --resume OUT`` goes on from its checkpoint)."""
