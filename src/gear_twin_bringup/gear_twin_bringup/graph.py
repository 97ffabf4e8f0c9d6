"""The gear_twin node graph, defined once for the launch file and the process launcher.

``launch/twin.launch.py`` (for ROS installations) and ``gear_twin_bringup.launcher`` (where
``ros2 launch`` is not available) both start exactly these nodes with the same parameter file.
Executables are resolved as ``ros2 run`` resolves them: the package's ament prefix, then
``<prefix>/lib/<package>/<executable>``.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class GraphNode:
    """One node of the graph: which executable of which package, under which node name.

    ``module`` is the Python module whose ``main`` the executable runs (where the node declares
    its parameters). No node is named like a topic (``/diagnostics`` is a topic).
    """

    package: str
    executable: str
    name: str
    module: str


SIM = GraphNode('gear_twin_sim', 'twin_sim_node', 'twin_sim', 'gear_twin_sim.node')
TE = GraphNode('gear_encoders', 'te_node', 'te_node', 'gear_encoders.node')
DIAGNOSTICS = GraphNode('gear_diagnostics', 'diagnostics_node', 'diagnostics_node',
                        'gear_diagnostics.node')
RECORDER = GraphNode('gear_msgs_py', 'recorder', 'recorder', 'gear_msgs_py.recorder_node')
PLAYER = GraphNode('gear_msgs_py', 'player', 'player', 'gear_msgs_py.player_node')

#: The live graph, consumers first so that they are up when the first edges arrive.
LIVE_GRAPH: tuple[GraphNode, ...] = (DIAGNOSTICS, TE, SIM)

PARAMS_FILE = 'twin.yaml'
#: Parameters rclpy declares on every node.
BUILTIN_PARAMETERS = ('start_type_description_service', 'use_sim_time')


def graph_nodes(record: bool) -> tuple[GraphNode, ...]:
    """The nodes ``gear-twin-sim graph`` and the launch file start: a recorder first if any."""
    return (RECORDER, *LIVE_GRAPH) if record else LIVE_GRAPH


def record_overrides(bag: str) -> dict[str, dict[str, object]]:
    """Per node, the parameters of a graph recorded into ``bag``.

    The recorder's output, and the producers' start-up waits for both of their consumers:
    The twin's edges go to te_node and the recorder, te_node's TE to diagnostics_node and the
    recorder; each producer holds its first message until both subscribe, so the bag holds the
    stream from its first sample (the recorder takes the latched config whenever it joins).
    """
    return {
        RECORDER.name: {'output': bag},
        SIM.name: {'min_subscribers': 2},
        TE.name: {'min_subscribers': 2},
    }


def declared_parameters(node: GraphNode) -> tuple[str, ...]:
    """Names of the parameters ``node`` declares, read from its module's source (not run).

    Every node declares its parameters through ``ros_interop.declare(self, NAME, ...)`` or
    ``self.declare_parameter(NAME, ...)``; both are found, plus rclpy's own
    (``BUILTIN_PARAMETERS``).
    """
    return tuple(sorted(set(declared_defaults(node)) | set(BUILTIN_PARAMETERS)))


#: A declared default the source does not give as a literal (its type is then unknown).
UNKNOWN_DEFAULT = object()


def declared_defaults(node: GraphNode) -> dict[str, object]:
    """The parameters ``node`` declares with their defaults, read from its module's source.

    A default is a literal, an f-string (a str), a list display or comprehension (a list), or
    ``NAME[key]`` of a module-level dict literal, the module's own or one it imports by name
    (also through a local alias ``d = NAME``); anything else is ``UNKNOWN_DEFAULT``.
    """
    spec = importlib.util.find_spec(node.module)
    if spec is None or spec.origin is None:
        raise FileNotFoundError(f'module {node.module} of node {node.name} is not installed')
    tree = ast.parse(Path(spec.origin).read_text(), spec.origin)
    tables = _dict_literals(tree)
    out: dict[str, object] = {}
    for call in ast.walk(tree):
        if not isinstance(call, ast.Call):
            continue
        func = call.func
        called = func.id if isinstance(func, ast.Name) else getattr(func, 'attr', '')
        position = {'declare': 1, 'declare_parameter': 0}.get(called)
        if position is None or len(call.args) <= position:
            continue
        arg = call.args[position]
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            default = call.args[position + 1] if len(call.args) > position + 1 else None
            out[arg.value] = _default_of(default, tables)
    return out


def _dict_literals(tree: ast.Module, imports: bool = True) -> dict[str, dict[object, object]]:
    """Module-level ``NAME = {...}`` literals, and the names aliased to them (``d = NAME``).

    With ``imports``, also the literals a ``from package.module import NAME`` brings in (read
    from that module's source, one level deep).
    """
    tables: dict[str, dict[object, object]] = {}
    for stmt in tree.body if imports else ():
        if isinstance(stmt, ast.ImportFrom) and stmt.module and not stmt.level:
            spec = importlib.util.find_spec(stmt.module)
            if spec is None or not (spec.origin or '').endswith('.py'):
                continue
            source = _dict_literals(ast.parse(Path(spec.origin).read_text(), spec.origin),
                                    imports=False)
            for alias in stmt.names:
                if alias.name in source:
                    tables[alias.asname or alias.name] = source[alias.name]
    for stmt in tree.body:
        target = (stmt.targets[0] if isinstance(stmt, ast.Assign) and len(stmt.targets) == 1
                  else stmt.target if isinstance(stmt, ast.AnnAssign) else None)
        value = getattr(stmt, 'value', None)
        if isinstance(target, ast.Name) and isinstance(value, ast.Dict):
            try:
                tables[target.id] = ast.literal_eval(value)
            except ValueError:
                continue
    for stmt in ast.walk(tree):
        if (isinstance(stmt, ast.Assign) and len(stmt.targets) == 1
                and isinstance(stmt.targets[0], ast.Name) and isinstance(stmt.value, ast.Name)
                and stmt.value.id in tables):
            tables.setdefault(stmt.targets[0].id, tables[stmt.value.id])
    return tables


def _default_of(expr: ast.expr | None, tables: Mapping[str, Mapping[object, object]]
                ) -> object:
    """The value of a declared default expression, as far as the source gives it."""
    if isinstance(expr, ast.Constant):
        return expr.value
    if isinstance(expr, ast.JoinedStr):
        return ''
    if isinstance(expr, (ast.List, ast.ListComp)):
        return []
    if (isinstance(expr, ast.Subscript) and isinstance(expr.value, ast.Name)
            and isinstance(expr.slice, ast.Constant) and expr.value.id in tables):
        return tables[expr.value.id].get(expr.slice.value, UNKNOWN_DEFAULT)
    return UNKNOWN_DEFAULT


def check_overrides(nodes: Sequence[GraphNode], overrides: Mapping[str, Mapping[str, object]]
                    ) -> None:
    """Refuse an override of a node that is not in ``nodes`` or of a parameter it lacks.

    rclpy silently ignores ``-p`` for an undeclared parameter, so a typo would otherwise run
    the graph with the default.

    Raises:
        ValueError: naming the unknown node or parameter and the valid ones.
    """
    by_name = {n.name: n for n in nodes}
    for name, params in overrides.items():
        if name not in by_name:
            hint = ' (the recorder runs with --record)' if name == RECORDER.name else ''
            raise ValueError(f'--set: no node {name!r} in this graph{hint}; nodes: '
                             f'{", ".join(sorted(by_name))}')
        valid = declared_parameters(by_name[name])
        unknown = sorted(set(params) - set(valid))
        if unknown:
            raise ValueError(f'--set: node {name} has no parameter {unknown[0]!r}; its '
                             f'parameters: {", ".join(valid)}')


def share_directory(package: str) -> Path:
    """The package's share directory from the ament index (the source tree as a fallback)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        return Path(__file__).resolve().parents[1]


def default_params_file() -> Path:
    """The graph's parameter file, ``<share>/config/twin.yaml`` of gear_twin_bringup."""
    return share_directory('gear_twin_bringup') / 'config' / PARAMS_FILE


def resolve_executable(node: GraphNode) -> Path:
    """Find a node's executable exactly as ``ros2 run`` does.

    Raises:
        FileNotFoundError: the package is not in the ament index or has no such executable.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(node.package)
    except PackageNotFoundError:
        raise FileNotFoundError(
            f'package {node.package} is not in the ament index (AMENT_PREFIX_PATH='
            f'{os.environ.get("AMENT_PREFIX_PATH", "")!r}); run `make venv` or source a workspace'
        ) from None
    path = Path(prefix) / 'lib' / node.package / node.executable
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path} is not an executable of package {node.package}')
    return path


_SINGLE_QUOTED = re.compile(r"'(?:[^']|'')*'", re.DOTALL)


def is_single_quoted(text: str) -> bool:
    """True when ``text`` is one single-quoted YAML scalar (``'...'``, quotes doubled)."""
    return _SINGLE_QUOTED.fullmatch(text) is not None


def parameter_text(value: object, default: object = UNKNOWN_DEFAULT) -> str:
    """A parameter value as ``-p key:=VALUE`` text (YAML: booleans are true/false).

    rclpy reads the text as YAML, so a string parameter (its declared ``default`` a str) is
    given YAML single-quoted, internal single quotes doubled: a JSON object or a number then
    arrives as the string it is, not as a YAML mapping (which rclpy cannot parse) or an int.
    A text that already is one single-quoted YAML scalar is passed as it is.
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(default, str):
        text = str(value)
        if is_single_quoted(text):
            return text
        return "'" + text.replace("'", "''") + "'"
    return str(value)


def node_command(
    node: GraphNode,
    params_file: Path | None,
    namespace: str = '',
    parameters: Mapping[str, object] | None = None,
) -> list[str]:
    """The command line that starts ``node`` with its parameters (``--ros-args`` syntax)."""
    command = [str(resolve_executable(node)), '--ros-args', '-r', f'__node:={node.name}']
    if namespace:
        command += ['-r', f'__ns:={namespace}']
    if params_file is not None:
        command += ['--params-file', str(params_file)]
    defaults = declared_defaults(node) if parameters else {}
    for key, value in (parameters or {}).items():
        command += ['-p', f'{key}:={parameter_text(value, defaults.get(key, UNKNOWN_DEFAULT))}']
    return command
