"""Parameter sweeps: a grid of scenarios, each simulate -> bag -> reconstruct -> analyse.

A `Scenario` names one run of the twin (load stage, speed, pit size and position, encoder
imperfections, seed, record length). `run_sweep` runs every scenario's simulation on a local
process pool (default) or on a Dask cluster (``scheduler='tcp://host:port'``, or a
``distributed.Client``): the same top-level function `simulate_scenario` runs in both. Each
scenario writes into a content-addressed folder of the cache, named by the hash of the scenario
and of the code version (every source and data file of the simulation, bag and encoder
packages, and this module), so re-running a
sweep reuses the finished scenarios and a code change invalidates them.

Each scenario's folder holds the bag (config, both edge streams, true TE), the TE the encoder
pipeline reconstructed from the bag's edges (Eq. 6) as ``te.npz`` and ``done.json`` (written
last: its presence marks the scenario finished). The analysis (Sec. 4.2-4.3, Eq. 7) runs in the
calling process afterwards (milliseconds per record), so the result cannot depend on where the
simulations ran.

Records: window A is the ``record_revs`` pinion revolutions (whole hunting periods) after
``settle_revs``. A healthy scenario simulates a second window B of ``record_revs`` right after
A. Window A of a healthy scenario is the **baseline record** of that rig and operating point.
A pitted scenario's record is its window A; a healthy scenario's record is its window B, so a
healthy record is never compared with itself. With ``baseline=True`` every record is analysed
against the baseline record of its healthy counterpart (same scenario, no pit), as
docs/diagnostics.md requires for exact sideband counts on simulator data: a pitted record
against the healthy run over the same revolutions, a healthy record against the stretch of the
same healthy run just before it, as a measured healthy reference would be.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_twin_validation.errors import ValidationError

if TYPE_CHECKING:
    from gear_diagnostics.analysis import Analysis
    from gear_msgs_py.messages import EdgeBatch, TeBatch
    from gear_msgs_py.rig_config import RigConfig
    from gear_twin_sim.gear_config import Pit
    from gear_twin_sim.scenario import Scenario as TwinScenario

SIMULATION_PACKAGES = ('gear_msgs_py', 'gear_twin_sim', 'gear_encoders')
#: The packaged rig of every scenario unless one names another (gear_twin_sim's default).
DEFAULT_RIG = 'fzg_rig'
PIT_KINDS = ('none', 'paper')
MEMBERS = ('pinion', 'gear')
DONE_FILE = 'done.json'
TE_FILE = 'te.npz'
CONFIG_FILE = 'config.json'
BAG_DIR = 'run'
CHUNK_S = 0.1
#: Scenarios per batched run of ``gear-diagnostics sweep`` and ``paper``. 1: one scenario per
#: pool task; measured faster on 2 cores than groups (docs/performance.md "Batched runs").
BATCH_SIZE = 1
# Encoder imperfections of the sensitivity study (docs/diagnostics.md "Robustness" values).
RIG_IMPERFECTIONS = (('eccentricity_rad', 3e-4), ('graduation_error_rms_rad', 1e-5))
#: Encoder presets of ``gear-diagnostics sweep --imperfections``: ideal disks, the sensitivity
#: study's rig, and each imperfection at the limit a healthy run must tolerate without
#: calibration (eccentricity 5e-4 rad, graduation errors 2e-5 rad RMS, timer jitter 5 ns),
#: alone and all together (same values on both disks; graduation errors differ per disk).
ENCODER_PRESETS: dict[str, dict[str, float]] = {
    'ideal': {},
    'rig': dict(RIG_IMPERFECTIONS),
    'eccentric': {'eccentricity_rad': 5e-4},
    'graduated': {'graduation_error_rms_rad': 2e-5},
    'jittery': {'timer_jitter_rms_s': 5e-9},
    'limits': {'eccentricity_rad': 5e-4, 'graduation_error_rms_rad': 2e-5,
               'timer_jitter_rms_s': 5e-9},
}


class SweepError(ValidationError):
    """A sweep or scenario is invalid (unknown pit kind, bad record length, bad scheduler)."""


@dataclass(frozen=True)
class Scenario:
    """One run of the twin.

    Attributes:
        load_stage: FZG load stage 4..10.
        pinion_speed_hz: pinion speed (Hz).
        pit: 'none' (healthy) or 'paper' (the packaged Fig. 9 pit, scaled and placed below).
        pit_member: wheel carrying the pit, 'pinion' or 'gear'.
        pit_tooth: tooth of that wheel.
        pit_scale: linear scale of the pit footprint (about its centroid) and of its depth.
        encoder_imperfections: sorted (name, value) pairs for EncoderImperfections.
        seed: scenario seed (encoder imperfections).
        record_revs: pinion revolutions analysed (a multiple of the hunting period, >= 9).
        settle_revs: pinion revolutions simulated and discarded first.
        rig_file: the rig structure, a packaged name (``fzg_rig``) or a TOML path; a path's
            contents are part of the cache key (`scenario_key`).
    """

    load_stage: int = 7
    pinion_speed_hz: float = 30.0
    pit: str = 'none'
    pit_member: str = 'pinion'
    pit_tooth: int = 0
    pit_scale: float = 1.0
    encoder_imperfections: tuple[tuple[str, float], ...] = ()
    seed: int = 0
    record_revs: int = 30
    settle_revs: int = 3
    rig_file: str = DEFAULT_RIG

    def __post_init__(self) -> None:
        """Validate and normalise (a healthy scenario has no pit placement)."""
        if self.pit not in PIT_KINDS:
            raise SweepError(f'pit must be one of {PIT_KINDS}, got {self.pit!r}')
        if self.pit_member not in MEMBERS:
            raise SweepError(f'pit_member must be one of {MEMBERS}, got {self.pit_member!r}')
        if not (math.isfinite(self.pit_scale) and 0.0 < self.pit_scale <= 2.0):
            raise SweepError(f'pit_scale must be in (0, 2], got {self.pit_scale!r}')
        from gear_msgs_py.rig_config import PINION_SPEED_RANGE_HZ

        low, high = PINION_SPEED_RANGE_HZ  # the twin's speed range
        if not (math.isfinite(self.pinion_speed_hz) and low <= self.pinion_speed_hz <= high):
            raise SweepError(f'pinion_speed_hz must be in {low:g}..{high:g} Hz, got '
                             f'{self.pinion_speed_hz!r}')
        if self.record_revs < 9 or self.record_revs % 3:
            raise SweepError(
                f'record_revs must be a multiple of 3 (the 16/24 hunting period) and >= 9, '
                f'got {self.record_revs!r}')
        if self.settle_revs < 0:
            raise SweepError(f'settle_revs must be >= 0, got {self.settle_revs!r}')
        if not isinstance(self.rig_file, str) or not self.rig_file:
            raise SweepError(f'rig_file must be a packaged rig name or a path, got '
                             f'{self.rig_file!r}')
        imperfections = tuple(sorted((str(k), float(v))
                                     for k, v in dict(self.encoder_imperfections).items()))
        object.__setattr__(self, 'encoder_imperfections', imperfections)
        object.__setattr__(self, 'pinion_speed_hz', float(self.pinion_speed_hz))
        object.__setattr__(self, 'pit_scale', float(self.pit_scale))
        if self.pit == 'none':
            object.__setattr__(self, 'pit_member', 'pinion')
            object.__setattr__(self, 'pit_tooth', 0)
            object.__setattr__(self, 'pit_scale', 1.0)

    @property
    def healthy(self) -> bool:
        """True without a pit."""
        return self.pit == 'none'

    def healthy_counterpart(self) -> Scenario:
        """The same scenario without the pit (whose second window is the baseline record)."""
        return replace(self, pit='none')

    def simulated_revs(self) -> int:
        """Pinion revolutions to simulate: settle, record and (healthy) the baseline record."""
        return self.settle_revs + self.record_revs * (2 if self.healthy else 1)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (imperfections as an object)."""
        out = asdict(self)
        out['encoder_imperfections'] = dict(self.encoder_imperfections)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        """Inverse of `to_dict`.

        Raises:
            SweepError: unknown keys or invalid values.
        """
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise SweepError(f'unknown scenario keys {sorted(unknown)}; known: {sorted(known)}')
        values = dict(data)
        values['encoder_imperfections'] = tuple(
            dict(values.get('encoder_imperfections') or {}).items())
        return cls(**values)

    def label(self) -> str:
        """Short human-readable name."""
        pit = 'healthy' if self.healthy else (
            f'pit {self.pit_member} {self.pit_tooth} x{self.pit_scale:g}')
        imperf = ' imperf' if self.encoder_imperfections else ''
        rig = '' if self.rig_file == DEFAULT_RIG else f' rig {Path(self.rig_file).stem}'
        return (f'stage {self.load_stage} {self.pinion_speed_hz:g} Hz {pit}{imperf} seed '
                f'{self.seed}{rig}')


