"""Rig configuration: the self-description that travels, latched, with every run and bag.

The configuration says what a consumer needs to interpret the edge and TE streams years later:
the gear pair (tooth counts, geometry, base radii), the encoders (pulses per revolution, shaft,
model node), the timer (frequency, counter width), the operating point and the scenario (pits,
encoder imperfections, seed). ``model`` carries the simulator's full model description as an
opaque JSON object, so a simulated bag can be re-run from itself.

The wire form is JSON text (``std_msgs/String``), versioned by ``schema_version``; readers reject
versions they do not know instead of guessing.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from gear_msgs_py.errors import ConfigError

SCHEMA_NAME = 'gear_twin/rig_config'
SCHEMA_VERSION = 1
WHEELS = ('pinion', 'gear')

#: FZG load stages 4..10: pinion torque in N m (the paper's Table 2 "load torque"). The one
#: table of the project: the simulator, its CLIs, twin_sim_node and the rig config use it.
FZG_PINION_TORQUE_NM: Mapping[int, float] = {
    4: 60.75, 5: 94.1, 6: 135.3, 7: 183.35, 8: 239.25, 9: 302.0, 10: 372.7,
}
#: The load stages accepted everywhere (the keys of FZG_PINION_TORQUE_NM), lowest and highest.
LOAD_STAGE_RANGE: tuple[int, int] = (min(FZG_PINION_TORQUE_NM), max(FZG_PINION_TORQUE_NM))

#: Pinion speeds (Hz, inclusive) that the twin simulates and the pipeline accepts: the single
#: definition behind twin_sim_node's ``speed_hz`` range, ``gear-twin-sim simulate --speed-hz``
#: and ``operating_point.pinion_speed_hz`` (docs/topics.md gives the physical reasons).
PINION_SPEED_RANGE_HZ: tuple[float, float] = (0.5, 100.0)


def _finite(
    name: str, value: float, *, positive: bool = False, non_negative: bool = False
) -> float:
    """Return ``value`` as float, or raise ConfigError naming ``name`` if it is not acceptable."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(number):
        raise ConfigError(f'{name} must be finite, got {number}')
    if positive and number <= 0.0:
        raise ConfigError(f'{name} must be > 0, got {number}')
    if non_negative and number < 0.0:
        raise ConfigError(f'{name} must be >= 0, got {number}')
    return number


def check_pinion_speed(value: float, name: str = 'pinion speed') -> float:
    """Return ``value`` (Hz) as float if it lies in PINION_SPEED_RANGE_HZ.

    Raises:
        ConfigError: not a finite number in the range, naming ``name``.
    """
    low, high = PINION_SPEED_RANGE_HZ
    number = _finite(name, value)
    if not low <= number <= high:
        shown = f'{number:g}' if float(f'{number:g}') == number else repr(number)
        raise ConfigError(f'{name} must be in {low:g}..{high:g} Hz, got {shown}')
    return number


def check_load_stage(value: Any, name: str = 'load stage') -> int:
    """Return ``value`` as an FZG load stage (one of LOAD_STAGE_RANGE, inclusive).

    Raises:
        ConfigError: not an integer of the table, naming ``name``.
    """
    low, high = LOAD_STAGE_RANGE
    if (isinstance(value, bool) or not isinstance(value, int | float)
            or value not in FZG_PINION_TORQUE_NM):
        raise ConfigError(f'{name} must be one of {low}..{high}, got {value!r}')
    return int(value)


def load_stage_torque_nm(value: Any, name: str = 'load stage') -> float:
    """Return the pinion torque (N m) of FZG load stage ``value`` (paper Table 2).

    Raises:
        ConfigError: not a load stage of the table (check_load_stage).
    """
    return FZG_PINION_TORQUE_NM[check_load_stage(value, name)]


