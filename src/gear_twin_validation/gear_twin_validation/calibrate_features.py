"""The TE features a calibration fits, read from bags (docs/calibration.md).

A bag's TE comes through the measured-data path (``gear_diagnostics.records.load_record``:
recorded TE, or Eq. 6 reconstruction from the edges, config checked against the data), so a
bag imported with ``gear-bag import-log`` is read as a simulated one. Per bag:

- constant speed: the mesh harmonics H1..H10 (um on the pinion base circle) of the last
  whole hunting periods (Blackman spectrum, ``gear_diagnostics.spectrum``);
- a speed profile (run-up, coast-down): the order tracks and the resonances found in them
  (``gear_diagnostics.orders``), each with its frequency and damping ratio.

The mean TE is not a feature: the angular method fixes the TE offset at the first sample
(``gear_encoders.reconstruct``), so a measured mean says nothing about the load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_twin_validation.errors import ValidationError

if TYPE_CHECKING:
    from gear_msgs_py.rig_config import RigConfig

HARMONIC_COUNT = 10
HUNTING_REVS = 3  # 16/24 teeth: the tooth pairs repeat every 3 pinion revolutions
SETTLE_S = 0.1    # start of a constant-speed record left out (start-up transient)
#: Harmonics below this fraction of H1 are left out (quantisation and leakage floor).
HARMONIC_FLOOR = 2e-3


class CalibrationError(ValidationError):
    """Bags that cannot be calibrated against (fault, mixed gear pairs, no TE features)."""


@dataclass
class BagFeatures:
    """The features of one bag.

    Attributes:
        path: the bag.
        kind: 'constant' or 'profile'.
        load_stage: FZG load stage (None with an explicit torque).
        pinion_torque_nm: the load.
        pinion_speed_hz: constant speed, or the profile's speed at t = 0.
        duration_s: the TE record's length from the first pinion edge (s).
        harmonics_um: H1..H10 (constant speed).
        track_speed_hz: window speeds of the order tracks (profile).
        track_um: (windows, 10) order-track amplitudes (profile).
        resonances: resonances of the order analysis (profile), frequency and damping.
        config: the bag's rig config.
        notes: what was left out and why.
    """

    path: str
    kind: str
    load_stage: int | None
    pinion_torque_nm: float
    pinion_speed_hz: float
    duration_s: float = 0.0
    harmonics_um: np.ndarray = field(default_factory=lambda: np.zeros(0))
    track_speed_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    track_um: np.ndarray = field(default_factory=lambda: np.zeros((0, HARMONIC_COUNT)))
    resonances: list[dict[str, Any]] = field(default_factory=list)
    config: RigConfig | None = None
    notes: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """JSON-ready description (no arrays of the tracks)."""
        out: dict[str, Any] = {'bag': self.path, 'kind': self.kind, 'load_stage': self.load_stage,
                               'pinion_torque_nm': self.pinion_torque_nm,
                               'pinion_speed_hz': self.pinion_speed_hz}
        if self.kind == 'constant':
            out['harmonics_um'] = [float(v) for v in self.harmonics_um]
        else:
            out['track_windows'] = int(self.track_speed_hz.size)
            out['resonances'] = [{'frequency_hz': r['frequency_hz'],
                                  'damping_ratio': r.get('damping_ratio'),
                                  'harmonics': list(r.get('harmonics', []))}
                                 for r in self.resonances]
        if self.notes:
            out['notes'] = list(self.notes)
        return out


def te_harmonics_um(te_rad: np.ndarray, edge_index: np.ndarray, time_s: np.ndarray,
                    config: RigConfig, settle_s: float = SETTLE_S) -> np.ndarray:
    """H1..H10 (um) of a constant-speed TE record: its last whole hunting periods after settle.

    Raises:
        CalibrationError: fewer than one hunting period after the settling time, or a gap.
    """
    from gear_diagnostics.harmonics import mesh_harmonics
    from gear_diagnostics.spectrum import mean_pinion_rotation_hz, te_spectrum

    n1 = config.encoders[0].pulses_per_rev
    keep = time_s >= time_s[0] + settle_s
    index, te, t = edge_index[keep], te_rad[keep], time_s[keep]
    period = HUNTING_REVS * n1
    periods = int((index.size - 1) // period) if index.size else 0
    if periods < 1:
        raise CalibrationError(f'the constant-speed record holds less than one hunting period '
                               f'({HUNTING_REVS} pinion revolutions) after {settle_s:g} s')
    index, te, t = index[-periods * period:], te[-periods * period:], t[-periods * period:]
    if np.any(np.diff(index) != 1):
        raise CalibrationError('the TE record has gaps in its analysed part')
    speed = mean_pinion_rotation_hz(index, t, n1)
    spectrum = te_spectrum(te, n1, speed, pad_factor=1)
    h = mesh_harmonics(spectrum, config.gear_pair.pinion_teeth, HARMONIC_COUNT)
    return h.amplitude * float(config.gear_pair.base_radius_m[0]) * 1e6


def _verdict(record: Any) -> str | None:
    """The record's verdict as ``gear-diagnostics analyze`` gives it (None if it cannot run)."""
    from gear_diagnostics.analysis import analyze_te
    from gear_diagnostics.errors import DiagnosticsError

    try:
        return str(analyze_te(record.te, record.config).verdict)
    except (DiagnosticsError, ValueError):
        return None


