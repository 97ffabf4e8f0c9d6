"""The packages form layers, and the modules of the repository import each other without a circle.

Every module under ``src/<package>/<package>/`` (and the launch files) is parsed with ``ast``,
never imported, so a function-local import counts as much as one at the top of a file:

- gear_msgs_py is the base; gear_encoders builds on it, gear_diagnostics on both (a user with
  measured data needs no simulator); gear_twin_sim builds on gear_msgs_py alone;
  gear_twin_bringup and gear_twin_validation sit on top of the four and nothing imports them.
- each package.xml declares (``exec_depend``) every gear_* package its modules import;
- the graph of module imports has no cycle. Imports under ``if TYPE_CHECKING:`` never run, so
  they count for the layers and package.xml, not for the cycles.
"""

from __future__ import annotations

import ast
import sys
import types
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / 'src'
CORE = frozenset({'gear_msgs_py', 'gear_encoders', 'gear_diagnostics', 'gear_twin_sim'})
#: The gear_* packages each package may import (besides itself).
ALLOWED: dict[str, frozenset[str]] = {
    'gear_msgs_py': frozenset(),
    'gear_encoders': frozenset({'gear_msgs_py'}),
    'gear_diagnostics': frozenset({'gear_msgs_py', 'gear_encoders'}),
    'gear_twin_sim': frozenset({'gear_msgs_py'}),
    'gear_twin_bringup': CORE,
    'gear_twin_validation': CORE,
}


@dataclass(frozen=True)
class Import:
    """One import statement: the repository module it reaches, where, and whether it runs."""

    target: str
    line: int
    runs: bool  # False under ``if TYPE_CHECKING:``


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == 'TYPE_CHECKING') or (
        isinstance(test, ast.Attribute) and test.attr == 'TYPE_CHECKING')


def module_files() -> dict[str, Path]:
    """Every importable module of every package under src/, by dotted name."""
    modules = {}
    for manifest in sorted(SRC.glob('*/package.xml')):
        package = manifest.parent.name
        for path in sorted((manifest.parent / package).rglob('*.py')):
            parts = list(path.relative_to(manifest.parent).with_suffix('').parts)
            if parts[-1] == '__init__':
                parts.pop()
            modules['.'.join(parts)] = path
    return modules


def launch_files() -> dict[str, Path]:
    """The launch files, named ``<package>/launch/<file>`` (not importable modules)."""
    return {f'{p.parents[1].name}/launch/{p.name}': p for p in sorted(SRC.glob('*/launch/*.py'))}


