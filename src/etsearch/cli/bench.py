"""``etsearch bench ...``: every benchmark command, each printing its figures (JSON with --json)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, cast

import typer

from etsearch.choices import Backend, Executor
from etsearch.cli import _common as ui
from etsearch.cli._common import (
    AddressOption,
    ExecutorOption,
    JsonOption,
    SetOption,
    bench_app,
    choice_option,
    default_scenario,
    load,
    print_figures,
    stage_progress,
    write_json_atomic,
)
from etsearch.files import atomic_write_text, check_output_dir


@bench_app.command("energy")
def bench_energy_cmd(
    file: Annotated[str | None, typer.Argument(help="Scenario (default: paper.yaml).")] = None,
    targets: Annotated[int, typer.Option("--targets", help="Moves in the row.")] = 2000,
    repeats: Annotated[int, typer.Option("--repeats", help="Timing repeats.")] = 5,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Time one energy row of 2 000 targets against batched inverse dynamics alone.

    Example: etsearch bench energy --targets 500 --json
    """
    from etsearch.bench.runs import bench_energy

    scenario = load(file or str(default_scenario()), set_)
    with stage_progress() as update:
        result = bench_energy(
            scenario,
            targets=targets,
            repeats=repeats,
            progress=lambda done, total: update("energy row: timed steps", done, total),
        )
    print_figures(result.to_dict(), as_json)


@bench_app.command("sim")
def bench_sim_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario (default: paper_fig22.yaml).")
    ] = None,
    moves: Annotated[int, typer.Option("--moves", help="Simulated moves.")] = 20,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Wall time of one simulated move and the real-time factor of the MuJoCo cell.

    Example: etsearch bench sim --moves 5 --json
    """
    from etsearch.assets import scenario_path
    from etsearch.bench.runs import bench_sim

    scenario = load(file or str(scenario_path("paper_fig22")), set_)
    with stage_progress() as update:
        result = bench_sim(
            scenario, moves=moves, progress=lambda done, total: update("moves", done, total)
        )
    print_figures(result.to_dict(), as_json)


@bench_app.command("plant")
def bench_plant_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Scenario (default: paper_fig22.yaml).")
    ] = None,
    moves: Annotated[int, typer.Option("--moves", help="Random moves per plant.")] = 100,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Validate the simulated plant: measured energy, nominal and under each mismatch preset.

    Exit code 1 when a case fails its check (docs/cell.md, "Measured energy").

    Example: etsearch bench plant --moves 20 --json
    """
    from rich.table import Table

    from etsearch.assets import scenario_path
    from etsearch.bench.plant import bench_plant

    scenario = load(file or str(scenario_path("paper_fig22")), set_)
    with stage_progress() as update:
        timed = bench_plant(
            scenario,
            moves=moves,
            progress=lambda done, total: update("simulated moves, all plants", done, total),
        )
    result, figures = timed.result, timed.to_dict()
    if as_json:
        typer.echo(json.dumps(figures, indent=2))
    else:
        table = Table(title=f"measured energy over {moves} moves ({result.scenario})")
        for col in ("plant", "measured/model", "measured shift", "predicted shift", "check"):
            table.add_column(col)
        for case in (c.to_dict() for c in result.cases):
            r, m, p = (
                cast(dict[str, float], case[key])
                for key in ("ratio", "measured_shift", "predicted_shift")
            )
            table.add_row(
                str(case["name"]),
                f"{r['median']:.4f} ({r['p05']:.4f}-{r['p95']:.4f})",
                f"{m['median']:.4f} ({m['p05']:.4f}-{m['p95']:.4f})",
                f"{p['median']:.4f} ({p['p05']:.4f}-{p['p95']:.4f})",
                "pass" if case["passed"] else "FAIL",
            )
        ui.console.print(table)
        ui.console.print(f"wall {figures['wall_s']:.1f} s, CPU {figures['cpu_s']:.1f} s")
    if not result.passed:
        raise typer.Exit(1)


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
    """Time the same run with and without --record in one process; print the ratio.

    Example: etsearch bench record --repeats 2 --json
    """
    from etsearch.assets import scenario_path
    from etsearch.bench.record import bench_record
    from etsearch.dynamics.energy_rows import checked_cache_dir

    scenario = load(file or str(scenario_path("paper_fig22")), set_)
    with stage_progress() as update:
        result = bench_record(
            scenario,
            repeats=repeats,
            backend=backend,
            cache_dir=checked_cache_dir() if cache else None,
            progress=lambda done, total: update("timed runs", done, total),
        )
    print_figures(result.to_dict(), as_json)


