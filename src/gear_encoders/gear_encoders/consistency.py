"""Checks that a rig configuration describes the edge streams it comes with.

A wrong line count, swapped tooth counts or a wrong speed in ``/rig/config`` do not stop the
angular method (Eq. 6): it still returns a TE, only a meaningless one (a ramp of metres, or a
spectrum whose mesh orders are off), and a diagnosis of it is a wrong verdict. These checks
compare what the edges themselves say with what the configuration claims, before anything is
reconstructed or diagnosed:

- the speed of each shaft measured from its edge rate, f = (edges per second) / N, against the
  configured pinion speed f1 and the gear speed f1 z1 / z2 it implies (equivalently: edges per
  revolution at the configured speed against the line count N);
- the gear / pinion edge-rate ratio against z1 N2 / (z2 N1): a gear train does not slip, so this
  ratio is exact whatever the speed, and catches a wrong line count or swapped tooth counts even
  when the configured speed is unknown or wrong;
- the wrapped counter: batches latched with another width than the configuration's, a wrap
  period 2**bits / f_timer so short that edge intervals cannot be unwrapped, and wraps that do
  not happen at 2**bits (a narrower counter than configured: every place where the count
  decreases is a normal interval modulo 2**k, k the bits of the largest count, and a step
  backwards on the configured width; a count going backwards once is no such wrap);
- absurd results: a shaft speed the rig cannot run (above ``MAX_PINION_SPEED_HZ`` by more than
  ``SPEED_TOLERANCE``) and a TE
  whose peak-to-peak exceeds ``TE_PP_LIMIT_BASE_PITCHES`` base pitches (see ``check_te``);
- the mesh order: the strongest line of the TE spectrum in pinion orders (one sample per pinion
  edge, N1 per configured revolution; orders below 3 left out) must sit at a multiple of the
  configured z1, as a gear pair's TE is dominated by its mesh order and harmonics
  (``check_mesh_order``): catches tooth counts changed in the same ratio, or line counts and
  speed changed together, which keep every edge rate.

Tolerances (docs/encoders.md explains the choice):
    SPEED_TOLERANCE = 5 %: the set point of a rig drive is not its speed (an induction motor's
        slip is 2-5 %); a wrong line count is off by far more (2000 for 2500 lines: 25 %).
    RATIO_TOLERANCE = 0.5 %: the edge rates are measured over the whole record (or batch) to a
        few counts in 1e5; the ratio of rigid gears is exact, so anything beyond the TE's speed
        ripple (1e-4) is a wrong configuration (2400 for 2500 gear lines: 4 %).

The edge rate is robust to encoder faults: each interval d counts round(d / median) lines, so a
missing edge (d = 2 T) counts two lines and a spurious edge's two pieces count one together;
intervals of more than MAX_LINES_PER_INTERVAL lines (a dropout, a lost message, a stop) are left
out, with their time.

Pure numpy; the CLIs (gear-encoders, gear-diagnostics) and the nodes (te_node,
diagnostics_node) all call ``check_edges`` / ``check_te`` and format ``Mismatch.message``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_encoders.errors import EncoderDataError
from gear_encoders.speed_profile import SpeedSchedule
from gear_msgs_py.rig_config import PINION_SPEED_RANGE_HZ

if TYPE_CHECKING:
    from gear_msgs_py.messages import EdgeBatch
    from gear_msgs_py.rig_config import Encoder, RigConfig

SPEED_TOLERANCE = 0.05
RATIO_TOLERANCE = 0.005
#: Highest pinion speed the rig runs, Hz (6000 rpm): the end of the speed range every config,
#: the twin and the log importer accept (gear_msgs_py.rig_config.PINION_SPEED_RANGE_HZ).
MAX_PINION_SPEED_HZ = PINION_SPEED_RANGE_HZ[1]
#: A TE peak-to-peak above this many base pitches is refused (0.1 p_b = 1.33 mm on FZG C).
TE_PP_LIMIT_BASE_PITCHES = 0.1
#: Longest interval, in lines, that counts towards the edge rate (as edge_checks.MAX_MISSING).
MAX_LINES_PER_INTERVAL = 4
#: Fewest usable intervals for a rate (below that a stream is not checked).
MIN_INTERVALS = 8


@dataclass(frozen=True)
class Mismatch:
    """One disagreement between the configuration and the data.

    Attributes:
        check: 'pinion_speed', 'gear_speed', 'edge_rate_ratio', 'counter_bits',
            'counter_period', 'counter_wrap', 'rig_speed', 'te_peak_to_peak' or 'mesh_order'.
        measured: what the data says (unit in ``unit``).
        expected: what the configuration says or implies, or the limit.
        unit: unit of both numbers ('Hz', '1', 'bit', 's', 'm').
        tolerance: relative tolerance used (0 for the TE limit).
        message: one line naming both numbers, for a CLI error or a status.
    """

    check: str
    measured: float
    expected: float
    unit: str
    tolerance: float
    message: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {'check': self.check, 'measured': self.measured, 'expected': self.expected,
                'unit': self.unit, 'tolerance': self.tolerance, 'message': self.message}


@dataclass(frozen=True)
class Consistency:
    """Outcome of the checks: the mismatches found and the quantities measured.

    Attributes:
        mismatches: every disagreement beyond its tolerance (empty: consistent).
        measured: measured quantities by name (pinion_speed_hz, gear_speed_hz,
            edge_rate_ratio, te_peak_to_peak_m, ...), for the JSON of the tools.
        ratio_judged: the edge-rate ratio, the check that can tell a config from another
            (LiveChecks), was measured and judged: not when the streams share no span of
            counts or a shaft accelerates.
    """

    mismatches: tuple[Mismatch, ...] = ()
    measured: Mapping[str, float] = field(default_factory=dict)
    ratio_judged: bool = True

    @property
    def ok(self) -> bool:
        """True when nothing disagrees."""
        return not self.mismatches

    def __add__(self, other: Consistency) -> Consistency:
        """Both reports' mismatches and measurements."""
        return Consistency(self.mismatches + other.mismatches,
                           {**self.measured, **other.measured},
                           self.ratio_judged and other.ratio_judged)

    def line(self) -> str:
        """One line for an error or a status: the first mismatch, and how many more."""
        if not self.mismatches:
            return 'the rig config agrees with the data'
        more = len(self.mismatches) - 1
        tail = f' (and {more} more: {", ".join(m.check for m in self.mismatches[1:])})'
        return self.mismatches[0].message + (tail if more else '')

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: ``consistent``, ``mismatches``, ``measured``."""
        return {'consistent': self.ok, 'mismatches': [m.to_dict() for m in self.mismatches],
                'measured': {k: float(v) for k, v in self.measured.items()}}


class ConsistencyError(EncoderDataError):
    """The rig configuration contradicts the data; ``report`` holds every mismatch."""

    def __init__(self, report: Consistency) -> None:
        super().__init__(report.line())
        self.report = report


@dataclass(frozen=True)
class EdgeRate:
    """Edge rate of one stream.

    Attributes:
        edges_per_s: lines passing the head per second.
        intervals: intervals used.
        median_ticks: typical interval in timer counts.
        wraps: places where the count decreases (a wrap, or a count going backwards).
        narrow_wraps: those of them that a counter of ``narrow_bits`` bits explains as a wrap
            (the step modulo 2**narrow_bits is a normal interval), where the configured width
            reads a step backwards.
        narrow_bits: bits of the largest latched count, ceil(log2(largest + 1)).
        largest_tick: largest latched count.
    """

    edges_per_s: float
    intervals: int
    median_ticks: float
    wraps: int
    narrow_wraps: int
    narrow_bits: int
    largest_tick: int


def _ticks_of(stream: EdgeBatch | Sequence[EdgeBatch] | np.ndarray) -> tuple[np.ndarray, set]:
    """The latched counts of a stream (batches joined in order) and the batches' widths."""
    if isinstance(stream, np.ndarray):
        return stream.astype(np.int64), set()
    batches = [stream] if hasattr(stream, 'edge_ticks') else list(stream)
    if not batches:
        return np.empty(0, np.int64), set()
    ticks = np.concatenate([np.asarray(b.edge_ticks, dtype=np.int64) for b in batches])
    return ticks, {int(b.counter_bits) for b in batches}