@functools.cache
def code_version() -> str:
    """Hash of the code a cached scenario depends on (the cache's code version).

    Every source and data file of the packages that produce the cached bag and TE
    (gear_msgs_py, gear_twin_sim, gear_encoders) and this module. The analysis is not cached
    (it reruns on every sweep), so the diagnostics' code is not part of the version. Computed
    once per process: the code a process has imported does not change while it runs.
    """
    digest = hashlib.sha256()
    for package in SIMULATION_PACKAGES:
        module = __import__(package)
        root = Path(module.__file__).resolve().parent
        for path in sorted(root.rglob('*')):
            if path.suffix in ('.py', '.toml', '.json') and '__pycache__' not in path.parts:
                digest.update(f'{package}/{path.relative_to(root)}'.encode())
                digest.update(path.read_bytes())
    digest.update(Path(__file__).read_bytes())
    return digest.hexdigest()[:16]


def scenario_key(scenario: Scenario, version: str) -> str:
    """Content address of a scenario's results: hash of the scenario and the code version.

    A rig file given by path adds the hash of its contents (a packaged rig is part of the code
    version), so an edited rig file is simulated again. The default rig adds nothing, so the
    keys of default-rig scenarios do not depend on the field's existence.
    """
    data = scenario.to_dict()
    if scenario.rig_file == DEFAULT_RIG:
        del data['rig_file']
    document: dict[str, Any] = {'scenario': data, 'code': version}
    if scenario.rig_file != DEFAULT_RIG:
        document['rig_sha256'] = _rig_digest(scenario.rig_file)
    text = json.dumps(document, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _rig_digest(rig_file: str) -> str:
    """Hash of a rig file's contents ('' for a packaged name: the code version covers it)."""
    from gear_twin_sim.scenario import is_packaged

    if is_packaged(rig_file):
        return ''
    try:
        return hashlib.sha256(Path(rig_file).read_bytes()).hexdigest()
    except OSError as exc:
        raise SweepError(f'cannot read rig file {rig_file}: {exc.strerror}') from None


def scaled_pit(scenario: Scenario, config: RigConfig) -> Pit:
    """The scenario's pit: the packaged paper pit scaled and placed.

    The footprint is scaled about its centroid and the depth by ``pit_scale``. On the gear the
    pit keeps its distance below the pitch point along the involute (roll length measured on
    the gear), so it sits in the gear's dedendum as the paper pit sits in the pinion's.
    """
    from gear_twin_sim.gear_config import Pit, load_pits

    paper = load_pits('paper')[0]
    vertices = np.asarray(paper.vertices_roll_axial_m, dtype=float)
    centroid = vertices.mean(axis=0)
    vertices = centroid + scenario.pit_scale * (vertices - centroid)
    if scenario.pit_member == 'gear':
        rb1, rb2 = config.gear_pair.base_radius_m
        tan_alpha_w = math.tan(math.acos((rb1 + rb2) / config.gear_pair.centre_distance_m))
        vertices[:, 0] += (rb2 - rb1) * tan_alpha_w
    return Pit(member=scenario.pit_member, tooth=int(scenario.pit_tooth),
               vertices_roll_axial_m=tuple((float(r), float(a)) for r, a in vertices),
               max_depth_m=float(scenario.pit_scale * paper.max_depth_m),
               bezier_control=tuple(float(c) for c in paper.bezier_control),
               name=f'paper x{scenario.pit_scale:g} on {scenario.pit_member} '
                    f'{scenario.pit_tooth}')


def twin_scenario(scenario: Scenario) -> TwinScenario:
    """The simulator's scenario of a sweep scenario.

    The FZG C pair in the scenario's rig, 2500-line encoders with the scenario's imperfections, and
    the scaled and placed pit as a pit fault.
    """
    from gear_msgs_py.rig_config import RigConfig
    from gear_twin_sim.faults.pit import from_pit
    from gear_twin_sim.scenario import Encoders, EncoderSpec, OperatingPoint
    from gear_twin_sim.scenario import Scenario as TwinScenario

    faults = () if scenario.healthy else (from_pit(scaled_pit(scenario, RigConfig.fzg_default())),)
    spec = EncoderSpec(imperfections=dict(scenario.encoder_imperfections))
    return TwinScenario(
        operating_point=OperatingPoint(pinion_speed_hz=scenario.pinion_speed_hz,
                                       load_stage=scenario.load_stage, seed=scenario.seed),
        rig_file=scenario.rig_file, encoders=Encoders(spec, spec), faults=faults)


def simulate_scenario(scenario: Scenario, cache_dir: str, version: str) -> dict[str, Any]:
    """Simulate one scenario into its cache folder (bag + reconstructed TE); reuse if done.

    This is the unit of work of the process pool and of Dask without batching: a top-level
    function of plain values, deterministic, writing only its own folder.

    Args:
        scenario: what to simulate.
        cache_dir: the sweep's cache root.
        version: code version (`code_version()` of the caller).

    Returns:
        The scenario's ``done.json`` object (key, timing, reused flag).
    """
    return simulate_batch([scenario], cache_dir, version, batched=False)[0]


def simulate_batch(scenarios: Sequence[Scenario], cache_dir: str, version: str,
                   batched: bool = True) -> list[dict[str, Any]]:
    """Simulate scenarios together into their cache folders; reuse the finished ones.

    The unit of work of the process pool and of Dask with batching: the scenarios not yet in
    the cache advance together in one `gear_twin_sim` batched run (``batched``; one
    ``Simulation`` each otherwise), each writing its own folder exactly as `simulate_scenario`
    does. The batch advances through every member's chunk ends (`_chunk_ends`), so each
    member's requested times, and with them its steps, edges and TE, are those of its own
    run.

    Returns:
        One ``done.json`` object per scenario, in the order given.
    """
    out: list[dict[str, Any] | None] = []
    todo: list[tuple[int, Scenario, Path]] = []
    for i, scenario in enumerate(scenarios):
        folder = Path(cache_dir) / scenario_key(scenario, version)
        cached = _cached(scenario, cache_dir, version)
        out.append(cached)
        if cached is not None:
            continue
        folder.mkdir(parents=True, exist_ok=True)
        if (folder / BAG_DIR).exists():
            _remove_tree(folder / BAG_DIR)
        todo.append((i, scenario, folder))
    if todo:
        for (i, _, _), record in zip(todo, _simulate_new([(s, f) for _, s, f in todo], version,
                                                         batched), strict=True):
            out[i] = {**record, 'reused': False}
    return [r for r in out if r is not None]


def _simulate_new(members: Sequence[tuple[Scenario, Path]], version: str,
                  batched: bool) -> list[dict[str, Any]]:
    """Simulate, record, reconstruct and mark done each (scenario, folder); one run for all."""
    from gear_msgs_py.bag import BagWriter
    from gear_twin_sim.simulation import simulation_config

    start = time.perf_counter()
    configs = [simulation_config(twin_scenario(s)) for s, _ in members]
    runs = _open_runs(configs, batched)
    durations = [(s.simulated_revs() + 0.01) / s.pinion_speed_hz for s, _ in members]
    ends = _chunk_ends(durations)
    simulated_s = [0.0] * len(members)
    recorded: list[dict[str, list[EdgeBatch]]] = [{'pinion': [], 'gear': []} for _ in members]
    configs_out = runs.rig_configs()
    with contextlib.ExitStack() as stack:
        bags = [stack.enter_context(BagWriter(folder / BAG_DIR)) for _, folder in members]
        for bag, config in zip(bags, configs_out, strict=True):
            bag.write_config(config, 0)
        reached = 0.0
        for end in ends:
            chunks = runs.advance(end - reached)
            reached = end
            for m, (bag, chunk) in enumerate(zip(bags, chunks, strict=True)):
                if end > durations[m] + 1e-12:
                    continue  # past this member's run: its output is not recorded
                simulated_s[m] = runs.time_s(m)
                t_ns = round(simulated_s[m] * 1e9)
                for batch in chunk.edges.values():
                    bag.write_edges(batch, t_ns)
                    recorded[m][batch.encoder].append(batch)
                bag.write_true_te(chunk.true_te, t_ns)
    share_s = (time.perf_counter() - start) / len(members)  # one member's share of the run
    return [_finish(scenario, folder, version, configs_out[m], recorded[m], simulated_s[m],
                    share_s, start, len(members))
            for m, (scenario, folder) in enumerate(members)]


def _chunk_ends(durations: Sequence[float]) -> list[float]:
    """Times a batch advances to: each member's CHUNK_S grid up to its duration, and its end.

    A member alone advances by CHUNK_S and then by the remainder to its duration; the union
    over the members keeps every member's own chunk ends, so each member sees the requested
    end times of its own run (the solver's steps depend only on them).
    """
    ends: set[float] = set()
    for duration in durations:
        chunks = max(1, math.ceil(duration / CHUNK_S - 1e-9))
        ends.update(min((i + 1) * CHUNK_S, duration) for i in range(chunks))
    return sorted(ends)


def _finish(scenario: Scenario, folder: Path, version: str, config: RigConfig,
            edges: dict[str, list[EdgeBatch]], simulated_s: float, share_s: float,
            start: float, batch_size: int) -> dict[str, Any]:
    """Reconstruct the TE of a recorded scenario and write its ``done.json`` (last).

    The TE is reconstructed from the edge batches just written to the bag and the config as
    the bag carries it (through its JSON), so reading the bag back would give the same input.
    """
    from gear_encoders.reconstruct import reconstruct
    from gear_msgs_py.messages import EdgeBatch
    from gear_msgs_py.rig_config import RigConfig

    config = RigConfig.from_json(config.to_json())
    te = reconstruct(EdgeBatch.concatenate(edges['pinion']),
                     EdgeBatch.concatenate(edges['gear']), config).to_batch()
    np.savez(folder / TE_FILE, edge_index=te.edge_index, time_s=te.time_s, te_rad=te.te_rad)
    (folder / CONFIG_FILE).write_text(config.to_json())
    record = {
        'key': folder.name,
        'scenario': scenario.to_dict(),
        'code_version': version,
        'simulated_s': simulated_s,
        'wall_s': time.perf_counter() - start,
        'real_time_factor': simulated_s / share_s if share_s > 0 else None,
        'batch_size': batch_size,
    }
    temporary = folder / (DONE_FILE + '.tmp')
    temporary.write_text(json.dumps(record, sort_keys=True))
    os.replace(temporary, folder / DONE_FILE)
    return record


def _remove_tree(path: Path) -> None:
    import shutil

    shutil.rmtree(path)


@dataclass(frozen=True)
class ScenarioRecords:
    """The analysed records of one scenario.

    Attributes:
        scenario: the scenario.
        key: its cache key.
        analysis: the record analysed against its baseline (or alone without baseline).
        unbaselined: the record analysed alone.
        baseline: the baseline record's analysis (None without baseline).
        run: the ``done.json`` object of its simulation.
    """

    scenario: Scenario
    key: str
    analysis: Analysis
    unbaselined: Analysis
    baseline: Analysis | None
    run: dict[str, Any]


@dataclass(frozen=True)
class SweepResult:
    """All scenarios of a sweep, analysed, in the order given.

    Attributes:
        records: one ScenarioRecords per requested scenario.
        table_path: the CSV written (None when no output folder was given).
        reused: how many scenario simulations were found in the cache.
        code_version: the code version of the cache keys.
    """

    records: tuple[ScenarioRecords, ...]
    table_path: Path | None
    reused: int
    code_version: str

    def rows(self) -> list[dict[str, Any]]:
        """One flat row per scenario: scenario columns then every analysis key."""
        return [table_row(r) for r in self.records]

    def find(self, **match: Any) -> ScenarioRecords:
        """The one record whose scenario has the given attribute values.

        Raises:
            SweepError: none or several match.
        """
        hits = [r for r in self.records
                if all(getattr(r.scenario, k) == v for k, v in match.items())]
        if len(hits) != 1:
            raise SweepError(f'{len(hits)} scenarios match {match}, expected exactly one')
        return hits[0]


def te_window(te: TeBatch, first_rev: int, revs: int, pulses: int) -> TeBatch:
    """Samples whose pinion edge index lies in [first_rev, first_rev + revs) revolutions."""
    from gear_msgs_py.messages import TeBatch

    low, high = first_rev * pulses, (first_rev + revs) * pulses
    keep = (te.edge_index >= low) & (te.edge_index < high)
    return TeBatch(edge_index=te.edge_index[keep], time_s=te.time_s[keep], te_rad=te.te_rad[keep])


def record_start_revs(scenario: Scenario) -> int:
    """First pinion revolution of a scenario's record: window A pitted, window B healthy."""
    return scenario.settle_revs + (scenario.record_revs if scenario.healthy else 0)


def load_scenario_te(cache_dir: str | Path, key: str) -> tuple[TeBatch, RigConfig]:
    """The reconstructed TE and rig configuration stored for a scenario.

    Raises:
        SweepError: the scenario has not been simulated into this cache.
    """
    from gear_msgs_py.messages import TeBatch
    from gear_msgs_py.rig_config import RigConfig

    folder = Path(cache_dir) / key
    if not (folder / DONE_FILE).exists():
        raise SweepError(f'scenario {key} is not finished in cache {cache_dir}')
    with np.load(folder / TE_FILE) as data:
        te = TeBatch(edge_index=data['edge_index'], time_s=data['time_s'], te_rad=data['te_rad'])
    return te, RigConfig.from_json((folder / CONFIG_FILE).read_text())


def analyse_scenarios(
    scenarios: Sequence[Scenario],
    cache_dir: str | Path,
    version: str,
    runs: dict[str, dict[str, Any]],
    baseline: bool = True,
) -> list[ScenarioRecords]:
    """Analyse the record of every scenario (and, with ``baseline``, against its baseline).

    Raises:
        SweepError: a scenario or its healthy counterpart was not simulated.
    """
    from gear_diagnostics.analysis import analyze_te

    baselines: dict[str, Analysis] = {}
    out = []
    for scenario in scenarios:
        key = scenario_key(scenario, version)
        te, config = load_scenario_te(cache_dir, key)
        pulses = config.encoders[0].pulses_per_rev
        record = te_window(te, record_start_revs(scenario), scenario.record_revs, pulses)
        alone = analyze_te(record, config)
        base = None
        if baseline:
            healthy = scenario.healthy_counterpart()
            healthy_key = scenario_key(healthy, version)
            if healthy_key not in baselines:
                base_te, base_config = load_scenario_te(cache_dir, healthy_key)
                window = te_window(base_te, healthy.settle_revs, healthy.record_revs, pulses)
                baselines[healthy_key] = analyze_te(window, base_config)
            base = baselines[healthy_key]
        analysis = analyze_te(record, config, baseline=base) if base is not None else alone
        out.append(ScenarioRecords(scenario, key, analysis, alone, base, runs[key]))
    return out


def flatten(value: Any, prefix: str = '') -> dict[str, Any]:
    """Flat {dotted.key: scalar} of nested dicts; lists become key.1, key.2, ... (1-based)."""
    out: dict[str, Any] = {}
    if isinstance(value, dict):
        for k, v in value.items():
            out.update(flatten(v, f'{prefix}{k}.'))
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value, start=1):
            out.update(flatten(v, f'{prefix}{i}.'))
    else:
        out[prefix[:-1]] = value
    return out


