"""`gear-twin-sim graph`: bad --duration and --set (a node or parameter it lacks, a value the
twin cannot start with) refused before anything starts, a node that
dies is named with its exit code, a twin that finishes its duration ends the graph normally,
and the launch file gives the same record-mode waits as the command."""

from __future__ import annotations

import json
import runpy
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

from gear_msgs_py import topics
from gear_msgs_py.bag.reader import load_run
from gear_twin_bringup.graph import (
    DIAGNOSTICS,
    LIVE_GRAPH,
    PLAYER,
    RECORDER,
    SIM,
    TE,
    declared_parameters,
    graph_nodes,
)
from gear_twin_sim.cli import main as twin_cli

sys.path.insert(0, str(Path(__file__).parent))
from graph_process import GraphProcess, alive

REPO = Path(__file__).resolve().parents[2]
LAUNCH_FILE = REPO / 'src' / 'gear_twin_bringup' / 'launch' / 'twin.launch.py'
START_TIMEOUT_S = 300.0


def _one_line_error(capsys, *argv: str) -> str:
    code = twin_cli(['graph', *argv])
    captured = capsys.readouterr()
    assert code == 2, captured
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('gear-twin-sim graph: error: '), captured.err
    assert captured.out == ''
    return lines[0]


@pytest.mark.parametrize('value', ['0', '-1', 'nan', 'inf', '-inf', 'soon'])
def test_a_duration_that_is_not_a_finite_positive_time_is_refused(capsys, value) -> None:
    line = _one_line_error(capsys, f'--duration={value}')
    assert '--duration must be' in line and value in line


def test_an_override_of_a_node_not_in_the_graph_names_the_nodes(capsys) -> None:
    line = _one_line_error(capsys, '--set', 'twin.pit:=none')
    assert "no node 'twin'" in line
    assert all(n.name in line for n in LIVE_GRAPH)
    line = _one_line_error(capsys, '--set', 'recorder.flush_interval_s:=0.2')  # no --record
    assert "no node 'recorder'" in line and '--record' in line


def test_an_override_of_an_unknown_parameter_names_the_node_parameters(capsys) -> None:
    line = _one_line_error(capsys, '--set', 'twin_sim.speed:=40')
    assert "twin_sim has no parameter 'speed'" in line
    assert 'speed_hz' in line and 'load_stage' in line and 'pit' in line


@pytest.mark.parametrize(('setting', 'reason'), [
    ('twin_sim.pit:=bogus', "pit must be 'none', 'paper' or an existing TOML file"),
    ('twin_sim.load_stage:=99', 'load stage must be one of 4..10, got 99'),
    ('twin_sim.load_stage:=abc', "twin_sim.load_stage must be an integer, got 'abc'"),
    ('twin_sim.speed_profile:=0:10,0:20', 'speed_profile times must increase strictly'),
    ('twin_sim.speed_hz:=0.1', 'must be in 0.5..100 Hz, got 0.1'),
    ('twin_sim.rig_file:=fzg_c', "'fzg_c' is a packaged gear pair, not a rig"),
    ('twin_sim.encoder_imperfections:={"jitter": 1}', "unknown encoder imperfection keys"),
    ('twin_sim.speed_profile:=0:10,1e-6:50', 'the mesh could unload'),
    ('twin_sim.speed_hz:=40.0\ntwin_sim.speed_profile:=0:10,1:50',
     'are both given: the profile gives the speed'),
])
def test_a_twin_value_it_cannot_start_with_is_refused_before_any_node_starts(
        capsys, setting, reason) -> None:
    # without the check the other nodes start, and a short --duration may stop the graph
    # before the twin has even failed: the graph then reads as a clean run
    sets = [arg for one in setting.split('\n') for arg in ('--set', one)]
    line = _one_line_error(capsys, '--duration', '30', *sets)
    assert 'twin_sim would not start: ' in line and reason in line


