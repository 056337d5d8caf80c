"""The outcome of one search run: every visited node (:class:`PathRecord`) and the scores.

:class:`SearchResult` is what :func:`etsearch.search.loop.run_search` returns; its
:meth:`~SearchResult.to_dict` is the search's part of ``result.json`` (the whole file is a
:class:`etsearch.search.report.RunReport`, which also reads it back).

Positions are in [m] in the visual-system frame, energies in [J], times in [s].
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from etsearch.choices import StopReason
from etsearch.search.observation import FinalObservation

__all__ = ["PathRecord", "SearchResult"]


@dataclass(frozen=True)
class PathRecord:
    """One visited node.

    Attributes:
        index: Node index (into the realistic nodes).
        position: Optical-centre position, shape (3,), in [m].
        N: N measured with one frame there.
        energy_left_J: Budget left after arriving, in [J].
        move_energy_J: Energy debited for the move that arrived here, in [J] (0 at the start):
            the model's energy in the analytic world, the measured one in the MuJoCo world.
        phase: ``"start"``, ``"initial"``, ``"search"``, ``"remeasure"`` (the camera stayed
            and measured the node again, :attr:`~etsearch.search.policy.Decision.measure_again`;
            ``move_energy_J`` is the frame's holding energy) or ``"return"`` (the move home
            after the search stopped).
        energy_model_J: The energy model's price of that move, in [J].
        energy_measured_J: Energy the simulated motors drew (MuJoCo backend), in [J].
        settling_s: Simulated settling time of the move (MuJoCo backend), in [s].
        tracking_error_rad: Largest deviation from the designed response (MuJoCo), in [rad].
        sigma_estimate: The estimator's σ̂ of the frame(s) taken here (rendered worlds), in [DN]
            on the 0–255 scale; None on a revisit under ``policy.remeasure: false``.
        sigma_true: The noise model's expected σ of those frames, same units.
        peak_current_A: Largest |i| of each joint's winding over the move (MuJoCo), shape (6,),
            in [A].
        saturated_s: Time of the move with a drive at its current or voltage limit (MuJoCo),
            in [s].
        energy_model_error: Relative error of the planner's price of the move against the
            measured energy, price / measured − 1 (MuJoCo), before the move updated the
            online correction (``energy.online_correction``); the nominal model's without it.
        wrist_flip: The move that arrived here turned joint 4 or joint 6 by more than 90°
            (:func:`etsearch.robot.configurations.wrist_flip_moves`).
        wrist_flip_moves: Such moves of the path so far, this one included.
        wrist_flip_energy_J: Their ``move_energy_J``, summed, in [J].
        standstill_J: Of ``move_energy_J``, the priced energy of standing still here after the
            move for the settle time and one frame, in [J] (0 at the start and unless
            ``energy.standstill``; :mod:`etsearch.dynamics.standstill`).
        standstill_total_J: ``standstill_J`` of the path so far, this one included, in [J].
        measured: Whether a measurement was taken here: False for a revisit that measured
            nothing new (``policy.remeasure: false``, the move home, or a re-measurement that
            could have cost the way home); its ``N`` is then the node's N as known.
        orientation: The node's orientation (``space.orientations``; ``down``, the paper's,
            without poses).
        optical_axis: The camera's optical axis there, a unit vector in the visual-system
            frame, shape (3,); (0, 0, −1) looking down.
    """

    index: int
    position: tuple[float, float, float]
    N: float
    energy_left_J: float
    move_energy_J: float
    phase: str
    energy_model_J: float | None = None
    energy_measured_J: float | None = None
    settling_s: float | None = None
    tracking_error_rad: float | None = None
    sigma_estimate: float | None = None
    sigma_true: float | None = None
    peak_current_A: tuple[float, ...] | None = None
    saturated_s: float | None = None
    energy_model_error: float | None = None
    wrist_flip: bool = False
    wrist_flip_moves: int = 0
    wrist_flip_energy_J: float = 0.0
    standstill_J: float = 0.0
    standstill_total_J: float = 0.0
    measured: bool = True
    orientation: str = "down"
    optical_axis: tuple[float, float, float] = (0.0, 0.0, -1.0)


@dataclass(frozen=True)
class SearchResult:
    """The outcome of one run; :meth:`to_dict` is the ``result.json`` object.

    Attributes:
        scenario: Scenario name.
        seed: The seed.
        iterations: Number of search moves (after the initial nodes).
        initial_moves: Number of moves to initial nodes.
        return_moves: Moves home after the search stopped (0 or 1).
        path: Every visited node in order.
        final_node, final_position, final_N: Where the camera stopped and the N it measured.
        final_true_N: The field's true N there.
        global_min_node, global_min_N: The true minimum over the realistic nodes.
        reached_global_min: final_true_N within ``noise.global_min_tolerance`` of global_min_N.
        regret_N: final_true_N − global_min_N.
        energy_budget_J, energy_used_J: The budget and what was spent, in [J].
        avg_dis_new_m: Eq. (87): mean distance from each search move's node to the nearest node
            explored before it (0 for a revisit), in [m].
        stop_reason: Why it stopped (:class:`~etsearch.choices.StopReason`; ``budget_overrun``:
            a simulated move drew more than the budget had left).
        best_explored_node, best_explored_N: The visited node with the smallest measured N
            among those that may be final (the policy's home).
        unfit_nodes: Measured nodes that may not be final (the marker is not observable there;
            ``noise.final_needs_marker``), in the order measured.
        ended_at_best_explored: Whether the camera stopped there (a run that explored a good
            node but could not afford to go back ends elsewhere).
        explored_nodes: Number of distinct nodes visited.
        nodes: Number of realistic nodes.
        parameters: The policy and energy parameters of the run.
        motion_s: Time the arm spent moving: the model's duration of every move of the path,
            summed, in [s].
        mean_power_W: ``energy_used_J`` / ``motion_s``, in [W] (0 without a move).
        preset: The drive-train preset the energy was priced with (``energy.motors.preset``).
        final_observation: The marker at the final node after averaging its N frames
            (rendering worlds, :meth:`etsearch.search.world.World.observe_final`), else None.
        wrist_flip_moves: Moves of the path that turned joint 4 or joint 6 by more than 90°.
        wrist_flip_energy_J: Their energy, summed, in [J].
        standstill_J: Standing still after the moves (settle time and one frame at each node
            reached), summed over the path, in [J]; part of ``energy_used_J``.
        final_observation_J: Holding still at the final node for its ⌈N⌉ frames, in [J]; part
            of ``energy_used_J`` (0 with ``energy.accounting: paper``).
        final_frames: The frames taken there: ⌈N⌉, or fewer where the energy left paid for
            fewer (a run that could not get back to its best node), never over the budget.
        stopped_early: The stop rule ended the search (``stop_reason: not_worth_energy``):
            no move was expected to save frames worth its energy (``policy.frame_value_J``).
        energy_saved_J: The energy left at the end of a run the rule stopped, in [J] (0 for
            any other run).
        final_orientation: The final node's orientation (``down`` without poses).
    """

    scenario: str
    seed: int
    iterations: int
    initial_moves: int
    path: tuple[PathRecord, ...]
    final_node: int
    final_position: tuple[float, float, float]
    final_N: float
    final_true_N: float
    global_min_node: int
    global_min_N: float
    reached_global_min: bool
    regret_N: float
    energy_budget_J: float
    energy_used_J: float
    avg_dis_new_m: float
    stop_reason: StopReason
    best_explored_node: int
    best_explored_N: float
    ended_at_best_explored: bool
    explored_nodes: int
    nodes: int
    parameters: dict[str, Any] = field(default_factory=dict)
    motion_s: float = 0.0
    mean_power_W: float = 0.0
    preset: str = ""
    return_moves: int = 0
    final_observation: FinalObservation | None = None
    unfit_nodes: tuple[int, ...] = ()
    wrist_flip_moves: int = 0
    wrist_flip_energy_J: float = 0.0
    standstill_J: float = 0.0
    final_observation_J: float = 0.0
    final_frames: int = 0
    stopped_early: bool = False
    energy_saved_J: float = 0.0
    final_orientation: str = "down"

    @property
    def final_first_visit(self) -> int:
        """Position in :attr:`path` of the first visit to the final node (0: the start)."""
        return next(i for i, rec in enumerate(self.path) if rec.index == self.final_node)

    @property
    def energy_to_best_J(self) -> float:
        """Energy spent until the final node was first measured (the moves there), in [J]."""
        return float(self.energy_budget_J - self.path[self.final_first_visit].energy_left_J)

    @property
    def energy_after_best_J(self) -> float:
        """Energy spent after the final node was first measured, in [J].

        The moves that found nothing better and the way back; not the final node's ⌈N⌉ frames.

        ``energy_used_J`` = ``energy_to_best_J`` + this + ``final_observation_J``.
        """
        return float(self.energy_used_J - self.energy_to_best_J - self.final_observation_J)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view (the ``result.json`` contract).

        Besides the fields: ``final_first_visit``, ``energy_to_best_J`` and
        ``energy_after_best_J`` (the properties of the same names).
        """
        out = asdict(self)
        out["final_first_visit"] = self.final_first_visit
        out["energy_to_best_J"] = self.energy_to_best_J
        out["energy_after_best_J"] = self.energy_after_best_J
        out["path"] = [
            asdict(p)
            | {"position": list(p.position), "optical_axis": list(p.optical_axis)}
            | ({"peak_current_A": list(p.peak_current_A)} if p.peak_current_A else {})
            for p in self.path
        ]
        out["final_position"] = list(self.final_position)
        out["stop_reason"] = str(self.stop_reason)
        if self.final_observation is not None:
            out["final_observation"] = self.final_observation.to_dict()
        out["unfit_nodes"] = list(self.unfit_nodes)
        return out