def _integer(name: str, value: Any, *, minimum: int, maximum: int | None = None) -> int:
    """Return ``value`` as int within [minimum, maximum], or raise ConfigError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value:
        raise ConfigError(f'{name} must be an integer, got {value!r}')
    number = int(value)
    if number < minimum or (maximum is not None and number > maximum):
        bound = f'>= {minimum}' if maximum is None else f'in [{minimum}, {maximum}]'
        raise ConfigError(f'{name} must be {bound}, got {number}')
    return number


def _wheel(name: str, value: Any) -> str:
    if value not in WHEELS:
        raise ConfigError(f'{name} must be one of {WHEELS}, got {value!r}')
    return str(value)


@dataclass(frozen=True)
class GearPair:
    """Geometry of an external gear pair (SI units, angles in rad)."""

    pinion_teeth: int
    gear_teeth: int
    normal_module_m: float
    pressure_angle_rad: float
    helix_angle_rad: float
    face_width_m: float
    profile_shift: tuple[float, float]
    centre_distance_m: float
    base_radius_m: tuple[float, float]

    def __post_init__(self) -> None:
        _integer('gear_pair.pinion_teeth', self.pinion_teeth, minimum=5)
        _integer('gear_pair.gear_teeth', self.gear_teeth, minimum=5)
        _finite('gear_pair.normal_module_m', self.normal_module_m, positive=True)
        alpha = _finite('gear_pair.pressure_angle_rad', self.pressure_angle_rad, positive=True)
        if alpha >= math.pi / 2:
            raise ConfigError(f'gear_pair.pressure_angle_rad must be < pi/2, got {alpha}')
        beta = _finite('gear_pair.helix_angle_rad', self.helix_angle_rad)
        if abs(beta) >= math.pi / 2:
            raise ConfigError(f'gear_pair.helix_angle_rad must be in (-pi/2, pi/2), got {beta}')
        _finite('gear_pair.face_width_m', self.face_width_m, positive=True)
        _finite('gear_pair.centre_distance_m', self.centre_distance_m, positive=True)
        if len(self.profile_shift) != 2 or len(self.base_radius_m) != 2:
            raise ConfigError('gear_pair.profile_shift and base_radius_m need [pinion, gear]')
        for i, wheel in enumerate(WHEELS):
            _finite(f'gear_pair.profile_shift[{wheel}]', self.profile_shift[i])
            _finite(f'gear_pair.base_radius_m[{wheel}]', self.base_radius_m[i], positive=True)
        rb1, rb2 = self.base_radius_m
        if rb1 + rb2 >= self.centre_distance_m:
            raise ConfigError(
                f'gear_pair: base radii {rb1} + {rb2} m do not fit the centre distance '
                f'{self.centre_distance_m} m'
            )

    @property
    def ratio(self) -> float:
        """Gear ratio Z2 / Z1 (the factor of Eq. 6)."""
        return self.gear_teeth / self.pinion_teeth


@dataclass(frozen=True)
class Encoder:
    """One optical encoder: which shaft, which model node, how many lines per revolution."""

    name: str
    shaft: str
    pulses_per_rev: int
    node: int

    def __post_init__(self) -> None:
        _wheel('encoder.name', self.name)
        _wheel(f'encoder[{self.name}].shaft', self.shaft)
        _integer(f'encoder[{self.name}].pulses_per_rev', self.pulses_per_rev, minimum=1)
        _integer(f'encoder[{self.name}].node', self.node, minimum=1, maximum=6)


@dataclass(frozen=True)
class Timer:
    """The common free-running timer that timestamps both encoders' rising edges."""

    frequency_hz: float = 80e6
    counter_bits: int = 32

    def __post_init__(self) -> None:
        _finite('timer.frequency_hz', self.frequency_hz, positive=True)
        _integer('timer.counter_bits', self.counter_bits, minimum=8, maximum=64)


