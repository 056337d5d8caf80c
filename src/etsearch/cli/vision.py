"""Frames and noise: ``etsearch denoise``, ``truth``, ``average``, ``precision``, ``estimate``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.table import Table

from etsearch.choices import Channel, EstimatorName, Eye, NoiseSource
from etsearch.cli import _common as ui
from etsearch.cli._common import (
    JsonOption,
    ScenarioArgument,
    SetOption,
    app,
    choice_option,
    load,
    stage_progress,
    status,
    write_json_atomic,
)
from etsearch.cli.reports import quantity_table, truth_rows
from etsearch.errors import ArgumentError
from etsearch.files import check_output_dir

if TYPE_CHECKING:
    from etsearch.experiments.precision import PrecisionResult


@app.command()
def denoise(
    image: Annotated[
        str | None,
        typer.Argument(
            metavar="IMAGE",
            help="Image file, read as grey by OpenCV (default: skimage.data.camera).",
        ),
    ] = None,
    snr_db: Annotated[
        float,
        typer.Option("--snr-db", help="SNR in [dB], 10·log10(mean(x²)/σ²), from -20 to 60."),
    ] = 5.0,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/denoise"),
    seed: Annotated[int, typer.Option("--seed", help="Seed of the noise.")] = 0,
) -> None:
    """Section 2: filters against averaging N frames; write Figures 2-4 and OUT/denoise.json.

    Example: etsearch denoise --snr-db 10 --out runs/denoise
    """
    from etsearch.vision.denoise import compare_denoising, load_image, write_figures

    pixels = load_image(image) if image is not None else None
    check_output_dir(out, "--out")
    with stage_progress() as update:
        result = compare_denoising(
            pixels,
            snr_db=snr_db,
            seed=seed,
            image_name=image,
            progress=lambda done, total: update("averaging frames", done, total),
        )
    write_json_atomic(out / "denoise.json", result.to_dict())
    figures = write_figures(result, out)
    table = Table(title=f"denoising {result.image_name} at {snr_db:g} dB (σ = {result.sigma:.4f})")
    for col in ("method", "PSNR \\[dB]", "SSIM", "HF power ratio", "HF transfer"):
        table.add_column(col, justify="left" if col == "method" else "right")
    for m in result.methods.values():
        ratios = (f"{v:.3f}" for v in (m.ssim, m.hf_power_ratio, m.hf_transfer))
        table.add_row(m.label, f"{m.psnr_db:.2f}", *ratios)
    ui.console.print(table)
    ui.err_console.print(
        f"wrote {out / 'denoise.json'} and {', '.join(p.name for p in figures.values())}"
    )


@app.command()
def truth(
    file: ScenarioArgument,
    out: Annotated[
        Path | None, typer.Option("--out", help="Also write OUT/truth.npz and OUT/truth.json.")
    ] = None,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Render every realistic node once and give the true N map (cached on disk).

    Example: etsearch truth scenarios/cell_lighting.yaml --out runs/truth --json
    """
    from etsearch.dynamics.energy_rows import checked_cache_dir
    from etsearch.robot.space import camera_configurations
    from etsearch.search.loop import scenario_field
    from etsearch.sim.truth import compute_truth

    scenario = load(file, set_)
    if out is not None:
        check_output_dir(out, "--out")
    with status("building the node grid"):
        positions = scenario.nodes().realistic_positions
        q = camera_configurations(positions, camera=scenario.camera())
    field = scenario_field(scenario) if scenario.noise.source == NoiseSource.FIELD else None
    with stage_progress() as update:
        tm = compute_truth(
            scenario,
            positions,
            q,
            field=field,
            cache_dir=checked_cache_dir(),
            progress=lambda done, total: update("rendering the nodes", done, total),
        )
    report = tm.summary(scenario.space.grid_resolution).to_dict()
    report["scenario"] = scenario.name
    if out is not None:
        tm.save(out / "truth.npz")
        write_json_atomic(out / "truth.json", report)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    title = f"true N map: {scenario.name} ({report['source']})"
    table = quantity_table(title, truth_rows(report), escape_keys=True)
    ui.console.print(table)