def table_row(records: ScenarioRecords) -> dict[str, Any]:
    """Scenario columns, every analysis key (against the baseline) and the un-baselined counts."""
    scenario = records.scenario.to_dict()
    scenario['encoder_imperfections'] = json.dumps(scenario['encoder_imperfections'],
                                                   sort_keys=True)
    row = {f'scenario.{k}': v for k, v in scenario.items()}
    row['key'] = records.key
    row.update(flatten(records.analysis.to_dict()))
    row['esd_ratio'] = records.analysis.esd_ratio
    row['sideband_ratio'] = records.analysis.sideband_ratio
    alone = records.unbaselined.to_dict()
    row['unbaselined.verdict'] = alone['verdict']
    for name, interval in alone['sidebands'].items():
        row[f'unbaselined.sidebands.{name}.count'] = interval['count']
    return row


def write_table(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Write the rows as CSV (columns in first-seen order; floats with repr precision)."""
    columns: list[str] = []
    for row in rows:
        columns.extend(k for k in row if k not in columns)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator='\n')
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _cell(row.get(k)) for k in columns})
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(buffer.getvalue())
    return out


def _cell(value: Any) -> Any:
    if value is None:
        return ''
    if isinstance(value, float):
        return repr(value)
    return value


def _with_counterparts(scenarios: Iterable[Scenario], baseline: bool) -> list[Scenario]:
    """Unique scenarios to simulate: the requested ones and, with baseline, healthy twins."""
    todo: list[Scenario] = []
    for scenario in scenarios:
        for s in ((scenario, scenario.healthy_counterpart()) if baseline else (scenario,)):
            if s not in todo:
                todo.append(s)
    # longest first, so the pool does not end on one long straggler
    return sorted(todo, key=lambda s: -_cost(s))


def _cached(scenario: Scenario, cache_dir: str, version: str) -> dict[str, Any] | None:
    """The ``done.json`` object of a scenario already in the cache (None: not finished)."""
    done = Path(cache_dir) / scenario_key(scenario, version) / DONE_FILE
    if not done.exists():
        return None
    return {**json.loads(done.read_text()), 'reused': True}


def _cost(scenario: Scenario) -> float:
    """Relative simulation cost: simulated seconds, a pitted one's steps 2.5 times dearer."""
    return scenario.simulated_revs() / scenario.pinion_speed_hz * (
        1.0 if scenario.healthy else 2.5)


def batch_groups(todo: Sequence[Scenario], batch_size: int) -> list[tuple[Scenario, ...]]:
    """Groups of at most ``batch_size`` scenarios to simulate together, dearest group first.

    Members of a group share the rig (a batch advances systems of one size) and are as close
    in duration as the grid allows (the batch advances to its longest member; shorter ones
    ride along unrecorded), so scenarios are grouped in order of rig and duration.
    """
    if batch_size < 1:
        raise SweepError(f'batch_size must be >= 1, got {batch_size!r}')
    ordered = sorted(todo, key=lambda s: (s.rig_file,
                                          -s.simulated_revs() / s.pinion_speed_hz, -_cost(s)))
    groups: list[tuple[Scenario, ...]] = []
    for scenario in ordered:
        if (groups and len(groups[-1]) < batch_size
                and groups[-1][0].rig_file == scenario.rig_file):
            groups[-1] = (*groups[-1], scenario)
        else:
            groups.append((scenario,))
    # dearest first, so the pool does not end on one long straggler
    return sorted(groups, key=lambda g: -max(_cost(s) for s in g) * len(g))


def batch_available() -> bool:
    """True when gear_twin_sim offers the batched run (scenarios advanced together)."""
    return _batch_class() is not None


def _batch_class() -> Any:
    try:
        from gear_twin_sim.dynamics.batch import BatchSimulation
    except ImportError:
        return None
    return BatchSimulation


class _Separate:
    """One `Simulation` per member, advanced in turn (the one-at-a-time run)."""

    def __init__(self, configs: Sequence[Any]) -> None:
        from gear_twin_sim.simulation import Simulation

        self.simulations = [Simulation(c) for c in configs]

    def rig_configs(self) -> list[RigConfig]:
        return [sim.rig_config() for sim in self.simulations]

    def advance(self, duration_s: float) -> list[Any]:
        return [sim.advance(duration_s) for sim in self.simulations]

    def time_s(self, member: int) -> float:
        return self.simulations[member].time_s


class _Batched(_Separate):
    """The members advanced together by gear_twin_sim's batched run."""

    def __init__(self, configs: Sequence[Any]) -> None:
        self.batch = _batch_class()(list(configs))
        self.simulations = list(self.batch.simulations)

    def advance(self, duration_s: float) -> list[Any]:
        return list(self.batch.advance(duration_s))


def _open_runs(configs: Sequence[Any], batched: bool) -> _Separate:
    """The runs of ``configs``: batched when asked for and available, else one each."""
    if batched and len(configs) > 1 and batch_available():
        return _Batched(configs)
    return _Separate(configs)


def _worker_init(threads: int) -> None:
    """Pool worker set-up: compiled parallel loops share the cores with the other workers."""
    with contextlib.suppress(ImportError, ValueError):
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


def _run_local(groups: Sequence[tuple[Scenario, ...]], cache_dir: str, version: str,
               workers: int, batched: bool,
               progress: Callable[[list[dict[str, Any]]], None]) -> list[dict[str, Any]]:
    """Simulate on a local process pool (spawned workers: no state shared with the caller)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    results: list[dict[str, Any]] = []
    if workers <= 1:
        for group in groups:
            done = simulate_batch(group, cache_dir, version, batched)
            results.extend(done)
            progress(done)
        return results
    context = multiprocessing.get_context('spawn')
    threads = max(1, (os.cpu_count() or 1) // workers)
    with ProcessPoolExecutor(max_workers=min(workers, len(groups)) or 1, mp_context=context,
                             initializer=_worker_init, initargs=(threads,)) as pool:
        futures = [pool.submit(simulate_batch, group, cache_dir, version, batched)
                   for group in groups]
        for future in as_completed(futures):
            done = future.result()
            results.extend(done)
            progress(done)
    return results


def _run_dask(groups: Sequence[tuple[Scenario, ...]], cache_dir: str, version: str,
              scheduler: Any, batched: bool,
              progress: Callable[[list[dict[str, Any]]], None]) -> list[dict[str, Any]]:
    """Simulate on a Dask cluster: ``scheduler`` is an address or a distributed.Client.

    The workers must see ``cache_dir`` (a shared file system) and have the packages installed.
    """
    from distributed import Client, as_completed

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = [client.submit(simulate_batch, group, cache_dir, version, batched, pure=False)
                   for group in groups]
        results: list[dict[str, Any]] = []
        for future in as_completed(futures):
            done = future.result()
            results.extend(done)
            progress(done)
    finally:
        if client is not scheduler:
            client.close()
    return results


def simulate_scenarios(
    scenarios: Sequence[Scenario],
    cache_dir: str | Path,
    baseline: bool = False,
    workers: int | None = None,
    scheduler: Any = None,
    show_progress: bool = True,
    batch_size: int | None = None,
) -> list[dict[str, Any]]:
    """Simulate every scenario missing from the cache (the simulation phase of `run_sweep`).

    Scenarios not yet in the cache are simulated in groups of ``batch_size``
    (`batch_groups`), each group advanced together in one process (`simulate_batch`); the
    groups go to the pool's workers or to Dask. Several sweeps over one cache (the paper's and
    the sensitivity study's) can be simulated in one call, so one pool serves them all and
    the groups span both; their `run_sweep` calls then find every scenario cached.

    Args:
        scenarios: what to simulate.
        cache_dir: the content-addressed cache root.
        baseline: also simulate each scenario's healthy counterpart (the baseline record of
            `run_sweep` with ``baseline``).
        workers: local pool size (None: the machine's cores; 1: in this process).
        scheduler: None for the local pool, a Dask scheduler address or a distributed.Client.
        show_progress: tqdm progress bar on stderr.
        batch_size: scenarios per batched run (None: `BATCH_SIZE`; 1: one `Simulation` per
            scenario; more: `simulate_batch` groups).

    Returns:
        The ``done.json`` object of every scenario (``reused`` true for the cached ones).

    Raises:
        SweepError: a bad batch size or a failed scenario.
    """
    version = code_version()
    cache = str(Path(cache_dir).resolve())
    Path(cache).mkdir(parents=True, exist_ok=True)
    todo = _with_counterparts(scenarios, baseline)
    workers = workers or os.cpu_count() or 1
    results = [r for r in (_cached(s, cache, version) for s in todo) if r is not None]
    cached = {r['key'] for r in results}
    new = [s for s in todo if scenario_key(s, version) not in cached]
    if batch_size is None:
        batch_size = BATCH_SIZE
    groups = batch_groups(new, batch_size) if new else []
    batched = batch_size > 1
    bar = None
    if show_progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), initial=len(results), unit='scenario', desc='sweep',
                   file=sys.stderr)

    def progress(done: list[dict[str, Any]]) -> None:
        if bar is not None:
            bar.update(len(done))

    try:
        if not groups:
            pass
        elif scheduler is None:
            results += _run_local(groups, cache, version, workers, batched, progress)
        else:
            results += _run_dask(groups, cache, version, scheduler, batched, progress)
    finally:
        if bar is not None:
            bar.close()
    return results


def run_sweep(
    scenarios: Sequence[Scenario],
    cache_dir: str | Path,
    out_dir: str | Path | None = None,
    baseline: bool = True,
    workers: int | None = None,
    scheduler: Any = None,
    show_progress: bool = True,
    batch_size: int | None = None,
) -> SweepResult:
    """Run a sweep: simulate (pool or Dask, cached, batched), analyse, write ``sweep.csv``.

    Scenarios missing from the cache are simulated in groups of ``batch_size``
    (`batch_groups`), each group advanced together in one process (`simulate_batch`); the
    groups go to the pool's workers or to Dask.

    Args:
        scenarios: the grid, in the order of the table.
        cache_dir: the content-addressed cache root (shared by workers).
        out_dir: where ``sweep.csv`` goes (None: no file).
        baseline: analyse each record against its healthy counterpart's baseline record.
        workers: local pool size (None: the machine's cores; 1: in this process).
        scheduler: None for the local pool, a Dask scheduler address or a distributed.Client.
        show_progress: tqdm progress bar on stderr.
        batch_size: scenarios per batched run (None: `BATCH_SIZE`; 1: one `Simulation` per
            scenario; more: `simulate_batch` groups).

    Returns:
        The analysed records and the table path.

    Raises:
        SweepError: empty grid, a bad batch size or a failed scenario.
    """
    if not scenarios:
        raise SweepError('the sweep has no scenarios')
    version = code_version()
    cache = str(Path(cache_dir).resolve())
    results = simulate_scenarios(scenarios, cache, baseline, workers, scheduler, show_progress,
                                 batch_size)
    runs = {r['key']: r for r in results}
    records = analyse_scenarios(scenarios, cache, version, runs, baseline)
    table = None
    if out_dir is not None:
        table = write_table([table_row(r) for r in records], Path(out_dir) / 'sweep.csv')
    reused = sum(1 for r in results if r['reused'])
    return SweepResult(tuple(records), table, reused, version)


def grid(
    load_stages: Sequence[int] = (7,),
    speeds_hz: Sequence[float] = (30.0,),
    pits: Sequence[str] = ('none', 'paper'),
    pit_members: Sequence[str] = ('pinion',),
    pit_teeth: Sequence[int] = (0,),
    pit_scales: Sequence[float] = (1.0,),
    imperfections: Sequence[dict[str, float]] = ({},),
    seeds: Sequence[int] = (0,),
    record_revs: int = 30,
    settle_revs: int = 3,
    rig_file: str = DEFAULT_RIG,
) -> list[Scenario]:
    """The Cartesian product of the given values (healthy scenarios once, not per pit size).

    Every scenario is on ``rig_file``.
    """
    out: list[Scenario] = []
    for stage in load_stages:
        for speed in speeds_hz:
            for imperf in imperfections:
                for seed in seeds:
                    for pit in pits:
                        places = [(m, t, s) for m in pit_members for t in pit_teeth
                                  for s in pit_scales] if pit != 'none' else [('pinion', 0, 1.0)]
                        for member, tooth, scale in places:
                            s = Scenario(stage, speed, pit, member, tooth, scale,
                                         tuple(imperf.items()), seed, record_revs, settle_revs,
                                         rig_file)
                            if s not in out:
                                out.append(s)
    return out


def plot_sweep(result: SweepResult, directory: str | Path) -> list[Path]:
    """Summary figures of a sweep: mean ESD and sideband counts of every scenario."""
    from gear_diagnostics.plots import pyplot

    plt = pyplot()
    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    labels = [r.scenario.label() for r in result.records]
    x = np.arange(len(labels))
    paths = []
    fig, axes = plt.subplots(2, 1, figsize=(max(6, 0.5 * len(labels) + 3), 7), sharex=True)
    axes[0].bar(x, [r.analysis.mean_esd for r in result.records], color='tab:blue')
    axes[0].set_ylabel('mean ESD [4,6] Fm (grid)')
    width = 0.4
    axes[1].bar(x - width / 2, [r.analysis.sidebands['4-5'].count for r in result.records],
                width, label='4-5')
    axes[1].bar(x + width / 2, [r.analysis.sidebands['5-6'].count for r in result.records],
                width, label='5-6')
    axes[1].set_ylabel('sidebands (vs baseline)')
    axes[1].legend()
    axes[1].set_xticks(x, labels, rotation=60, ha='right', fontsize=7)
    fig.tight_layout()
    path = out_dir / 'sweep_summary.png'
    fig.savefig(path, dpi=90)
    plt.close(fig)
    paths.append(path)
    return paths
