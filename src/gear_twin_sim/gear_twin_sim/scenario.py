"""One description of a run: the scenario (TOML file, docs/scenario.md) as frozen dataclasses.

A scenario says everything one simulated run depends on: the operating point (pinion speed,
FZG load stage or torque, seed), the gear pair and rig files (a packaged name such as
``fzg_c`` / ``fzg_rig`` or a path), both encoders (line count, model node, imperfections), the
edge timer and the faults (``[[faults]]``, parsed by the fault registry of
``gear_twin_sim.faults``). ``simulate``, ``static``, ``modes``, twin_sim_node and the sweep all
take one; the latched rig config carries it, resolved, in ``scenario.resolved``.

Errors name the file, the key and the line: ``s.toml: line 4: [operating_point] load_stage
must be one of 4..10, got 3``. tomllib reports lines only for syntax errors, so for a value
that parses but is wrong the line is found in the text by the section and the key.
"""

from __future__ import annotations

import functools
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gear_msgs_py.errors import ConfigError
from gear_msgs_py.rig_config import (
    LOAD_STAGE_RANGE,
    Timer,
    check_load_stage,
    check_pinion_speed,
    check_speed_profile,
    load_stage_torque_nm,
    plain_json,
)
from gear_twin_sim.errors import ScenarioError

if TYPE_CHECKING:  # the registry imports the gear config parser; loaded when faults are parsed
    from gear_twin_sim.dynamics.rig_model import RigModel
    from gear_twin_sim.faults import Fault
    from gear_twin_sim.gear_config import GearConfig, GearPairSpec

WHEELS = ('pinion', 'gear')
DEFAULT_GEAR_PAIR = 'fzg_c'
DEFAULT_RIG = 'fzg_rig'
DEFAULT_PULSES_PER_REV = 2500  # the paper's encoders (Sec. 3.2): 2500 lines on each shaft
MAX_PULSES_PER_REV = 1_000_000
MAX_SEED = 2**31 - 1
MIN_COUNTS_PER_EDGE = 100  # timer counts between two consecutive edges, at least
MAX_TORQUE_NM = 5000.0
#: Faults of the default scenario: the paper's pit (Fig. 9, data/pit_paper.toml).
PAPER_PIT_TABLE: Mapping[str, Any] = {'kind': 'pit', 'preset': 'paper', 'wheel': 'pinion',
                                      'tooth': 0}
SECTIONS = ('operating_point', 'gear_pair', 'rig', 'encoders', 'timer', 'faults')


@dataclass(frozen=True)
class OperatingPoint:
    """Pinion speed (Hz), FZG load stage or explicit pinion torque (N m), scenario seed.

    ``speed_profile`` ((t_s, pinion_speed_hz), ...): the pinion speed against time, piecewise
    linear and held at the last value (a run-up or coast-down); empty: constant speed. With a
    profile, ``pinion_speed_hz`` is set to the profile's speed at t = 0.
    """

    pinion_speed_hz: float = 30.0
    load_stage: int | None = 7
    pinion_torque_nm: float | None = None
    seed: int = 0
    speed_profile: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        profile = _check('operating_point', 'speed_profile',
                         lambda: check_speed_profile(self.speed_profile, 'speed_profile'))
        object.__setattr__(self, 'speed_profile', profile)
        # the value given is checked even where the profile's first speed replaces it
        _check('operating_point', 'pinion_speed_hz',
               lambda: check_pinion_speed(self.pinion_speed_hz, 'pinion_speed_hz'))
        if profile:
            object.__setattr__(self, 'pinion_speed_hz', profile[0][1])
        if self.load_stage is not None and self.pinion_torque_nm is not None:
            raise _error('operating_point', 'pinion_torque_nm',
                         'give load_stage or pinion_torque_nm, not both')
        if self.load_stage is None and self.pinion_torque_nm is None:
            raise _error('operating_point', 'load_stage', 'give load_stage or pinion_torque_nm')
        if self.load_stage is not None:
            _check('operating_point', 'load_stage',
                   lambda: check_load_stage(self.load_stage, 'load_stage'))
        else:
            _number('operating_point', 'pinion_torque_nm', self.pinion_torque_nm,
                    low=0.0, high=MAX_TORQUE_NM, low_open=True)
        _integer('operating_point', 'seed', self.seed, 0, MAX_SEED)

    def torque_nm(self) -> float:
        """The pinion torque: the load stage's (paper Table 2) or the explicit value."""
        if self.load_stage is not None:
            return load_stage_torque_nm(self.load_stage)
        return float(self.pinion_torque_nm)

    @property
    def max_speed_hz(self) -> float:
        """The highest pinion speed of the run (Hz): the profile's, or the constant speed."""
        if self.speed_profile:
            return max(f for _, f in self.speed_profile)
        return float(self.pinion_speed_hz)