def check_speed_profile(
    value: Any, name: str = 'speed_profile',
) -> tuple[tuple[float, float], ...]:
    """Return a speed profile as ((t_s, pinion_speed_hz), ...) floats, or raise naming ``name``.

    A profile is piecewise linear in time and held at its last value: at least two points,
    the first at t = 0, times strictly increasing, every speed in PINION_SPEED_RANGE_HZ.
    An empty sequence is the constant-speed run and is returned as ().

    Raises:
        ConfigError: not a list of [t, f] number pairs, or one of the rules above broken.
    """
    if isinstance(value, str | bytes) or not isinstance(value, list | tuple):
        raise ConfigError(f'{name} must be a list of [t_s, pinion_speed_hz] pairs, got {value!r}')
    if len(value) == 0:
        return ()
    if len(value) < 2:
        raise ConfigError(
            f'{name} needs at least 2 points [t_s, pinion_speed_hz], got {len(value)}')
    points = []
    for i, point in enumerate(value):
        if isinstance(point, str | bytes) or not isinstance(point, list | tuple) \
                or len(point) != 2:
            raise ConfigError(f'{name} point {i} must be a pair [t_s, pinion_speed_hz], got '
                              f'{point!r}')
        t, f = point
        for what, number in (('t_s', t), ('pinion_speed_hz', f)):
            if isinstance(number, bool) or not isinstance(number, int | float):
                raise ConfigError(f'{name} point {i}: {what} must be a number, got {number!r}')
        t = _finite(f'{name} point {i}: t_s', t)
        f = check_pinion_speed(f, f'{name} point {i}: speed')
        if i == 0 and t != 0.0:
            raise ConfigError(f'{name} must start at t = 0 s, got {t:g} s')
        if i > 0 and t <= points[-1][0]:
            raise ConfigError(
                f'{name} times must increase strictly: point {i} at {t:g} s after '
                f'{points[-1][0]:g} s')
        points.append((t, f))
    return tuple(points)


def parse_speed_profile(text: str, name: str = 'speed_profile') -> tuple[tuple[float, float], ...]:
    """Read the text form of a speed profile, ``T:F,T:F,...`` (s:Hz pairs; '' = none).

    Example: ``0:10,6:50`` is 10 Hz at t = 0 rising linearly to 50 Hz at 6 s, then held.

    Raises:
        ConfigError: not that form, or a profile check_speed_profile refuses (names ``name``).
    """
    if not isinstance(text, str):
        raise ConfigError(f'{name} must be text T:F,T:F,..., got {text!r}')
    if not text.strip():
        return ()
    points = []
    for item in text.split(','):
        parts = item.split(':')
        try:
            if len(parts) != 2:
                raise ValueError
            points.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise ConfigError(f'{name} must be T:F pairs (s:Hz) separated by commas, e.g. '
                              f'0:10,6:50; got {item.strip()!r}') from None
    return check_speed_profile(points, name)


def profile_speed_hz(profile: Any, t_s: Any) -> np.ndarray:
    """Pinion speed (Hz) of a speed profile at the times ``t_s`` (linear, held at the ends).

    Args:
        profile: ((t_s, pinion_speed_hz), ...), at least two points (check_speed_profile).
        t_s: time(s) (s).

    Returns:
        The speeds, shaped as ``t_s``.
    """
    points = np.asarray(profile, dtype=float).reshape(-1, 2)
    return np.interp(np.asarray(t_s, dtype=float), points[:, 0], points[:, 1])


def nominal_speed_range_hz(op: OperatingPoint) -> tuple[float, float]:
    """(lowest, highest) pinion speed (Hz) of an operating point: over its profile, if any."""
    if not op.speed_profile:
        return (float(op.pinion_speed_hz), float(op.pinion_speed_hz))
    speeds = [f for _, f in op.speed_profile]
    return (float(min(speeds)), float(max(speeds)))


@dataclass(frozen=True)
class OperatingPoint:
    """Pinion (input) speed and torque; ``load_stage`` is the FZG stage or None.

    ``speed_profile`` ((t_s, pinion_speed_hz), ...) is the run's speed against time (piecewise
    linear, held at the last value; check_speed_profile); empty for a constant-speed run. With
    one, ``pinion_speed_hz`` is its speed at t = 0.
    """

    pinion_speed_hz: float
    load_stage: int | None
    pinion_torque_nm: float
    speed_profile: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        check_pinion_speed(self.pinion_speed_hz, 'operating_point.pinion_speed_hz')
        _finite('operating_point.pinion_torque_nm', self.pinion_torque_nm, non_negative=True)
        if self.load_stage is not None:
            check_load_stage(self.load_stage, 'operating_point.load_stage')
        object.__setattr__(self, 'speed_profile', check_speed_profile(
            self.speed_profile, 'operating_point.speed_profile'))