@bench_app.command("policies")
def bench_policies_cmd(
    suite: Annotated[
        str, typer.Argument(help="Suite YAML file, or a bundled name (policy_suite).")
    ],
    seeds: Annotated[
        int | None, typer.Option("--seeds", min=1, max=10_000, help="Seeds per cell.")
    ] = None,
    workers: Annotated[int | None, typer.Option("--workers", help="Worker processes.")] = None,
    executor: ExecutorOption = Executor.LOCAL,
    address: AddressOption = None,
    out: Annotated[Path | None, typer.Option("--out", help="Output folder.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON to stdout.")] = False,
) -> None:
    """Run every policy on every scenario of a suite; mean and 95 % interval per metric.

    Example: etsearch bench policies scenarios/policy_suite.yaml --seeds 5 --workers 2
    """
    from etsearch.bench.policies import bench_policies
    from etsearch.experiments.policy_benchmark import load_suite, policies_table_markdown

    folder = out or Path("runs") / "bench" / load_suite(suite)[0].name
    check_output_dir(folder, "--out")
    with stage_progress() as progress:
        result = bench_policies(
            suite,
            seeds=seeds,
            workers=workers,
            executor=executor,
            address=address,
            progress=progress,
        ).to_dict()
    write_json_atomic(folder / "policies.json", result)
    table = policies_table_markdown(result)
    atomic_write_text(folder / "policies.md", table)
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        ui.console.print(table)
    ui.err_console.print(
        f"wrote {folder / 'policies.json'} and {folder / 'policies.md'} "
        f"(wall {result['wall_s']:.0f} s, CPU {result['cpu_s']:.0f} s)"
    )