@dataclass(frozen=True)
class EncoderSpec:
    """One optical encoder: lines per revolution, model node (None: the rig file's), errors."""

    pulses_per_rev: int = DEFAULT_PULSES_PER_REV
    node: int | None = None
    imperfections: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Encoders:
    """The pinion's and the gear's encoder."""

    pinion: EncoderSpec = field(default_factory=EncoderSpec)
    gear: EncoderSpec = field(default_factory=EncoderSpec)

    def __post_init__(self) -> None:
        from gear_twin_sim.encoder_imperfections import EncoderImperfections

        for wheel in WHEELS:
            spec = getattr(self, wheel)
            section = f'encoders.{wheel}'
            _integer(section, 'pulses_per_rev', spec.pulses_per_rev, 1, MAX_PULSES_PER_REV)
            if spec.node is not None:
                _integer(section, 'node', spec.node, 1, 6)
            try:
                EncoderImperfections.from_dict(spec.imperfections)
            except ValueError as exc:
                key = _first_key(str(exc), spec.imperfections)
                raise _error(f'{section}.imperfections' if key else section,
                             key or 'imperfections', str(exc).rstrip('.')) from None
            _check_line_pitch(section, spec.pulses_per_rev, spec.imperfections)

    def of(self, wheel: str) -> EncoderSpec:
        """The encoder of ``wheel`` ('pinion' or 'gear')."""
        return getattr(self, wheel)


def _check_line_pitch(section: str, pulses_per_rev: int, imperfections: Mapping[str, Any]
                      ) -> None:
    """Refuse disk errors that could put lines out of order (docs/scenario.md, encoders).

    A line's angle error must stay well below the line pitch 2 pi / pulses_per_rev so that
    consecutive edges keep their order: the eccentricity (the amplitude of the once-per-rev
    error) must be below a quarter of the pitch, the graduation error's rms below a twentieth
    (five standard deviations inside a quarter pitch).
    """
    pitch = 2.0 * math.pi / pulses_per_rev
    for key, share, label in (('eccentricity_rad', 0.25, 'a quarter'),
                              ('graduation_error_rms_rad', 0.05, 'a twentieth')):
        value = float(imperfections.get(key, 0.0))
        if value >= share * pitch:
            raise _error(f'{section}.imperfections', key,
                         f'must stay well below the line pitch 2 pi / {pulses_per_rev} = '
                         f'{pitch:.4g} rad: below {label} of it ({share * pitch:.4g} rad), '
                         f'got {value!r}')


def _check_timer(timer: Timer, point: OperatingPoint, encoders: Encoders) -> None:
    """Refuse a timer too slow to timestamp consecutive edges (docs/scenario.md, timer).

    The fastest edge rate is the pinion speed times the larger line count (the gear turns
    slower, so this bounds both encoders); the timer must give at least
    MIN_COUNTS_PER_EDGE counts between two such edges, or edges collapse onto one count.
    """
    lines = max(encoders.pinion.pulses_per_rev, encoders.gear.pulses_per_rev)
    speed = point.max_speed_hz  # a speed profile's highest speed
    edge_rate = speed * lines
    needed = MIN_COUNTS_PER_EDGE * edge_rate
    if timer.frequency_hz < needed:
        raise _error('timer', 'frequency_hz',
                     f'{timer.frequency_hz:g} Hz gives {timer.frequency_hz / edge_rate:.3g} '
                     f'counts between two edges at {speed:g} Hz x {lines} '
                     f'lines = {edge_rate:g} edges/s; needs >= {MIN_COUNTS_PER_EDGE} counts, '
                     f'i.e. >= {needed:g} Hz')


