"""``etsearch oracle``: the lowest true N a camera can end at within its budget."""

from __future__ import annotations

import json
from typing import Annotated

import typer

from etsearch.cli import _common as ui
from etsearch.cli._common import SetOption, app, load, stage_progress


@app.command()
def oracle(
    file: Annotated[str, typer.Argument(help="Scenario YAML file.")],
    seed: Annotated[
        int | None, typer.Option("--seed", help="Override the scenario's seed (start node).")
    ] = None,
    set_: SetOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
) -> None:
    """With the true N map and the energy graph known: the best node within the budget.

    The cheapest multi-hop path from the seed's start node to the node of lowest true N whose
    energy is within E_bound: oracle_N, oracle_node, oracle_path, oracle_energy_J. The energy
    matrix is read from the cache or computed once (minutes on the paper's grid).

    Example: etsearch oracle scenarios/paper_fig22.yaml --json
    """
    from etsearch.dynamics.energy_rows import checked_cache_dir
    from etsearch.search.oracle import scenario_oracle

    scenario = load(file, set_, seed)
    with stage_progress() as progress:
        result = scenario_oracle(
            scenario,
            cache_dir=checked_cache_dir(),
            progress=lambda d, n: progress("energy", d, n),
        ).to_dict()
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    for key, value in result.items():
        ui.console.print(f"{key}: {value}")