def imported_names(source: str, name: str, is_package: bool) -> list[tuple[str, int, bool]]:
    """Absolute dotted names that ``source`` (module ``name``) imports, with line and "runs".

    ``from a.b import c`` yields ``a.b.c`` (resolved to a module, or to ``a.b``, later).
    """
    found: list[tuple[str, int, bool]] = []

    def visit(node: ast.AST, runs: bool) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.body:
                visit(child, False)
            for child in node.orelse:
                visit(child, runs)
            return
        if isinstance(node, ast.Import):
            found.extend((alias.name, node.lineno, runs) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split('.')[:len(name.split('.')) + is_package - node.level]
                module = '.'.join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ''
            found.extend((f'{module}.{alias.name}', node.lineno, runs) for alias in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child, runs)

    visit(ast.parse(source), True)
    return found


def resolve(dotted: str, modules: dict[str, Path]) -> str | None:
    """The repository module a dotted name belongs to (longest prefix), None if outside."""
    while dotted and dotted not in modules:
        dotted = dotted.rpartition('.')[0]
    return dotted or None


def repo_imports() -> dict[str, list[Import]]:
    """Per module (and launch file), the repository modules it imports."""
    modules = module_files()
    out: dict[str, list[Import]] = {}
    for name, path in {**modules, **launch_files()}.items():
        is_package = path.name == '__init__.py'
        out[name] = [
            Import(target, line, runs)
            for dotted, line, runs in imported_names(path.read_text(), name, is_package)
            if (target := resolve(dotted, modules)) is not None and target != name]
    return out


def package_of(module: str) -> str:
    return module.split('.')[0].split('/')[0]


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path that ends where it starts, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def walk(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt):], nxt]
            if nxt not in state and (cycle := walk(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := walk(start)):
            return cycle
    return None


@pytest.fixture(scope='module')
def imports() -> dict[str, list[Import]]:
    return repo_imports()


def test_every_package_has_a_place_in_the_layers() -> None:
    assert sorted(p.parent.name for p in SRC.glob('*/package.xml')) == sorted(ALLOWED)


def test_the_import_reader_sees_local_relative_and_typing_only_imports() -> None:
    source = (
        'from typing import TYPE_CHECKING\n'
        'import gear_msgs_py.codecs as c\n'
        'from . import spectrum\n'
        'from .tsa import decompose\n'
        'if TYPE_CHECKING:\n'
        '    from gear_encoders.stream import StreamingReconstructor\n'
        'def f():\n'
        '    from gear_twin_sim.simulation import Simulation\n')
    found = imported_names(source, 'gear_diagnostics.cli', is_package=False)
    assert ('gear_msgs_py.codecs', 2, True) in found
    assert ('gear_diagnostics.spectrum', 3, True) in found
    assert ('gear_diagnostics.tsa.decompose', 4, True) in found
    assert ('gear_encoders.stream.StreamingReconstructor', 6, False) in found
    assert ('gear_twin_sim.simulation.Simulation', 8, True) in found
    modules = module_files()
    assert resolve('gear_diagnostics.tsa.decompose', modules) == 'gear_diagnostics.tsa'
    assert resolve('numpy.fft', modules) is None


def test_the_cycle_finder_finds_a_circle_through_three_modules() -> None:
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_cycle({'a': {'b', 'c'}, 'b': {'c'}, 'c': set()}) is None


def test_each_package_imports_only_the_packages_below_it(imports) -> None:
    wrong = [f'{module}:{i.line} imports {i.target}'
             for module, found in imports.items() for i in found
             if package_of(i.target) != package_of(module)
             and package_of(i.target) not in ALLOWED[package_of(module)]]
    assert wrong == []


def test_gear_diagnostics_needs_no_simulator(imports) -> None:
    """Measured data is diagnosed without gear_twin_sim or the packages built on it."""
    forbidden = {'gear_twin_sim', 'gear_twin_bringup', 'gear_twin_validation'}
    wrong = [f'{module}:{i.line} imports {i.target}'
             for module, found in imports.items() if package_of(module) == 'gear_diagnostics'
             for i in found if package_of(i.target) in forbidden]
    assert wrong == []
    assert imports['gear_diagnostics.cli']  # the reader did read the package


def test_each_package_xml_declares_the_gear_packages_it_imports(imports) -> None:
    for package in ALLOWED:
        declared = {d.name for d in parse_package(SRC / package / 'package.xml').exec_depends}
        used = {package_of(i.target) for module, found in imports.items()
                if package_of(module) == package for i in found} - {package}
        assert used <= declared, (package, sorted(used - declared))


def test_no_module_of_the_repository_imports_itself_through_others(imports) -> None:
    graph = {module: {i.target for i in found if i.runs} for module, found in imports.items()}
    assert sum(map(len, graph.values())) > 100  # the graph is the repository's
    assert find_cycle(graph) is None


def test_the_commands_of_higher_packages_arrive_through_entry_points() -> None:
    """`gear-twin-sim graph` is gear_twin_bringup's and `gear-twin-sim calibrate`
    gear_twin_validation's (it reads TE through the encoders and diagnostics), found without
    gear_twin_sim importing either."""
    from gear_twin_sim.cli import COMMANDS_GROUP, build_parser

    points = {p.name: p.value for p in entry_points(group=COMMANDS_GROUP)}
    assert points == {'graph': 'gear_twin_bringup.graph_commands',
                      'calibrate': 'gear_twin_validation.calibrate_commands'}
    parser = build_parser()
    graph = parser.parse_args(['graph', '--duration', '1'])
    assert graph.func.__module__ == 'gear_twin_bringup.graph_commands'
    calibrate = parser.parse_args(['calibrate', 'some_bag', '--free', 'modal_damping',
                                  '--out', 'rig.toml'])
    assert calibrate.func.__module__ == 'gear_twin_validation.calibrate_commands'


def test_a_command_module_that_fails_to_import_is_left_out_with_one_warning(monkeypatch, capsys):
    from gear_msgs_py import plugins

    good = types.ModuleType('good_commands')
    points = [EntryPoint('zz_broken', 'no_such_module_of_gear_twin', 'demo.commands'),
              EntryPoint('aa_good', 'good_commands', 'demo.commands')]
    monkeypatch.setitem(sys.modules, 'good_commands', good)
    monkeypatch.setattr(plugins, 'entry_points', lambda group: [
        p for p in points if p.group == group])
    assert plugins.command_modules('demo.commands', 'demo-prog') == [good]
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith('demo-prog: warning: command zz_broken (no_such_module_of_gear_twin) '
                           'is not available: ')
    assert plugins.command_modules('other.group', 'demo-prog') == []