@dataclass(frozen=True)
class ScenarioSource:
    """Where a scenario was read: its file name and text (to put lines in later errors)."""

    origin: str
    text: str


@dataclass(frozen=True)
class Scenario:
    """Everything one run depends on (docs/scenario.md)."""

    operating_point: OperatingPoint = field(default_factory=OperatingPoint)
    gear_pair_file: str = DEFAULT_GEAR_PAIR
    rig_file: str = DEFAULT_RIG
    encoders: Encoders = field(default_factory=Encoders)
    timer: Timer = field(default_factory=Timer)
    faults: tuple[Fault, ...] = ()
    source: ScenarioSource | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        for section, value in (('gear_pair', self.gear_pair_file), ('rig', self.rig_file)):
            if not isinstance(value, str) or not value:
                raise _error(section, 'file', f'must be a packaged name or a path, got '
                             f'{value!r}')
        _check_timer(self.timer, self.operating_point, self.encoders)
        object.__setattr__(self, 'faults', tuple(self.faults))

    @property
    def healthy(self) -> bool:
        """True without faults."""
        return not self.faults

    def with_operating_point(self, **changes: Any) -> Scenario:
        """A copy with these operating-point fields changed (``load_stage=None`` with a torque)."""
        return replace(self, operating_point=replace(self.operating_point, **changes))

    def with_encoders(self, **changes: Any) -> Scenario:
        """A copy with these fields of both encoders changed (e.g. ``imperfections={...}``)."""
        return replace(self, encoders=Encoders(
            replace(self.encoders.pinion, **changes), replace(self.encoders.gear, **changes)))


# ---- errors with file, key and line --------------------------------------------------------

class _KeyError(ScenarioError):
    """A scenario error not yet placed in a file: section and key, the reason."""

    def __init__(self, section: str, key: str, reason: str) -> None:
        self.section, self.key, self.reason = section, key, reason
        if key and reason.startswith(f'{key} '):
            reason = reason[len(key) + 1:]
        glue = ' ' if reason.startswith('must') else ': '
        super().__init__(f'{_where(section, key)}{glue}{reason}' if key
                         else f'[{section}] {reason}')


def _where(section: str, key: str) -> str:
    return f'[{section}] {key}' if section else key


def _error(section: str, key: str, reason: str) -> _KeyError:
    return _KeyError(section, key, reason)


def _check(section: str, key: str, check: Any) -> Any:
    try:
        return check()
    except ConfigError as exc:
        reason = str(exc)
        reason = reason[len(key) + 1:] if reason.startswith(f'{key} ') else reason
        raise _error(section, key, reason) from None


