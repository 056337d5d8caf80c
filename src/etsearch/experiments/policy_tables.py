"""The policy benchmark's tables: the Markdown table and the per-policy summary.

:func:`policies_table_markdown` writes ``bench policies``' table (one row per scenario and
policy, mean and 95 % interval); :func:`policies_summary` sums and pairs the rows per policy
(``policies.json``'s ``summary``), with the final regret's paired difference against ``paper``
(:mod:`etsearch.experiments.paired`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["policies_summary", "policies_table_markdown"]


def policies_table_markdown(result: dict[str, Any]) -> str:
    """The benchmark as a Markdown table (mean [95 % interval]; violations as run counts)."""
    head = [
        "scenario",
        "policy",
        "final regret",
        "oracle regret",
        "best regret",
        "reached",
        "E used [kJ]",
        "E after best [kJ]",
        "budget viol.",
        "return viol.",
        "stranded",
        "iterations",
        "images",
        "decision [ms]",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def cell(x: dict[str, float], scale: float = 1.0, digits: int = 2) -> str:
        return (
            f"{x['mean'] / scale:.{digits}f} [{x['low'] / scale:.{digits}f}, "
            f"{x['high'] / scale:.{digits}f}]"
        )

    for r in result["rows"]:
        runs = r["runs"]
        lines.append(
            "| "
            + " | ".join(
                [
                    r["scenario"],
                    r["policy"],
                    cell(r["final_regret"]),
                    cell(r["oracle_regret"]),
                    cell(r["best_regret"]),
                    cell(r["reached_global_min"]),
                    cell(r["energy_used_J"], 1e3, 1),
                    cell(r["energy_after_best_J"], 1e3, 1),
                    f"{round(r['budget_violations']['mean'] * runs)}",
                    f"{round(r['return_violations']['mean'] * runs)}",
                    f"{r['stranded_runs']['mean']:.2f}",
                    cell(r["iterations"], 1.0, 1),
                    cell(r["images_total"], 1.0, 0),
                    f"{r['decision_ms']['mean']:.1f}",
                ]
            )
            + " |"
        )
    return "\n".join(lines) + "\n"


def policies_summary(result: dict[str, Any]) -> list[dict[str, Any]]:
    """Per policy, over the scenarios of a benchmark: the sums and maxima the targets name.

    Returns:
        One dict per policy, in the benchmark's order: ``policy``, ``sum_final_regret`` and
        ``sum_oracle_regret`` (sums over scenarios of the mean), ``mean_oracle_regret`` (their
        mean over scenarios), ``budget_violations`` and
        ``return_violations`` (run counts), ``max_decision_ms`` (the largest per-scenario mean),
        ``mean_energy_used_J``, ``mean_energy_to_best_J`` and ``mean_energy_after_best_J``
        (means over every run; None for rows written without them), and ``paired_vs_paper``:
        the final regret's paired difference against ``paper`` over (scenario, seed)
        (:class:`~etsearch.experiments.paired.PairedDifference`: ``mean_difference``, ``ci95``,
        ``wilcoxon_p``, ...), or None where the benchmark has no ``paper``.
    """
    out = []
    by_seed = {(r["scenario"], r["policy"]): r.get("final_regret_by_seed") for r in result["rows"]}
    for policy in result["policies"]:
        rows = [r for r in result["rows"] if r["policy"] == policy]
        out.append(
            {
                "policy": policy,
                "sum_final_regret": float(sum(r["final_regret"]["mean"] for r in rows)),
                "sum_oracle_regret": float(sum(r["oracle_regret"]["mean"] for r in rows)),
                "mean_oracle_regret": float(np.mean([r["oracle_regret"]["mean"] for r in rows])),
                "budget_violations": int(
                    sum(round(r["budget_violations"]["mean"] * r["runs"]) for r in rows)
                ),
                "return_violations": int(
                    sum(round(r["return_violations"]["mean"] * r["runs"]) for r in rows)
                ),
                "max_decision_ms": float(max(r["decision_ms"]["mean"] for r in rows)),
                **{
                    f"mean_{m}": _mean_of(rows, m)
                    for m in ("energy_used_J", "energy_to_best_J", "energy_after_best_J")
                },
                "paired_vs_paper": _paired_vs_paper(policy, rows, by_seed),
            }
        )
    return out


def _mean_of(rows: list[dict[str, Any]], metric: str) -> float | None:
    """The mean of a metric's row means (each row has the same runs); None where none has it."""
    means = [r[metric]["mean"] for r in rows if metric in r]
    return float(np.mean(means)) if means else None


def _paired_vs_paper(
    policy: str, rows: list[dict[str, Any]], by_seed: dict[tuple[str, str], Any]
) -> dict[str, Any] | None:
    """The final regret of ``policy`` minus ``paper``'s, paired over (scenario, seed)."""
    from etsearch.experiments.paired import paired_difference

    mine: list[float] = []
    theirs: list[float] = []
    for r in rows:
        own, ref = by_seed.get((r["scenario"], policy)), by_seed.get((r["scenario"], "paper"))
        if own is None or ref is None or len(own) != len(ref):
            return None
        mine.extend(own)
        theirs.extend(ref)
    return paired_difference(mine, theirs).to_dict() if mine else None