@bench_app.command("invariants")
def bench_invariants_cmd(
    runs: Annotated[int, typer.Option("--runs", min=1, help="Random configurations.")] = 100,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the configurations.")] = 0,
    reruns: Annotated[
        int | None,
        typer.Option(
            "--reruns", min=0, help="Runs repeated in a fresh process (default: 1 in 20, <= 50)."
        ),
    ] = None,
    as_json: JsonOption = False,
) -> None:
    """Budget, return, crash and determinism checks over N random configurations.

    Example: etsearch bench invariants --runs 50 --json
    """
    from etsearch.bench.invariants import bench_invariants

    with stage_progress() as progress:
        report = bench_invariants(runs, seed=seed, reruns=reruns, progress=progress).to_dict()
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    keys = ("runs", "budget_violations", "return_violations", "crashes", "nondeterministic")
    print_figures({k: report[k] for k in (*keys, "reruns", "runs_per_s", "wall_s")}, False)
    for name, counts in report["by_policy"].items():
        ui.console.print(f"  {name}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))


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
    """Median time of one policy decision, and the wall time of one run.

    Example: etsearch bench search --decisions 20 --json
    """
    from etsearch.assets import scenario_path
    from etsearch.bench.runs import bench_search

    scenario = load(file or str(scenario_path("paper_fig22")), set_)
    labels = {"run": "one run: % of the budget spent", "decisions": "timed decisions"}
    with stage_progress() as update:
        result = bench_search(
            scenario,
            explored=explored,
            decisions=decisions,
            progress=lambda stage, done, total: update(labels[stage], done, total),
        )
    print_figures(result.to_dict(), as_json)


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
    """Accuracy (renders, skimage.data) and 1080p speed of every noise estimator; targets.

    Example: etsearch bench noise --quick --json
    """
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


@bench_app.command("views")
def bench_views_cmd(
    file: Annotated[
        str | None, typer.Argument(help="Pose scenario (default: paper_pose.yaml).")
    ] = None,
    positions: Annotated[
        int,
        typer.Option("--positions", min=2, help="Positions where every orientation is measured."),
    ] = 30,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Each orientation's precision and σ̂ against looking down, and the view terms' prediction.

    Renders every pose at the positions in the MuJoCo cell (the frame check off, the objective
    precision) and prints, per orientation, the ratio to the same position's down measurement
    and the analytic view factor at depth exponents 0, 1 and 2.

    Example: etsearch bench views paper_pose --positions 30 --json
    """
    from etsearch.experiments.view_calibration import view_calibration

    with stage_progress() as update:
        result = view_calibration(
            file or "paper_pose",
            list(set_ or []),
            positions,
            progress=lambda done, total: update("positions", done, total),
        )
    print_figures(result.to_dict(), as_json)


@bench_app.command("run")
def bench_run_cmd(
    file: Annotated[
        str,
        typer.Argument(help="Scenario path or bundled name (default: paper, README command 1)."),
    ] = "paper",
    set_: SetOption = None,
    beside_load: Annotated[
        bool,
        typer.Option(
            "--load/--no-load",
            help="Also time the warm run beside a 2-thread job (warm_loaded_s; default on).",
        ),
    ] = True,
    as_json: JsonOption = False,
) -> None:
    """Time `etsearch run FILE` from an empty cache and again warm, stage by stage.

    Prints cold_s, warm_s, cpu_s and stages (setup, energy, moves, render, sensor, estimate,
    observe, truth, plots; wall and CPU seconds each), the CPU time of `etsearch --help`, and
    peak_rss_mb, the largest child's maximum resident set in MB; then the warm run on one forced
    thread and once more as it is (thread_ratio), and beside a 2-thread job (warm_loaded_s,
    warm_loaded_cpu_s). The runs
    write into a temporary folder and a temporary cache, never into the checkout.

    Example: etsearch bench run paper --json
    """
    from etsearch.bench.run_job import bench_run

    load(file, set_)  # a bad scenario fails here, in one line, before minutes of work
    with stage_progress() as update:
        started = [0]

        def next_command(label: str) -> None:
            # Called as each timed command (cold run, warm run, loaded run, --help) starts:
            # the bar counts those finished; its ETA assumes the warm run costs the cold one's.
            update(label_all, started[0], total)
            started[0] += 1

        total = 4 if beside_load else 3
        label_all = "timed commands (cold run, warm run, --help)"
        if beside_load:
            label_all = "timed commands (cold, warm, loaded, --help)"
        result = bench_run(file, set_ or (), progress=next_command, load=beside_load)
        update(label_all, total, total)
    print_figures(result.to_dict(), as_json)


@bench_app.command("render")
def bench_render_cmd(
    file: Annotated[
        str, typer.Argument(help="Scenario path or bundled name (default: cell_lighting).")
    ] = "cell_lighting",
    every: Annotated[
        int, typer.Option("--every", help="Measure every K-th realistic node (default 1: all).")
    ] = 1,
    variant: Annotated[
        list[str] | None,
        typer.Option(
            "--variant",
            metavar="<name>",
            help="Only this variant; repeat the option for several. The default is always run.",
        ),
    ] = None,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Rendering choices measured: each variant's cost and its effect on the σ_true ranking.

    Variants: the previous default (the estimator's frame whole, 1024² shadow maps), floor
    reflection off, shadow maps of 256², 1024² and 2048², the estimator's frame at full and
    quarter resolution, the pinhole frames (no lens), no fixed pattern, and neither (the cost of
    the lens and the sensor's pattern). Each takes the loop's measurement at the same nodes with
    the same noise and is compared with the scenario as it is: render and measurement CPU per
    node, Spearman ρ of σ_true and σ̂ against the default's σ_true, the nodes whose true N
    changed, and whether the least-σ node is the same (adoptable: ρ ≥ 0.99 and the same node).

    Example: etsearch bench render cell_lighting --every 4 --json
    """
    from etsearch.bench.render import bench_render

    load(file, set_)
    with stage_progress() as update:
        result = bench_render(
            file,
            set_ or (),
            every=every,
            variants=variant,
            progress=lambda _label, done, total: update("rounds of render variants", done, total),
        )
    print_figures(result.to_dict(), as_json)