#: Intervals per block of the local median that each interval's line count is judged by: a
#: speed that changes along the record (a run-up) changes the interval, so one median of the
#: whole record would count the slow end's intervals as several lines. 256 intervals are 10 ms
#: of a 2500-line disk at 10 Hz, over which a 10 -> 50 Hz run-up in 5 s changes speed < 1 %.
LOCAL_MEDIAN_INTERVALS = 256


def _local_median(steps: np.ndarray, good: np.ndarray, fallback: float) -> np.ndarray:
    """Median of the good intervals of each block of LOCAL_MEDIAN_INTERVALS, per interval."""
    block = LOCAL_MEDIAN_INTERVALS
    blocks = -(-steps.size // block)
    padded = np.full(blocks * block, np.nan)
    padded[:steps.size] = np.where(good, steps, np.nan)
    padded = padded.reshape(blocks, block)
    empty = ~np.any(np.isfinite(padded), axis=1)
    padded[empty, 0] = fallback  # a block of dropouts only: the record's median
    # the median of each row's finite values (NaN sort last): np.nanmedian goes through masked
    # arrays, 1000 times slower on rows this short, and te_node checks every batch
    ordered = np.sort(padded, axis=1)
    count = np.isfinite(ordered).sum(axis=1)
    low = np.take_along_axis(ordered, ((count - 1) // 2)[:, None], 1)[:, 0]
    high = np.take_along_axis(ordered, (count // 2)[:, None], 1)[:, 0]
    medians = 0.5 * (low + high)
    if blocks > 1 and steps.size - (blocks - 1) * block < block // 2:
        medians[-1] = medians[-2]  # a short last block: a few intervals make no median
    return np.repeat(medians, block)[:steps.size]


Intervals = tuple[np.ndarray, float, np.ndarray, np.ndarray]


def _intervals(ticks: np.ndarray, counter_bits: int) -> Intervals | None:
    """Unwrapped intervals, their median, the lines each spans and which count towards a rate.

    Each interval d counts round(d / m) lines, m the median of its block of
    LOCAL_MEDIAN_INTERVALS (a speed that changes along the record changes m); intervals of more
    than MAX_LINES_PER_INTERVAL lines or a step backwards are not usable.

    Returns:
        (steps, median, lines, usable), or None below MIN_INTERVALS forward intervals.
    """
    mask = (1 << int(counter_bits)) - 1
    ticks = np.asarray(ticks, dtype=np.int64)
    if ticks.size < MIN_INTERVALS + 1:
        return None
    steps = np.diff(ticks) & mask
    good = (steps > 0) & (steps <= mask >> 1)
    if np.count_nonzero(good) < MIN_INTERVALS:
        return None
    median = float(np.median(steps[good]))
    lines = np.rint(steps / _local_median(steps, good, median))
    usable = (steps <= mask >> 1) & (lines <= MAX_LINES_PER_INTERVAL)
    return steps, median, lines, usable


def edge_rate(ticks: np.ndarray, counter_bits: int, timer_hz: float,
              intervals: Intervals | None = None) -> EdgeRate | None:
    """Robust edge rate of one stream of latched counts.

    Args:
        ticks: latched counts in stream order (int64).
        counter_bits: counter width the counts wrap at.
        timer_hz: timer frequency.

    Returns:
        The rate, or None when fewer than MIN_INTERVALS intervals are usable.
    """
    intervals = intervals if intervals is not None else _intervals(ticks, counter_bits)
    if intervals is None:
        return None
    steps, median, lines, usable = intervals
    mask = (1 << int(counter_bits)) - 1
    ticks = np.asarray(ticks, dtype=np.int64)
    time_ticks = float(steps[usable].sum())
    if np.count_nonzero(usable) < MIN_INTERVALS or time_ticks <= 0:
        return None
    raw_steps = np.diff(ticks)
    wrapped = raw_steps < 0
    largest = int(ticks.max())
    narrow_bits = max(1, int(largest).bit_length())
    narrow_steps = raw_steps[wrapped] & ((1 << narrow_bits) - 1)
    narrow = (narrow_steps <= MAX_LINES_PER_INTERVAL * median) & (steps[wrapped] > mask >> 1)
    return EdgeRate(
        edges_per_s=float(lines[usable].sum()) * float(timer_hz) / time_ticks,
        intervals=int(np.count_nonzero(usable)),
        median_ticks=median,
        wraps=int(np.count_nonzero(wrapped)),
        narrow_wraps=int(np.count_nonzero(narrow)),
        narrow_bits=narrow_bits,
        largest_tick=largest,
    )


def _encoder(config: RigConfig, shaft: str) -> Encoder:
    found = [e for e in config.encoders if e.shaft == shaft]
    return found[0] if len(found) == 1 else config.encoder(shaft)


def _relative(measured: float, expected: float) -> float:
    return abs(measured / expected - 1.0) if expected > 0 else math.inf


def _counter_checks(config: RigConfig, shaft: str, widths: set, rate: EdgeRate | None,
                    expected_rate: float) -> list[Mismatch]:
    """Counter width of the batches, wrap period against the edge interval, wrap plausibility."""
    bits = int(config.timer.counter_bits)
    out = []
    for width in sorted(widths - {bits}):
        out.append(Mismatch(
            'counter_bits', float(width), float(bits), 'bit', 0.0,
            f'{shaft} edges were latched by a {width}-bit counter, the rig config says '
            f'{bits} bits'))
    wrap_s = 2.0**bits / float(config.timer.frequency_hz)
    if expected_rate > 0 and 1.0 / expected_rate >= 0.5 * wrap_s:
        out.append(Mismatch(
            'counter_period', 1.0 / expected_rate, 0.5 * wrap_s, 's', 0.0,
            f'{shaft} edges {1.0 / expected_rate:.3g} s apart at the configured speed do not fit '
            f'the {bits}-bit counter at {config.timer.frequency_hz:g} Hz (it wraps every '
            f'{wrap_s:.3g} s; intervals must stay below half of that)'))
    if rate is not None and rate.wraps and rate.narrow_wraps == rate.wraps \
            and rate.narrow_bits < min(widths | {bits}):
        out.append(Mismatch(
            'counter_wrap', float(rate.narrow_bits), float(bits), 'bit', 0.0,
            f'the {shaft} counts wrap at {1 << rate.narrow_bits} ({rate.narrow_bits} bits): '
            f'all {rate.wraps} wraps are normal intervals on a {rate.narrow_bits}-bit counter '
            f'and steps backwards on the {bits}-bit counter the rig config says'))
    return out


def _speed_mismatch(shaft: str, rate: EdgeRate, lines: int, expected_hz: float,
                    tolerance: float) -> Mismatch | None:
    measured = rate.edges_per_s / lines
    if _relative(measured, expected_hz) <= tolerance:
        return None
    per_rev = rate.edges_per_s / expected_hz
    return Mismatch(
        f'{shaft}_speed', measured, expected_hz, 'Hz', tolerance,
        f'{shaft} edges come at {rate.edges_per_s:.6g} /s: {measured:.4g} Hz with the config\'s '
        f'{lines} lines, but the rig config says {expected_hz:.4g} Hz (that is '
        f'{per_rev:.0f} edges per revolution, not {lines}; tolerance {100 * tolerance:g} %)')


@dataclass(frozen=True)
class SpeedWindows:
    """A shaft's measured speed in successive windows of one revolution of lines.

    Attributes:
        revs_start: turned angle at each window's first edge, revolutions from the stream start.
        revs_end: turned angle at its last edge.
        speed_hz: measured mean speed of the window (usable intervals only), Hz.
    """

    revs_start: np.ndarray
    revs_end: np.ndarray
    speed_hz: np.ndarray


def speed_windows(ticks: np.ndarray, counter_bits: int, timer_hz: float, lines: int,
                  first_index: int = 0, intervals: Intervals | None = None
                  ) -> SpeedWindows | None:
    """The speed along a stream, one revolution of lines per window (one window if shorter).

    The angle of each edge is its line count from the stream start (``first_index`` plus the
    lines of the intervals before it, each counted as in ``edge_rate``), so a missing or
    spurious edge does not shift the windows; a window keeps only its usable intervals' time.
    A window with fewer than MIN_INTERVALS usable intervals is left out.

    Returns:
        The windows, or None when the stream has too few edges for a rate.
    """
    found = intervals if intervals is not None else _intervals(ticks, counter_bits)
    if found is None:
        return None
    steps, _, counted, usable = found
    at = float(first_index) + np.concatenate(([0.0], np.cumsum(counted)))
    window = np.floor((at[:-1] - at[0]) / max(int(lines), 1)).astype(np.int64)
    window = np.cumsum(np.diff(window, prepend=window[0]) != 0)  # non-decreasing: 0, 1, ...
    size = int(window.max()) + 1
    used_lines = np.bincount(window, counted * usable, size)
    used_ticks = np.bincount(window, steps * usable, size)
    used = np.bincount(window, usable.astype(float), size)
    starts = np.flatnonzero(np.diff(window, prepend=-1))
    ends = np.append(starts[1:], window.size)
    keep = (used >= MIN_INTERVALS) & (used_ticks > 0)
    if not np.any(keep):
        return None
    return SpeedWindows(
        revs_start=at[starts][keep] / lines,
        revs_end=at[ends][keep] / lines,
        speed_hz=used_lines[keep] * float(timer_hz) / used_ticks[keep] / lines,
    )


def _profile_mismatch(shaft: str, windows: SpeedWindows, schedule: SpeedSchedule,
                      per_pinion: float, tolerance: float, what: str = '') -> Mismatch | None:
    """The windows' speeds against the configured schedule (a constant or a speed_profile).

    ``per_pinion`` is the shaft's speed per pinion speed (1 for the pinion, z1 / z2 for the
    gear); the shaft's angle is converted to the pinion's to place it on the schedule.
    ``what`` names the data in the message (default: '<shaft> edges').
    """
    what = what or f'{shaft} edges'
    pinion_start, pinion_end = windows.revs_start / per_pinion, windows.revs_end / per_pinion
    expected = schedule.mean_speed_hz(pinion_start, pinion_end) * per_pinion
    relative = np.abs(windows.speed_hz / expected - 1.0)
    worst = int(np.argmax(relative))
    if relative[worst] <= tolerance:
        return None
    low, high = float(windows.speed_hz.min()), float(windows.speed_hz.max())
    steady = high / low - 1.0 <= tolerance
    measured, wanted = float(windows.speed_hz[worst]), float(expected[worst])
    config = schedule.describe() + (f' of the pinion ({per_pinion:.4g} x on the gear)'
                                    if shaft == 'gear' else '')
    if schedule.is_constant and not steady:
        text = (f'{what} change speed from {windows.speed_hz[0]:.4g} to '
                f'{windows.speed_hz[-1]:.4g} Hz along the record ({low:.4g}..{high:.4g} Hz), '
                f'but the rig config says {config} (no speed_profile)')
    elif steady and not schedule.is_constant:
        text = (f'{what} hold a steady {low:.4g}..{high:.4g} Hz, but the rig config says '
                f'{config}')
    else:
        t_s = float(schedule.time_of_revs(0.5 * (pinion_start[worst] + pinion_end[worst])))
        text = (f'{what} turn at {measured:.4g} Hz at revolution '
                f'{windows.revs_start[worst]:.1f} (t = {t_s:.3g} s of the profile), but the '
                f'rig config says {wanted:.4g} Hz there ({config})')
    return Mismatch(f'{shaft}_speed', measured, wanted, 'Hz', tolerance,
                    f'{text}; tolerance {100 * tolerance:g} %')


def _first_index(stream: EdgeBatch | Sequence[EdgeBatch] | np.ndarray) -> int:
    """Stream index of the first edge (0 for bare counts)."""
    if isinstance(stream, np.ndarray):
        return 0
    batches = [stream] if hasattr(stream, 'edge_ticks') else list(stream)
    return int(batches[0].first_index) if batches else 0


def check_edges(
    config: RigConfig,
    pinion: EdgeBatch | Sequence[EdgeBatch] | np.ndarray,
    gear: EdgeBatch | Sequence[EdgeBatch] | np.ndarray,
    speed_tolerance: float = SPEED_TOLERANCE,
    ratio_tolerance: float = RATIO_TOLERANCE,
    first_index: Mapping[str, int] | None = None,
    intervals: Mapping[str, Intervals | None] | None = None,
) -> Consistency:
    """Compare both edge streams with the configuration (see the module docstring).

    Args:
        config: the rig configuration the edges came with.
        pinion: pinion stream: EdgeBatch, its messages in order, or latched counts.
        gear: gear stream, likewise (may be empty: only the pinion is checked).
        speed_tolerance: relative tolerance of the speeds.
        ratio_tolerance: relative tolerance of the edge-rate ratio.

    Returns:
        The mismatches (empty when consistent) and the measured speeds and ratio. A stream with
        too few edges (fewer than MIN_INTERVALS usable intervals) is not checked.

    The speed of each shaft is judged in windows of one revolution along the stream against
    the configured schedule (``speed_profile.SpeedSchedule``: the constant speed, or the
    speed_profile at the angle the window was measured at, the stream's edge 0 being t = 0); a
    steady record with a constant config is reported with its whole-record edge rate.
    ``first_index`` gives each stream's index of its first edge where the streams are bare
    counts or cut from a longer stream (default: the first batch's ``first_index``, or 0).
    ``intervals`` passes each stream's intervals where the caller has them already
    (``LiveChecks``), so they are not found twice.
    """
    pair = config.gear_pair
    z1, z2 = int(pair.pinion_teeth), int(pair.gear_teeth)
    n1 = int(_encoder(config, 'pinion').pulses_per_rev)
    n2 = int(_encoder(config, 'gear').pulses_per_rev)
    schedule = SpeedSchedule.of(config.operating_point)
    f1 = float(config.operating_point.pinion_speed_hz)
    slowest = schedule.range_hz[0]
    bits, timer_hz = int(config.timer.counter_bits), float(config.timer.frequency_hz)
    per_pinion = {'pinion': 1.0, 'gear': z1 / z2}
    lines = {'pinion': n1, 'gear': n2}
    mismatches: list[Mismatch] = []
    measured: dict[str, float] = {}
    rates: dict[str, EdgeRate | None] = {}
    fastest = 0.0
    for shaft, stream in (('pinion', pinion), ('gear', gear)):
        ticks, widths = _ticks_of(stream)
        counter = min(widths | {bits})
        found_intervals = ((intervals or {}).get(shaft) if shaft in (intervals or {})
                           else _intervals(ticks, counter))
        rate = edge_rate(ticks, counter, timer_hz, found_intervals)
        rates[shaft] = rate
        mismatches += _counter_checks(config, shaft, widths, rate,
                                      slowest * per_pinion[shaft] * lines[shaft])
        if rate is None:
            continue
        measured[f'{shaft}_speed_hz'] = rate.edges_per_s / lines[shaft]
        measured[f'{shaft}_edges_per_s'] = rate.edges_per_s
        start = (first_index or {}).get(shaft, _first_index(stream))
        # at a constant configured speed a stream of under two revolutions is one window, the
        # whole-record rate (te_node's batches): nothing to add
        windows = (speed_windows(ticks, counter, timer_hz, lines[shaft], start, found_intervals)
                   if not schedule.is_constant or ticks.size > 2 * lines[shaft] else None)
        if windows is not None:
            measured[f'{shaft}_speed_min_hz'] = float(windows.speed_hz.min())
            measured[f'{shaft}_speed_max_hz'] = float(windows.speed_hz.max())
            if shaft == 'pinion':
                fastest = float(windows.speed_hz.max())
        if f1 <= 0:
            continue
        found = _speed_mismatch(shaft, rate, lines[shaft], f1 * per_pinion[shaft],
                                speed_tolerance) if schedule.is_constant else None
        if windows is not None and (found is None or schedule.is_constant):
            varying = _profile_mismatch(shaft, windows, schedule, per_pinion[shaft],
                                        speed_tolerance)
            steady = windows.speed_hz.max() / windows.speed_hz.min() - 1.0 <= speed_tolerance
            if varying is not None and (found is None or not steady):
                found = varying  # a run-up against a constant config says so
        mismatches += [found] if found else []
    p, g = rates['pinion'], rates['gear']
    if p is not None and g is not None:
        ratio, expected = g.edges_per_s / p.edges_per_s, z1 * n2 / (z2 * n1)
        measured['edge_rate_ratio'] = ratio
        if _relative(ratio, expected) > ratio_tolerance:
            mismatches.append(Mismatch(
                'edge_rate_ratio', ratio, expected, '1', ratio_tolerance,
                f'gear/pinion edge-rate ratio is {ratio:.5g}, the rig config implies '
                f'z1 N2 / (z2 N1) = {z1}*{n2}/({z2}*{n1}) = {expected:.5g} (wrong line count '
                f'or tooth counts? tolerance {100 * ratio_tolerance:g} %)'))
    if p is not None:
        top = max(measured['pinion_speed_hz'], fastest)
        mismatches += check_speed_limit(top, speed_tolerance).mismatches
    return Consistency(tuple(mismatches), measured)


#: Checks a real change of speed also fails (a stop, a reversal, a speed step before the new
#: config arrives); every other check fails only when the config does not describe the rig.
SPEED_CHECKS = frozenset({'pinion_speed', 'gear_speed'})


class LiveChecks:
    """``check_edges`` for a live consumer: each batch against the other stream's recent edges.

    Both streams are cut to the span of timer counts they share (the newest batch and the
    other stream's last ``keep`` batches), so the edge-rate ratio compares the same stretch of
    time; while the shaft accelerates (ACCELERATION_LIMIT) the ratio is not judged.
    """

    def __init__(self, config: RigConfig, keep: int = 4) -> None:
        """Start with no edges.

        Args:
            config: the rig configuration to check against.
            keep: batches of each stream kept for the overlap.
        """
        from collections import deque

        self.config = config
        self._recent: dict[str, Any] = {'pinion': deque(maxlen=keep), 'gear': deque(maxlen=keep)}

    def push(self, batch: EdgeBatch) -> Consistency:
        """Check the new batch against the other stream's recent edges over the same counts.

        Both streams are cut to the span of counts they share, so that while the speed
        changes (a stop, a start) both rates are averages over the same stretch of time.
        """
        self._recent[batch.encoder].append(batch)
        own, _ = _ticks_of(batch)
        other_name = 'gear' if batch.encoder == 'pinion' else 'pinion'
        other, _ = _ticks_of(list(self._recent[other_name]))
        bits, timer_hz = int(self.config.timer.counter_bits), float(self.config.timer.frequency_hz)
        recent = self._recent[other_name]
        own, other, skips = _common_span(own, other, bits)
        streams = {batch.encoder: own, other_name: other}
        starts = {batch.encoder: batch.first_index + skips[0],
                  other_name: (recent[0].first_index if recent else 0) + skips[1]}
        found = {name: _intervals(ticks, bits) for name, ticks in streams.items()}
        report = check_edges(self.config, streams['pinion'], streams['gear'],
                             first_index=starts, intervals=found)
        mismatches = _counter_checks(self.config, batch.encoder, {int(batch.counter_bits)},
                                     None, 0.0)
        mismatches += report.mismatches
        judged = 'edge_rate_ratio' in report.measured
        if any(_accelerating(intervals, timer_hz) for intervals in found.values()):
            mismatches = [m for m in mismatches if m.check != 'edge_rate_ratio']
            judged = False
        return Consistency(tuple(mismatches), report.measured, ratio_judged=judged)


#: Relative rate difference between the halves of a window above which the shaft accelerates:
#: the two streams' edges then sample a changing speed up to an interval apart at the window's
#: ends, and their ratio is not judged (it errs by up to about limit x 2 / edges in the window).
ACCELERATION_LIMIT = 0.02


def _accelerating(intervals: Intervals | None, timer_hz: float) -> bool:
    """True when the two halves of a window differ in edge rate by more than the limit."""
    if intervals is None:
        return False
    steps, _, lines, usable = intervals
    half = steps.size // 2
    rates = []
    for part in (slice(None, half), slice(half, None)):
        used = usable[part]
        ticks = float(steps[part][used].sum())
        if np.count_nonzero(used) < MIN_INTERVALS or ticks <= 0:
            return False
        rates.append(float(lines[part][used].sum()) * timer_hz / ticks)
    return _relative(rates[1], rates[0]) > ACCELERATION_LIMIT


def _common_span(a: np.ndarray, b: np.ndarray, counter_bits: int
                 ) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """The counts of ``a`` and of ``b`` inside the span of counts both cover (wrap-aware).

    Returns:
        Both cut streams and how many leading counts each lost (their index offset).
    """
    if a.size < 2 or b.size < 2:
        return a, b[:0], (0, 0)
    mask = (1 << int(counter_bits)) - 1
    rel_a = (a - int(a[0])) & mask
    rel_b = (b - int(a[0])) & mask
    rel_b = np.where(rel_b > mask >> 1, rel_b - (mask + 1), rel_b)
    low, high = max(0, int(rel_b.min())), min(int(rel_a.max()), int(rel_b.max()))
    keep_a, keep_b = (rel_a >= low) & (rel_a <= high), (rel_b >= low) & (rel_b <= high)
    skips = (int(np.argmax(keep_a)) if keep_a.any() else 0,
             int(np.argmax(keep_b)) if keep_b.any() else 0)
    return a[keep_a], b[keep_b], skips


def check_speed_limit(pinion_speed_hz: float, tolerance: float = SPEED_TOLERANCE) -> Consistency:
    """Refuse a pinion speed the rig cannot run (above MAX_PINION_SPEED_HZ, or not finite).

    The limit gets the relative ``tolerance`` of every other speed check: a record at the top
    speed reads a little above it (one-revolution windows of the twin's 100 Hz bags give
    100.003 Hz, a drive's set point is not its speed), which is no speed the rig cannot run.
    """
    limit = MAX_PINION_SPEED_HZ * (1.0 + tolerance)
    if math.isfinite(pinion_speed_hz) and pinion_speed_hz <= limit:
        return Consistency()
    return Consistency((Mismatch(
        'rig_speed', float(pinion_speed_hz), MAX_PINION_SPEED_HZ, 'Hz', tolerance,
        f'the pinion would turn at {pinion_speed_hz:.6g} Hz, faster than the rig can run '
        f'({MAX_PINION_SPEED_HZ:g} Hz, tolerance {100 * tolerance:g} %): the data or the rig '
        'config is wrong'),))


def te_limit_m(config: RigConfig) -> float:
    """Largest TE peak-to-peak accepted, m: TE_PP_LIMIT_BASE_PITCHES base pitches of the pinion.

    The base pitch p_b = 2 pi r_b1 / z1 (ISO 21771) is the spacing of the teeth along the line
    of action; a TE of a whole pitch would mean a tooth skipped. Tooth deflections and
    manufacturing errors are tens of um (ISO 6336-1), a tenth of a pitch (1.33 mm on FZG C)
    leaves a factor ten above any loaded, worn, eccentric pair.
    """
    pair = config.gear_pair
    return TE_PP_LIMIT_BASE_PITCHES * 2.0 * math.pi * float(pair.base_radius_m[0]) / int(
        pair.pinion_teeth)


def check_te(config: RigConfig, te_rad: np.ndarray) -> Consistency:
    """Refuse a TE that no gear pair can have (peak-to-peak above ``te_limit_m``).

    Args:
        config: the rig configuration (base radius, tooth count).
        te_rad: TE samples, rad of pinion rotation.

    Returns:
        A 'te_peak_to_peak' mismatch when the finite samples span more than the limit, else
        no mismatch; ``measured['te_peak_to_peak_m']`` in both cases (when there are samples).
    """
    te = np.asarray(te_rad, dtype=float)
    te = te[np.isfinite(te)]  # NaN or inf samples are refused by the analysis, with that name
    if te.size == 0:
        return Consistency()
    rb1 = float(config.gear_pair.base_radius_m[0])
    ptp = float(np.ptp(te)) * rb1
    limit = te_limit_m(config)
    measured = {'te_peak_to_peak_m': ptp}
    mismatches: list[Mismatch] = []
    if ptp > limit:
        mismatches.append(Mismatch(
            'te_peak_to_peak', ptp, limit, 'm', 0.0,
            f'the reconstructed TE spans {ptp:.4g} m peak to peak, more than {limit:.3g} m (a '
            f'tenth of a base pitch): the rig config does not describe these edges'))
    mesh = check_mesh_order(config, te)
    return Consistency(tuple(mismatches) + mesh.mismatches, {**measured, **mesh.measured})


#: Shaft orders below this are left out of the mesh-order search: encoder eccentricity and
#: run-out put a large line at 1x and 2x pinion revolution, which is no mesh line.
MESH_SEARCH_MIN_ORDER = 3.0
#: Fewest configured pinion revolutions in a TE record for the mesh-order check.
MESH_MIN_REVS = 2.0
#: The strongest line is judged only when it stands this many times above the median amplitude
#: of the searched band (a gear pair's mesh line stands orders of magnitude above it).
MESH_MIN_PROMINENCE = 10.0


#: Bins off m z1 the strongest line may lie when the config has a speed_profile: a harmonic
#: that sweeps through a resonance in a run-up turns its phase by about pi across it (the
#: receptance's phase), which splits its line in the whole-record angle spectrum so that the
#: strongest bin may sit a bin or two beside m z1. A wrong tooth or line count moves the line
#: by whole orders, far more than 3 bins (0.02 orders on a 150-revolution record).
MESH_RUNUP_BINS = 3.0


def strongest_order(te_rad: np.ndarray, samples_per_rev: int) -> tuple[float, float] | None:
    """Order (per configured pinion revolution) of the strongest TE line above 3x, and the bin.

    The TE is sampled once per pinion edge, ``samples_per_rev`` samples per revolution, so bin
    k of the n-point spectrum is order k samples_per_rev / n. Mean and linear trend are
    removed and a Hann window keeps a strong line's leakage off its neighbours. One rfft.

    Returns:
        (order, bin width in orders), or None when the record is shorter than MESH_MIN_REVS or
        no line stands MESH_MIN_PROMINENCE times above the band's median.
    """
    te = np.asarray(te_rad, dtype=float)
    n = te.size
    if samples_per_rev <= 0 or n < MESH_MIN_REVS * samples_per_rev:
        return None
    x = np.arange(n, dtype=float)
    te = te - np.polyval(np.polyfit(x, te, 1), x)
    amplitude = np.abs(np.fft.rfft(te * np.hanning(n)))
    bin_orders = samples_per_rev / n
    first = math.ceil(MESH_SEARCH_MIN_ORDER / bin_orders)
    if first >= amplitude.size:
        return None
    band = amplitude[first:]
    k = int(np.argmax(band))
    if not band[k] > MESH_MIN_PROMINENCE * float(np.median(band)):
        return None  # no line stands out (a zero or white-noise TE): nothing to judge
    return (first + k) * bin_orders, bin_orders


def check_mesh_order(config: RigConfig, te_rad: np.ndarray) -> Consistency:
    """Refuse a TE whose strongest line (above 3x) is no multiple of the configured z1.

    A spur or helical pair's TE is dominated by the mesh order, z1 per pinion revolution, and
    its harmonics (ISO 21771 kinematics; the tooth-pair stiffness varies with the mesh period).
    The TE comes one sample per pinion edge, N1 per configured revolution, so with the right z1
    and N1 the strongest line of the spectrum in pinion orders sits at m z1 (within half a bin).
    This catches what the edge rates cannot: tooth counts changed in the same ratio (32/48
    for 16/24) or both line counts halved with the speed doubled. With a speed_profile the
    line may lie up to MESH_RUNUP_BINS bins off m z1.

    Returns:
        A 'mesh_order' mismatch naming the strongest order and z1, else none;
        ``measured['te_strongest_order']`` whenever the record is long enough.
    """
    z1 = int(config.gear_pair.pinion_teeth)
    n1 = int(_encoder(config, 'pinion').pulses_per_rev)
    found = strongest_order(te_rad, n1) if z1 <= n1 / 2 else None
    if found is None:
        return Consistency()
    order, bin_orders = found
    measured = {'te_strongest_order': order}
    harmonic = max(1, round(order / z1))
    steady = SpeedSchedule.of(config.operating_point).is_constant
    if abs(order - harmonic * z1) <= (0.5 if steady else MESH_RUNUP_BINS) * bin_orders:
        return Consistency((), measured)
    return Consistency((Mismatch(
        'mesh_order', order, float(z1), '1', 0.0,
        f'the strongest TE line is at order {order:.4g} per pinion revolution of the config\'s '
        f'{n1} lines, no multiple of the mesh order z1 = {z1} the rig config says: the tooth or '
        f'line counts of the rig config do not describe these edges'),), measured)


def check_te_stream(config: RigConfig, edge_index: np.ndarray, time_s: np.ndarray,
                    te_rad: np.ndarray, speed_tolerance: float = SPEED_TOLERANCE) -> Consistency:
    """Check a TE stream (one sample per pinion edge) against the configuration.

    For a consumer that sees the TE but not the edges (diagnostics_node, a bag with a recorded
    TE stream): the pinion speed from the sample rate, (index span / time span) / N1, against
    the configured speed and the rig's limit, and the TE peak-to-peak and mesh order
    (``check_te``; a mesh-order mismatch is listed after the speed's, the more direct finding).

    Args:
        config: the rig configuration.
        edge_index: pinion line number of each sample.
        time_s: time of each sample, s.
        te_rad: the TE samples, rad.

    Returns:
        The mismatches and ``measured`` pinion_speed_hz / te_peak_to_peak_m.
    """
    index = np.asarray(edge_index, dtype=np.int64)
    t = np.asarray(time_s, dtype=float)
    report = check_te(config, te_rad)
    if index.size < MIN_INTERVALS + 1 or not t[-1] > t[0]:
        return report
    lines = int(_encoder(config, 'pinion').pulses_per_rev)
    speed = float(index[-1] - index[0]) / float(t[-1] - t[0]) / lines
    nominal = float(config.operating_point.pinion_speed_hz)
    schedule = SpeedSchedule.of(config.operating_point)
    mismatches = [m for m in report.mismatches if m.check != 'mesh_order']
    mesh = [m for m in report.mismatches if m.check == 'mesh_order']  # named after the speed
    windows = te_speed_windows(index, t, lines)
    measured = {**report.measured, 'pinion_speed_hz': speed}
    fastest = speed
    if windows is not None:
        fastest = max(speed, float(windows.speed_hz.max()))
        measured['pinion_speed_min_hz'] = float(windows.speed_hz.min())
        measured['pinion_speed_max_hz'] = float(windows.speed_hz.max())
        steady = windows.speed_hz.max() / windows.speed_hz.min() - 1.0 <= speed_tolerance
        if not (schedule.is_constant and steady):
            found = _profile_mismatch('pinion', windows, schedule, 1.0, speed_tolerance,
                                      'the TE samples (one per pinion edge)')
            if found is not None:
                limit = check_speed_limit(fastest, speed_tolerance).mismatches
                mismatches += [found, *limit, *mesh]
                return Consistency(tuple(mismatches), measured)
    if schedule.is_constant and nominal > 0 and _relative(speed, nominal) > speed_tolerance:
        mismatches.append(Mismatch(
            'pinion_speed', speed, nominal, 'Hz', speed_tolerance,
            f'the TE samples (one per pinion edge) come at {speed * lines:.6g} /s: {speed:.4g} Hz '
            f'with the config\'s {lines} lines, but the rig config says {nominal:.4g} Hz (that is '
            f'{speed * lines / nominal:.0f} edges per revolution, not {lines}; tolerance '
            f'{100 * speed_tolerance:g} %)'))
    mismatches += check_speed_limit(fastest, speed_tolerance).mismatches
    return Consistency(tuple(mismatches + mesh), measured)


def te_speed_windows(edge_index: np.ndarray, time_s: np.ndarray, lines: int
                     ) -> SpeedWindows | None:
    """The pinion speed along a TE stream, one revolution of samples (lines) per window.

    Each window's speed is its edge-index span over its time span, / N1; windows of fewer than
    MIN_INTERVALS + 1 samples or no time span are left out.

    Returns:
        The windows, or None when none is left.
    """
    index = np.asarray(edge_index, dtype=np.int64)
    t = np.asarray(time_s, dtype=float)
    if index.size < MIN_INTERVALS + 1:
        return None
    window = (index - index[0]) // max(int(lines), 1)
    starts = np.flatnonzero(np.diff(window, prepend=window[0] - 1))
    ends = np.append(starts[1:], index.size) - 1
    span_t = t[ends] - t[starts]
    keep = (ends - starts >= MIN_INTERVALS) & (span_t > 0)
    if not np.any(keep):
        return None
    starts, ends = starts[keep], ends[keep]
    return SpeedWindows(
        revs_start=index[starts] / lines,
        revs_end=index[ends] / lines,
        speed_hz=(index[ends] - index[starts]) / span_t[keep] / lines,
    )
