"""Bad files and bad command lines: every CLI answers bad input with one line
`<prog> <cmd>: error: ...` naming the input and the problem, exit 2, no traceback; readers
recover what is recoverable from damaged bags and say what was skipped."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rel_harness import synthetic_run

from gear_diagnostics import cli as diagnostics_cli
from gear_encoders import cli as encoders_cli
from gear_msgs_py import cli as bag_cli
from gear_msgs_py import codecs
from gear_msgs_py.bag import BagWriter, load_run, read_messages
from gear_msgs_py.topics import QosSpec
from gear_twin_sim import cli as sim_cli

RUN = synthetic_run(duration_s=1.2)
CLIS = {'gear-bag': bag_cli.main, 'gear-encoders': encoders_cli.main,
        'gear-diagnostics': diagnostics_cli.main, 'gear-twin-sim': sim_cli.main}


@pytest.fixture(scope='module')
def bags(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp('bags')
    out = {'good': RUN.write_bag(root / 'good')}
    # one chunk per message, so a cut file keeps every message before the cut
    chunked = root / 'chunked'
    with BagWriter(chunked, flush_interval_s=0.0) as writer:
        writer.write_config(RUN.config, 0)
        for t_ns, batch in RUN.batches:
            writer.write_edges(batch, t_ns)
    out['chunked'] = chunked
    nometa = shutil.copytree(chunked, root / 'nometa')
    (nometa / 'metadata.yaml').unlink()
    out['nometa'] = nometa
    truncated = shutil.copytree(chunked, root / 'truncated')
    (truncated / 'metadata.yaml').unlink()
    mcap = next(truncated.glob('*.mcap'))
    out['cut_at'] = mcap.stat().st_size * 6 // 10
    with mcap.open('r+b') as handle:
        handle.truncate(out['cut_at'])
    out['truncated'] = truncated
    cut_indexed = shutil.copytree(chunked, root / 'cut_indexed')  # metadata.yaml kept
    mcap = next(cut_indexed.glob('*.mcap'))
    with mcap.open('r+b') as handle:
        handle.truncate(mcap.stat().st_size * 6 // 10)
    out['cut_indexed'] = cut_indexed
    empty = root / 'empty'
    empty.mkdir()
    out['empty'] = empty
    foreign = root / 'foreign'
    string = codecs.typestore().types['std_msgs/msg/String']
    with BagWriter(foreign) as writer:
        writer.add_topic('/chatter', 'std_msgs/msg/String', QosSpec(depth=10))
        for k in range(5):
            writer.write_raw('/chatter', codecs._serialize(string(data=f'hello {k}')), k)
    out['foreign'] = foreign
    mixed = root / 'mixed'
    with BagWriter(mixed) as writer:
        writer.add_topic('/chatter', 'std_msgs/msg/String', QosSpec(depth=10))
        writer.write_raw('/chatter', codecs._serialize(string(data='hello')), 0)
        writer.write_config(RUN.config, 0)
        for t_ns, batch in RUN.batches:
            writer.write_edges(batch, t_ns)
    out['mixed'] = mixed
    no_messages = root / 'no_messages'
    with BagWriter(no_messages):
        pass
    out['no_messages'] = no_messages
    return out


def run_cli(capsys, prog: str, *argv: str) -> tuple[int, str, str]:
    code = CLIS[prog]([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line_error(err: str, prog: str, command: str, *fragments: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'{prog} {command}: error: '), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


# --- bad files -------------------------------------------------------------------------------


def _chunked_messages(bags) -> list:
    return list(read_messages(bags['chunked']))


def test_truncated_mcap_is_read_up_to_the_cut_and_the_cut_is_stated(bags, capsys):
    complete = _chunked_messages(bags)
    notes: list[str] = []
    partial = list(read_messages(bags['truncated'], notes))
    assert 0 < len(partial) < len(complete)
    assert [m.data for m in partial] == [m.data for m in complete[:len(partial)]]  # a prefix
    # at 60 % of the file, about 60 % of the (equal-sized) edge messages survive
    assert len(partial) == pytest.approx(0.6 * len(complete), abs=0.05 * len(complete))
    assert len(notes) == 1 and f'{len(partial)} messages read, the rest is lost' in notes[0]
    code, out, _ = run_cli(capsys, 'gear-bag', 'info', bags['truncated'])
    assert code == 0 and 'is truncated' in out and 'no metadata.yaml' in out


def test_recover_rebuilds_a_complete_bag_of_everything_before_the_cut(bags, capsys, tmp_path):
    complete = _chunked_messages(bags)
    code, out, _ = run_cli(capsys, 'gear-bag', 'recover', bags['truncated'],
                           tmp_path / 'recovered', '--json')
    assert code == 0
    report = json.loads(out)
    assert report['source_complete'] is False and report['stopped_by']
    recovered = list(read_messages(tmp_path / 'recovered'))
    assert (tmp_path / 'recovered' / 'metadata.yaml').exists()
    assert sum(report['counts'].values()) == len(recovered)
    assert [m.data for m in recovered] == [m.data for m in complete[:len(recovered)]]
    run = load_run(tmp_path / 'recovered')
    assert run.config == RUN.config and run.notes == []
    code, out, _ = run_cli(capsys, 'gear-bag', 'recover', bags['truncated'], tmp_path / 'r2')
    assert 'at most its flush_interval_s of recording, is lost' in out


def test_bag_without_metadata_is_streamed_with_a_note(bags, capsys):
    run = load_run(bags['nometa'])
    assert run.edges['pinion'] == RUN.stream('pinion')  # nothing lost
    assert any('no metadata.yaml' in n for n in run.notes)
    code, out, err = run_cli(capsys, 'gear-encoders', 'reconstruct', bags['nometa'], '--json')
    assert code == 0 and json.loads(out)['samples'] > 0
    assert 'gear-encoders reconstruct: note: ' in err and 'no metadata.yaml' in err


def test_indexed_bag_with_a_cut_file_is_streamed_and_points_to_recover(bags, capsys):
    complete = _chunked_messages(bags)
    notes: list[str] = []
    partial = list(read_messages(bags['cut_indexed'], notes))
    assert 0 < len(partial) < len(complete)
    assert [m.data for m in partial] == [m.data for m in complete[:len(partial)]]
    assert any(f'gear-bag recover {bags["cut_indexed"]}' in n for n in notes)
    code, out, _ = run_cli(capsys, 'gear-bag', 'info', bags['cut_indexed'], '--json')
    info = json.loads(out)
    assert code == 0 and info['complete'] is False and info['messages'] == len(partial)


def test_bag_of_another_graph_is_refused_naming_its_topics(bags, capsys):
    for prog, command in (('gear-encoders', 'reconstruct'), ('gear-diagnostics', 'analyze')):
        code, _, err = run_cli(capsys, prog, command, bags['foreign'])
        assert code == 2
        assert_one_line_error(err, prog, command, str(bags['foreign']), 'no rig configuration',
                              'outside the gear_twin contract: /chatter')
    code, out, _ = run_cli(capsys, 'gear-bag', 'info', bags['foreign'], '--json')
    assert code == 0 and json.loads(out)['topics']['/chatter']['contract'] is False


def test_foreign_topics_next_to_the_contract_ones_are_skipped_and_said(bags, capsys):
    run = load_run(bags['mixed'])
    assert run.foreign_topics == {'/chatter': 1}
    assert run.edges['gear'] == RUN.stream('gear')
    code, _, err = run_cli(capsys, 'gear-encoders', 'reconstruct', bags['mixed'], '--json')
    assert code == 0 and 'ignored topics outside the contract: /chatter' in err


@pytest.mark.parametrize('name,problem', [('empty', 'holds no .mcap file'),
                                          ('no_messages', 'holds no rig configuration')])
def test_empty_bags_give_one_line_errors(bags, capsys, name, problem):
    for prog, command in (('gear-encoders', 'reconstruct'), ('gear-diagnostics', 'analyze'),
                          ('gear-bag', 'echo')):
        extra = ('/rig/config',) if command == 'echo' else ()
        code, _, err = run_cli(capsys, prog, command, bags[name], *extra)
        assert code == 2
        fragment = problem if command != 'echo' or name == 'empty' else 'no message on topic'
        assert_one_line_error(err, prog, command, str(bags[name]), fragment)


def test_missing_bag_path_gives_one_line_errors(capsys, tmp_path):
    missing = tmp_path / 'nowhere'
    for prog, command in (('gear-bag', 'info'), ('gear-bag', 'recover'),
                          ('gear-encoders', 'reconstruct'), ('gear-encoders', 'calibrate'),
                          ('gear-diagnostics', 'analyze')):
        extra = ('--out', tmp_path / 'cal.json') if command == 'calibrate' else ()
        code, _, err = run_cli(capsys, prog, command, missing, *extra)
        assert code == 2
        assert_one_line_error(err, prog, command, str(missing))


# --- config files and logs (import-log) ------------------------------------------------------


def _rig_file(tmp_path: Path, change) -> Path:
    data = json.loads(RUN.config.to_json())
    change(data)
    path = tmp_path / 'rig.json'
    path.write_text(json.dumps(data, indent=2, sort_keys=True))
    return path


def _channels(tmp_path: Path, pinion_text: str | None = None) -> tuple[Path, Path]:
    pinion, gear = tmp_path / 'p.csv', tmp_path / 'g.csv'
    ticks = {n: RUN.stream(n).edge_ticks[:2000] for n in ('pinion', 'gear')}
    pinion.write_text(pinion_text if pinion_text is not None else
                      '\n'.join(map(str, ticks['pinion'])) + '\n')
    gear.write_text('\n'.join(map(str, ticks['gear'])) + '\n')
    return pinion, gear


def _line_of(path: Path, key: str, after: str | None = None) -> int:
    lines = path.read_text().splitlines()
    start = 0 if after is None else next(i for i, t in enumerate(lines) if after in t)
    return next(i for i, t in enumerate(lines) if i >= start and f'"{key}"' in t) + 1


@pytest.mark.parametrize('change,key,after,problem', [
    (lambda d: d['gear_pair'].update(pinion_teeth=4), 'pinion_teeth', None, 'must be >= 5'),
    (lambda d: d['encoders'][1].update(pulses_per_rev=0), 'pulses_per_rev', '"name": "gear"',
     'must be >= 1'),
    (lambda d: d['operating_point'].update(pinion_torque_nm=-1.0), 'pinion_torque_nm', None,
     'must be >= 0'),
    (lambda d: d['timer'].update(frequency_hz='fast'), 'frequency_hz', None, 'must be a number'),
])
def test_rig_file_errors_name_the_line_and_the_key(capsys, tmp_path, change, key, after,
                                                   problem):
    rig = _rig_file(tmp_path, change)
    pinion, gear = _channels(tmp_path)
    code, _, err = run_cli(capsys, 'gear-bag', 'import-log', '--rig', rig, '--pinion', pinion,
                           '--gear', gear, tmp_path / 'out')
    assert code == 2
    assert_one_line_error(err, 'gear-bag', 'import-log', f'line {_line_of(rig, key, after)}:',
                          key, problem)
    assert not (tmp_path / 'out').exists()


def test_rig_file_with_a_syntax_error_names_line_and_column(capsys, tmp_path):
    rig = tmp_path / 'rig.json'
    rig.write_text(json.dumps(json.loads(RUN.config.to_json()), indent=2).replace(
        '"gear_teeth": 24,', '"gear_teeth": 24,,'))
    pinion, gear = _channels(tmp_path)
    code, _, err = run_cli(capsys, 'gear-bag', 'import-log', '--rig', rig, '--pinion', pinion,
                           '--gear', gear, tmp_path / 'out')
    assert code == 2
    line = _line_of(rig, 'gear_teeth')
    assert_one_line_error(err, 'gear-bag', 'import-log', 'not valid JSON', f'line {line}')


@pytest.mark.parametrize('text,problem', [
    ('120\n130\n-5\n', 'line 3'),
    ('120\n1e3\n', 'line 2'),
    ('', 'holds no count'),
    ('99999999999\n', 'exceed the 32-bit counter'),
])
def test_bad_channel_files_name_the_line_or_the_problem(capsys, tmp_path, text, problem):
    rig = _rig_file(tmp_path, lambda d: None)
    pinion, gear = _channels(tmp_path, text)
    code, _, err = run_cli(capsys, 'gear-bag', 'import-log', '--rig', rig, '--pinion', pinion,
                           '--gear', gear, tmp_path / 'out')
    assert code == 2
    assert_one_line_error(err, 'gear-bag', 'import-log', str(pinion), problem)


def test_unknown_schema_version_in_a_bag_is_skipped_and_said(capsys, tmp_path):
    bag = tmp_path / 'v2'
    data = json.loads(RUN.config.to_json())
    data['schema_version'] = 2
    string = codecs.typestore().types['std_msgs/msg/String']
    with BagWriter(bag) as writer:
        from gear_msgs_py import topics
        writer.write(topics.CONFIG, codecs._serialize(string(data=json.dumps(data))), 0)
        for t_ns, batch in RUN.batches[:4]:
            writer.write_edges(batch, t_ns)
    code, _, err = run_cli(capsys, 'gear-encoders', 'reconstruct', bag)
    assert code == 2
    assert_one_line_error(err, 'gear-encoders', 'reconstruct', str(bag),
                          'schema_version 2 is not supported')


# --- bad values on the command lines ---------------------------------------------------------


@pytest.mark.parametrize('argv,fragments', [
    (['--speed-hz', 'nan'], ['speed', 'nan']),
    (['--speed-hz', '-3'], ['speed', '-3']),
    (['--load-stage', '11'], ['load stage', '11']),
    (['--duration', '-1'], ['--duration', '-1']),
    (['--pit', '/no/such/pit.toml'], ['/no/such/pit.toml']),
])
def test_simulate_rejects_bad_operating_points(capsys, tmp_path, argv, fragments):
    base = {'--load-stage': '7', '--speed-hz': '30', '--duration': '0.05'}
    for key, value in zip(argv[::2], argv[1::2], strict=True):
        base[key] = value
    args = ['simulate', *[x for kv in base.items() for x in kv], *(
        argv if argv[0] == '--pit' else []), '--no-progress', '--out', tmp_path / 'out']
    code, _, err = run_cli(capsys, 'gear-twin-sim', *args)
    assert code == 2
    assert_one_line_error(err, 'gear-twin-sim', 'simulate', *fragments)
    assert not (tmp_path / 'out').exists()


def test_graph_rejects_a_malformed_override(capsys):
    code, _, err = run_cli(capsys, 'gear-twin-sim', 'graph', '--set', 'twin_sim_pit=none')
    assert code == 2
    assert_one_line_error(err, 'gear-twin-sim', 'graph', "'twin_sim_pit=none'",
                          'NODE.PARAM:=VALUE')


def test_analyze_rejects_a_window_that_is_not_whole_hunting_periods(bags, capsys):
    code, _, err = run_cli(capsys, 'gear-diagnostics', 'analyze', bags['good'],
                           '--window-revs', '30', '--hop-revs', '4')
    assert code == 2
    assert_one_line_error(err, 'gear-diagnostics', 'analyze', '--hop-revs 4')


def test_installed_entry_points_print_no_traceback(bags, tmp_path):
    bin_dir = Path(sys.executable).parent
    for argv in (['gear-bag', 'info', tmp_path / 'nowhere'],
                 ['gear-encoders', 'reconstruct', bags['foreign']],
                 ['gear-diagnostics', 'analyze', bags['empty']],
                 ['gear-twin-sim', 'simulate', '--load-stage', '7', '--speed-hz', 'inf',
                  '--duration', '1', '--out', tmp_path / 'x']):
        done = subprocess.run([str(bin_dir / argv[0]), *map(str, argv[1:])],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 2, done.stderr
        assert 'Traceback' not in done.stderr and len(done.stderr.strip().splitlines()) == 1
        assert done.stdout == ''