def _number(section: str, key: str, value: Any, *, low: float | None = None,
            high: float | None = None, low_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _error(section, key, f'must be a finite number, got {value!r}')
    if (low is not None and (value <= low if low_open else value < low)) or (
            high is not None and value > high):
        bracket = '(' if low_open else '['
        raise _error(section, key, f'must be in {bracket}{low:g}, {high:g}], got {value!r}')
    return float(value)


def _integer(section: str, key: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise _error(section, key, f'must be an integer in {low}..{high}, got {value!r}')
    return value


def _first_key(message: str, table: Mapping[str, Any]) -> str | None:
    for key in table:
        if str(key) in message:
            return str(key)
    match = re.search(r"\['([^']+)'", message)
    return match.group(1) if match else None


_HEADER = re.compile(r'^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$')
_ASSIGN = re.compile(r'^\s*([A-Za-z0-9_."\' -]+?)\s*=')


def _parts(dotted: str) -> tuple[str, ...]:
    return tuple(p.strip().strip('"\'') for p in dotted.split('.'))


def line_of(text: str, section: str, key: str | None) -> int | None:
    """The line (1-based) of ``key`` in ``section`` of TOML ``text``.

    Without the key, the line of the section's header; None if neither is written.
    ``section`` is dotted (``encoders.pinion``); the i-th ``[[faults]]`` table is ``faults.i``.
    """
    target = _parts(section) if section else ()
    wanted = (*target, key) if key else target
    current: tuple[str, ...] = ()
    arrays: dict[tuple[str, ...], int] = {}
    header = None
    for number, line in enumerate(text.splitlines(), start=1):
        match = _HEADER.match(line)
        if match:
            name = _parts(match.group(2))
            if match.group(1) == '[[':
                arrays[name] = arrays.get(name, -1) + 1
                name = (*name, str(arrays[name]))
            current = name
            if current == target:
                header = number
            continue
        assign = _ASSIGN.match(line)
        if assign:
            path = (*current, *_parts(assign.group(1)))
            if path == wanted or (key and wanted[:len(path)] == path and len(path) > len(target)):
                return number
    return header


def _placed(exc: _KeyError, source: ScenarioSource | None) -> ScenarioError:
    """The error with the file and the line of its key, when the text is known."""
    if source is None:
        return ScenarioError(str(exc))
    line = line_of(source.text, exc.section, exc.key)
    where = f'{source.origin}: line {line}' if line else source.origin
    return ScenarioError(f'{where}: {exc}')


_FAULT_ORIGIN = re.compile(r'^(?P<origin>.*?) \[\[faults\]\] (?P<index>\d+): (?P<reason>.*)$', re.S)
_FAULT_KEY = re.compile(r"(?:missing key|unknown key|key) '(?P<key>[A-Za-z0-9_]+)'")


def _fault_error(message: str, source: ScenarioSource | None, index: int | None = None,
                 key: str | None = None) -> ScenarioError:
    """A fault registry error with the file and the line of the key it names."""
    match = _FAULT_ORIGIN.match(message)
    reason = message
    if match:
        index, reason = int(match.group('index')), match.group('reason')
    if key is None:
        named = _FAULT_KEY.search(reason)
        key = named.group('key') if named and 'missing key' not in named.group(0) else None
    label = f'[[faults]] {index}' if index is not None else '[[faults]]'
    if source is None:
        return ScenarioError(f'{label}: {reason}')
    line = line_of(source.text, f'faults.{index}' if index is not None else 'faults', key)
    where = f'{source.origin}: line {line}' if line else source.origin
    return ScenarioError(f'{where}: {label}: {reason}')


# ---- reading -------------------------------------------------------------------------------

def default_scenario() -> Scenario:
    """The paper's case: the paper pit on pinion tooth 0, 30 Hz, load stage 7, ideal encoders."""
    from gear_twin_sim.faults import parse_faults

    return Scenario(faults=parse_faults([dict(PAPER_PIT_TABLE)], 'default scenario'))


def healthy_scenario() -> Scenario:
    """The default scenario without its fault (what the CLIs start from without --scenario)."""
    return Scenario()


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario file (relative file paths in it are taken from its folder).

    Raises:
        ScenarioError: cannot be read, not TOML, or a key missing, unknown or out of range;
            the message names the file, the key and the line.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f'cannot read scenario file {path}: {exc.strerror}') from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f'{path}: not a TOML text file (byte {exc.start} is not UTF-8)'
                            ) from None
    return parse_scenario(text, str(path), path.resolve().parent)


def parse_scenario(text: str, origin: str = 'scenario', base_dir: Path | None = None
                   ) -> Scenario:
    """Parse scenario TOML ``text`` (``origin`` names it in errors).

    Raises:
        ScenarioError: as `load_scenario`.
    """
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f'{origin}: not valid TOML: {exc}') from None
    return scenario_from_dict(document, ScenarioSource(origin, text), base_dir)


def _table(document: Mapping[str, Any], key: str, known: Sequence[str]) -> dict[str, Any]:
    table = document.get(key, {})
    if not isinstance(table, dict):
        raise _error('', key, f'must be a table ([{key}]), got {table!r}')
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise _error(key, unknown[0], f'unknown key (known: {", ".join(known)})')
    return table


