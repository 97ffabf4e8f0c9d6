"""Batched sweep runs: groups, chunk ends, results equal to one scenario at a time, cache keys."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from gear_twin_validation.sweep import (
    CHUNK_S,
    DONE_FILE,
    TE_FILE,
    Scenario,
    SweepError,
    _chunk_ends,
    batch_available,
    batch_groups,
    grid,
    run_sweep,
    scenario_key,
    simulate_scenarios,
)

SPEED_HZ = 90.0  # 9 revolutions in 0.1 s: the shortest analysable record, quickly simulated
REVS = 9


def test_chunk_ends_hold_every_members_own_chunk_ends_and_nothing_else():
    durations = [0.25, 0.1, 0.17]
    ends = _chunk_ends(durations)
    # alone, a run of d advances by CHUNK_S up to d and then by the remainder
    own = {d: [min(CHUNK_S * (i + 1), d) for i in range(int(np.ceil(d / CHUNK_S - 1e-9)))]
           for d in durations}
    assert own[0.25] == pytest.approx([0.1, 0.2, 0.25])
    for d in durations:
        assert all(any(abs(e - o) < 1e-12 for e in ends) for o in own[d])
    assert ends == sorted(ends)
    assert len(ends) == len({round(e, 12) for d in durations for e in own[d]})


def test_batch_groups_cover_every_scenario_once_within_the_size_and_one_rig_per_group():
    scenarios = grid(load_stages=(5, 7), speeds_hz=(20.0, 30.0, 40.0), pits=('none', 'paper'))
    other = Scenario(rig_file='fzg_rig_a')
    groups = batch_groups([*scenarios, other], 4)
    members = [s for g in groups for s in g]
    assert sorted(members, key=repr) == sorted([*scenarios, other], key=repr)
    assert all(1 <= len(g) <= 4 for g in groups)
    assert all(len({s.rig_file for s in g}) == 1 for g in groups)
    assert len(groups) == 1 + int(np.ceil(len(scenarios) / 4))  # the lone rig makes its own
    with pytest.raises(SweepError, match='batch_size'):
        batch_groups(scenarios, 0)


def test_default_rig_keeps_the_key_and_an_edited_rig_file_changes_it(tmp_path):
    base = Scenario()
    old_form = json.dumps({'scenario': {k: v for k, v in base.to_dict().items()
                                        if k != 'rig_file'}, 'code': 'v1'}, sort_keys=True)
    assert scenario_key(base, 'v1') == hashlib.sha256(old_form.encode()).hexdigest()[:20]
    rig = tmp_path / 'rig.toml'
    rig.write_text('name = "a"\n')
    first = scenario_key(Scenario(rig_file=str(rig)), 'v1')
    rig.write_text('name = "b"\n')
    assert scenario_key(Scenario(rig_file=str(rig)), 'v1') != first
    assert first != scenario_key(base, 'v1')


@pytest.fixture(scope='module')
def both(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    """The same 2-scenario sweep one scenario at a time and as one batch (one process each)."""
    scenarios = grid(speeds_hz=(SPEED_HZ,), pits=('none', 'paper'), record_revs=REVS,
                     settle_revs=1)
    single = tmp_path_factory.mktemp('single')
    batch = tmp_path_factory.mktemp('batch')
    one = run_sweep(scenarios, single, workers=1, show_progress=False, batch_size=1)
    many = run_sweep(scenarios, batch, workers=1, show_progress=False, batch_size=4)
    return one, many, single, batch


def test_a_batched_sweep_gives_the_one_at_a_time_records(both):
    assert batch_available()  # the groups advance through gear_twin_sim.dynamics.batch
    one, many, single, batch = both
    assert [r.key for r in one.records] == [r.key for r in many.records]
    for a, b in zip(one.records, many.records, strict=True):
        assert a.analysis.verdict == b.analysis.verdict
        assert a.analysis.faulty_wheel == b.analysis.faulty_wheel
        assert a.analysis.faulty_tooth == b.analysis.faulty_tooth
        for name, interval in a.analysis.sidebands.items():
            assert b.analysis.sidebands[name].count == interval.count
        with np.load(single / a.key / TE_FILE) as x, np.load(batch / b.key / TE_FILE) as y:
            assert np.array_equal(x['edge_index'], y['edge_index'])
            te_a, te_b = x['te_rad'], y['te_rad']
            # the accuracy budget of a faster solver: RMS difference below 1 % of TE p-p
            rms = np.sqrt(np.mean((te_a - te_b) ** 2))
            assert rms < 0.01 * np.ptp(te_a)
    pitted = one.find(pit='paper').analysis
    assert (pitted.verdict, pitted.faulty_wheel, pitted.faulty_tooth) == ('fault', 'pinion', 0)


def test_the_cached_te_is_the_reconstruction_of_the_cached_bag(both):
    from gear_encoders.reconstruct import reconstruct
    from gear_msgs_py.bag import load_run

    _, many, _, batch = both
    for record in many.records:
        run = load_run(Path(batch) / record.key / 'run')
        te = reconstruct(run.edges['pinion'], run.edges['gear'], run.config).to_batch()
        with np.load(Path(batch) / record.key / TE_FILE) as cached:
            assert np.array_equal(cached['edge_index'], te.edge_index)
            np.testing.assert_allclose(cached['te_rad'], te.te_rad, rtol=0, atol=1e-15)


def test_a_batch_records_its_size_and_a_rerun_reuses_the_batched_cache(both):
    _, many, _, batch = both
    sizes = [json.loads((Path(batch) / r.key / DONE_FILE).read_text())['batch_size']
             for r in many.records]
    assert sizes == [2, 2]
    again = run_sweep([r.scenario for r in many.records], batch, workers=1,
                      show_progress=False, batch_size=4)
    assert again.reused == 2


def test_two_sweeps_simulated_in_one_call_are_then_found_in_the_cache(tmp_path):
    first = grid(speeds_hz=(SPEED_HZ,), pits=('paper',), record_revs=REVS, settle_revs=1)
    second = grid(speeds_hz=(SPEED_HZ,), load_stages=(5,), pits=('none',), record_revs=REVS,
                  settle_revs=1)
    done = simulate_scenarios([*first, *second], tmp_path, baseline=True, workers=1,
                              show_progress=False, batch_size=4)
    # the pitted scenario, its healthy counterpart and the stage-5 healthy run
    assert len(done) == 3 and not any(r['reused'] for r in done)
    assert run_sweep(first, tmp_path, workers=1, show_progress=False).reused == 2
    assert run_sweep(second, tmp_path, workers=1, show_progress=False).reused == 1

