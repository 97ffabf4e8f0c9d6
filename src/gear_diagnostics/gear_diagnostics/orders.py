"""Order analysis of a TE record at varying speed: order tracks, order maps and resonances.

TE is sampled once per pinion encoder edge, i.e. in angle, so a mesh harmonic k (pinion order
k Z1) stays on one order whatever the speed does; only its amplitude changes, with the dynamic
amplification at its frequency f = k Z1 f1. The record is cut into short windows of a few
pinion revolutions (Blackman, overlapped; order tracking as in Randall 2011,
*Vibration-based Condition Monitoring*); each window gives the amplitude of every mesh harmonic and
its mean speed from the edge times. Plotted against frequency, the track of each harmonic is
the TE's dynamic amplification sampled along its sweep: a resonance at f0 shows in every
harmonic that sweeps across f0, at the speed f0 / (k Z1). ``resonances`` are the frequencies at
which the tracks of several harmonics peak together; each peak's damping ratio is the half-power
bandwidth estimate zeta = (f2 - f1) / (2 f0) (Ewins 2000, *Modal Testing*, 2nd ed., the
peak-amplitude method of SDOF modal analysis).

The core is pure numpy/scipy; ``order_plots`` draws the figures.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.signal import find_peaks, get_window, peak_prominences

from gear_diagnostics.errors import RecordError
from gear_diagnostics.harmonics import HARMONIC_COUNT
from gear_diagnostics.rig import GearFacts
from gear_diagnostics.windowing import gap_free_runs

if TYPE_CHECKING:
    from gear_msgs_py.rig_config import RigConfig

DEFAULT_WINDOW_REVS = 4
DEFAULT_OVERLAP = 0.75
#: Highest order of the order map, in mesh orders (Z1).
MAP_MESH_ORDERS = 10.5
#: Peaks of different harmonics within this relative distance in Hz are one resonance.
CLUSTER_TOLERANCE = 0.03
#: A resonance needs peaks in this many different harmonics.
MIN_HARMONICS = 2
#: A track peak must stand this many times above the window's noise floor (median bin): its
#: fall to the half-power level is then ~6 noise amplitudes, not a noise excursion.
MIN_SNR = 20.0
#: A record whose speed spans less than this relative range has no resolvable resonance.
MIN_SPEED_SPAN = 0.05
#: A peak beside a higher one needs a valley this deep (fraction of its amplitude) between.
MIN_VALLEY = 0.1
#: Width of the track's speed bins, relative: windows in one bin are one point of a track.
MERGE_TOLERANCE = 5e-4
#: Peaks whose window smears the track over at most this fraction of the half-power bandwidth
#: give the damping ratio (more smear widens the band: the ratio is then an upper bound).
SHARP_SMEAR = 0.5
#: The damping ratios of a resonance's harmonics agreeing within this relative spread (the
#: highest used over the lowest of all, - 1) make a reliable estimate; wider, some band is
#: widened by more than the window (a neighbouring peak, a fast sweep: coast-downs of a few
#: seconds) and the note says the ratio is uncertain, with the lowest, the nearest bound.
DAMPING_AGREEMENT = 0.3
#: Model modes with less of their strain energy in the mesh than this are not TE-visible.
MODE_MIN_SHARE = 0.01
#: Windows read in one FFT batch (bounds the memory of long records).
_BATCH_WINDOWS = 256
_HALF_POWER = 1.0 / np.sqrt(2.0)


@dataclass(frozen=True)
class TrackPeak:
    """One half-power peak of one harmonic's track over frequency.

    Attributes:
        harmonic: k (order k Z1).
        frequency_hz: peak frequency (parabola through the three highest track points).
        damping_ratio: (f2 - f1) / (2 f0) from the half-power crossings f1 < f0 < f2.
        bandwidth_hz: f2 - f1.
        peak_amplitude_um: track amplitude at the peak, um on the base circle.
        strength: peak amplitude over the higher of the track's minima on each side
            (the peak's prominence base), >= sqrt(2) by construction.
        points_in_band: track points between f1 and f2 (how well the peak is resolved).
        window_span_hz: frequency swept by this harmonic during one window at the peak
            (the smearing of the track; the bandwidth is trustworthy when it is several times
            this).
        speed_hz: pinion speed at the peak.
        one_sided: the band is mirrored from one side (a higher neighbouring peak rises
            before the other side falls to the half-power level).
    """

    harmonic: int
    frequency_hz: float
    damping_ratio: float
    bandwidth_hz: float
    peak_amplitude_um: float
    strength: float
    points_in_band: int
    window_span_hz: float
    speed_hz: float
    one_sided: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON object with the attribute names as keys."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


@dataclass(frozen=True, eq=False)
class OrderAnalysis:
    """Order tracks, order map and resonances of one TE record; ``to_dict`` gives the JSON.

    Attributes:
        facts: rig facts used (Z1, N1, rb1).
        window_revs: pinion revolutions per window.
        overlap: fraction of a window shared with the next.
        harmonics: k = 1..10.
        time_s: centre time of each window, s (W,).
        speed_hz: mean pinion speed of each window from its edge times, Hz (W,).
        amplitude_um: mesh harmonic amplitudes, um on the base circle (W, K).
        noise_um: noise floor of each window (median of its spectrum up to the map's top
            order), um (W,).
        map_orders: pinion orders of the order map's columns (O,).
        map_amplitude_um: Blackman amplitude spectrum of each window, um (W, O).
        peaks: every valid half-power peak of every track.
        resonances: the peaks several harmonics share, as JSON objects.
        notes: what limited the analysis.
        model_modes: the model's modes from the bag's config (may be empty).
    """

    facts: GearFacts
    window_revs: int
    overlap: float
    harmonics: np.ndarray
    time_s: np.ndarray
    speed_hz: np.ndarray
    amplitude_um: np.ndarray
    noise_um: np.ndarray
    map_orders: np.ndarray = field(repr=False)
    map_amplitude_um: np.ndarray = field(repr=False)
    peaks: list[TrackPeak] = field(default_factory=list)
    resonances: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    model_modes: list[dict[str, Any]] = field(default_factory=list)

    @property
    def frequency_hz(self) -> np.ndarray:
        """Frequency of each harmonic in each window, k Z1 f1, Hz (W, K)."""
        return np.outer(self.speed_hz, self.harmonics * self.facts.pinion_teeth)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``gear-diagnostics orders`` (the order map is left to the plots).

        Keys: ``pinion_teeth``, ``window_revs``, ``overlap``, ``window_count``,
        ``speed_range_hz``, ``time_s``, ``speed_hz`` (per window), ``tracks`` (one object per
        harmonic: ``harmonic``, ``order``, ``frequency_hz``, ``amplitude_um``, per window),
        ``noise_um``, ``resonances``, ``track_peaks``, ``model_modes``, ``notes``.
        """
        z1 = self.facts.pinion_teeth
        freq = self.frequency_hz
        tracks = [
            {
                'harmonic': int(k),
                'order': int(k * z1),
                'frequency_hz': _rounded(freq[:, i], 4),
                'amplitude_um': _rounded(self.amplitude_um[:, i], 5),
            }
            for i, k in enumerate(self.harmonics)
        ]
        speed = self.speed_hz
        return {
            'pinion_teeth': z1,
            'window_revs': self.window_revs,
            'overlap': self.overlap,
            'window_count': int(speed.size),
            'speed_range_hz': [float(speed.min()), float(speed.max())],
            'time_s': _rounded(self.time_s, 5),
            'speed_hz': _rounded(speed, 5),
            'tracks': tracks,
            'noise_um': _rounded(self.noise_um, 5),
            'resonances': self.resonances,
            'track_peaks': [p.to_dict() for p in self.peaks],
            'model_modes': self.model_modes,
            'notes': self.notes,
        }


def _rounded(values: np.ndarray, digits: int) -> list[float]:
    """Plain floats with ``digits`` significant digits (compact JSON)."""
    return [float(f'{v:.{digits}g}') for v in np.asarray(values, dtype=float)]


def _window_starts(edge_index: np.ndarray, window: int, hop: int) -> np.ndarray:
    """First sample of every gap-free window of ``window`` samples, every ``hop`` samples."""
    starts = [np.arange(a, b - window + 1, hop) for a, b in gap_free_runs(edge_index)]
    return np.concatenate(starts) if starts else np.zeros(0, dtype=np.int64)


def _window_spectra(
    te_rad: np.ndarray, starts: np.ndarray, window: int, top_bin: int
) -> np.ndarray:
    """Blackman amplitude spectra, rad, of the windows starting at ``starts`` (W, top_bin + 1).

    The windows are strided views of the record; FFTs run in batches of windows.
    """
    taper = get_window('blackman', window, fftbins=True)
    scale = 2.0 / taper.sum()
    view = np.lib.stride_tricks.sliding_window_view(te_rad, window)
    out = np.empty((starts.size, top_bin + 1))
    for first in range(0, starts.size, _BATCH_WINDOWS):
        rows = view[starts[first:first + _BATCH_WINDOWS]]
        rows = (rows - rows.mean(axis=1, keepdims=True)) * taper
        out[first:first + _BATCH_WINDOWS] = np.abs(np.fft.rfft(rows, axis=1)[:, :top_bin + 1])
    return out * scale


def _model_modes(config: Any) -> list[dict[str, Any]]:
    """The ``modes`` of the config's model description, [] when absent or malformed."""
    model = getattr(config, 'model', None)
    modes = model.get('modes') if isinstance(model, Mapping) else None
    if not isinstance(modes, Sequence):
        return []
    out = []
    for mode in modes:
        if isinstance(mode, Mapping) and isinstance(mode.get('frequency_hz'), int | float):
            share = mode.get('mesh_strain_energy_share')
            out.append({'frequency_hz': float(mode['frequency_hz']),
                        'mesh_strain_energy_share':
                            float(share) if isinstance(share, int | float) else None})
    return out


def order_analysis(
    te_rad: np.ndarray,
    edge_index: np.ndarray,
    time_s: np.ndarray,
    config: RigConfig | GearFacts,
    window_revs: int = DEFAULT_WINDOW_REVS,
    overlap: float = DEFAULT_OVERLAP,
) -> OrderAnalysis:
    """Order tracks of the mesh harmonics k = 1..10, the order map and the resonances.

    Args:
        te_rad: TE, one sample per pinion edge, rad of the pinion.
        edge_index: pinion edge index of each sample (jumps are gaps; no window spans one).
        time_s: time of each sample's pinion edge, s.
        config: the rig configuration (or its ``GearFacts``); its model's ``modes`` are
            carried to the result when present.
        window_revs: pinion revolutions per window (integer >= 2).
        overlap: fraction of a window shared with the next, in [0, 1).

    Returns:
        The analysis; ``resonances`` is empty (with a note) when the speed range is too
        narrow or no peak is shared by several harmonics.

    Raises:
        RecordError: bad arguments, mismatched arrays, or no gap-free window in the record.
    """
    facts = config if isinstance(config, GearFacts) else GearFacts.from_config(config)
    te = np.asarray(te_rad, dtype=np.float64)
    index = np.asarray(edge_index, dtype=np.int64)
    time = np.asarray(time_s, dtype=np.float64)
    if not (te.shape == index.shape == time.shape and te.ndim == 1):
        raise RecordError(f'te_rad, edge_index and time_s differ in shape: {te.shape}, '
                          f'{index.shape}, {time.shape}')
    if int(window_revs) != window_revs or window_revs < 2:
        raise RecordError(f'window_revs must be an integer >= 2, got {window_revs}')
    if not 0.0 <= overlap < 1.0:
        raise RecordError(f'overlap must lie in [0, 1), got {overlap}')
    if not (np.all(np.isfinite(te)) and np.all(np.isfinite(time))):
        raise RecordError('TE record holds NaN or infinite samples')
    n1, z1 = facts.pinion_pulses_per_rev, facts.pinion_teeth
    window_revs = int(window_revs)
    window = window_revs * n1
    if HARMONIC_COUNT * z1 * 2 >= n1:
        raise RecordError(f'mesh harmonic {HARMONIC_COUNT} (order {HARMONIC_COUNT * z1}) is above '
                          f'the Nyquist order {n1 // 2} of {n1} pulses per revolution')
    hop = max(1, round(window * (1.0 - overlap)))
    starts = _window_starts(index, window, hop)
    if starts.size == 0:
        longest = max((b - a for a, b in gap_free_runs(index)), default=0)
        raise RecordError(
            f'TE record has {longest / n1:.3g} gap-free pinion revolutions; the order analysis '
            f'needs at least one window of {window_revs} revolutions ({window} samples)'
        )
    top_bin = min(window // 2, int(np.ceil(MAP_MESH_ORDERS * z1 * window_revs)))
    spectra = _window_spectra(te, starts, window, top_bin)
    duration = time[starts + window - 1] - time[starts]
    if np.any(duration <= 0):
        raise RecordError('TE record time_s does not increase within a window')
    speed = (window - 1) / n1 / duration
    centre = 0.5 * (time[starts] + time[starts + window - 1])
    harmonics = np.arange(1, HARMONIC_COUNT + 1)
    rb_um = facts.pinion_base_radius_m * 1e6
    amplitude = spectra[:, harmonics * z1 * window_revs] * rb_um
    noise = np.median(spectra[:, window_revs:], axis=1) * rb_um
    notes: list[str] = []
    peaks = _all_track_peaks(centre, speed, amplitude, noise, harmonics, facts, window_revs, notes)
    resonances = _without_shadows(_resonances(peaks), notes)
    modes = _model_modes(config)
    _add_nearest_mode(resonances, modes)
    if peaks and not resonances:
        notes.append(f'no peak is shared by {MIN_HARMONICS} or more harmonics within '
                     f'{CLUSTER_TOLERANCE:.0%} in frequency: no resonance reported')
    elif not peaks and not notes:
        notes.append('no track has a half-power peak inside the swept range: no resonance '
                     'reported')
    return OrderAnalysis(
        facts=facts, window_revs=window_revs, overlap=float(overlap), harmonics=harmonics,
        time_s=centre, speed_hz=speed, amplitude_um=amplitude, noise_um=noise,
        map_orders=np.arange(top_bin + 1) / window_revs, map_amplitude_um=spectra * rb_um,
        peaks=peaks, resonances=resonances, notes=notes, model_modes=modes,
    )


def _merged_track(
    frequency: np.ndarray, columns: Sequence[np.ndarray]
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Track sorted by frequency, windows in one bin of a fixed relative grid averaged.

    The bins are MERGE_TOLERANCE wide in relative frequency (a log grid), so the track does not
    depend on how densely the windows sample the speed (overlap, ramp rate): a chain of windows
    each close to the next is not one point. Returns the bin mean frequencies and each of
    ``columns`` averaged the same way.
    """
    order = np.argsort(frequency, kind='stable')
    f = frequency[order]
    cell = np.floor(np.log(np.maximum(f, np.finfo(float).tiny)) / np.log1p(MERGE_TOLERANCE))
    new_group = np.concatenate(([True], cell[1:] != cell[:-1]))
    group = np.cumsum(new_group) - 1
    count = np.bincount(group)
    merged = [np.bincount(group, weights=c[order]) / count for c in columns]
    return np.bincount(group, weights=f) / count, merged


def _crossing(f: np.ndarray, a: np.ndarray, i: int, level: float, step: int
              ) -> tuple[float | None, float]:
    """Frequency where the track first falls below ``level`` walking from ``i`` by ``step``.

    Returns:
        (frequency, deepest dip): frequency None when the track ends first, or rises above
        a[i] first (a neighbouring, higher peak); the dip is the lowest amplitude on the way
        to that higher point (a[i] when the track ends).
    """
    side = a[i + 1:] if step > 0 else a[:i][::-1]
    below = np.flatnonzero(side < level)
    higher = np.flatnonzero(side > a[i])
    if higher.size and (below.size == 0 or higher[0] < below[0]):
        return None, float(side[:higher[0]].min(initial=a[i]))
    if below.size == 0:
        return None, float(a[i])
    j = i + step * (int(below[0]) + 1)  # first point below; j - step is still above
    inner = j - step
    frac = (a[inner] - level) / (a[inner] - a[j])
    return float(f[inner] + frac * (f[j] - f[inner])), float(level)


def _vertex(f: np.ndarray, a: np.ndarray, i: int) -> float:
    """Frequency of the parabola's vertex through the track points i-1, i, i+1."""
    x, y = f[i - 1:i + 2], a[i - 1:i + 2]
    c2, c1, _ = np.polyfit(x - x[1], y, 2)
    if c2 >= 0:
        return float(f[i])
    return float(np.clip(x[1] - c1 / (2 * c2), x[0], x[2]))


def _track_peaks(
    harmonic: int, f: np.ndarray, a: np.ndarray, noise: np.ndarray, speed: np.ndarray,
    span: np.ndarray,
) -> list[TrackPeak]:
    """Valid half-power peaks of one merged, frequency-sorted track.

    A local maximum counts when the track falls to 1/sqrt(2) of it on both sides before rising
    above it (so not at a track end, i.e. not at the profile's start or end, and the highest of
    its lobe), or on one side with a valley of MIN_VALLEY or more towards a higher neighbour on
    the other (band mirrored), and when it stands MIN_SNR times above the noise floor.
    """
    candidates, _ = find_peaks(a)
    if candidates.size == 0:
        return []
    _, left_base, right_base = peak_prominences(a, candidates)
    out = []
    for i, left, right in zip(candidates, left_base, right_base, strict=True):
        level = a[i] * _HALF_POWER
        (lo, lo_dip), (hi, hi_dip) = _crossing(f, a, i, level, -1), _crossing(f, a, i, level, +1)
        if a[i] < MIN_SNR * noise[i] or (lo is None and hi is None):
            continue
        f0 = _vertex(f, a, i)
        if lo is None or hi is None:
            # One side runs into a higher neighbouring peak before the half-power level: the
            # band is mirrored from the other side, if the valley between them is deep enough;
            # a side that reaches the track's end (profile start or end) is no peak.
            dip = lo_dip if lo is None else hi_dip
            if dip > (1.0 - MIN_VALLEY) * a[i]:
                continue
            lo = 2.0 * f0 - hi if lo is None else lo
            hi = 2.0 * f0 - lo if hi is None else hi
            one_sided = True
        else:
            one_sided = False
        base = max(a[left], a[right])
        out.append(TrackPeak(
            harmonic=int(harmonic), frequency_hz=f0, damping_ratio=(hi - lo) / (2.0 * f0),
            bandwidth_hz=hi - lo, peak_amplitude_um=float(a[i]),
            strength=float(a[i] / base) if base > 0 else float('inf'),
            points_in_band=int(np.count_nonzero((f >= lo) & (f <= hi))),
            window_span_hz=float(span[i]), speed_hz=float(speed[i]), one_sided=one_sided,
        ))
    return out


def _all_track_peaks(
    time: np.ndarray, speed: np.ndarray, amplitude: np.ndarray, noise: np.ndarray,
    harmonics: np.ndarray, facts: GearFacts, window_revs: int, notes: list[str],
) -> list[TrackPeak]:
    """Half-power peaks of every harmonic's track; a note when the speed range is too narrow."""
    lo, hi = float(speed.min()), float(speed.max())
    if hi - lo < MIN_SPEED_SPAN * hi:
        notes.append(
            f'speed range {lo:.4g}-{hi:.4g} Hz is too narrow for resonances (the tracks need a '
            f'span of {MIN_SPEED_SPAN:.0%} or more): each track is one speed'
        )
        return []
    # Speed swept during one window (d f1/dt x window duration): the smear of every track.
    rate = np.abs(np.gradient(speed, time)) if speed.size > 1 else np.zeros_like(speed)
    speed_span = rate * window_revs / speed
    peaks = []
    for column, k in enumerate(harmonics):
        order = k * facts.pinion_teeth
        f, (a, n, s, span) = _merged_track(
            order * speed, (amplitude[:, column], noise, speed, order * speed_span))
        if f.size >= 5:
            peaks += _track_peaks(int(k), f, a, n, s, span)
    return peaks


def _weighted(values: np.ndarray, weights: np.ndarray) -> float:
    return float(np.sum(values * weights) / np.sum(weights))


def _resonances(peaks: Sequence[TrackPeak]) -> list[dict[str, Any]]:
    """Peaks of different harmonics within CLUSTER_TOLERANCE in Hz, as resonance objects.

    Peaks are taken in order of frequency; a peak joins the current cluster when it lies within
    the tolerance of the cluster's mean and its harmonic is not yet in it. Frequency and damping
    are means weighted by the points in each peak's half-power band (its resolution).
    """
    clusters: list[list[TrackPeak]] = []
    for peak in sorted(peaks, key=lambda p: p.frequency_hz):
        if clusters:
            current = clusters[-1]
            centre = float(np.mean([p.frequency_hz for p in current]))
            if (abs(peak.frequency_hz - centre) <= CLUSTER_TOLERANCE * centre
                    and peak.harmonic not in {p.harmonic for p in current}):
                current.append(peak)
                continue
        clusters.append([peak])
    out = []
    for cluster in clusters:
        if len(cluster) < MIN_HARMONICS:
            continue
        f0 = np.array([p.frequency_hz for p in cluster])
        weight = np.array([p.points_in_band for p in cluster], dtype=float)
        smear = np.array([p.window_span_hz / p.bandwidth_hz for p in cluster])
        # Damping from the peaks a window smears least (the low harmonics, at high speed).
        sharp = smear <= max(SHARP_SMEAR, float(smear.min()))
        zeta = np.array([p.damping_ratio for p in cluster])
        zeta0 = _weighted(zeta[sharp], weight[sharp])
        worst = float(smear[sharp].max())
        # Every bias widens a band (smear, sweep, a neighbour), so any harmonic's lower ratio,
        # smeared or not, says the estimate is too high.
        spread = float(zeta[sharp].max() / zeta.min() - 1.0) if zeta.min() > 0 else float('inf')
        out.append({
            'frequency_hz': _weighted(f0, weight),
            'damping_ratio': zeta0,
            'harmonics': sorted(p.harmonic for p in cluster),
            'strength': float(np.median([p.strength for p in cluster])),
            'quality_factor': 1.0 / (2.0 * zeta0),
            'frequency_spread_hz': float(f0.max() - f0.min()),
            'damping_ratio_range': [float(zeta.min()), float(zeta.max())],
            'damping_harmonics': sorted(p.harmonic for p, s in zip(cluster, sharp, strict=True)
                                        if s),
            'damping_note': (
                'half-power bandwidth of the tracks over frequency, from the harmonics in '
                f'damping_harmonics, whose windows smear the track over at most {worst:.0%} of '
                'the bandwidth'
                + (', so the damping ratio is an upper bound' if worst > SHARP_SMEAR else '')
                + (_disagreement(cluster, sharp, spread) if spread > DAMPING_AGREEMENT else '')
            ),
            'peaks': [p.to_dict() for p in cluster],
        })
    return out


def _shadowed_by(resonance: Mapping[str, Any], other: Mapping[str, Any]) -> bool:
    """True when each peak of ``resonance`` is at the speed of a neighbour's peak in ``other``.

    A neighbour: harmonic k +- 1 (the mesh stiffness varies at the mesh frequency, so it mixes
    harmonic k into k - 1 and k + 1). The same speed: within the narrower of the two peaks'
    half-power half-widths (zeta times the speed: the response of the crossing harmonic and of
    the one it lifts spread over the same speeds, their maxima a little apart where both add),
    and at least CLUSTER_TOLERANCE.
    """
    def near(p: Mapping[str, Any], q: Mapping[str, Any]) -> bool:
        width = max(CLUSTER_TOLERANCE, min(p['damping_ratio'], q['damping_ratio']))
        return abs(p['harmonic'] - q['harmonic']) == 1 and \
            abs(p['speed_hz'] - q['speed_hz']) <= width * q['speed_hz']

    return all(any(near(p, q) for q in other['peaks']) for p in resonance['peaks'])


def _without_shadows(resonances: list[dict[str, Any]], notes: list[str]
                     ) -> list[dict[str, Any]]:
    """Drop a resonance every peak of which is where a neighbouring harmonic crosses a stronger.

    While harmonic k crosses a resonance, the mesh's varying stiffness passes part of that
    response on to harmonic k + 1, whose track then peaks at the same speed, at
    (k + 1) / k times the resonance frequency. Two such lifted harmonics (H8 and H10 beside the
    H7 and H9 crossings of a 2.43 kHz mode: 2.76 and 2.69 kHz) fall within the cluster
    tolerance and look like a mode of their own. A resonance is kept only if at least one of
    its peaks lies at a speed where no resonance with more harmonics (or as many, stronger)
    peaks; otherwise a note names both.
    """
    ranked = sorted(resonances, key=lambda r: (-len(r['harmonics']), -r['strength']))
    kept: list[dict[str, Any]] = []
    for resonance in ranked:
        other = next((k for k in kept if _shadowed_by(resonance, k)), None)
        if other is None:
            kept.append(resonance)
            continue
        mine = ', '.join(f'H{h}' for h in resonance['harmonics'])
        theirs = ', '.join(f'H{h}' for h in other['harmonics'])
        notes.append(
            f'{resonance["frequency_hz"]:.0f} Hz ({mine}) not reported: each of its peaks is '
            f'at the pinion speed of a peak of the {other["frequency_hz"]:.0f} Hz resonance '
            f'({theirs}), i.e. a harmonic lifted by that resonance through the mesh, not a '
            'mode of its own')
    return sorted(kept, key=lambda r: r['frequency_hz'])


def _disagreement(cluster: Sequence[TrackPeak], sharp: np.ndarray, spread: float) -> str:
    """The note's clause when the harmonics disagree on the damping ratio."""
    floor = min(p.damping_ratio for p, s in zip(cluster, sharp, strict=True) if s)
    shown = sorted((p for p, s in zip(cluster, sharp, strict=True)
                    if s or p.damping_ratio < floor), key=lambda p: p.harmonic)
    low = min(cluster, key=lambda p: p.damping_ratio)
    ratios = ', '.join(f'H{p.harmonic} {p.damping_ratio:.3f}' for p in shown)
    return (f'; but the harmonics disagree by {spread:.0%} ({ratios}): a band widened by more '
            'than the window (a neighbouring peak, a fast sweep such as a short coast-down), '
            f'so the damping ratio is uncertain; the lowest, {low.damping_ratio:.3f} from '
            f'H{low.harmonic}, is the nearest bound')


def mesh_coupled_modes(modes: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The modes with at least MODE_MIN_SHARE of their strain energy in the mesh (all if unknown).

    Only modes that strain the mesh are excited by the TE and show in it.
    """
    return [m for m in modes if m.get('mesh_strain_energy_share') is None
            or m['mesh_strain_energy_share'] >= MODE_MIN_SHARE]


def _add_nearest_mode(resonances: list[dict[str, Any]], modes: Sequence[Mapping[str, Any]]
                      ) -> None:
    """Give each resonance the mesh-coupled model mode nearest in frequency, and the difference."""
    coupled = mesh_coupled_modes(modes)
    if not coupled:
        return
    freqs = np.array([m['frequency_hz'] for m in coupled])
    for res in resonances:
        nearest = int(np.argmin(np.abs(freqs - res['frequency_hz'])))
        res['model_mode_hz'] = float(freqs[nearest])
        res['model_mode_difference'] = float(res['frequency_hz'] / freqs[nearest] - 1.0)