def scenario_from_dict(document: Mapping[str, Any], source: ScenarioSource | None = None,
                       base_dir: Path | None = None) -> Scenario:
    """Build a scenario from its TOML document (``scenario_to_dict`` gives one back).

    Raises:
        ScenarioError: a key is missing, unknown or out of range (with line when ``source``).
    """
    try:
        scenario = _from_dict(document, base_dir)
    except _KeyError as exc:
        raise _placed(exc, source) from None
    except ConfigError as exc:
        raise ScenarioError(f'{source.origin}: {exc}' if source else str(exc)) from None
    tables = document.get('faults', [])
    if not isinstance(tables, list):
        raise _placed(_error('', 'faults', 'must be an array of tables ([[faults]])'), source)
    from gear_twin_sim.faults import FaultError, parse_faults

    try:
        faults = parse_faults(tables, source.origin if source else 'scenario')
    except FaultError as exc:
        raise _fault_error(str(exc), source) from None
    return replace(scenario, faults=faults, source=source)


def _from_dict(document: Mapping[str, Any], base_dir: Path | None) -> Scenario:
    unknown = sorted(set(document) - set(SECTIONS))
    if unknown:
        raise _error('', unknown[0], f'unknown section or key (known: {", ".join(SECTIONS)})')
    op = _table(document, 'operating_point',
                ('pinion_speed_hz', 'load_stage', 'pinion_torque_nm', 'seed',
                 'speed_profile'))
    torque = op.get('pinion_torque_nm')
    stage = op.get('load_stage', None if torque is not None else 7)
    point = OperatingPoint(pinion_speed_hz=op.get('pinion_speed_hz', 30.0), load_stage=stage,
                           pinion_torque_nm=torque, seed=op.get('seed', 0),
                           speed_profile=op.get('speed_profile', ()))
    gear = _table(document, 'gear_pair', ('file',)).get('file', DEFAULT_GEAR_PAIR)
    rig = _table(document, 'rig', ('file',)).get('file', DEFAULT_RIG)
    encoders_table = _table(document, 'encoders', WHEELS)
    specs = []
    for wheel in WHEELS:
        spec = encoders_table.get(wheel, {})
        if not isinstance(spec, dict):
            raise _error('encoders', wheel, f'must be a table ([encoders.{wheel}])')
        unknown = sorted(set(spec) - {'pulses_per_rev', 'node', 'imperfections'})
        if unknown:
            raise _error(f'encoders.{wheel}', unknown[0],
                         'unknown key (known: imperfections, node, pulses_per_rev)')
        imperfections = spec.get('imperfections', {})
        if not isinstance(imperfections, dict):
            raise _error(f'encoders.{wheel}', 'imperfections', f'must be a table of named '
                         f'values, got {imperfections!r}')
        specs.append(EncoderSpec(spec.get('pulses_per_rev', DEFAULT_PULSES_PER_REV),
                                 spec.get('node'), dict(imperfections)))
    encoders = Encoders(*specs)
    timer_table = _table(document, 'timer', ('frequency_hz', 'counter_bits'))
    defaults = Timer()
    frequency = timer_table.get('frequency_hz', defaults.frequency_hz)
    _number('timer', 'frequency_hz', frequency, low=0.0, high=1e12, low_open=True)
    bits = _integer('timer', 'counter_bits', timer_table.get('counter_bits',
                                                             defaults.counter_bits), 8, 64)
    return Scenario(operating_point=point,
                    gear_pair_file=_file_spec('gear_pair', gear, base_dir),
                    rig_file=_file_spec('rig', rig, base_dir),
                    encoders=encoders, timer=Timer(float(frequency), bits))


def _file_spec(section: str, value: Any, base_dir: Path | None) -> str:
    """A packaged name as it is, a path made absolute against ``base_dir`` (the file's folder)."""
    if not isinstance(value, str) or not value:
        raise _error(section, 'file', f'must be a packaged name or a path, got {value!r}')
    names = ', '.join(packaged_names(section))
    if is_packaged(value):
        if value not in packaged_names(section):
            other = 'rig' if section == 'gear_pair' else 'gear pair'
            raise _error(section, 'file', f'{value!r} is a packaged {other}, not a '
                         f'{section.replace("_", " ")} (packaged: {names})')
        return value
    path = Path(value).expanduser()
    if base_dir is not None and not path.is_absolute():
        path = base_dir / path
    if not path.is_file():
        raise _error(section, 'file', f'{value!r} is neither a packaged name ({names}) nor '
                     f'an existing file')
    return str(path)


