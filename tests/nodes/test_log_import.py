"""Measured encoder logs (CSV and raw uint32) become a contract bag whose streams equal the
counts that were logged; malformed logs give an error naming the file and line."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from gear_msgs_py.bag import load_run
from gear_msgs_py.cli import main as gear_bag
from gear_msgs_py.errors import ContractError
from gear_msgs_py.log_import import import_log

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_run import synthetic_run


@pytest.fixture(scope='module')
def logged(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('log')
    run = synthetic_run(0.5)
    (tmp / 'rig.json').write_text(run.config.to_json())
    for name in ('pinion', 'gear'):
        ticks = run.stream(name).edge_ticks
        (tmp / f'{name}.csv').write_text('count\n' + '\n'.join(map(str, ticks)) + '\n')
        (tmp / f'{name}.u32').write_bytes(ticks.astype('<u4').tobytes())
    return run, tmp


@pytest.mark.parametrize('fmt', ['csv', 'u32'])
def test_imported_log_reads_back_as_the_logged_counts(logged, fmt):
    run, tmp = logged
    out = tmp / f'bag_{fmt}'
    assert gear_bag(['import-log', '--rig', str(tmp / 'rig.json'), '--pinion',
                     str(tmp / f'pinion.{fmt}'), '--gear', str(tmp / f'gear.{fmt}'),
                     '--format', fmt, str(out)]) == 0
    bag = load_run(out)
    assert bag.config == run.config
    for name in ('pinion', 'gear'):
        assert np.array_equal(bag.edges[name].edge_ticks, run.stream(name).edge_ticks)


def test_malformed_log_names_file_and_line(logged, tmp_path):
    _, tmp = logged
    bad = tmp_path / 'bad.csv'
    bad.write_text('count\n12\n-3\n')
    with pytest.raises(ContractError, match='line 3'):
        import_log(tmp / 'rig.json', bad, tmp / 'gear.csv', tmp_path / 'out')
    odd = tmp_path / 'odd.u32'
    odd.write_bytes(b'\x00\x01\x02')
    with pytest.raises(ContractError, match='uint32'):
        import_log(tmp / 'rig.json', odd, tmp / 'gear.u32', tmp_path / 'out2', fmt='u32')
    assert gear_bag(['import-log', '--rig', str(tmp_path / 'missing.json'), '--pinion',
                     str(bad), '--gear', str(bad), str(tmp_path / 'out3')]) == 2


@pytest.mark.parametrize('bits', [16, 32])
def test_forward_wrap_limit_is_half_the_counter_range(bits):
    """A step below 2**(bits-1) ticks is a forward run (wrapping or not); from it on, the
    wrapped difference is the same as a count going back by less than half the range."""
    from gear_msgs_py.log_import import check_forward

    top = (1 << bits) - 1
    half = 1 << (bits - 1)
    frequency = 80e6
    check_forward(np.array([top - 10, 5, 5 + half - 1], dtype=np.uint64), bits, frequency, 'f')
    with pytest.raises(ContractError, match=r'f count 2: count .* ticks before'):
        check_forward(np.array([0, 100, 100 + half], dtype=np.uint64), bits, frequency, 'f')
    with pytest.raises(ContractError, match='repeats the count of count 0'):
        check_forward(np.array([7, 7], dtype=np.uint64), bits, frequency, 'f')
    with pytest.raises(ContractError, match='is 1 ticks before the count 0'):
        check_forward(np.array([0, top], dtype=np.uint64), bits, frequency, 'f')


def test_a_measured_rig_description_needs_no_simulation_fields(logged, tmp_path):
    # a rig on a test bench has no simulated scenario and no model: both may be left out, and
    # the fields after them keep their line numbers in the error messages
    run, tmp = logged
    data = json.loads(run.config.to_json())
    for key in ('scenario', 'model', 'schema', 'schema_version'):
        del data[key]
    rig = tmp_path / 'bench.json'
    rig.write_text(json.dumps(data, indent=1))
    out = tmp_path / 'bench'
    import_log(rig, tmp / 'pinion.csv', tmp / 'gear.csv', out)
    config = load_run(out).config
    assert config.scenario.name == 'measured' and config.scenario.pits == ()
    assert config.model == {} and config.gear_pair == run.config.gear_pair
    data['timer']['counter_bits'] = 0
    lines = json.dumps(data, indent=1).splitlines()
    rig.write_text('\n'.join(lines))
    with pytest.raises(ContractError) as err:
        import_log(rig, tmp / 'pinion.csv', tmp / 'gear.csv', tmp_path / 'bad')
    line = next(i for i, text in enumerate(lines, 1) if '"counter_bits"' in text)
    assert f'line {line}' in str(err.value)
