"""Figures 2–4 of the paper drawn from a denoising comparison (:mod:`etsearch.vision.denoise`).

Headless: every figure is drawn on matplotlib's Agg canvas, pyplot's global state is untouched.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from etsearch.files import atomic_write_bytes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from etsearch.vision.denoise import DenoiseResult

__all__ = ["plot_images", "plot_spectra_averaging", "plot_spectra_methods", "write_figures"]


def _new_figure(width_in: float, height_in: float) -> Figure:
    """A figure on the Agg canvas (headless; pyplot's global state is not touched)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def plot_images(result: DenoiseResult) -> Figure:
    """Figure 2: the clean image, the noisy frame and the denoised images.

    Args:
        result: A :func:`compare_denoising` result.

    Returns:
        The figure (2×3 panels, pixel axes), titles with PSNR [dB] and SSIM.
    """
    largest = f"average_{result.n_frames[-1]}"
    names = ["noisy", "gaussian", "wavelet_bayes", "wavelet_visu", largest]
    fig = _new_figure(9.0, 6.4)
    axes = fig.subplots(2, 3, sharex=True, sharey=True)
    panels = [("original", result.original, None)] + [
        (result.methods[n].label, result.methods[n].image, result.methods[n]) for n in names
    ]
    for ax, (title, img, m) in zip(axes.ravel(), panels, strict=True):
        ax.imshow(img, cmap="gray", vmin=0.0, vmax=1.0, interpolation="antialiased")
        if m is not None:
            title = f"{title}\nPSNR {m.psnr_db:.1f} dB, SSIM {m.ssim:.3f}"
        ax.set_title(title, fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("x [px]")
    for ax in axes[:, 0]:
        ax.set_ylabel("y [px]")
    fig.suptitle(
        f"{result.image_name}: white Gaussian noise at {result.snr_db:g} dB SNR "
        f"(σ = {result.sigma:.3f} of full scale)",
        fontsize=10,
    )
    return fig


def _spectra(result: DenoiseResult, names: Sequence[str], title: str) -> Figure:
    fig = _new_figure(6.4, 4.4)
    ax = fig.subplots()
    for name in names:
        m = result.methods[name]
        ax.semilogy(result.frequency, m.power, lw=1.0, label=m.label)
    ax.semilogy(result.frequency, result.original_power, "k--", lw=1.0, zorder=5, label="original")
    lo, hi = result.hf_band
    ax.axvspan(lo, min(hi, 0.5), color="0.9", zorder=0, label="HF band of the ratios")
    ax.set_xlim(0.0, 0.5)
    ax.set_xlabel("spatial frequency [cycles/pixel]")
    ax.set_ylabel("radially averaged power [(full scale)²]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="major", lw=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_spectra_averaging(result: DenoiseResult) -> Figure:
    """Figure 3: radially averaged power spectra of the averages of N frames.

    Args:
        result: A :func:`compare_denoising` result.

    Returns:
        The figure: original, noisy and every average, power on a log axis.
    """
    names = ["noisy"] + [f"average_{n}" for n in result.n_frames]
    return _spectra(result, names, "Image averaging: power spectra against N")


def plot_spectra_methods(result: DenoiseResult) -> Figure:
    """Figure 4: radially averaged power spectra of the three kinds of denoising.

    Args:
        result: A :func:`compare_denoising` result.

    Returns:
        The figure: original, noisy, Gaussian filter, both wavelet filters and the largest
        average, power on a log axis.
    """
    names = ["noisy", "gaussian", "wavelet_bayes", "wavelet_visu", f"average_{result.n_frames[-1]}"]
    return _spectra(result, names, "Denoising methods: power spectra")


def _save_grey_png(fig: Figure, path: Path, dpi: int) -> None:
    """Save an all-grey figure as an 8-bit greyscale PNG (a third of the RGB file's size)."""
    from PIL import Image

    fig.set_dpi(dpi)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
    encoded = io.BytesIO()
    Image.fromarray(rgba[..., :3]).convert("L").save(encoded, format="PNG", optimize=True)
    atomic_write_bytes(path, encoded.getvalue())


def write_figures(result: DenoiseResult, out_dir: str | Path, *, dpi: int = 80) -> dict[str, Path]:
    """Write Figures 2–4 as PNG files.

    Args:
        result: A :func:`compare_denoising` result.
        out_dir: Folder, created if missing.
        dpi: Resolution, in [dots/inch]; the default keeps each file well under 200 kB.

    Returns:
        ``{"figure2": path, "figure3": path, "figure4": path}``: ``fig2_images.png``,
        ``fig3_averaging_spectra.png`` and ``fig4_methods_spectra.png`` in ``out_dir``.
    """
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    for key, filename, draw in (
        ("figure2", "fig2_images.png", plot_images),
        ("figure3", "fig3_averaging_spectra.png", plot_spectra_averaging),
        ("figure4", "fig4_methods_spectra.png", plot_spectra_methods),
    ):
        path = folder / filename
        fig = draw(result)
        if key == "figure2":
            _save_grey_png(fig, path, dpi)
        else:
            encoded = io.BytesIO()
            fig.savefig(encoded, format="png", dpi=dpi)
            atomic_write_bytes(path, encoded.getvalue())
        written[key] = path
    return written