@app.command()
def average(
    file: ScenarioArgument,
    node: Annotated[int, typer.Option("--node", help="Realistic node index.")] = 0,
    frames: Annotated[
        str, typer.Option("--frames", help="Comma-separated frame counts N to average.")
    ] = "1,4,16,64",
    eye: Annotated[Eye, choice_option(Eye, "--eye", help="left or right.")] = Eye.LEFT,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Average N frames at a node and check the achieved σ against σ/√N.

    Example: etsearch average scenarios/cell_lighting.yaml --node 3 --frames 1,4,16
    """
    from rich.markup import escape

    from etsearch.experiments.averaging import average_at_node

    scenario = load(file, set_)
    try:
        ns = [int(v) for v in frames.split(",") if v.strip()]
    except ValueError:
        raise ArgumentError(
            f"--frames {frames!r}: give comma-separated whole numbers, e.g. 1,4,16,64"
        ) from None
    with stage_progress() as update:
        result = average_at_node(
            scenario,
            node,
            ns,
            eye=eye,
            progress=lambda done, total: update("averaging frames", done, total),
        )
    report = result.to_dict()
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    table = Table(
        title=f"averaging at node {result.node} ({result.eye} eye, {result.channel}): "
        f"σ_true {result.sigma_true:.3f}, σ̂ {result.sigma_estimate:.3f} DN, "
        f"N needed {result.N_needed}"
    )
    for col in ("N", "σ/√N [DN]", "two_frame [DN]", "ratio", f"{result.estimator} [DN]"):
        table.add_column(escape(col), justify="right")
    for pt in result.points:
        table.add_row(
            str(pt.n),
            f"{pt.sigma_expected:.4f}",
            f"{pt.sigma_two_frame:.4f}",
            f"{pt.ratio:.4f}",
            f"{pt.sigma_estimate:.4f}",
        )
    ui.console.print(table)


@app.command()
def precision(
    file: ScenarioArgument,
    node: Annotated[int, typer.Option("--node", help="Realistic node index.")] = 0,
    frames: Annotated[
        str, typer.Option("--frames", help="Comma-separated frame counts N to average.")
    ] = "1,4,16,64",
    repeats: Annotated[
        int, typer.Option("--repeats", help="Independent captures per N (>= 2).")
    ] = 20,
    all_nodes: Annotated[
        bool,
        typer.Option(
            "--all-nodes",
            help="Instead: at every node, the precision_m [m] the paper's N = (σ/σ_target)² "
            "frames reach, and its spread over the nodes (OUT/premise.json).",
        ),
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Write OUT/precision.json and OUT/precision.png."),
    ] = None,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Precision at a node: spread of the marker's image centre [px] and 3D position [m] per N.

    Repeated independent captures of N averaged frames; each is detected in both eyes and
    triangulated with the Zed 2's intrinsics and baseline (Table A3). precision_m is the 3D RMS
    spread in [m]; the slope of log precision against log N is -0.5 when averaging works.

    Example: etsearch precision scenarios/cell_lighting.yaml --node 3 --frames 1,4,16 --json
    """
    from etsearch.experiments.precision import precision_at_node

    scenario = load(file, set_)
    ns = _frame_counts(frames)
    if out is not None:
        check_output_dir(out, "--out")
    if all_nodes:
        _premise(scenario, repeats, out, as_json)
        return
    with stage_progress() as update:
        result = precision_at_node(
            scenario,
            node,
            ns,
            repeats=repeats,
            progress=lambda done, total: update("averaging frames", done, total),
        )
    report = result.to_dict()
    report["scenario"] = scenario.name
    if out is not None:
        _write_precision(report, result.observable, out)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    if not result.observable:
        ui.console.print(f"node {result.node}: the marker is not observable ({result.reason})")
        return
    _print_precision(result)


def _frame_counts(frames: str) -> list[int]:
    """``--frames 1,4,16``: the frame counts N, as whole numbers."""
    try:
        return [int(v) for v in frames.split(",") if v.strip()]
    except ValueError:
        raise ArgumentError(
            f"--frames {frames!r}: give comma-separated whole numbers, e.g. 1,4,16,64"
        ) from None


def _write_precision(report: dict[str, Any], observable: bool, out: Path) -> None:
    """OUT/precision.json, and OUT/precision.png where the marker is observable."""
    write_json_atomic(out / "precision.json", report)
    if observable:
        from etsearch.viz.precision import plot_precision

        plot_precision(report, out / "precision.png")


def _print_precision(result: PrecisionResult) -> None:
    """The table of ``etsearch precision`` at one node and the log-log slopes."""
    from rich.markup import escape

    table = Table(
        title=f"precision at node {result.node}: depth {result.depth_m:.3f} m, "
        f"z²/(f·b) {result.depth_resolution_m_per_px * 1e3:.1f} mm/px, "
        f"disk {result.marker_area_px} px, clean error {result.error_clean_m * 1e3:.2f} mm, "
        f"N(σ_target) {result.N_sigma}"
    )
    cols = ("N", "detected", "centre L [px]", "centre R [px]", "precision [mm]")
    for col in (*cols, "depth [mm]", "predicted [mm]", "error [mm]", "bias [mm]"):
        table.add_column(escape(col), justify="right")
    for pt in result.points:
        table.add_row(
            str(pt.n),
            f"{pt.detected:.2f}",
            f"{pt.centre_spread_px['left']:.4f}",
            f"{pt.centre_spread_px['right']:.4f}",
            *(
                f"{1e3 * v:.3f}"
                for v in (
                    pt.precision_m,
                    pt.depth_spread_m,
                    pt.depth_predicted_m,
                    pt.marker_error_m,
                    pt.bias_m,
                )
            ),
        )
    ui.console.print(table)
    ui.console.print(
        f"log-log slope against N: precision {result.slope_precision:.3f}, "
        f"left centre {result.slope_centre:.3f} (ideal -0.5); accuracy floor (the fixed "
        f"pattern, no noise) {result.accuracy_floor_m * 1e3:.3f} mm"
    )


def _premise(scenario: Any, repeats: int, out: Path | None, as_json: bool) -> None:
    """``etsearch precision --all-nodes``: does a fixed σ_target give a fixed precision?"""
    from etsearch.experiments.precision import premise_over_nodes

    with stage_progress() as update:
        result = premise_over_nodes(
            scenario,
            repeats=repeats,
            progress=lambda done, total: update("measuring the nodes", done, total),
        )
    report = result.to_dict()
    if out is not None:
        write_json_atomic(out / "premise.json", report)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    ui.console.print(
        f"{result.scenario}: σ_target {result.sigma_target:g} DN gives a 3D precision of "
        f"{1e3 * result.precision_min_m:.2f} to {1e3 * result.precision_max_m:.2f} mm "
        f"(median {1e3 * result.precision_median_m:.2f} mm, ratio {result.precision_ratio:.2f}) "
        f"over {result.observable} of {len(result.nodes)} nodes where the marker is observable; "
        f"Spearman ρ with depth {result.spearman_depth:.2f}; ρ of N(precision "
        f"{1e3 * result.precision_target_m:g} mm) with N(σ) {result.spearman_N:.2f}; "
        f"clean marker error median {1e3 * result.median_clean_marker_error_m:.2f} mm; "
        f"σ_target infeasible at {len(result.infeasible_nodes)} nodes ({result.n_rule} rule)"
    )


@app.command()
def estimate(
    image: Annotated[
        str, typer.Argument(help="Image file: grey, BGR or BGRA, 8 or 16 bit (cv2.imread).")
    ],
    estimator: Annotated[
        EstimatorName,
        choice_option(
            EstimatorName,
            "--estimator",
            help="liu2013 (default), immerkaer, wavelet_mad, chen2015 or two_frame.",
        ),
    ] = EstimatorName.LIU2013,
    second: Annotated[
        str | None, typer.Option("--second", help="Second frame of the same pose (two_frame).")
    ] = None,
    channel: Annotated[
        Channel,
        choice_option(Channel, "--channel", help="grey (BT.709, default), red, green or blue."),
    ] = Channel.GREY,
    as_json: JsonOption = False,
) -> None:
    """Estimate the noise σ of one image, on the 0–255 scale (16-bit files too).

    Example: etsearch estimate frame.png --estimator immerkaer --channel green --json
    """
    from etsearch.errors import ImageError
    from etsearch.vision.noise import estimate_sigma, read_image

    first = read_image(image)
    other = read_image(second) if second is not None else None
    if other is not None and other.bit_depth != first.bit_depth:
        raise ImageError(f"--second is {other.bit_depth} bit, IMAGE is {first.bit_depth} bit")
    result = estimate_sigma(
        first.pixels,
        estimator,
        second=None if other is None else other.pixels,
        channel=channel,
    )
    report = result.to_dict()
    report["sigma"] = result.sigma / first.scale
    report.update(
        sigma_native=result.sigma,
        scale="0-255" if first.bit_depth == 8 else "0-255 (sigma_native: 0-65535)",
        bit_depth=first.bit_depth,
        layout=first.layout,
        shape=list(first.pixels.shape),
        file=str(first.path),
    )
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    patches = f", {result.patches} patches" if result.patches is not None else ""
    native = f" ({result.sigma:.4g} on the 16-bit scale)" if first.bit_depth == 16 else ""
    ui.console.print(
        f"{first.path}: σ = {report['sigma']:.4f} on 0–255{native} "
        f"({estimator}, {channel} channel{patches})"
    )