@dataclass(frozen=True)
class Scenario:
    """What was simulated or measured: a name, the seed, the pits and encoder imperfections.

    ``resolved`` is the simulator's whole scenario (its TOML document as an object, schema in
    docs/scenario.md), opaque here; empty for a measured run and in bags written before it
    existed (the wire form then has no ``resolved`` key).
    """

    name: str = 'healthy'
    seed: int = 0
    pits: tuple[Mapping[str, Any], ...] = ()
    encoder_imperfections: Mapping[str, Any] = field(default_factory=dict)
    resolved: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f'scenario.name must be a non-empty string, got {self.name!r}')
        _integer('scenario.seed', self.seed, minimum=0)
        for i, pit in enumerate(self.pits):
            if not isinstance(pit, Mapping):
                raise ConfigError(f'scenario.pits[{i}] must be an object, got {pit!r}')
        if not isinstance(self.resolved, Mapping):
            raise ConfigError(f'scenario.resolved must be an object, got {self.resolved!r}')


@dataclass(frozen=True)
class RigConfig:
    """The whole self-description of a run (schema ``gear_twin/rig_config`` version 1)."""

    gear_pair: GearPair
    encoders: tuple[Encoder, ...]
    timer: Timer = field(default_factory=Timer)
    operating_point: OperatingPoint = field(
        default_factory=lambda: OperatingPoint(30.0, 7, FZG_PINION_TORQUE_NM[7])
    )
    scenario: Scenario = field(default_factory=Scenario)
    model: Mapping[str, Any] = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION

    def __post_init__(self) -> None:
        if self.schema_version != SCHEMA_VERSION:
            raise ConfigError(
                f'rig config schema_version {self.schema_version!r} is not supported '
                f'(this reader knows version {SCHEMA_VERSION})'
            )
        names = [e.name for e in self.encoders]
        if sorted(names) != sorted(WHEELS):
            raise ConfigError(f'encoders must be one pinion and one gear encoder, got {names}')

    @property
    def hardware_id(self) -> str:
        """The gear pair as a DiagnosticStatus hardware_id, e.g. 'gear_pair_16x24'."""
        return f'gear_pair_{self.gear_pair.pinion_teeth}x{self.gear_pair.gear_teeth}'

    def encoder(self, name: str) -> Encoder:
        """Return the encoder called ``name`` ('pinion' or 'gear')."""
        for enc in self.encoders:
            if enc.name == name:
                return enc
        raise ConfigError(f'no encoder named {name!r}')

    @classmethod
    def fzg_default(cls, **changes: Any) -> RigConfig:
        """Return the paper's FZG C-type rig at 30 Hz, load stage 7 (its Table 1, Sec. 3.2, 4.2).

        Base radii are r cos(alpha) of the reference circles (72 and 108 mm, spur gear).
        """
        alpha = math.radians(20.0)
        pair = GearPair(
            pinion_teeth=16,
            gear_teeth=24,
            normal_module_m=4.5e-3,
            pressure_angle_rad=alpha,
            helix_angle_rad=0.0,
            face_width_m=14e-3,
            profile_shift=(0.1817, 0.1715),
            centre_distance_m=91.5e-3,
            base_radius_m=(0.036 * math.cos(alpha), 0.054 * math.cos(alpha)),
        )
        encoders = (Encoder('pinion', 'pinion', 2500, 3), Encoder('gear', 'gear', 2500, 6))
        return replace(cls(gear_pair=pair, encoders=encoders), **changes)

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON-ready dict of the wire schema."""
        data = asdict(self)
        data['scenario']['pits'] = [dict(p) for p in self.scenario.pits]
        data['scenario']['encoder_imperfections'] = dict(self.scenario.encoder_imperfections)
        if self.scenario.resolved:
            data['scenario']['resolved'] = plain_json(self.scenario.resolved)
        else:  # a config without it keeps the wire form of before
            del data['scenario']['resolved']
        data['model'] = dict(self.model)
        if self.operating_point.speed_profile:
            data['operating_point']['speed_profile'] = [
                list(p) for p in self.operating_point.speed_profile]
        else:  # a constant-speed config keeps the wire form of before
            del data['operating_point']['speed_profile']
        return {'schema': SCHEMA_NAME, **data}

    def to_json(self) -> str:
        """Return the wire form: compact, key-sorted JSON (the same config gives the same bytes)."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(',', ':'), allow_nan=False)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RigConfig:
        """Build and validate a config from its wire dict.

        Raises:
            ConfigError: unknown schema or version, missing or extra fields, invalid values.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f'rig config must be a JSON object, got {type(data).__name__}')
        if data.get('schema') != SCHEMA_NAME:
            got = data.get('schema')
            raise ConfigError(f'rig config schema must be {SCHEMA_NAME!r}, got {got!r}')
        version = data.get('schema_version')
        if version != SCHEMA_VERSION:
            raise ConfigError(
                f'rig config schema_version {version!r} is not supported '
                f'(this reader knows version {SCHEMA_VERSION})'
            )
        try:
            pair = dict(_section(data, 'gear_pair'))
            pair['profile_shift'] = tuple(pair['profile_shift'])
            pair['base_radius_m'] = tuple(pair['base_radius_m'])
            scenario = dict(_section(data, 'scenario'))
            scenario['pits'] = tuple(scenario.get('pits', ()))
            encoders = data['encoders']
            if not isinstance(encoders, list | tuple):
                raise ConfigError('rig config encoders must be a list')
            return cls(
                gear_pair=GearPair(**pair),
                encoders=tuple(Encoder(**_plain(e, 'encoders[]')) for e in encoders),
                timer=Timer(**_section(data, 'timer')),
                operating_point=OperatingPoint(**_section(data, 'operating_point')),
                scenario=Scenario(**scenario),
                model=dict(_section(data, 'model')),
                schema_version=version,
            )
        except KeyError as exc:
            raise ConfigError(f'rig config is missing field {exc.args[0]!r}') from None
        except TypeError as exc:
            raise ConfigError(f'rig config has unexpected or missing fields: {exc}') from None

    @classmethod
    def from_json(cls, text: str | bytes) -> RigConfig:
        """Parse the wire form.

        Raises:
            ConfigError: the text is not JSON or not a valid rig config.
        """
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f'rig config is not valid JSON: {exc}') from None
        try:
            return cls.from_dict(data)
        except ConfigError as exc:
            where = _lines_of_field(text, str(exc))
            if where is None:
                raise
            raise ConfigError(f'{where}: {exc}') from None


_FIELD = re.compile(r"^(?:rig config field '|rig config is missing field ')?([a-z_]+[a-z_.\[\]]*)")


def _lines_of_field(text: str | bytes, message: str) -> str | None:
    """'line N' (or 'lines N, M') where the key a ConfigError names is written in ``text``.

    Only for multi-line text (a file someone edits); the compact wire form is one line.
    """
    if isinstance(text, bytes):
        text = text.decode('utf-8', 'replace')
    if '\n' not in text.strip():
        return None
    match = _FIELD.match(message)
    if match is None:
        return None
    key = re.sub(r'\[[^\]]*\]', '', match.group(1)).split('.')[-1]
    needle = f'"{key}"'
    rows = text.splitlines()
    lines = [n for n, line in enumerate(rows, start=1) if needle in line]
    wheel = re.search(r'\[(pinion|gear)\]', match.group(1))
    if wheel and len(lines) > 1:  # encoder[gear].x: the x after that encoder's name
        named = [n for n, line in enumerate(rows, start=1)
                 if re.search(rf'"name":\s*"{wheel.group(1)}"', line)]
        after = [n for n in lines if named and n > named[0]]
        lines = after[:1] or lines
    if not lines:
        return None
    return f'line {lines[0]}' if len(lines) == 1 else 'lines ' + ', '.join(map(str, lines))


def plain_json(value: Any) -> Any:
    """``value`` with every mapping a dict and every tuple a list (what JSON gives back).

    Also what TOML writers take (tomli_w writes no tuples or mapping proxies).
    """
    if isinstance(value, Mapping):
        return {str(k): plain_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain_json(v) for v in value]
    return value


def _section(data: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    return _plain(data[key], key)


def _plain(value: Any, key: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ConfigError(f'rig config field {key!r} must be an object, got {type(value).__name__}')
    return value
