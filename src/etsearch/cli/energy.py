"""``etsearch energy``: the motor energy of one move, Table 1 and the drive-train checks."""

from __future__ import annotations

import json
from typing import Annotated

import numpy as np
import typer

from etsearch.choices import Executor, Gravity, MotorModel, MotorPreset, RobotModel
from etsearch.cli import _common as ui
from etsearch.cli._common import (
    AddressOption,
    ExecutorOption,
    JsonOption,
    SetOption,
    choice_option,
    default_scenario,
    energy_app,
    load,
    strict_json,
)
from etsearch.cli.reports import (
    drive_train_table,
    move_report,
    move_rows,
    quantity_table,
    table1_table,
)
from etsearch.errors import ArgumentError, UnreachableError

#: ``--scenario FILE`` of the commands that read only the motor parameters from a scenario.
MotorsScenarioOption = Annotated[
    str | None, typer.Option("--scenario", help="Take the motor parameters from this file.")
]

_MODEL_HELP = "Motor model: physical (consistent, default) or paper (eqs. 27-28 as printed)."


@energy_app.callback()
def energy(
    ctx: typer.Context,
    from_: Annotated[
        tuple[float, float, float] | None,
        typer.Option("--from", help="Start: optical centre X Y Z in [m], camera arm base frame."),
    ] = None,
    to: Annotated[
        tuple[float, float, float] | None,
        typer.Option("--to", help="End: optical centre X Y Z in [m]."),
    ] = None,
    tau_delay: Annotated[
        float | None,
        typer.Option(
            "--tau-delay",
            help="Delay constant τ_delay in [s] of the paper's delayed step (implies "
            "energy.reference=delayed_step).",
        ),
    ] = None,
    model: Annotated[
        MotorModel | None, choice_option(MotorModel, "--model", help=_MODEL_HELP)
    ] = None,
    gravity: Annotated[
        Gravity | None, choice_option(Gravity, "--gravity", help="full (default) or balanced.")
    ] = None,
    scenario: Annotated[
        str | None, typer.Option("--scenario", help="Take the energy section from this file.")
    ] = None,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Motor energy (section 4.4): one move from --from to --to (camera down), or a subcommand.

    Example: etsearch energy --from -0.30 0.05 1.20 --to -0.45 0.45 1.20 --json
    """
    if ctx.invoked_subcommand is not None:
        return
    if from_ is None or to is None:
        raise typer.BadParameter("give both --from X Y Z and --to X Y Z", param_hint="--from/--to")
    for option, point in (("--from", from_), ("--to", to)):
        if not np.isfinite(np.asarray(point, dtype=float)).all():
            raise ArgumentError(
                f"{option} {' '.join(str(v) for v in point)}: coordinates must be finite "
                "numbers in [m]"
            )

    items = list(set_ or [])
    if tau_delay is not None:  # τ_delay belongs to the paper's delayed step
        items += [f"energy.tau_delay={tau_delay}", "energy.reference=delayed_step"]
    if model is not None:
        items.append(f"energy.motor_model={model}")
    if gravity is not None:
        items.append(f"energy.gravity={gravity}")
    base = scenario or str(default_scenario())
    sc = load(base, items)
    points = np.array([from_, to], dtype=float)
    q = sc.cell().looking_down(points)
    for point, row in zip((from_, to), q, strict=True):
        if not np.isfinite(row).all():
            raise UnreachableError(
                f"optical centre {list(point)} m: no IK solution inside the joint limits "
                "with the camera facing down"
            )
    move = sc.energy_model().move(q[0], q[1])
    report = move_report(from_, to, sc, move)
    if as_json:
        typer.echo(strict_json(report.to_dict(), "energy --json"))  # never NaN, which is not JSON
        return
    table = quantity_table("one move", move_rows(move))
    ui.console.print(table)


@energy_app.command("table1")
def energy_table1(
    model: Annotated[
        MotorModel, choice_option(MotorModel, "--model", help=_MODEL_HELP)
    ] = MotorModel.PHYSICAL,
    gravity: Annotated[
        Gravity,
        choice_option(Gravity, "--gravity", help="balanced (default, as the paper) or full."),
    ] = Gravity.BALANCED,
    tau_in: Annotated[float, typer.Option("--tau-in", help="τ_in in [s].")] = 0.01,
    band: Annotated[float, typer.Option("--band", help="Settling band (fraction).")] = 0.03,
    regeneration: Annotated[bool, typer.Option("--regeneration", help="Count regen.")] = False,
    preset: Annotated[
        MotorPreset | None,
        choice_option(
            MotorPreset,
            "--preset",
            help="Drive train (default: table_a4, the paper's; the scenario's with --scenario).",
        ),
    ] = None,
    scenario: MotorsScenarioOption = None,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Reproduce Table 1: energy and settling time of the paper's move against τ_delay.

    Example: etsearch energy table1 --gravity full --json
    """
    from etsearch.experiments.table1 import TABLE1_SETTINGS, table1

    motors = None
    accounting: dict[str, object] = {}  # the paper's, unless a scenario says otherwise
    preset_name = str(MotorPreset.TABLE_A4)
    items = [*(set_ or []), *([f"energy.motors.preset={preset}"] if preset is not None else [])]
    if scenario is not None or items:
        loaded = load(scenario or str(default_scenario()), items)
        if loaded.robot.model is not RobotModel.IRB4600:
            raise ArgumentError(
                f"--scenario: robot.model {str(loaded.robot.model)!r}; Table 1 is the paper's "
                "move of the IRB 4600 (use a scenario of robot.model irb4600)"
            )
        motors_section = loaded.energy.motors
        motors, preset_name = motors_section.parameters(), str(motors_section.preset)
        fields = ("accounting", "bus", "gear_losses", "standstill", "settle_s")
        accounting = {k: getattr(loaded.energy, k) for k in fields}
        accounting["frame_rate_hz"] = loaded.energy_settings().frame_rate_hz
    settings = TABLE1_SETTINGS.with_overrides(
        **accounting,
        motor_model=model,
        gravity=gravity,
        tau_in=tau_in,
        settling_band=band,
        regeneration=regeneration,
    )
    result = table1(settings, motors=motors)
    if as_json:
        typer.echo(json.dumps(result.to_dict() | {"preset": preset_name}, indent=2))
        return
    title = f"Table 1 ({preset_name}, {model} model, gravity {gravity}, τ_in = {tau_in} s)"
    table = table1_table(result, title)
    ui.console.print(table)
    if result.optimal_tau_delay is not None:
        ui.console.print(
            f"energy-optimal τ_delay = {result.optimal_tau_delay:.3f} s "
            f"(E = {result.optimal_energy_J:.4g} J)"
        )


@energy_app.command("drive-train")
def energy_drive_train(
    preset: Annotated[
        MotorPreset | None,
        choice_option(MotorPreset, "--preset", help="Motor preset (default: the scenario's)."),
    ] = None,
    payload: Annotated[
        float | None,
        typer.Option(
            "--payload",
            help="Point payload at the flange in [kg] (default: the arm's rated payload, "
            "45 kg on the IRB 4600).",
        ),
    ] = None,
    scenario: MotorsScenarioOption = None,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Check a drive train: axis speed, holding torque and current, reflected inertia.

    Example: etsearch energy drive-train --preset irb4600 --payload 20
    """
    from etsearch.robot.arms import arm_spec

    items = ([f"energy.motors.preset={preset}"] if preset is not None else []) + list(set_ or [])
    sc = load(scenario or str(default_scenario()), items)
    robot = str(sc.robot.model)
    payload = arm_spec(robot).payload_kg if payload is None else payload
    check = sc.check_drive_train(payload)
    if as_json:
        typer.echo(json.dumps(check.to_dict(), indent=2, allow_nan=False))
        return
    name = sc.energy.motors.preset
    title = f"drive train {name}, {payload:g} kg payload"
    ui.console.print(drive_train_table(check, title))
    motors = check.motors
    if all(np.isinf(getattr(motors, k)).all() for k in ("T_peak", "T_rated", "I_peak", "n_max")):
        ui.console.print(f"{name}: no rating, so the checks (a)-(c) pass trivially")
    elif check.passed:
        ui.console.print(f"{name}: passes the checks (a)-(c)")
    else:
        weak = ", ".join(str(j) for j in check.cannot_hold) or "none"
        ui.console.print(
            f"{name}: fails the checks (a)-(c); joints that cannot hold the arm: {weak}"
        )


@energy_app.command("matrix")
def energy_matrix(
    scenario: Annotated[
        str | None,
        typer.Option("--scenario", help="Scenario file or bundled name (default: paper)."),
    ] = None,
    executor: ExecutorOption = Executor.LOCAL,
    address: AddressOption = None,
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="Parallel chunks (1: in this process).")
    ] = 1,
    chunk_rows: Annotated[
        int, typer.Option("--chunk-rows", min=1, help="Rows per chunk (one cache file each).")
    ] = 64,  # energy_rows.DEFAULT_CHUNK_ROWS (not imported here: `etsearch --help` stays light)
    max_chunks: Annotated[
        int | None,
        typer.Option("--max-chunks", min=1, help="Compute at most this many chunks now."),
    ] = None,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Fill the cache with a scenario's whole energy matrix, in chunks on an executor.

    Rows already cached are kept; the missing ones are split into chunks that run in this
    process, on a process pool (--workers N) or on Ray (--executor ray [--address HOST:PORT]).
    Each chunk is written to the cache when it returns; the matrix is assembled at the end.

    Example: etsearch energy matrix --scenario paper_fig22 --workers 2 --max-chunks 2 --json
    """
    from etsearch.dynamics.energy_rows import checked_cache_dir
    from etsearch.experiments.energy_matrix import compute_matrix
    from etsearch.search.loop import setup_search

    if address is not None and executor != Executor.RAY:
        raise typer.BadParameter("only used with --executor ray", param_hint="--address")
    sc = load(scenario or str(default_scenario()), list(set_ or []))
    cache_dir = checked_cache_dir()
    setup = setup_search(sc, cache_dir=cache_dir)
    with ui.stage_progress() as progress:
        report = compute_matrix(
            setup.rows,
            cache_dir,
            executor=executor,
            workers=workers,
            address=address,
            chunk_rows=chunk_rows,
            max_chunks=max_chunks,
            progress=lambda done, total: progress("energy", done, total),
        )
    if as_json:
        typer.echo(json.dumps(report.to_dict(), indent=2))
        return
    state = (
        f"assembled in {report.matrix_file}"
        if report.complete
        else f"{report.chunks_total - report.chunks_computed} chunk(s) left for a later call"
    )
    ui.console.print(
        f"energy matrix {report.nodes} x {report.nodes} ({report.key}): {report.rows_cached} "
        f"rows were cached, {report.chunks_computed} chunk(s) of up to {report.chunk_rows} rows "
        f"computed ({report.cpu_s:.1f} s CPU in the workers, {report.wall_s:.1f} s wall, worker "
        f"peak {report.worker_peak_rss_bytes / 2**20:.0f} MiB); {state}"
    )
