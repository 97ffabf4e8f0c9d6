"""The gear_twin node graph, defined once for the launch file and the process launcher.

``launch/twin.launch.py`` (for ROS installations) and ``gear_twin_sim.launcher`` (where
``ros2 launch`` is not available) both start exactly these nodes with the same parameter file.
Executables are resolved as ``ros2 run`` resolves them: the package's ament prefix, then
``<prefix>/lib/<package>/<executable>``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class GraphNode:
    """One node of the graph: which executable of which package, under which node name."""

    package: str
    executable: str
    name: str


SIM = GraphNode('gear_twin_sim', 'twin_sim_node', 'twin_sim')
TE = GraphNode('gear_encoders', 'te_node', 'te_node')
DIAGNOSTICS = GraphNode('gear_diagnostics', 'diagnostics_node', 'diagnostics')
RECORDER = GraphNode('gear_msgs_py', 'recorder', 'recorder')
PLAYER = GraphNode('gear_msgs_py', 'player', 'player')

#: The live graph, consumers first so that they are up when the first edges arrive.
LIVE_GRAPH: tuple[GraphNode, ...] = (DIAGNOSTICS, TE, SIM)

PARAMS_FILE = 'twin.yaml'


def share_directory(package: str) -> Path:
    """The package's share directory from the ament index (the source tree as a fallback)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        return Path(__file__).resolve().parents[1]


def default_params_file() -> Path:
    """The graph's parameter file, ``<share>/config/twin.yaml`` of gear_twin_sim."""
    return share_directory('gear_twin_sim') / 'config' / PARAMS_FILE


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


def node_command(
    node: GraphNode,
    params_file: Path | None,
    namespace: str = '',
    parameters: dict[str, str] | None = None,
) -> list[str]:
    """The command line that starts ``node`` with its parameters (``--ros-args`` syntax)."""
    command = [str(resolve_executable(node)), '--ros-args', '-r', f'__node:={node.name}']
    if namespace:
        command += ['-r', f'__ns:={namespace}']
    if params_file is not None:
        command += ['--params-file', str(params_file)]
    for key, value in (parameters or {}).items():
        command += ['-p', f'{key}:={value}']
    return command