# ---- packaged files ------------------------------------------------------------------------

def packaged_names(section: str | None = None) -> tuple[str, ...]:
    """Names of the packaged files (data/*.toml without the suffix): gear pairs and rigs.

    Args:
        section: 'gear_pair' (the files with a [gear_pair] table), 'rig' (the others), or
            None for both.
    """
    return tuple(name for name, gear_pair in _packaged_files().items()
                 if section is None or gear_pair == (section == 'gear_pair'))


@functools.cache
def _packaged_files() -> dict[str, bool]:
    """Each packaged gear or rig file's name and whether it is a gear pair (read once)."""
    data = resources.files('gear_twin_sim').joinpath('data')
    return {p.name[:-5]: 'gear_pair' in tomllib.loads(p.read_text())
            for p in sorted(data.iterdir(), key=lambda p: p.name)
            if p.name.endswith('.toml') and not p.name.startswith('pit_')}


def is_packaged(name: str) -> bool:
    """True when ``name`` is a packaged file's name (e.g. ``fzg_c``), not a path."""
    return '/' not in name and '\\' not in name and name in packaged_names()


def file_path(name: str) -> Path:
    """The file behind a packaged name or a path (for reading)."""
    if is_packaged(name):
        return Path(str(resources.files('gear_twin_sim').joinpath('data', f'{name}.toml')))
    return Path(name)


def file_label(name: str) -> str:
    """How a file is named in the rig config: ``packaged fzg_c.toml`` or the path."""
    return f'packaged {name}.toml' if is_packaged(name) else name


def check_file(section: str, value: str) -> str:
    """A CLI flag or node parameter naming a gear or rig file: the packaged name or the path.

    Raises:
        ScenarioError: neither a packaged name nor an existing file (naming ``section``).
    """
    try:
        return _file_spec(section, value, None)
    except _KeyError as exc:
        raise ScenarioError(exc.reason) from None


# ---- overrides (CLI flags, node parameters) ------------------------------------------------

def pit_faults(pit: str | Path, pair: GearPairSpec | None = None) -> tuple[Fault, ...]:
    """The faults of a ``--pit`` / ``pit`` value.

    'none', 'paper' (the paper pit on pinion tooth 0) or a TOML file of ``[[pits]]`` tables
    (each a pit fault of explicit geometry). With ``pair``, the pits of a file are checked
    against it (errors name the file).

    Raises:
        ValueError: the file cannot be read, a pit in it is malformed or not on the tooth.
    """
    if str(pit) == 'none':
        return ()
    if str(pit) == 'paper':
        return default_scenario().faults
    from gear_twin_sim.faults.pit import from_pit
    from gear_twin_sim.gear_config import load_pits

    teeth = None if pair is None else (pair.pinion_teeth, pair.gear_teeth)
    return tuple(from_pit(p) for p in load_pits(pit, teeth, pair))