def bag_features(path: str | Path, force: bool = False) -> BagFeatures:
    """Read one bag and compute its features.

    Raises:
        CalibrationError: unreadable bag, a fault diagnosis (unless ``force``), or no feature.
    """
    from gear_diagnostics.errors import DiagnosticsError
    from gear_diagnostics.records import load_record

    try:
        record = load_record(path, force=force)
    except (DiagnosticsError, ValueError, OSError) as exc:
        raise CalibrationError(str(exc)) from None
    config = record.config
    op = config.operating_point
    profile = tuple(getattr(op, 'speed_profile', ()) or ())
    te = record.te
    out = BagFeatures(str(path), 'profile' if profile else 'constant', op.load_stage,
                      float(op.pinion_torque_nm), float(op.pinion_speed_hz),
                      float(np.asarray(te.time_s)[-1]) if len(te.time_s) else 0.0, config=config,
                      notes=list(record.notes))
    if not force and _verdict(record) == 'fault':
        raise CalibrationError(f'bag {path} is diagnosed "fault" (a damaged tooth): calibrate '
                               f'healthy runs only (--force uses it anyway)')
    if not profile:
        try:
            out.harmonics_um = te_harmonics_um(np.asarray(te.te_rad), np.asarray(te.edge_index),
                                               np.asarray(te.time_s), config)
        except (CalibrationError, DiagnosticsError) as exc:
            raise CalibrationError(f'bag {path}: no TE features: {exc}') from None
        return out
    from gear_diagnostics.orders import order_analysis

    try:
        oa = order_analysis(np.asarray(te.te_rad), np.asarray(te.edge_index),
                            np.asarray(te.time_s), config)
    except (DiagnosticsError, ValueError) as exc:
        raise CalibrationError(f'bag {path}: no TE features: {exc}') from None
    out.track_speed_hz = np.asarray(oa.speed_hz, dtype=float)
    out.track_um = np.asarray(oa.amplitude_um, dtype=float)
    out.resonances = [dict(r) for r in oa.resonances
                      if r.get('frequency_hz') is not None and math.isfinite(r['frequency_hz'])]
    if out.track_speed_hz.size == 0:
        raise CalibrationError(f'bag {path}: no TE features: the run-up has no order window')
    return out


def pair_key(g: Any) -> tuple:
    """What makes a gear pair (teeth, module, angles, width, shift, centre distance).

    ``g`` is a bag's ``RigConfig.gear_pair`` or a gear file's pair: both name their fields
    alike. Lengths are rounded to 1 nm, angles to 1 urad, profile shifts to 1e-4.
    """
    return (int(g.pinion_teeth), int(g.gear_teeth), round(float(g.normal_module_m), 9),
            round(float(g.pressure_angle_rad), 6), round(float(g.helix_angle_rad), 6),
            round(float(g.face_width_m), 9), tuple(round(float(x), 4) for x in g.profile_shift),
            round(float(g.centre_distance_m), 9))


def describe_pair(g: Any) -> str:
    """A short description of a gear pair for a message."""
    shift = ', '.join(f'{float(x):.4g}' for x in g.profile_shift)
    return (f'z {g.pinion_teeth}/{g.gear_teeth}, m_n {float(g.normal_module_m) * 1e3:.4g} mm, '
            f'b {float(g.face_width_m) * 1e3:.4g} mm, x [{shift}], '
            f'beta {math.degrees(float(g.helix_angle_rad)):.4g} deg, '
            f'a {float(g.centre_distance_m) * 1e3:.4g} mm')


def gear_pair_key(config: RigConfig) -> tuple:
    """What makes two bags the same gear pair (``pair_key`` of the bag's gear pair)."""
    return pair_key(config.gear_pair)


def check_same_pair(features: list[BagFeatures]) -> None:
    """Refuse bags of different gear pairs.

    Raises:
        CalibrationError: two bags differ in their gear pair.
    """
    keys = {gear_pair_key(f.config): f.path for f in features if f.config is not None}
    if len(keys) > 1:
        raise CalibrationError(f'the bags are of different gear pairs ({", ".join(keys.values())}'
                               f'): calibrate one gear pair at a time')
