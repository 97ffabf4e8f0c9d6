"""PNG figures of an order analysis (matplotlib, Agg backend); the core never imports this module.

- ``plot_campbell``: frequency against pinion speed, the mesh harmonic lines f = k Z1 f1 with
  their amplitudes as colour, the detected resonances and the model's mesh-coupled modes;
- ``plot_order_tracks``: amplitude of each mesh harmonic (um) against pinion speed (Hz);
- ``plot_order_map``: speed x order map of the windows' spectra;
- ``plot_frequency_map``: the same spectra on a speed x frequency map.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_diagnostics.orders import MIN_SPEED_SPAN, MODE_MIN_SHARE, mesh_coupled_modes
from gear_diagnostics.plots import plot_directory, pyplot

if TYPE_CHECKING:
    from gear_diagnostics.orders import OrderAnalysis


def _save(fig: Any, plt: Any, path: str | Path) -> Path:
    out = Path(path)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _narrow(analysis: OrderAnalysis) -> bool:
    """True when the speed hardly varies: the figures then use time as their axis."""
    speed = analysis.speed_hz
    return float(speed.max() - speed.min()) < MIN_SPEED_SPAN * float(speed.max())


def _run_axis(analysis: OrderAnalysis) -> tuple[np.ndarray, str]:
    """Pinion speed per window and its label, or the window times at (nearly) constant speed."""
    if _narrow(analysis):
        mean = float(np.mean(analysis.speed_hz))
        return analysis.time_s, f'time (s), pinion speed {mean:.2f} Hz (constant)'
    return analysis.speed_hz, 'pinion speed f1 (Hz)'


def _log_um(values: np.ndarray) -> np.ndarray:
    """log10 of amplitudes in um, floored at 1e-6 of the largest (for colour maps)."""
    top = float(np.max(values)) if values.size else 1.0
    return np.log10(np.maximum(values, max(top, 1e-30) * 1e-6))


def plot_campbell(analysis: OrderAnalysis, path: str | Path) -> Path:
    """Campbell-style diagram: harmonic lines, resonances and model modes over speed."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 6))
    speed = analysis.speed_hz
    freq = analysis.frequency_hz
    line_speed = np.linspace(0.0, float(speed.max()) * 1.05, 2)
    z1 = analysis.facts.pinion_teeth
    for k in analysis.harmonics:
        ax.plot(line_speed, k * z1 * line_speed, color='0.75', lw=0.6, zorder=1)
        ax.annotate(f'H{k}', (line_speed[-1], k * z1 * line_speed[-1]), fontsize=7,
                    color='0.4', xytext=(2, 0), textcoords='offset points', va='center')
    dots = ax.scatter(np.repeat(speed, freq.shape[1]), freq.ravel(),
                      c=_log_um(analysis.amplitude_um).ravel(), s=6, cmap='viridis', zorder=2)
    fig.colorbar(dots, ax=ax, label='log10 harmonic amplitude (um)')
    for i, mode in enumerate(mesh_coupled_modes(analysis.model_modes)):
        ax.axhline(mode['frequency_hz'], color='tab:blue', ls='--', lw=0.8,
                   label=f'model mode (mesh strain energy >= {MODE_MIN_SHARE:.0%})'
                   if i == 0 else None)
    for i, res in enumerate(analysis.resonances):
        f0 = res['frequency_hz']
        ax.axhline(f0, color='tab:red', lw=0.8, label='detected resonance' if i == 0 else None)
        for k in res['harmonics']:
            ax.plot(f0 / (k * z1), f0, 'o', mfc='none', color='tab:red', ms=8, zorder=3)
        ax.annotate(f'{f0:.0f} Hz, zeta {res["damping_ratio"]:.3f}', (0.0, f0), fontsize=8,
                    color='tab:red', xytext=(4, 3), textcoords='offset points')
    ax.set_xlim(0.0, line_speed[-1] * 1.08)
    ax.set_ylim(0.0, float(freq.max()) * 1.12)  # room for the top harmonic's label
    ax.set_xlabel('pinion speed f1 (Hz)')
    ax.set_ylabel('frequency (Hz)')
    ax.set_title('Campbell diagram of the TE: mesh harmonics f = k Z1 f1')
    if analysis.resonances or analysis.model_modes:
        ax.legend(loc='upper left', fontsize=8)
    return _save(fig, plt, path)