def with_overrides(scenario: Scenario, *, load_stage: int | None = None,
                   pinion_torque_nm: float | None = None, pinion_speed_hz: float | None = None,
                   seed: int | None = None, pit: str | None = None, rig_file: str | None = None,
                   gear_pair_file: str | None = None,
                   encoder_imperfections: Mapping[str, float] | None = None,
                   speed_profile: Sequence[Sequence[float]] | None = None) -> Scenario:
    """``scenario`` with the given values instead of its own (None: keep the scenario's).

    A load stage replaces the scenario's torque and a torque its load stage; ``pit``
    replaces all of its faults; ``encoder_imperfections`` those of both encoders; a pinion
    speed replaces the scenario's speed profile (a constant-speed run) and a speed profile
    the scenario's speed.

    Raises:
        ValueError: a value out of range, a file that is neither packaged nor there.
    """
    op = {}
    if load_stage is not None:
        op.update(load_stage=check_load_stage(load_stage), pinion_torque_nm=None)
    if pinion_torque_nm is not None:
        op.update(pinion_torque_nm=pinion_torque_nm, load_stage=None)
    if pinion_speed_hz is not None:
        op.update(pinion_speed_hz=pinion_speed_hz, speed_profile=())
    if speed_profile is not None:
        op['speed_profile'] = tuple(tuple(p) for p in speed_profile)
    if seed is not None:
        op['seed'] = seed
    try:
        if op:
            scenario = scenario.with_operating_point(**op)
        if encoder_imperfections is not None:
            scenario = scenario.with_encoders(imperfections=dict(encoder_imperfections))
    except _KeyError as exc:
        raise ScenarioError(str(exc)) from None
    if rig_file is not None:
        scenario = replace(scenario, rig_file=check_file('rig', rig_file))
    if gear_pair_file is not None:
        scenario = replace(scenario, gear_pair_file=check_file('gear_pair', gear_pair_file))
    if pit is not None:  # the file's lines no longer describe the faults
        pair = None if str(pit) in ('none', 'paper') else load_gear_pair(scenario).pair
        scenario = replace(scenario, faults=pit_faults(pit, pair), source=None)
    return scenario


# ---- resolving -----------------------------------------------------------------------------

def load_gear_pair(scenario: Scenario) -> GearConfig:
    """The scenario's gear configuration without its faults."""
    from gear_twin_sim.gear_config import load_gear_config

    name = scenario.gear_pair_file
    return load_gear_config(None if name == DEFAULT_GEAR_PAIR else file_path(name))


def load_rig(scenario: Scenario) -> RigModel:
    """The scenario's rig structure, encoder nodes of the scenario applied, checked."""
    from gear_twin_sim.validation import check_rig
    from gear_twin_sim.validation import load_rig as load_rig_file

    name = scenario.rig_file
    rig = load_rig_file(None if name == DEFAULT_RIG else file_path(name))
    nodes = {f'{w}_encoder_node': scenario.encoders.of(w).node for w in WHEELS}
    changes = {k: v for k, v in nodes.items() if v is not None and v != getattr(rig, k)}
    if changes:
        rig = replace(rig, **changes)
        check_rig(rig, f'{file_label(name)} with the scenario\'s encoder nodes')
    return rig


def apply_scenario_faults(scenario: Scenario, config: GearConfig) -> GearConfig:
    """``config`` with every fault of the scenario applied (errors name the fault and line)."""
    from gear_twin_sim.faults import FaultError

    for i, fault in enumerate(scenario.faults):
        try:
            config = fault.apply(config)
        except FaultError as exc:
            raise _fault_error(str(exc), scenario.source, i, 'tooth' if 'tooth' in str(exc)
                               else None) from None
    return config


def _named(scenario: Scenario, section: str, load: Any) -> Any:
    """``load(scenario)``; an error names the scenario file and line of ``[section] file``."""
    try:
        return load(scenario)
    except ValueError as exc:
        source = scenario.source
        if source is None:
            raise
        line = line_of(source.text, section, 'file')
        where = f'{source.origin}: line {line}' if line else source.origin
        raise ScenarioError(f'{where}: [{section}] file: {exc}') from None


@dataclass(frozen=True)
class Resolved:
    """A scenario with its files read: every default filled in, the faults applied."""

    scenario: Scenario
    gear_config: GearConfig
    rig: RigModel


def resolve(scenario: Scenario) -> Resolved:
    """Read the scenario's files, apply its faults and fill in the rig's encoder nodes.

    Raises:
        ValueError: a file cannot be read or is invalid, a fault does not fit the pair.
    """
    rig = _named(scenario, 'rig', load_rig)
    gear = apply_scenario_faults(scenario, _named(scenario, 'gear_pair', load_gear_pair))
    op = scenario.operating_point
    if op.speed_profile:
        from gear_twin_sim.validation import check_profile_acceleration, rigid_inertia_kg_m2

        ratio = gear.pair.gear_teeth / gear.pair.pinion_teeth
        try:
            check_profile_acceleration(op.speed_profile, rigid_inertia_kg_m2(rig, ratio),
                                       op.torque_nm(), '')
        except ScenarioError as exc:  # with the file and the line of the key
            reason = str(exc).removeprefix('[operating_point] speed_profile: ')
            raise _placed(_error('operating_point', 'speed_profile', reason),
                          scenario.source) from None
    encoders = Encoders(
        replace(scenario.encoders.pinion, node=rig.pinion_encoder_node),
        replace(scenario.encoders.gear, node=rig.gear_encoder_node))
    return Resolved(replace(scenario, encoders=encoders), gear, rig)


