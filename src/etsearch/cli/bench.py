"""``etsearch bench ...``: every benchmark command, each printing its figures (JSON with --json)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from etsearch.choices import Backend, Executor
from etsearch.cli import _common as ui
from etsearch.cli._common import (
    JsonOption,
    SetOption,
    bench_app,
    choice_option,
    default_scenario,
    load,
    print_figures,
    stage_progress,
    status,
    write_json_atomic,
)


@bench_app.command("energy")
def bench_energy_cmd(
    file: Annotated[str | None, typer.Argument(help="Scenario (default: paper.yaml).")] = None,
    targets: Annotated[int, typer.Option("--targets", help="Moves in the row.")] = 2000,
    repeats: Annotated[int, typer.Option("--repeats", help="Timing repeats.")] = 5,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Time one energy row of 2 000 targets against batched inverse dynamics alone."""
    from etsearch.bench.runs import bench_energy

    with status("benchmarking the energy row"):
        scenario = load(file or str(default_scenario()), set_)
        result = bench_energy(scenario, targets=targets, repeats=repeats)
    print_figures(result, as_json)


@bench_app.command("sim")
def bench_sim_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario (default: paper_fig22.yaml).")
    ] = None,
    moves: Annotated[int, typer.Option("--moves", help="Simulated moves.")] = 20,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Wall time of one simulated move and the real-time factor of the MuJoCo cell."""
    from etsearch.assets import scenario_path
    from etsearch.bench.runs import bench_sim

    with status("benchmarking the simulated moves"):
        result = bench_sim(load(file or str(scenario_path("paper_fig22")), set_), moves=moves)
    print_figures(result, as_json)


@bench_app.command("record")
def bench_record_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario (default: paper_fig22.yaml).")
    ] = None,
    repeats: Annotated[int, typer.Option("--repeats", help="Timed runs of each kind.")] = 3,
    backend: Annotated[
        Backend, choice_option(Backend, "--backend", help="analytic or mujoco.")
    ] = Backend.ANALYTIC,
    cache: Annotated[
        bool,
        typer.Option(
            "--cache/--no-cache",
            help="Read a cached energy matrix as etsearch run does (--no-cache: rows computed "
            "during each run).",
        ),
    ] = True,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Time the same run with and without --record in one process; print the ratio."""
    from etsearch.assets import scenario_path
    from etsearch.dynamics.energy_rows import default_cache_dir
    from etsearch.viz.recording import bench_record

    with status("benchmarking the recording"):
        result = bench_record(
            load(file or str(scenario_path("paper_fig22")), set_),
            repeats=repeats,
            backend=backend,
            cache_dir=default_cache_dir() if cache else None,
        )
    print_figures(result, as_json)


@bench_app.command("policies")
def bench_policies_cmd(
    suite: Annotated[str, typer.Argument(help="Suite YAML file (scenarios/policy_suite.yaml).")],
    seeds: Annotated[int | None, typer.Option("--seeds", help="Seeds per cell.")] = None,
    workers: Annotated[int | None, typer.Option("--workers", help="Worker processes.")] = None,
    executor: Annotated[
        Executor, choice_option(Executor, "--executor", help="local or ray.")
    ] = Executor.LOCAL,
    address: Annotated[str | None, typer.Option("--address", help="Ray cluster address.")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Output folder.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON to stdout.")] = False,
) -> None:
    """Run every policy on every scenario of a suite; mean and 95 % interval per metric."""
    from etsearch.experiments.policy_benchmark import bench_policies, policies_table_markdown

    with stage_progress() as progress:
        result = bench_policies(
            suite,
            seeds=seeds,
            workers=workers,
            executor=executor,
            address=address,
            progress=progress,
        )
    folder = out or Path("runs") / "bench" / result["suite"]
    write_json_atomic(folder / "policies.json", result)
    table = policies_table_markdown(result)
    (folder / "policies.md").write_text(table, encoding="utf-8")
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        ui.console.print(table)
    ui.err_console.print(
        f"wrote {folder / 'policies.json'} and {folder / 'policies.md'} "
        f"(wall {result['wall_s']:.0f} s, CPU {result['cpu_s']:.0f} s)"
    )


@bench_app.command("search")
def bench_search_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario for run_s (default: paper_fig22.yaml).")
    ] = None,
    explored: Annotated[int, typer.Option("--explored", help="Explored nodes.")] = 50,
    decisions: Annotated[int, typer.Option("--decisions", help="Timed decisions.")] = 50,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Median time of one policy decision, and the wall time of one run."""
    from etsearch.assets import scenario_path
    from etsearch.bench.runs import bench_search

    with status("benchmarking the search"):
        result = bench_search(
            load(file or str(scenario_path("paper_fig22")), set_),
            explored=explored,
            decisions=decisions,
        )
    print_figures(result, as_json)


@bench_app.command("noise")
def bench_noise_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario of the renders (default: paper.yaml).")
    ] = None,
    quick: Annotated[
        bool, typer.Option("--quick", help="One render, three skimage images, one seed.")
    ] = False,
    seeds: Annotated[
        int | None, typer.Option("--seeds", help="Noise draws per image and σ (default 10).")
    ] = None,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Accuracy (renders, skimage.data) and 1080p speed of every noise estimator; targets."""
    from etsearch.bench.noise import bench_noise, noise_table_markdown

    scenario = load(file or str(default_scenario()), set_)
    with stage_progress() as progress:
        result = bench_noise(
            seeds=seeds, quick=quick, scenario=scenario, progress=progress
        ).to_dict()
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        ui.console.print(noise_table_markdown(result), markup=False)
