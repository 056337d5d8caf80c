"""Per-decision time of the policies with many measured nodes (the ≤ 50 ms target).

Usage (from the repository root)::

    python scripts/decision_times.py                         # safe_bo, gp_ei, paper; 250/1000/2000
    python scripts/decision_times.py --policies safe_bo --measured 250 1000 2000 --decisions 20

On the grid of ``scenarios/paper_fig22.yaml`` (2 185 realistic nodes) under the default return
rule, each policy gets ``measured`` random nodes with their true N, then decides ``decisions``
times, each decision followed by the measurement of the chosen node (the map grows as in a
run; :func:`etsearch.experiments.policy_benchmark.decision_timing`). With 250 measured nodes
about 1 900 nodes are candidates; with 2 000 about 185. The energy matrix is read from the
cache when ``etsearch bench policies scenarios/policy_suite.yaml`` has computed it (else the
rows are computed as needed, inside the first decision). Prints one JSON object a line.
"""

from __future__ import annotations

import argparse
import json
import time

from etsearch.config.bundled import FileKind, resolve_file
from etsearch.config.scenario import load_scenario
from etsearch.dynamics.energy_rows import default_cache_dir
from etsearch.experiments.policy_benchmark import decision_timing


def main() -> None:
    """Parse the arguments and print one JSON line per policy and measured count."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_fig22.yaml")
    parser.add_argument("--policies", nargs="+", default=["safe_bo", "gp_ei", "paper"])
    parser.add_argument("--measured", nargs="+", type=int, default=[250, 1000, 2000])
    parser.add_argument("--decisions", type=int, default=20)
    args = parser.parse_args()
    path = resolve_file(args.scenario, FileKind.SCENARIO)
    for policy in args.policies:
        for k in args.measured:
            sc = load_scenario(path, [f"policy.name={policy}", 'policy.return_reserve="always"'])
            c0 = time.process_time()
            t = decision_timing(sc, k, decisions=args.decisions, cache_dir=str(default_cache_dir()))
            row = {"policy": policy, **t.to_dict(), "total_cpu_s": time.process_time() - c0}
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