# ---- writing -------------------------------------------------------------------------------

def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as its TOML document (JSON-ready; ``scenario_from_dict`` reads it back)."""
    op = scenario.operating_point
    point: dict[str, Any] = {'pinion_speed_hz': float(op.pinion_speed_hz)}
    if op.load_stage is not None:
        point['load_stage'] = int(op.load_stage)
    else:
        point['pinion_torque_nm'] = float(op.pinion_torque_nm)
    point['seed'] = int(op.seed)
    if op.speed_profile:
        point['speed_profile'] = [[float(t), float(f)] for t, f in op.speed_profile]
    encoders = {}
    for wheel in WHEELS:
        spec = scenario.encoders.of(wheel)
        table: dict[str, Any] = {'pulses_per_rev': int(spec.pulses_per_rev)}
        if spec.node is not None:
            table['node'] = int(spec.node)
        table['imperfections'] = {str(k): float(v) for k, v in spec.imperfections.items()}
        encoders[wheel] = table
    from gear_twin_sim.faults.registry import faults_to_tables

    return {
        'operating_point': point,
        'gear_pair': {'file': scenario.gear_pair_file},
        'rig': {'file': scenario.rig_file},
        'encoders': encoders,
        'timer': {'frequency_hz': float(scenario.timer.frequency_hz),
                  'counter_bits': int(scenario.timer.counter_bits)},
        'faults': plain_json(faults_to_tables(scenario.faults)),
    }


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ScenarioError(f'a scenario value must be finite, got {value!r}')
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return '[' + ', '.join(_toml_value(v) for v in value) + ']'
    if isinstance(value, Mapping):
        return '{' + ', '.join(f'{k} = {_toml_value(v)}' for k, v in value.items()) + '}'
    raise ScenarioError(f'cannot write {value!r} to a scenario file')


def _toml_table(lines: list[str], header: str, table: Mapping[str, Any]) -> None:
    lines.append(header)
    subtables = []
    for key, value in table.items():
        if isinstance(value, Mapping) and not header.startswith('[['):
            if value:  # an empty table (ideal encoders) is the default: not written
                subtables.append((key, value))
        else:
            lines.append(f'{key} = {_toml_value(value)}')
    for key, value in subtables:
        lines.append('')
        _toml_table(lines, f'[{header.strip("[]")}.{key}]', value)


def scenario_to_toml(scenario: Scenario, comments: bool = True) -> str:
    """The scenario as a TOML file that `parse_scenario` reads back to an equal scenario."""
    data = scenario_to_dict(scenario)
    lines: list[str] = []
    if comments:
        low, high = LOAD_STAGE_RANGE
        lines += ['# gear_twin scenario (docs/scenario.md). SI units.', '']
        torque = scenario.operating_point.torque_nm()
        lines.append(f'# pinion torque {torque:g} N m; load_stage {low}..{high} (paper Table 2) '
                     'or pinion_torque_nm')
    _toml_table(lines, '[operating_point]', data['operating_point'])
    for section in ('gear_pair', 'rig'):
        lines.append('')
        if comments:
            lines.append(f'# a packaged name ({", ".join(packaged_names(section))}) or a path')
        _toml_table(lines, f'[{section}]', data[section])
    for wheel in WHEELS:
        lines.append('')
        _toml_table(lines, f'[encoders.{wheel}]', data['encoders'][wheel])
    lines.append('')
    _toml_table(lines, '[timer]', data['timer'])
    for table in data['faults']:
        lines.append('')
        _toml_table(lines, '[[faults]]', table)
    return '\n'.join(lines) + '\n'