def test_the_twin_check_takes_the_parameter_file_and_the_overrides_as_the_node(tmp_path) -> None:
    from gear_twin_bringup.graph import default_params_file
    from gear_twin_bringup.twin_check import check_twin_start, twin_start_values

    check_twin_start(default_params_file(), {})  # the shipped file starts
    values = twin_start_values(default_params_file(), {'speed_hz': '12.5', 'seed': 3})
    assert values['speed_hz'] == 12.5 and values['seed'] == 3 and values['pit'] == 'paper'
    params = tmp_path / 'p.yaml'
    params.write_text("twin_sim:\n  ros__parameters:\n    pit: nowhere.toml\n")
    with pytest.raises(ValueError, match="twin_sim would not start: pit must be"):
        check_twin_start(params, {})
    check_twin_start(params, {'pit': 'none'})  # the command line wins


def test_the_parameters_read_from_the_sources_are_the_ones_the_nodes_declare(tmp_path) -> None:
    """Built in a child process (rclpy's default context), each node lists its parameters."""
    script = (
        'import json, sys, rclpy\n'
        'from gear_twin_bringup.graph import SIM, TE, DIAGNOSTICS, RECORDER\n'
        'from importlib import import_module\n'
        'classes = {SIM.name: "TwinSimNode", TE.name: "TeNode",\n'
        '           DIAGNOSTICS.name: "DiagnosticsNode", RECORDER.name: "RecorderNode"}\n'
        'rclpy.init(args=["x", "--ros-args", "-p", "output:=" + sys.argv[1]])\n'
        'out = {}\n'
        'for n in (SIM, TE, DIAGNOSTICS, RECORDER):\n'
        '    node = getattr(import_module(n.module), classes[n.name])()\n'
        '    out[n.name] = [node.get_name(), sorted(node.list_parameters([], 0).names)]\n'
        '    getattr(node, "close", lambda: None)()\n'
        '    node.destroy_node()\n'
        'rclpy.shutdown()\n'
        'print(json.dumps(out))\n')
    done = subprocess.run([sys.executable, '-c', script, str(tmp_path / 'bag')],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    declared = json.loads(done.stdout.strip().splitlines()[-1])
    for node in (SIM, TE, DIAGNOSTICS, RECORDER):
        default_name, parameters = declared[node.name]
        assert default_name == node.name  # ros2 run without remapping: the graph's name
        assert tuple(parameters) == declared_parameters(node), node.name


def test_no_node_is_named_like_a_topic() -> None:
    """A node /diagnostics beside the topic /diagnostics confuses every graph tool."""
    topic_names = {'/' + t.name.lstrip('/') for t in topics.ALL_TOPICS}
    topic_names |= {name.rsplit('/', 1)[0] for name in topic_names if name.count('/') > 1}
    clashes = [n.name for n in (SIM, TE, DIAGNOSTICS, RECORDER, PLAYER)
               if '/' + n.name in topic_names]
    assert clashes == []


def test_the_launch_file_makes_both_producers_wait_for_both_consumers_when_recording() -> None:
    """twin.launch.py run against stand-ins of launch/launch_ros (not installed here)."""
    made: list[dict] = []

    class Config:
        def __init__(self, name: str) -> None:
            self.name = name

        def perform(self, context: dict) -> str:
            return context[self.name]

    fakes = {
        'launch': types.SimpleNamespace(LaunchDescription=list),
        'launch.actions': types.SimpleNamespace(
            DeclareLaunchArgument=lambda name, **kw: ('argument', name, kw),
            OpaqueFunction=lambda function: ('opaque', function)),
        'launch.substitutions': types.SimpleNamespace(LaunchConfiguration=Config),
        'launch_ros': types.SimpleNamespace(),
        'launch_ros.actions': types.SimpleNamespace(Node=lambda **kw: made.append(kw) or kw),
    }
    saved = {name: sys.modules.get(name) for name in fakes}
    sys.modules.update(fakes)
    try:
        description = runpy.run_path(str(LAUNCH_FILE))['generate_launch_description']()
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name)
            else:
                sys.modules[name] = module
    arguments = {a[1]: a[2] for a in description if a[0] == 'argument'}
    assert set(arguments) == {'params_file', 'record'}
    assert all(kw['description'] for kw in arguments.values())
    (function,) = [a[1] for a in description if a[0] == 'opaque']

    def node_parameters(record: str) -> dict[str, dict]:
        made.clear()
        function({'params_file': 'twin.yaml', 'record': record})
        out = {}
        for kw in made:
            assert kw['parameters'][0] == 'twin.yaml'  # the file first, overrides after it
            out[kw['name']] = {k: v for p in kw['parameters'][1:] for k, v in p.items()}
        return out

    recorded = node_parameters('out/run1')
    assert list(recorded) == [n.name for n in graph_nodes(True)]
    # edges: te_node and the recorder; TE: diagnostics_node and the recorder
    assert recorded[SIM.name]['min_subscribers'] == 2
    assert recorded[TE.name]['min_subscribers'] == 2
    assert recorded[RECORDER.name] == {'output': 'out/run1'}
    live = node_parameters('')
    assert list(live) == [n.name for n in LIVE_GRAPH]
    assert all(params == {} for params in live.values())  # twin.yaml alone: wait for te_node