def plot_order_tracks(analysis: OrderAnalysis, path: str | Path) -> Path:
    """Amplitude of each mesh harmonic against pinion speed, resonance crossings marked."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(11, 5))
    speed, label = _run_axis(analysis)
    order = np.argsort(speed, kind='stable')
    colours = plt.get_cmap('tab10')
    z1 = analysis.facts.pinion_teeth
    for i, k in enumerate(analysis.harmonics):
        ax.semilogy(speed[order], analysis.amplitude_um[order, i], lw=0.9, color=colours(i),
                    label=f'H{k} (order {k * z1})')
    for res in analysis.resonances:
        for k in res['harmonics']:
            ax.axvline(res['frequency_hz'] / (k * z1), color=colours(k - 1), ls=':', lw=0.8)
    ax.set_xlabel(label)
    ax.set_ylabel('mesh harmonic amplitude (um, base circle)')
    crossings = '; dotted: resonance crossings' if analysis.resonances else ''
    ax.set_title(f'Order tracks ({analysis.window_revs} pinion rev. Blackman windows, '
                 f'{analysis.overlap:.0%} overlap){crossings}')
    # beside the axes: inside, it covers the strongest tracks
    ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    return _save(fig, plt, path)


def _speed_sorted(analysis: OrderAnalysis) -> tuple[np.ndarray, np.ndarray, str]:
    """Window order by speed (a coast-down reads as a run-up), the sorted axis and its label.

    At (nearly) constant speed the rows follow time instead.
    """
    rows, label = _run_axis(analysis)
    order = np.argsort(rows, kind='stable')
    return order, rows[order], label


def plot_order_map(analysis: OrderAnalysis, path: str | Path) -> Path:
    """Speed x order map of the windows' Blackman spectra (log amplitude, um)."""
    plt = pyplot()
    order, rows, label = _speed_sorted(analysis)
    fig, ax = plt.subplots(figsize=(9, 5))
    mesh = ax.pcolormesh(analysis.map_orders, rows, _log_um(analysis.map_amplitude_um[order]),
                         shading='nearest', cmap='magma')
    fig.colorbar(mesh, ax=ax, label='log10 amplitude (um)')
    ax.set_xlabel(f'pinion order (mesh harmonic k at k x {analysis.facts.pinion_teeth})')
    ax.set_ylabel(label)
    ax.set_title('Order map of the TE')
    return _save(fig, plt, path)


def plot_frequency_map(analysis: OrderAnalysis, path: str | Path) -> Path:
    """Speed x frequency map of the same spectra: resonances stand as vertical bands."""
    plt = pyplot()
    order, rows, label = _speed_sorted(analysis)
    fig, ax = plt.subplots(figsize=(9, 5))
    freq = np.outer(analysis.speed_hz[order], analysis.map_orders)
    mesh = ax.pcolormesh(freq, np.broadcast_to(rows[:, None], freq.shape),
                         _log_um(analysis.map_amplitude_um[order]), shading='nearest',
                         cmap='magma')
    fig.colorbar(mesh, ax=ax, label='log10 amplitude (um)')
    for res in analysis.resonances:
        ax.axvline(res['frequency_hz'], color='cyan', ls='--', lw=0.8)
    ax.set_xlabel('frequency (Hz)')
    ax.set_ylabel(label)
    ax.set_title('Frequency map of the TE (dashed: detected resonances)')
    return _save(fig, plt, path)


def plot_orders(analysis: OrderAnalysis, directory: str | Path) -> list[Path]:
    """Write campbell.png, order_tracks.png, order_map.png and frequency_map.png."""
    out = plot_directory(directory)
    return [
        plot_campbell(analysis, out / 'campbell.png'),
        plot_order_tracks(analysis, out / 'order_tracks.png'),
        plot_order_map(analysis, out / 'order_map.png'),
        plot_frequency_map(analysis, out / 'frequency_map.png'),
    ]
