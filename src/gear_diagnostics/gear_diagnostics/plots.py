"""PNG figures of an analysis (matplotlib, Agg backend); the core never imports this module.

- ``plot_spectrum``: normalised amplitude against frequency as in the paper's Figs. 10-13, mesh
  harmonics and detected sidebands marked;
- ``plot_esd_bars``: mean ESD bar chart as in Fig. 14, both Eq. 7 variants;
- ``plot_tsa``: synchronous average and residual of each wheel, the located tooth shaded;
- ``plot_overlay``: two runs' spectra on one axis (offline comparison).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_diagnostics.errors import DiagnosticsError

if TYPE_CHECKING:
    from gear_diagnostics.analysis import Analysis


def pyplot() -> Any:
    """matplotlib.pyplot on the headless Agg backend (PNG files, no display needed)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def _frequency_label(analysis: Analysis) -> str:
    """'frequency (Hz)', or at a varying speed what the Hz axis means (the mean speed)."""
    if not analysis.speed_varies:
        return 'frequency (Hz)'
    low, high = analysis.speed_range_hz
    return (f'frequency (Hz) at the mean pinion speed {analysis.pinion_rotation_hz:.4g} Hz '
            f'(the record ran {low:.4g}..{high:.4g} Hz: order = Hz / '
            f'{analysis.pinion_rotation_hz:.4g})')


def plot_spectrum(
    analysis: Analysis, path: str | Path, harmonic_range: tuple[float, float] = (0.0, 10.5)
) -> Path:
    """Normalised TE spectrum over a range of mesh harmonics, harmonics and sidebands marked."""
    plt = pyplot()
    spectrum = analysis.spectrum
    fm = analysis.mesh_frequency_hz
    freq = spectrum.frequency_hz
    keep = (freq >= harmonic_range[0] * fm) & (freq <= harmonic_range[1] * fm)
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(freq[keep], spectrum.normalised[keep], lw=0.7, color='k')
    f_r1 = analysis.pinion_rotation_hz
    for k, amp in enumerate(analysis.harmonic_amplitudes, start=1):
        if harmonic_range[0] <= k <= harmonic_range[1]:
            ax.plot(k * fm, amp, 'v', color='tab:red', ms=6)
            ax.annotate(f'H{k}', (k * fm, amp), textcoords='offset points', xytext=(0, 6),
                        ha='center', fontsize=8, color='tab:red')
    for interval in analysis.sidebands.values():
        orders = np.asarray(interval.orders)
        if orders.size:
            padded_bin = np.rint(orders * spectrum.record_revs * spectrum.pad_factor)
            amp = spectrum.normalised[padded_bin.astype(np.int64)]
            hz = orders * f_r1
            inside = (hz >= harmonic_range[0] * fm) & (hz <= harmonic_range[1] * fm)
            ax.plot(hz[inside], amp[inside], 'o', mfc='none', color='tab:blue', ms=4)
    ax.set_xlabel(_frequency_label(analysis))
    ax.set_ylabel('normalised amplitude')
    ax.set_title(f'TE spectrum (Blackman, {analysis.record_revs:g} pinion rev.), verdict: '
                 f'{analysis.verdict}')
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_esd_bars(analyses: Mapping[str, Analysis], path: str | Path) -> Path:
    """Bar chart of both mean ESD variants per named analysis (Fig. 14 style)."""
    plt = pyplot()
    names = list(analyses)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(4, 1.5 * len(names) + 2), 4))
    ax.bar(x - 0.2, [analyses[n].mean_esd for n in names], 0.4, label='mean_esd (grid)')
    ax.bar(x + 0.2, [analyses[n].mean_esd_peaks for n in names], 0.4, label='mean_esd_peaks')
    ax.set_xticks(x, names)
    ax.set_ylabel('mean ESD, normalised amplitude^2')
    ax.set_title('Mean ESD on [4 Fm, 6 Fm] (Eq. 7)')
    ax.legend()
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_tsa(analysis: Analysis, path: str | Path) -> Path:
    """TSA and residual of the pinion and the gear in um on the base circle, fault shaded."""
    plt = pyplot()
    rb1 = analysis.facts.pinion_base_radius_m
    fig, axes = plt.subplots(2, 1, figsize=(10, 6))
    for ax, wheel in zip(axes, ('pinion', 'gear'), strict=True):
        raw = analysis.raw_signals[wheel]
        shown = analysis.signals[wheel]
        deg = np.degrees(raw.angle_rad)
        ax.plot(deg, (raw.average - raw.average.mean()) * rb1 * 1e6, lw=0.7, label='TSA')
        ax.plot(deg, shown.residual * rb1 * 1e6, lw=0.7, label='residual')
        if analysis.faulty_wheel == wheel and analysis.location is not None:
            loc = analysis.location
            centre, half = np.degrees(loc.centre_rad), np.degrees(loc.extent_rad) / 2
            ax.axvspan(centre - half, centre + half, color='tab:red', alpha=0.3,
                       label=f'tooth {loc.tooth}')
        ax.set_xlabel(f'{wheel} angle from the encoder zero (deg)')
        ax.set_ylabel('TE (um)')
        ax.legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_overlay(
    first: Analysis, second: Analysis, path: str | Path, labels: tuple[str, str] = ('A', 'B'),
    harmonic_range: tuple[float, float] = (0.0, 10.5),
) -> Path:
    """Normalised spectra of two runs on one axis (the offline comparison)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 4))
    for analysis, label, style in ((first, labels[0], 'k-'), (second, labels[1], 'r--')):
        freq = analysis.spectrum.frequency_hz
        fm = analysis.mesh_frequency_hz
        keep = (freq >= harmonic_range[0] * fm) & (freq <= harmonic_range[1] * fm)
        ax.plot(freq[keep], analysis.spectrum.normalised[keep], style, lw=0.7, label=label)
    ax.set_xlabel(_frequency_label(first) if first.speed_varies else _frequency_label(second))
    ax.set_ylabel('normalised amplitude')
    ax.legend()
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_directory(directory: str | Path) -> Path:
    """The folder the figures go to, made if needed.

    Raises:
        DiagnosticsError: the path exists and is not a folder (instead of errno 17).
    """
    out = Path(directory)
    if out.exists() and not out.is_dir():
        raise DiagnosticsError(f'--plot {out}: exists and is not a directory; give a folder '
                               'for the figures')
    out.mkdir(parents=True, exist_ok=True)
    return out


def plot_analysis(analysis: Analysis, directory: str | Path, baseline: Analysis | None = None
                  ) -> list[Path]:
    """Write spectrum.png, spectrum_4_6.png, esd.png and tsa.png into ``directory``."""
    out = plot_directory(directory)
    named = {'record': analysis} if baseline is None else {'baseline': baseline, 'record': analysis}
    return [
        plot_spectrum(analysis, out / 'spectrum.png'),
        plot_spectrum(analysis, out / 'spectrum_4_6.png', harmonic_range=(3.8, 6.2)),
        plot_esd_bars(named, out / 'esd.png'),
        plot_tsa(analysis, out / 'tsa.png'),
    ]