def _wait_started(graph: GraphProcess, names: set[str]) -> dict[str, tuple[int, int]]:
    end = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < end:
        children = graph.nodes()
        if set(children) == names and 'twin ready' in graph.stderr:
            return children
        assert graph.proc.poll() is None, graph.stderr[-3000:]
        time.sleep(0.2)
    raise AssertionError(f'graph not started: {graph.stderr[-3000:]}')


def test_a_node_killed_in_the_graph_is_named_with_its_exit_code(tmp_path, ros_env) -> None:
    graph = GraphProcess(tmp_path, ros_env)
    try:
        children = _wait_started(graph, {'diagnostics_node', 'te_node', 'twin_sim_node'})
        subprocess.run(['kill', '-9', str(children['te_node'][0])], check=True)
        code = graph.wait(120)
    finally:
        graph.kill()
    lines = graph.stderr.strip().splitlines()
    assert code == 1, lines[-20:]
    assert lines[-1] == ('gear-twin-sim graph: error: te_node ended unexpectedly (exit code -9 '
                         '(killed by SIGKILL)); the other nodes were stopped')
    assert graph.result()['nodes'] == {'te_node': -signal.SIGKILL, 'twin_sim': 0,
                                       'diagnostics_node': 0}
    assert not [exe for exe, c in children.items() if alive(*c)]
    assert 'Traceback' not in graph.stderr


def test_a_twin_that_finishes_its_duration_ends_the_graph_normally(tmp_path, ros_env) -> None:
    graph = GraphProcess(tmp_path, ros_env, '--set', 'twin_sim.duration_s:=0.2',
                         '--set', 'twin_sim.exit_when_done:=true',
                         '--set', 'twin_sim.real_time:=false')
    try:
        code = graph.wait(START_TIMEOUT_S)
    finally:
        graph.kill()
    assert code == 0, graph.stderr[-3000:]
    assert 'error' not in graph.stderr and 'Traceback' not in graph.stderr
    assert graph.result()['nodes'] == {'twin_sim': 0, 'te_node': 0, 'diagnostics_node': 0}


def test_a_twin_that_finishes_its_duration_leaves_every_edge_in_the_bag(tmp_path, ros_env) -> None:
    """The twin exits only once its subscribers have acknowledged the last batch."""
    bag = tmp_path / 'bag'
    duration_s = 0.3
    graph = GraphProcess(tmp_path, ros_env, '--record', str(bag),
                         '--set', f'twin_sim.duration_s:={duration_s}',
                         '--set', 'twin_sim.exit_when_done:=true',
                         '--set', 'twin_sim.real_time:=false')
    try:
        code = graph.wait(START_TIMEOUT_S)
    finally:
        graph.kill()
    assert code == 0, graph.stderr[-3000:]
    run = load_run(bag)
    assert run.notes == []
    # 2500 lines on each shaft; pinion at 30 Hz, gear at 30 x 16 / 24 = 20 Hz: the edges of
    # 0.3 s are 22 500 and 15 000, +-1 for where the first edge falls. A lost 10 ms batch
    # would take 750 and 500 of them.
    edges = {name: sum(len(b) for b in batches) for name, batches in run.edge_batches.items()}
    assert abs(edges['pinion'] - 2500 * 30.0 * duration_s) <= 1, edges
    assert abs(edges['gear'] - 2500 * 20.0 * duration_s) <= 1, edges
