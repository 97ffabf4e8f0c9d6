"""Cutting a TE stream into analysis windows: gap-free, whole hunting periods.

The live diagnostics node and the offline CLI both call ``split_windows`` so that they analyse
exactly the same samples and report the same numbers.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from gear_diagnostics.errors import RecordError
from gear_diagnostics.rig import GearFacts
from gear_diagnostics.spectrum import MIN_HUNTING_PERIODS

if TYPE_CHECKING:
    from gear_msgs_py.messages import TeBatch

DEFAULT_WINDOW_HUNTING_PERIODS = 10  # 30 pinion revolutions = 1 s at 30 Hz for 16/24


def hunting_window_samples(
    facts: GearFacts, hunting_periods: int = DEFAULT_WINDOW_HUNTING_PERIODS
) -> int:
    """Samples in a window of ``hunting_periods`` whole hunting periods.

    Raises:
        RecordError: fewer than MIN_HUNTING_PERIODS periods.
    """
    if int(hunting_periods) < MIN_HUNTING_PERIODS:
        raise RecordError(
            f'an analysis window needs at least {MIN_HUNTING_PERIODS} hunting periods '
            f'({MIN_HUNTING_PERIODS * facts.hunting_revs} pinion revolutions), '
            f'got {hunting_periods}'
        )
    return int(hunting_periods) * facts.hunting_samples


def window_samples_of_revs(facts: GearFacts, pinion_revs: int) -> int:
    """Samples of a window of ``pinion_revs`` pinion revolutions, which must be whole periods.

    Raises:
        RecordError: the revolutions are not a multiple of the hunting period or too few.
    """
    periods, rest = divmod(int(pinion_revs), facts.hunting_revs)
    if rest or pinion_revs != int(pinion_revs):
        raise RecordError(
            f'window of {pinion_revs} pinion revolutions is not a whole number of hunting periods '
            f'({facts.hunting_revs} revolutions each)'
        )
    return hunting_window_samples(facts, periods)


def gap_free_runs(edge_index: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) sample ranges over which edge_index increases by exactly 1.

    Raises:
        RecordError: edge_index goes backwards or repeats.
    """
    index = np.asarray(edge_index, dtype=np.int64)
    if index.size == 0:
        return []
    step = np.diff(index)
    if np.any(step < 1):
        raise RecordError('TE edge_index must increase strictly (found a repeat or a step back)')
    cuts = np.flatnonzero(step != 1) + 1
    bounds = np.concatenate(([0], cuts, [index.size]))
    return [(int(a), int(b)) for a, b in itertools.pairwise(bounds)]


def _slice(te: TeBatch, start: int, stop: int) -> TeBatch:
    return type(te)(te.edge_index[start:stop], te.time_s[start:stop], te.te_rad[start:stop])


def split_windows(
    te: TeBatch, window_samples: int, hop_samples: int | None = None
) -> list[TeBatch]:
    """Windows of ``window_samples`` gap-free samples every ``hop_samples`` (default: no overlap).

    Windows start at the beginning of each gap-free run and never span a gap; a run's tail
    shorter than a window is left out.

    Raises:
        RecordError: non-positive window or hop, or a malformed edge_index.
    """
    hop = window_samples if hop_samples is None else hop_samples
    if int(window_samples) < 1 or int(hop) < 1:
        raise RecordError(f'window ({window_samples}) and hop ({hop}) samples must be >= 1')
    windows = []
    for start, stop in gap_free_runs(te.edge_index):
        for first in range(start, stop - window_samples + 1, hop):
            windows.append(_slice(te, first, first + window_samples))
    return windows


def whole_hunting_record(te: TeBatch, facts: GearFacts) -> TeBatch:
    """The longest gap-free run, cut to a whole number of hunting periods from its start.

    Raises:
        RecordError: no run holds MIN_HUNTING_PERIODS hunting periods.
    """
    runs = gap_free_runs(te.edge_index)
    start, stop = max(runs, key=lambda r: r[1] - r[0], default=(0, 0))
    periods = (stop - start) // facts.hunting_samples
    if periods < MIN_HUNTING_PERIODS:
        raise RecordError(
            f'TE record has {stop - start} gap-free samples; the analysis needs at least '
            f'{MIN_HUNTING_PERIODS} hunting periods = '
            f'{MIN_HUNTING_PERIODS * facts.hunting_samples} samples '
            f'({MIN_HUNTING_PERIODS * facts.hunting_revs} pinion revolutions)'
        )
    return _slice(te, start, start + periods * facts.hunting_samples)
