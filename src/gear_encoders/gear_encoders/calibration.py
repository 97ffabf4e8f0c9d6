"""Encoder calibration: per-line angular errors learnt by synchronous averaging over revolutions.

Graduation errors and disk eccentricity are fixed to each disk, repeat every revolution and sit
exactly on the shaft-order lines where pitting sidebands appear; they dominate quantisation by
orders of magnitude. On a healthy run each revolution r gives every line n an apparent angle
from its time: the shaft's angle over the revolution is modelled as uniformly accelerated,
theta(tau) = w tau + a tau^2 / 2 (tau from the revolution's line 0), with w and a fitted exactly
through the times at which the same line 0 passes one and two revolutions later (one before and
one after for the last revolution), so that line 0's own error cancels. At a steady speed a = 0
and this is 2 pi (t[rN+n] - t[rN]) / (t[(r+1)N] - t[rN]); in a run-up (10 -> 50 Hz in 5 s the
speed changes by 8 % over a revolution at 10 Hz) the constant-speed model would read the
acceleration as line errors of up to 0.06 rad, a thousand times the graduation errors. Minus the
nominal 2 pi n / N, averaged over the revolutions, this is the line's position error plus
whatever shaft-synchronous motion the run had. Mesh harmonics are synchronous too
(Z teeth per revolution), so the orders that are multiples of the tooth count are removed from
the learnt errors: they belong to the TE, and the encoder error content at those orders stays
uncorrected (about 1/Z of a random graduation error's energy).

Line numbers are those of the calibration stream (line 0 = its first edge). A later stream
starts at an unknown line of the disk; `line_phase` finds it by circular cross-correlation of
that stream's own synchronous average with the calibration.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_encoders.edge_checks import FLAG_SUSPECT, EdgeCleaner
from gear_encoders.errors import CalibrationError

if TYPE_CHECKING:
    from gear_msgs_py.rig_config import RigConfig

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

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON."""
        return {'encoder': self.encoder, 'errors_rad': self.errors_rad.tolist(),
                'revolutions': self.revolutions, 'teeth': self.teeth}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LineErrors:
        """Inverse of to_dict.

        Args:
            data: dict with keys encoder, errors_rad, revolutions, teeth.

        Returns:
            The line errors.

        Raises:
            CalibrationError: keys missing or errors not a finite 1-D list.
        """
        try:
            errors = np.asarray(data['errors_rad'], dtype=np.float64)
            out = cls(str(data['encoder']), errors, int(data['revolutions']), int(data['teeth']))
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f'line errors need encoder, errors_rad, revolutions, teeth: '
                                   f'{exc}') from None
        if errors.ndim != 1 or errors.size == 0 or not np.all(np.isfinite(errors)):
            raise CalibrationError('line errors_rad must be a non-empty list of finite numbers.')
        return out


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

    def to_json(self) -> str:
        """JSON text of both encoders' line errors (phases are per stream, not stored).

        Raises:
            CalibrationError: a line error is NaN or infinite (never written as bare NaN).
        """
        for errors in (self.pinion, self.gear):
            if not np.all(np.isfinite(errors.errors_rad)):
                raise CalibrationError(f'the learnt {errors.encoder} line errors are not all '
                                       f'finite: calibration not written')
        return json.dumps({'schema': 'gear_twin/encoder_calibration', 'version': 1,
                           'pinion': self.pinion.to_dict(), 'gear': self.gear.to_dict()},
                          allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> EncoderCalibration:
        """Read a calibration written by to_json (phases 0).

        Args:
            text: JSON text.

        Returns:
            The calibration.

        Raises:
            CalibrationError: not a calibration of this schema.
        """
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CalibrationError(f'calibration is not valid JSON: {exc}') from None
        if not isinstance(data, dict) or data.get('schema') != 'gear_twin/encoder_calibration':
            raise CalibrationError('not a gear_twin/encoder_calibration JSON document.')
        if data.get('version') != 1:
            raise CalibrationError(f"calibration version {data.get('version')!r} is not "
                                   f'supported (this reader knows version 1)')
        return cls(LineErrors.from_dict(data.get('pinion', {})),
                   LineErrors.from_dict(data.get('gear', {})))

    @classmethod
    def from_file(cls, path: str | Path) -> EncoderCalibration:
        """Read a calibration file written by `gear-encoders calibrate`.

        Raises:
            CalibrationError: the file cannot be read, is not UTF-8 text, or is not a
                calibration (the message names the file).
        """
        try:
            text = Path(path).read_text(encoding='utf-8')
        except OSError as exc:
            raise CalibrationError(f'cannot read calibration {path}: {exc.strerror}') from None
        except UnicodeDecodeError as exc:
            raise CalibrationError(f'calibration {path} is not a JSON text file (byte '
                                   f'{exc.start} is not UTF-8)') from None
        try:
            return cls.from_json(text)
        except CalibrationError as exc:
            raise CalibrationError(f'calibration {path}: {exc}') from None

    def aligned_to(self, pinion: Sequence, gear: Sequence, counter_bits: int) -> EncoderCalibration:
        """The same calibration with the line phases of two new streams (see line_phase).

        Args:
            pinion: the new pinion stream's EdgeBatch messages.
            gear: the new gear stream's EdgeBatch messages.
            counter_bits: counter width.

        Returns:
            A calibration whose phases point each stream's line 0 at its disk line.

        Raises:
            CalibrationError: a stream is too short to find its phase.
        """
        return replace(self, pinion_phase=line_phase(self.pinion, pinion, counter_bits),
                       gear_phase=line_phase(self.gear, gear, counter_bits))


def _clean_lines(
    batches: Sequence, encoder: str, pulses_per_rev: int, counter_bits: int
) -> tuple[np.ndarray, ...]:
    """Unwrapped counts and line numbers of the unsuspected edges of one stream."""
    cleaner = EdgeCleaner(encoder, counter_bits, pulses_per_rev)
    parts = [cleaner.push(b.first_index, b.edge_ticks) for b in batches]
    ticks = np.concatenate([p.ticks for p in parts])
    lines = np.concatenate([p.lines for p in parts])
    good = (np.concatenate([p.flags for p in parts]) & FLAG_SUSPECT) == 0
    return ticks[good], lines[good]


def _accelerated_angles(table: np.ndarray, boundaries: np.ndarray) -> np.ndarray:
    """Angle of each line's time in its revolution, the shaft uniformly accelerated over it.

    Args:
        table: times of the lines of each revolution (revolutions x N), counts.
        boundaries: times of line 0 of each revolution and of the one after the last
            (revolutions + 1).

    Returns:
        theta = w tau + a tau^2 / 2 per line (tau from the revolution's line 0), w and a solved
        from two further passes of line 0 at +-2 pi and 4 pi (NaN where a time is missing; a
        single revolution falls back to the constant speed through its end).
    """
    rows = table.shape[0]
    start = boundaries[:rows]
    tau1 = boundaries[1:rows + 1] - start  # one revolution later
    later = np.full(rows, np.nan)
    later[:rows - 1] = boundaries[2:rows + 1] - start[:rows - 1]  # two revolutions later
    earlier = np.full(rows, np.nan)
    earlier[1:] = boundaries[:rows - 1] - start[1:]  # one revolution earlier (negative)
    last = ~np.isfinite(later)
    tau2 = np.where(last, earlier, later)
    theta2 = np.where(last, -2 * np.pi, 4 * np.pi)
    # w tau1 + a tau1^2 / 2 = 2 pi and w tau2 + a tau2^2 / 2 = theta2, solved for w and a
    det = 0.5 * tau1 * tau2 * (tau2 - tau1)
    with np.errstate(invalid='ignore', divide='ignore'):
        w = (2 * np.pi * 0.5 * tau2**2 - theta2 * 0.5 * tau1**2) / det
        a = (tau1 * theta2 - tau2 * 2 * np.pi) / det
    steady = ~np.isfinite(w) | ~np.isfinite(a)  # no second pass of line 0 (one revolution)
    w = np.where(steady, 2 * np.pi / tau1, w)
    a = np.where(steady, 0.0, a)
    tau = table - start[:, None]
    return w[:, None] * tau + 0.5 * a[:, None] * tau**2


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
    ticks, lines = _clean_lines(batches, encoder, n, counter_bits)
    revolutions = int(lines[-1]) // n if lines.size else 0
    times = np.full(revolutions * n + 1, np.nan)
    inside = lines <= revolutions * n
    times[lines[inside]] = (ticks[inside] - ticks[0]).astype(np.float64)
    table = times[:revolutions * n].reshape(revolutions, n)
    apparent = _accelerated_angles(table, times[::n][:revolutions + 1])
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


def learn_calibration(pinion: Sequence, gear: Sequence, config: RigConfig) -> EncoderCalibration:
    """Learn both encoders' line errors from a healthy run (phases 0: the run's own lines).

    Args:
        pinion: the pinion stream's EdgeBatch messages.
        gear: the gear stream's EdgeBatch messages.
        config: rig configuration (tooth counts, lines per revolution, counter width).

    Returns:
        The calibration.

    Raises:
        CalibrationError: a stream is too short.
    """
    bits = int(config.timer.counter_bits)
    pair = config.gear_pair
    learnt = [
        learn_line_errors(batches, shaft, int(config.encoder(shaft).pulses_per_rev), teeth, bits)
        for batches, shaft, teeth in ((pinion, 'pinion', pair.pinion_teeth),
                                      (gear, 'gear', pair.gear_teeth))
    ]
    return EncoderCalibration(*learnt)
