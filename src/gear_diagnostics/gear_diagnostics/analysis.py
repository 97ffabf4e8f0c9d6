"""One call from a TE record to the full diagnosis: ``analyze_te``.

Steps: longest gap-free run cut to whole hunting periods (``windowing``), speed from the edge
rate, Blackman spectrum (Sec. 4.2), mesh harmonics, mean ESD in both variants (Eq. 7, ``esd``),
sidebands with the one peak criterion (``peaks``), verdict, then the synchronous averages
(``tsa``), condition metrics (``metrics``) and, for a fault, the wheel and tooth (``location``).

With a healthy ``baseline`` (an Analysis of a healthy record of the same rig), sideband search,
wheel attribution and location work on what the record has in excess of the baseline: the
spectrum sqrt(max(A^2 - A0^2, 0)) line by line and the TSA minus the baseline's TSA. Errors
fixed to the shafts (encoder eccentricity and graduation errors) then cancel. Harmonic
amplitudes, ESD and metrics stay those of the record itself, as the paper computes them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_diagnostics import esd as esd_mod
from gear_diagnostics.fault_list import (
    DistributedError,
    LocalFault,
    distributed_errors,
    is_strong,
    rank_faults,
)
from gear_diagnostics.harmonics import MeshHarmonics, mesh_harmonics
from gear_diagnostics.location import FaultLocation, locate_fault
from gear_diagnostics.metrics import ConditionMetrics, condition_metrics
from gear_diagnostics.peaks import PEAK_MARGIN, SKIRT_BINS, Peaks, find_peaks
from gear_diagnostics.rig import GearFacts
from gear_diagnostics.sidebands import SidebandInterval, exclusive_line_power, sideband_table
from gear_diagnostics.spectrum import (
    DEFAULT_PAD_FACTOR,
    TeSpectrum,
    mean_pinion_rotation_hz,
    te_spectrum,
)
from gear_diagnostics.tsa import SynchronousSignals, decompose, gear_signals, pinion_signals
from gear_diagnostics.windowing import whole_hunting_record
from gear_encoders.consistency import te_speed_windows
from gear_encoders.speed_profile import SpeedSchedule

if TYPE_CHECKING:
    from gear_msgs_py.messages import TeBatch
    from gear_msgs_py.rig_config import OperatingPoint, RigConfig


@dataclass(frozen=True)
class HistoryEntry:
    """What a later record's NA4 needs from an earlier one: its metrics, no arrays.

    A live node analysing a window per second keeps these, not whole Analyses (which hold the
    spectrum and the averages, about 1 MB per second of TE).
    """

    metrics: dict[str, ConditionMetrics]


@dataclass(frozen=True, eq=False)
class Analysis:
    """Diagnosis of one TE record; ``to_dict()`` gives the CLI's JSON keys exactly.

    Attributes (JSON): see ``to_dict``. Further attributes keep the intermediate results:
        facts: the rig facts used.
        first_edge_index: pinion edge index of the record's first sample.
        record_revs: pinion revolutions analysed (whole hunting periods).
        band_orders: ESD band in pinion orders.
        spectrum: the Blackman spectrum of the record.
        harmonics: mesh harmonics 1..10.
        esd_peaks: peaks found in the ESD band (for ``mean_esd_peaks``).
        esd_ratio: mean_esd_abs / baseline's, or None without baseline.
        sideband_ratio: band energy off / on the mesh harmonics (of the excess spectrum).
        wheel_power: mean power of pinion-only and gear-only lines in the band.
        locations: fault location on each wheel (computed for both, reported for the faulty one).
        signals: TSA of each wheel (baseline's TSA subtracted when a baseline was given).
        raw_signals: TSA of each wheel of the record itself.
    """

    mesh_frequency_hz: float
    pinion_rotation_hz: float
    gear_rotation_hz: float
    harmonic_amplitudes: tuple[float, ...]
    dominant_harmonic: int
    sidebands: dict[str, SidebandInterval]
    faulty_wheel: str | None
    faulty_tooth: int | None
    mean_esd: float
    mean_esd_peaks: float
    mean_esd_abs: float
    metrics: dict[str, ConditionMetrics]
    verdict: str
    facts: GearFacts
    first_edge_index: int
    record_revs: float
    band_orders: tuple[float, float]
    spectrum: TeSpectrum = field(repr=False)
    harmonics: MeshHarmonics = field(repr=False)
    esd_peaks: Peaks = field(repr=False)
    esd_ratio: float | None = None
    sideband_ratio: float = 0.0
    wheel_power: dict[str, float] = field(default_factory=dict)
    locations: dict[str, FaultLocation] = field(default_factory=dict)
    signals: dict[str, SynchronousSignals] = field(default_factory=dict, repr=False)
    raw_signals: dict[str, SynchronousSignals] = field(default_factory=dict, repr=False)
    operating_point: OperatingPoint | None = None
    baseline_used: bool = False
    baseline_reason: str | None = None
    faults: tuple[LocalFault, ...] = ()
    distributed: tuple[DistributedError, ...] = ()
    speed_range_hz: tuple[float, float] = (0.0, 0.0)

    @property
    def speed_varies(self) -> bool:
        """True when the pinion speed changed by more than 1 % over the record (a run-up).

        Everything in orders (spectrum, harmonics, sidebands, ESD band, TSA, location) is then
        as valid as at a steady speed; a value in Hz (``mesh_frequency_hz``, the spectrum's Hz
        axis, a sideband's ``spacing_hz``) is at the record's mean speed only.
        """
        low, high = self.speed_range_hz
        return low > 0 and high / low - 1.0 > SPEED_VARIES

    def history_entry(self) -> HistoryEntry:
        """The light record of this analysis for the ``history`` of later ones."""
        return HistoryEntry(self.metrics)

    @property
    def location(self) -> FaultLocation | None:
        """Location on the faulty wheel, or None when healthy."""
        return self.locations.get(self.faulty_wheel) if self.faulty_wheel else None

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``gear-diagnostics analyze``, keys as in docs/diagnostics.md (CLI).

        ``metrics`` holds one object per wheel ('pinion', 'gear'), each with FM0, FM4, M6A, NA4,
        SER, kurtosis and crest_factor of that wheel's TSA.
        """
        return {
            'mesh_frequency_hz': self.mesh_frequency_hz,
            'pinion_rotation_hz': self.pinion_rotation_hz,
            'gear_rotation_hz': self.gear_rotation_hz,
            'harmonic_amplitudes': [float(a) for a in self.harmonic_amplitudes],
            'dominant_harmonic': self.dominant_harmonic,
            'sidebands': {k: v.to_dict() for k, v in self.sidebands.items()},
            'faulty_wheel': self.faulty_wheel,
            'faulty_tooth': self.faulty_tooth,
            'faults': [f.to_dict() for f in self.faults],
            'distributed': [d.to_dict() for d in self.distributed],
            'mean_esd': self.mean_esd,
            'mean_esd_peaks': self.mean_esd_peaks,
            'mean_esd_abs': self.mean_esd_abs,
            'metrics': {wheel: m.to_dict() for wheel, m in self.metrics.items()},
            'verdict': self.verdict,
            'baseline_used': self.baseline_used,
            'baseline_reason': self.baseline_reason,
        }


#: Relative change of the pinion speed over a record (between its slowest and fastest
#: revolution) above which the record is a run-up or coast-down (``Analysis.speed_varies``).
SPEED_VARIES = 0.01


def _speed_range_hz(record: TeBatch, lines: int, mean_hz: float) -> tuple[float, float]:
    """Slowest and fastest one-revolution mean pinion speed of the record, Hz."""
    windows = te_speed_windows(record.edge_index, record.time_s, lines)
    if windows is None:
        return mean_hz, mean_hz
    return float(windows.speed_hz.min()), float(windows.speed_hz.max())


#: Native bins on each side of a mesh harmonic left out of the excess spectrum: the Blackman
#: window's main lobe is 3 bins wide on each side, so a harmonic slightly stronger than in the
#: baseline (load, speed) leaves excess in its own +-2 bins, which are no sideband. The nearest
#: true fault line sits on the hunting-period grid, 3 or more bins away (3 hunting periods).
HARMONIC_GUARD_BINS = 2


def _excess_amplitude(spectrum: TeSpectrum, baseline: Analysis) -> np.ndarray:
    """sqrt(max(A^2 - A0^2, 0)) at the record's native bins, A0 read at the same orders.

    The +-HARMONIC_GUARD_BINS bins around every mesh harmonic and the Blackman skirts of every
    hunting-grid line (bins 1 and 2 away from it) are set to zero.
    """
    own = spectrum.native_amplitude
    base_spec = baseline.spectrum
    orders = np.arange(own.size) / spectrum.record_revs
    base = np.interp(orders, np.arange(base_spec.native_amplitude.size) / base_spec.record_revs,
                     base_spec.native_amplitude)
    excess = np.sqrt(np.maximum(own**2 - base**2, 0.0))
    # The skirts of a grid line (+-1, +-2 bins) scale with the record length: against a
    # baseline of another length they do not cancel and would read as peaks. Synchronous
    # content lives on the grid lines, where both spectra are exact; the skirts are left out.
    grid = spectrum.record_revs / baseline.facts.hunting_revs
    bins = np.arange(own.size)
    off_grid = np.abs(bins - grid * np.rint(bins / grid))
    excess[(off_grid > 1e-6) & (off_grid < SKIRT_BINS - 1e-6)] = 0.0
    mesh_bins = spectrum.record_revs * baseline.facts.pinion_teeth
    nearest = np.rint(np.arange(own.size) / mesh_bins) * mesh_bins
    excess[(np.abs(np.arange(own.size) - nearest) <= HARMONIC_GUARD_BINS) & (nearest > 0)] = 0.0
    return excess


def _minus_baseline(signals: SynchronousSignals, baseline: Analysis) -> SynchronousSignals:
    base = baseline.raw_signals[signals.wheel].average
    return decompose(signals.average - base, signals.teeth, signals.wheel, signals.revolutions)


#: A baseline is used only at the record's operating point: the same speed schedule (constant,
#: or the same speed_profile: ``analyze --window-revs`` gives a run-up's window the same
#: revolutions of a healthy run-up, cli.baseline_run_windows), measured mean pinion speed within 1 %
#: (mesh orders and the resonance's place among them move with speed), the same FZG load stage
#: or a pinion torque within 5 % (the harmonic amplitudes and mean ESD scale with the load,
#: Fig. 14), the same tooth counts, line counts and base radius.
BASELINE_SPEED_TOLERANCE = 0.01
BASELINE_TORQUE_TOLERANCE = 0.05


def _profile(point: OperatingPoint) -> tuple[tuple[float, float], ...]:
    """The operating point's speed_profile (() at constant speed)."""
    return tuple(tuple(float(v) for v in p) for p in point.speed_profile)


def _schedule_text(point: OperatingPoint) -> str:
    """'a constant 30 Hz' or 'a speed_profile of 10 -> 50 Hz over 5 s'."""
    return SpeedSchedule.of(point).describe()


def baseline_mismatch(
    facts: GearFacts, speed_hz: float, point: OperatingPoint | None, baseline: Analysis
) -> str | None:
    """Why ``baseline`` is not from this record's rig and operating point, or None if it is.

    Args:
        facts: the record's rig facts.
        speed_hz: the record's measured pinion speed.
        point: the record's configured operating point (load stage, torque), or None.
        baseline: the baseline analysis.

    Returns:
        One sentence naming both values, or None when the baseline may be used. A baseline
        whose own verdict is not healthy is never used: its fault lines would be subtracted
        from the record and hide the same fault there (the live node refuses such a window as
        a baseline for the same reason).
    """
    if baseline.verdict != 'healthy':
        where = (f' ({baseline.faulty_wheel} tooth {baseline.faulty_tooth})'
                 if baseline.faulty_wheel is not None else '')
        return f"the baseline's own verdict is {baseline.verdict}{where}"
    if baseline.facts != facts:
        mine, theirs = facts, baseline.facts
        return (f'the baseline is of another gear pair or encoders (z {theirs.pinion_teeth}/'
                f'{theirs.gear_teeth}, lines {theirs.pinion_pulses_per_rev}/'
                f'{theirs.gear_pulses_per_rev}; this record z {mine.pinion_teeth}/'
                f'{mine.gear_teeth}, lines {mine.pinion_pulses_per_rev}/'
                f'{mine.gear_pulses_per_rev})')
    base_speed = baseline.pinion_rotation_hz
    other = baseline.operating_point
    if point is not None and other is not None and _profile(point) != _profile(other):
        return (f'the baseline ran at {_schedule_text(other)}, this record at '
                f'{_schedule_text(point)}')
    if abs(speed_hz / base_speed - 1.0) > BASELINE_SPEED_TOLERANCE:
        return (f'the baseline ran at {base_speed:.4g} Hz, this record at {speed_hz:.4g} Hz '
                f'(more than {100 * BASELINE_SPEED_TOLERANCE:g} % apart)')
    if point is None or other is None:
        return None
    same_stage = point.load_stage is not None and point.load_stage == other.load_stage
    t0, t1 = other.pinion_torque_nm, point.pinion_torque_nm
    close = t0 > 0 and abs(t1 / t0 - 1.0) <= BASELINE_TORQUE_TOLERANCE
    if not (same_stage or close):
        return (f'the baseline is of load stage {other.load_stage} ({t0:.4g} N m), this record '
                f'of load stage {point.load_stage} ({t1:.4g} N m): neither the same stage nor '
                f'a torque within {100 * BASELINE_TORQUE_TOLERANCE:g} %')
    return None


def analyze_te(
    te: TeBatch,
    config: RigConfig,
    baseline: Analysis | None = None,
    history: Sequence[Analysis | HistoryEntry] | None = None,
    band_harmonics: tuple[float, float] = esd_mod.DEFAULT_BAND_HARMONICS,
    margin: float = PEAK_MARGIN,
    pad_factor: int = DEFAULT_PAD_FACTOR,
) -> Analysis:
    """Diagnose a TE record (see module docstring).

    Args:
        te: TE stream, one sample per pinion edge; its longest gap-free run is analysed, cut to
            whole hunting periods (at least 3).
        config: the rig configuration (tooth counts, encoder pulses, base radius).
        baseline: Analysis of a healthy record of the same rig, or None. It is used only at
            the same operating point (``baseline_mismatch``); otherwise the record is analysed
            without it and ``baseline_used`` is False with the reason in ``baseline_reason``.
        history: earlier Analyses (or their ``history_entry()``) of the same run, for NA4.
        band_harmonics: ESD band in mesh harmonics, default (4, 6).
        margin: peak criterion margin over the noise floor.
        pad_factor: zero-padding factor of the spectrum.

    Returns:
        The Analysis.

    Raises:
        RecordError: record too short, malformed or non-finite.
        DiagnosticsError: band or harmonics outside the spectrum.
    """
    facts = GearFacts.from_config(config)
    record = whole_hunting_record(te, facts)
    z1, hunt = facts.pinion_teeth, facts.hunting_revs
    f_r1 = mean_pinion_rotation_hz(record.edge_index, record.time_s, facts.pinion_pulses_per_rev)
    baseline_reason = None
    if baseline is not None:
        baseline_reason = baseline_mismatch(facts, f_r1, config.operating_point, baseline)
        if baseline_reason is not None:
            baseline = None  # a baseline of another operating point must not judge this one
    baseline_used = baseline is not None
    spectrum = te_spectrum(record.te_rad, facts.pinion_pulses_per_rev, f_r1, pad_factor)
    revs = spectrum.record_revs
    harmonics = mesh_harmonics(spectrum, z1)
    normaliser = spectrum.maximum
    # The peak criterion's dynamic range refers to the largest mesh harmonic, not to the
    # spectrum maximum: low shaft-order lines (encoder eccentricity, runout) may exceed the
    # harmonics and must not raise the floor over the sidebands.
    reference = float(harmonics.amplitude.max())
    band = esd_mod.band_orders_of(z1, band_harmonics)
    native = spectrum.native_amplitude
    mean_esd_abs = esd_mod.mean_esd_grid(native, revs, band, hunt)
    mean_esd = mean_esd_abs / normaliser**2 if normaliser > 0 else 0.0
    teeth = (z1, facts.gear_teeth)
    esd_peaks = find_peaks(native, revs, band, hunt, margin, reference=reference, teeth=teeth)
    mean_esd_peaks = esd_mod.mean_esd_of_peaks(esd_peaks, normaliser)

    search = native if baseline is None else _excess_amplitude(spectrum, baseline)
    sidebands = sideband_table(search, revs, z1, hunt, normaliser, f_r1, margin=margin,
                               reference=reference, gear_teeth=facts.gear_teeth)
    search_peaks = (
        esd_peaks if baseline is None
        else find_peaks(search, revs, band, hunt, margin, reference=reference, teeth=teeth)
    )
    alias_step = esd_mod.mesh_alias_step(
        z1, facts.gear_teeth, facts.pinion_pulses_per_rev, facts.gear_pulses_per_rev
    )
    sideband_ratio = esd_mod.sideband_energy_ratio(
        search_peaks, native, revs, z1, band, alias_step,
        esd_mod.low_modulation_offsets(z1, facts.gear_teeth),
    )
    esd_ratio = None
    if baseline is not None:
        esd_ratio = mean_esd_abs / baseline.mean_esd_abs if baseline.mean_esd_abs > 0 else np.inf

    raw = {
        'pinion': pinion_signals(record.edge_index, record.te_rad, facts),
        'gear': gear_signals(record.edge_index, record.te_rad, facts),
    }
    signals = raw if baseline is None else {w: _minus_baseline(s, baseline) for w, s in raw.items()}
    locations = {w: locate_fault(s, facts.pinion_base_radius_m) for w, s in signals.items()}
    # Local faults of both wheels, strongest first (fault_list): the faulty wheel is the one
    # whose residual concentrates more (the other sees the defect diluted at 2 or 3 places of
    # its revolution); a fault of the other wheel is sought once that wheel's echo is removed.
    # Fault needs the spectral evidence and a localised pulse, or, without a baseline (whose
    # own start would stay in the difference), a strong steady pulse alone.
    base_averages = (None if baseline is None
                     else {w: s.average for w, s in baseline.raw_signals.items()})
    candidates = rank_faults(record.edge_index, record.te_rad, facts, base_averages)
    spectral = esd_mod.verdict(esd_ratio, sideband_ratio) == 'fault'
    strong = baseline is None and bool(candidates) and is_strong(candidates[0])
    verdict = 'fault' if candidates and (spectral or strong) else 'healthy'
    faults = candidates if verdict == 'fault' else ()
    pinion_power, gear_power = exclusive_line_power(
        search, revs, band, z1, facts.gear_teeth, hunt
    )
    faulty_wheel = faults[0].wheel if faults else None
    earlier = list(history or ())
    metrics = {
        w: condition_metrics(s, [h.metrics[w].residual_energy for h in earlier])
        for w, s in raw.items()
    }
    return Analysis(
        mesh_frequency_hz=z1 * f_r1,
        pinion_rotation_hz=f_r1,
        gear_rotation_hz=f_r1 * facts.gear_per_pinion,
        harmonic_amplitudes=tuple(float(a) for a in harmonics.normalised),
        dominant_harmonic=harmonics.dominant,
        sidebands=sidebands,
        faulty_wheel=faulty_wheel,
        faulty_tooth=faults[0].tooth if faults else None,
        mean_esd=float(mean_esd),
        mean_esd_peaks=mean_esd_peaks,
        mean_esd_abs=mean_esd_abs,
        metrics=metrics,
        verdict=verdict,
        facts=facts,
        first_edge_index=int(record.edge_index[0]),
        record_revs=revs,
        band_orders=band,
        spectrum=spectrum,
        harmonics=harmonics,
        esd_peaks=esd_peaks,
        esd_ratio=None if esd_ratio is None else float(esd_ratio),
        sideband_ratio=float(sideband_ratio),
        wheel_power={'pinion': pinion_power, 'gear': gear_power},
        locations=locations,
        signals=signals,
        raw_signals=raw,
        operating_point=config.operating_point,
        baseline_used=baseline_used,
        baseline_reason=baseline_reason,
        faults=faults,
        distributed=distributed_errors(record.edge_index, record.te_rad, facts, base_averages),
        speed_range_hz=_speed_range_hz(record, facts.pinion_pulses_per_rev, f_r1),
    )
