"""Start the gear_twin graph as separate OS processes, where ``ros2 launch`` is not available.

Each node runs as its own process, started from the executable ``ros2 run`` would start
(``graph.resolve_executable``) with the shared parameter file; stopping sends SIGINT to the
producers first and to the recorder last (so it records what the others still publish), then
escalates to SIGTERM and SIGKILL for a process that does not end.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from gear_twin_sim.graph import RECORDER, GraphNode, node_command


@dataclass
class GraphRun:
    """A set of running node processes.

    Args:
        nodes: nodes in start order (consumers first); a recorder, if any, is stopped last.
        params_file: the ros2 parameter file given to every node (None: node defaults).
        namespace: ROS namespace for every node ('' = root).
        parameters: per node name, parameter overrides (``-p key:=value``).
        env: environment of the processes (default: this process's).
        log_dir: where each node's stdout/stderr go (``<name>.log``); None = inherit.
    """

    nodes: Sequence[GraphNode]
    params_file: Path | None = None
    namespace: str = ''
    parameters: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    env: Mapping[str, str] | None = None
    log_dir: Path | None = None
    processes: dict[str, subprocess.Popen] = field(default_factory=dict)
    _logs: list[IO[bytes]] = field(default_factory=list)

    def start(self) -> None:
        """Start every node (raises FileNotFoundError naming a missing executable)."""
        commands = {
            n.name: node_command(n, self.params_file, self.namespace,
                                 dict(self.parameters.get(n.name, {})))
            for n in self.nodes
        }
        for node in self.nodes:
            self.start_node(node, commands[node.name])

    def start_node(self, node: GraphNode, command: list[str] | None = None) -> None:
        """Start (or restart) one node."""
        command = command or node_command(node, self.params_file, self.namespace,
                                          dict(self.parameters.get(node.name, {})))
        out = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = (self.log_dir / f'{node.name}.log').open('ab')
            self._logs.append(out)
        self.processes[node.name] = subprocess.Popen(
            command, env=dict(self.env) if self.env is not None else None, stdout=out,
            stderr=subprocess.STDOUT if out else None, start_new_session=True,
        )

    def returncodes(self) -> dict[str, int | None]:
        """Exit code of every process (None while it runs)."""
        return {name: p.poll() for name, p in self.processes.items()}

    def wait(self, seconds: float) -> None:
        """Wait ``seconds`` or until a non-recorder process ends."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if any(code is not None for name, code in self.returncodes().items()
                   if name != RECORDER.name):
                return
            time.sleep(0.1)

    def stop_node(self, name: str, timeout_s: float = 10.0) -> int:
        """Stop one node: SIGINT, then SIGTERM, then SIGKILL; return its exit code."""
        proc = self.processes[name]
        for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 5.0),
                            (signal.SIGKILL, 5.0)):
            if proc.poll() is not None:
                break
            os.killpg(proc.pid, sig)
            try:
                proc.wait(wait_s)
            except subprocess.TimeoutExpired:
                continue
        return proc.wait()

    def stop(self, timeout_s: float = 10.0, drain_s: float = 1.0) -> dict[str, int]:
        """Stop producers first (reverse start order), the recorder last; return exit codes."""
        order = [n.name for n in reversed(self.nodes) if n.name != RECORDER.name]
        codes = {}
        for i, name in enumerate(order):
            codes[name] = self.stop_node(name, timeout_s)
            if i == 0:
                time.sleep(drain_s)  # let consumers finish what the producer sent
        if RECORDER.name in self.processes:
            time.sleep(drain_s)
            codes[RECORDER.name] = self.stop_node(RECORDER.name, timeout_s)
        for log in self._logs:
            log.close()
        return codes
