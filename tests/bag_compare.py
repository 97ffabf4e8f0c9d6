"""Equality of two simulated runs across machines: decoded contents within stated tolerances.

Floating-point results depend on the CPU (numba's code generation, the BLAS kernels chosen at
run time), so a bag remade on another machine is not the same bytes. What must hold is:

- the same messages: topics, order and time stamps (simulated time, from the step count);
- the rig configuration: the same keys and the same strings, integers and booleans; every
  float within ``CONFIG_REL`` relative, but the modes' mesh strain-energy shares (fractions
  0..1 from eigenvectors; near-degenerate modes and shares of 1e-30 differ between CPUs in
  more than the last digits) within ``SHARE_ABS`` absolute;
- each encoder's edge stream: the same batches (first index and length), every edge within
  ``EDGE_TICKS`` timer tick, and at most a share ``EDGE_SHARE`` of the edges off at all (an
  edge whose exact time falls within a rounding error of a tick boundary may latch either
  tick);
- the ground truth: every column within ``TRUTH_REL`` of its largest magnitude;
- the same diagnoses (verdict, faulty wheel, faulty tooth): of the whole record against a
  healthy baseline and of each window of 9 pinion revolutions (three hunting periods).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gear_msgs_py.bag import load_run, read_messages
from gear_msgs_py.messages import EdgeBatch, TrueTeBatch

EDGE_TICKS = 1
EDGE_SHARE = 1e-4
CONFIG_REL = 1e-9
SHARE_ABS = 1e-6
TRUTH_REL = 1e-9
WINDOW_REVS = 9  # three hunting periods of the 16/24 pair (0.3 s at 30 Hz)
WHEELS = ('pinion', 'gear')


@dataclass(frozen=True)
class BagContents:
    """What a bag holds, decoded: the unit of comparison across machines."""

    messages: tuple[tuple[str, int], ...]  # (topic, t_ns) in bag order
    config: dict[str, Any]
    batches: dict[str, tuple[tuple[int, int], ...]]  # per encoder: (first_index, length)
    edges: dict[str, EdgeBatch]
    true_te: TrueTeBatch | None


def read_contents(bag: Path) -> BagContents:
    """Decode a bag into ``BagContents``."""
    run = load_run(bag)
    return BagContents(
        messages=tuple((m.topic, m.t_ns) for m in read_messages(bag)),
        config=run.config.to_dict(),
        batches={w: tuple((b.first_index, len(b)) for b in run.edge_batches[w]) for w in WHEELS},
        edges=run.edges,
        true_te=run.true_te,
    )


def config_differences(made: Any, reference: Any, where: str = 'config') -> list[str]:
    """Where two decoded JSON values differ beyond ``CONFIG_REL`` (floats) or at all (rest)."""
    if isinstance(reference, dict) and isinstance(made, dict):
        if made.keys() != reference.keys():
            return [f'{where}: keys {sorted(made)} != {sorted(reference)}']
        return [d for k in reference for d in config_differences(made[k], reference[k],
                                                                  f'{where}.{k}')]
    if isinstance(reference, list) and isinstance(made, list):
        if len(made) != len(reference):
            return [f'{where}: {len(made)} items != {len(reference)}']
        return [d for i, (a, b) in enumerate(zip(made, reference, strict=True))
                for d in config_differences(a, b, f'{where}[{i}]')]
    if isinstance(reference, float) and isinstance(made, float):
        if abs(made - reference) <= CONFIG_REL * max(abs(made), abs(reference)):
            return []
        if where.endswith('.mesh_strain_energy_share') and abs(made - reference) <= SHARE_ABS:
            return []
        rel = abs(made - reference) / max(abs(made), abs(reference))
        return [f'{where}: {made!r} != {reference!r} (relative {rel:.2g} > {CONFIG_REL:g})']
    if type(made) is not type(reference) or made != reference:
        return [f'{where}: {made!r} != {reference!r}']
    return []


def edge_differences(made: EdgeBatch, reference: EdgeBatch) -> list[str]:
    """Where two edge streams differ beyond ``EDGE_TICKS`` or ``EDGE_SHARE``."""
    name = reference.encoder
    if (made.encoder, made.first_index, len(made), made.counter_bits) != (
            reference.encoder, reference.first_index, len(reference), reference.counter_bits):
        return [f'{name} edges: stream {made.encoder} from {made.first_index}, {len(made)} '
                f'edges, {made.counter_bits} bits != {reference.first_index}, {len(reference)}, '
                f'{reference.counter_bits}']
    span = 1 << reference.counter_bits
    raw = made.edge_ticks.astype(np.int64) - reference.edge_ticks.astype(np.int64)
    off = np.abs((raw + span // 2) % span - span // 2)  # the counter wraps: ticks modulo 2**bits
    out = []
    worst = int(off.max()) if off.size else 0
    if worst > EDGE_TICKS:
        first = int(np.argmax(off > EDGE_TICKS))
        out.append(f'{name} edges: {worst} ticks apart (first at index '
                   f'{reference.first_index + first}) > {EDGE_TICKS}')
    moved = int(np.count_nonzero(off))
    if moved > EDGE_SHARE * len(reference):
        out.append(f'{name} edges: {moved} of {len(reference)} differ '
                   f'(> {EDGE_SHARE:g} of them)')
    return out


def truth_differences(made: TrueTeBatch | None, reference: TrueTeBatch | None) -> list[str]:
    """Where two ground-truth records differ beyond ``TRUTH_REL`` of each column's peak."""
    if made is None or reference is None:
        return [] if made is reference else ['true_te: recorded in one bag only']
    if len(made) != len(reference):
        return [f'true_te: {len(made)} samples != {len(reference)}']
    out = []
    for column, _ in reference.COLUMNS:
        a, b = getattr(made, column), getattr(reference, column)
        worst = float(np.max(np.abs(a - b))) if len(b) else 0.0
        scale = float(np.max(np.abs(b))) if len(b) else 0.0
        if not worst <= TRUTH_REL * scale:
            out.append(f'true_te.{column}: {worst:.3g} apart > {TRUTH_REL:g} of its peak '
                       f'{scale:.3g}')
    return out


def content_differences(made: BagContents, reference: BagContents) -> list[str]:
    """Every difference between two decoded bags beyond the tolerances (empty: equal)."""
    out = []
    if made.messages != reference.messages:
        out.append(f'messages: {len(made.messages)} (topic, stamp) pairs differ from the '
                   f'{len(reference.messages)} of the reference')
    out += config_differences(made.config, reference.config)
    for wheel in WHEELS:
        if made.batches[wheel] != reference.batches[wheel]:
            out.append(f'{wheel} edges: batch layout differs')
        out += edge_differences(made.edges[wheel], reference.edges[wheel])
    out += truth_differences(made.true_te, reference.true_te)
    return out


def diagnoses(bag: Path, baseline: Path) -> list[tuple[str, str | None, int | None]]:
    """(verdict, faulty wheel, faulty tooth) of the whole record against the healthy record
    ``baseline``, then of each window of ``WINDOW_REVS`` revolutions (no baseline)."""
    from gear_diagnostics.analysis import analyze_te
    from gear_diagnostics.cli import analyse_windows
    from gear_diagnostics.records import load_te

    te, config = load_te(bag)
    base_te, base_config = load_te(baseline)
    analyses = [analyze_te(te, config, analyze_te(base_te, base_config)),
                *analyse_windows(te, config, WINDOW_REVS, None)]
    return [(a.verdict, a.faulty_wheel, a.faulty_tooth) for a in analyses]
