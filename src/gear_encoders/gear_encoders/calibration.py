"""Encoder calibration: per-line angular errors learnt by synchronous averaging (DESIGN.md s. 5).

Graduation errors and disk eccentricity are fixed to each disk, repeat every revolution and sit
exactly on the shaft-order lines where pitting sidebands appear; they dominate quantisation by
orders of magnitude. On a healthy run each revolution r gives every line n an apparent angle
2 pi (t[rN+n] - t[rN]) / (t[(r+1)N] - t[rN]) (the speed taken as constant over one revolution);
minus the nominal 2 pi n / N, averaged over the revolutions, this is the line's position error
plus whatever shaft-synchronous motion the run had. Mesh harmonics are synchronous too
(Z teeth per revolution), so the orders that are multiples of the tooth count are removed from
the learnt errors: they belong to the TE, and the encoder error content at those orders stays
uncorrected (about 1/Z of a random graduation error's energy).

Line numbers are those of the calibration stream (line 0 = its first edge). A later stream
starts at an unknown line of the disk; `line_phase` finds it by circular cross-correlation of
that stream's own synchronous average with the calibration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gear_encoders.edge_checks import FLAG_SUSPECT, EdgeCleaner
from gear_encoders.errors import CalibrationError

MIN_REVOLUTIONS = 4


@dataclass(frozen=True)
class LineErrors:
    """Learnt per-line angular errors of one encoder disk.

    Attributes:
        encoder: encoder name.
        errors_rad: error of line n (rad), n counted from the calibration stream's first edge,
            zero mean, orders that are multiples of `teeth` removed.
        revolutions: number of complete revolutions averaged.
        teeth: tooth count of the wheel on this shaft (its mesh orders were removed).
    """

    encoder: str
    errors_rad: np.ndarray
    revolutions: int
    teeth: int


@dataclass(frozen=True)
class EncoderCalibration:
    """Both encoders' line errors and where each reconstructed stream starts on its disk.

    Attributes:
        pinion: pinion encoder line errors.
        gear: gear encoder line errors.
        pinion_phase: calibration line number of the pinion stream's first edge.
        gear_phase: calibration line number of the gear stream's first edge.
    """

    pinion: LineErrors
    gear: LineErrors
    pinion_phase: int = 0
    gear_phase: int = 0


def _clean_lines(batches: Sequence, encoder: str, counter_bits: int) -> tuple[np.ndarray, ...]:
    """Unwrapped counts and line numbers of the unsuspected edges of one stream."""
    cleaner = EdgeCleaner(encoder, counter_bits)
    parts = [cleaner.push(b.first_index, b.edge_ticks) for b in batches]
    ticks = np.concatenate([p.ticks for p in parts])
    lines = np.concatenate([p.lines for p in parts])
    good = (np.concatenate([p.flags for p in parts]) & FLAG_SUSPECT) == 0
    return ticks[good], lines[good]


def synchronous_average(
    batches: Sequence, encoder: str, pulses_per_rev: int, counter_bits: int
) -> tuple[np.ndarray, int]:
    """Mean apparent angle error of each line over the complete revolutions of a stream.

    Args:
        batches: the stream's EdgeBatch messages, in order.
        encoder: encoder name.
        pulses_per_rev: lines per revolution N.
        counter_bits: counter width.

    Returns:
        (error of line n in rad, zero mean; number of revolutions averaged).

    Raises:
        CalibrationError: fewer than MIN_REVOLUTIONS complete revolutions.
    """
    n = int(pulses_per_rev)
    ticks, lines = _clean_lines(batches, encoder, counter_bits)
    revolutions = int(lines[-1]) // n if lines.size else 0
    times = np.full(revolutions * n + 1, np.nan)
    inside = lines <= revolutions * n
    times[lines[inside]] = (ticks[inside] - ticks[0]).astype(np.float64)
    starts = times[0:revolutions * n:n]
    ends = times[n::n]
    table = times[:revolutions * n].reshape(revolutions, n)
    apparent = 2 * np.pi * (table - starts[:, None]) / (ends - starts)[:, None]
    complete = np.all(np.isfinite(apparent), axis=1)
    if np.count_nonzero(complete) < MIN_REVOLUTIONS:
        raise CalibrationError(
            f'encoder {encoder!r}: {np.count_nonzero(complete)} complete revolutions in the '
            f'record, at least {MIN_REVOLUTIONS} are needed for a calibration.'
        )
    error = apparent[complete].mean(axis=0) - 2 * np.pi * np.arange(n) / n
    return error - error.mean(), int(np.count_nonzero(complete))


def without_orders(errors_rad: np.ndarray, teeth: int) -> np.ndarray:
    """Remove the mean and the orders k * teeth (the mesh harmonics) from per-line errors.

    Args:
        errors_rad: per-line errors over one revolution.
        teeth: tooth count of the wheel on the shaft.

    Returns:
        The filtered errors.
    """
    spectrum = np.fft.rfft(errors_rad)
    spectrum[::int(teeth)] = 0.0
    return np.fft.irfft(spectrum, n=errors_rad.size)


def learn_line_errors(
    batches: Sequence, encoder: str, pulses_per_rev: int, teeth: int, counter_bits: int
) -> LineErrors:
    """Learn one encoder's per-line errors from a healthy run.

    Args:
        batches: the encoder's EdgeBatch messages, in order (a healthy, steady run).
        encoder: encoder name.
        pulses_per_rev: lines per revolution.
        teeth: tooth count of the wheel on that shaft.
        counter_bits: counter width.

    Returns:
        The learnt line errors.

    Raises:
        CalibrationError: the run is too short.
    """
    average, revolutions = synchronous_average(batches, encoder, pulses_per_rev, counter_bits)
    return LineErrors(encoder, without_orders(average, teeth), revolutions, int(teeth))


def line_phase(reference: LineErrors, batches: Sequence, counter_bits: int) -> int:
    """Calibration line number of a new stream's first edge (circular cross-correlation).

    Args:
        reference: the calibration of this encoder.
        batches: the new stream's EdgeBatch messages (at least MIN_REVOLUTIONS revolutions).
        counter_bits: counter width.

    Returns:
        phase such that stream line l is calibration line (l + phase) mod N.

    Raises:
        CalibrationError: the stream is too short.
    """
    n = reference.errors_rad.size
    own, _ = synchronous_average(batches, reference.encoder, n, counter_bits)
    own = without_orders(own, reference.teeth)
    # own[l] ~ reference[(l + phase) mod N]; the correlation peaks at that shift
    correlation = np.fft.irfft(np.fft.rfft(reference.errors_rad) * np.conj(np.fft.rfft(own)), n=n)
    return int(np.argmax(correlation))
