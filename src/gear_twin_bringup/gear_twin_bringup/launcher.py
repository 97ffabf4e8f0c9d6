"""Start the gear_twin graph as separate OS processes, where ``ros2 launch`` is not available.

Each node runs as its own process, started from the executable ``ros2 run`` would start
(``graph.resolve_executable``) with the shared parameter file; stopping sends SIGINT to the
producers first and to the recorder last (so it records what the others still publish), then
escalates to SIGTERM and SIGKILL for a process that does not end: one that has made no progress
(no CPU time, no page read in) for ``STOP_STALL_S``, or is still running after ``STOP_LIMIT_S``.
A loaded machine can stretch a node's clean shutdown well past 10 s while it is visibly working
on it; killing it then would lose what it was closing.

No node outlives the launcher. The nodes stay in the launcher's process group, so a terminal
Ctrl-C reaches every one of them (each stops on the first stop signal and ignores the rest,
``ros_interop.run_node``), and each asks the kernel for SIGTERM when the launcher dies
(``prctl(PR_SET_PDEATHSIG)``), which stops it cleanly even after a SIGKILL of the launcher.
``StopSignals`` makes the launcher itself stop the graph in order on the first SIGINT, SIGTERM
or SIGHUP and ignore the repeats.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO

from gear_twin_bringup.graph import RECORDER, GraphNode, node_command

#: Stop signals handled by the launcher (and by every node, ``ros_interop.STOP_SIGNALS``).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: prctl option: the signal the kernel sends to this process when its parent dies (Linux).
PR_SET_PDEATHSIG = 1
#: While stopping a node, SIGINT is repeated this often, s: a node still starting up ignores it
#: until its handler is installed (it starts with SIGINT ignored), one stopping ignores repeats.
RESEND_S = 1.0
#: A stopping node is sent SIGTERM, then SIGKILL, once it has made no progress for this long, s.
STOP_STALL_S = 10.0
#: ... or once it has been stopping this long, progress or not (a node busy in a loop), s.
STOP_LIMIT_S = 60.0
#: After SIGTERM, the wait before SIGKILL, s.
TERM_WAIT_S = 5.0
#: Nice value of the node processes (setpriority(2)). The paced twin has to keep the wall
#: clock, and its consumers have to keep up with it, while other work shares the cores: at -10
#: the scheduler's weight of each node is about 9 times that of a process at the default 0
#: (sched(7): CFS weights grow about 1.25 times per nice step), so a CPU-bound neighbour no
#: longer takes half of the core the twin needs. Unprivileged processes may not lower their
#: nice value (EPERM; needs CAP_SYS_NICE or RLIMIT_NICE): the nodes then keep the launcher's.
NODE_NICE = -10


def progress_mark(pid: int) -> tuple[int, int, int] | None:
    """Major page faults, user and system CPU ticks of a process so far (None: unknown).

    Read from ``/proc/<pid>/stat`` (proc(5): fields 12, 14 and 15); any change means the
    process ran, so it is still working on its shutdown and is not hung.
    """
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(')') + 2:].split()  # fields[0] is field 3 (the state)
    return int(fields[9]), int(fields[11]), int(fields[12])


def _load_prctl() -> Callable[..., int] | None:
    """Return libc's prctl, resolved here once (not in the forked child); None off Linux."""
    if not sys.platform.startswith('linux'):
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong,
                      ctypes.c_ulong]
    prctl.restype = ctypes.c_int
    return prctl


_PRCTL = _load_prctl()


def child_setup(parent_pid: int, nice: int | None = None) -> Callable[[], None]:
    """The ``preexec_fn`` of a node process: die with the launcher, ignore an early Ctrl-C.

    In the child, between fork and exec: SIGTERM is requested for when the parent dies (kept
    across exec), and if the parent is already gone the child ends at once. SIGINT starts
    ignored (kept across exec, and Python then installs no KeyboardInterrupt handler), so a
    Ctrl-C while the node is still importing prints no traceback; ``run_node`` installs the
    real handler, and the launcher repeats its SIGINT until the node takes it. With ``nice``
    the child sets that nice value (kept across exec) where it is allowed to.
    """

    def setup() -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if _PRCTL is not None:
            _PRCTL(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent_pid:
            os._exit(1)
        if nice is not None:
            with contextlib.suppress(OSError):  # not permitted: keep the parent's value
                os.setpriority(os.PRIO_PROCESS, 0, nice)

    return setup


def process_nice(pid: int) -> int | None:
    """The nice value of a running process (None: it has ended)."""
    try:
        return os.getpriority(os.PRIO_PROCESS, pid)
    except OSError:
        return None


class StopSignals:
    """The launcher's stop signals: the first sets ``requested``, every later one is ignored.

    A context manager: the handlers are installed on entry and the previous ones restored on
    exit, after the graph was stopped (a Ctrl-C while it is being stopped interrupts nothing).
    """

    def __init__(self) -> None:
        self.signal: int | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> StopSignals:
        self._previous = {sig: signal.signal(sig, self._on_signal) for sig in STOP_SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        if self.signal is None:
            self.signal = signum

    @property
    def requested(self) -> bool:
        """True once a stop signal arrived."""
        return self.signal is not None


def describe_exit(code: int) -> str:
    """'exit code 3', or 'exit code -9 (killed by SIGKILL)' for a signal."""
    if code < 0:
        try:
            return f'exit code {code} (killed by {signal.Signals(-code).name})'
        except ValueError:
            return f'exit code {code} (killed by signal {-code})'
    return f'exit code {code}'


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
        nice: nice value of the node processes (``NODE_NICE``; None = the launcher's own).
    """

    nodes: Sequence[GraphNode]
    params_file: Path | None = None
    namespace: str = ''
    parameters: Mapping[str, Mapping[str, object]] = field(default_factory=dict)
    env: Mapping[str, str] | None = None
    log_dir: Path | None = None
    nice: int | None = NODE_NICE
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
            stderr=subprocess.STDOUT if out else None,
            preexec_fn=child_setup(os.getpid(), self.nice),
        )

    def returncodes(self) -> dict[str, int | None]:
        """Exit code of every process (None while it runs)."""
        return {name: p.poll() for name, p in self.processes.items()}

    def wait(self, seconds: float, stop: StopSignals | None = None) -> str | None:
        """Wait ``seconds``, until a process ends or until ``stop`` is requested.

        Returns:
            The name of the first node found ended (None: time is up or a stop was requested).
        """
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (stop is not None and stop.requested):
            ended = [name for name, code in self.returncodes().items() if code is not None]
            if ended:
                return ended[0]
            time.sleep(0.1)
        return None

    def stop_node(self, name: str, timeout_s: float = STOP_STALL_S,
                  limit_s: float = STOP_LIMIT_S) -> int:
        """Stop one node: SIGINT (repeated), then SIGTERM, then SIGKILL; return its exit code.

        SIGTERM comes once the node has made no progress (``progress_mark``) for ``timeout_s``
        or has been stopping for ``limit_s``, SIGKILL ``TERM_WAIT_S`` later.
        """
        proc = self.processes[name]
        start = last_progress = time.monotonic()
        mark = progress_mark(proc.pid)
        while proc.poll() is None:
            deadline = min(last_progress + timeout_s, start + limit_s)
            if time.monotonic() >= deadline:
                break
            proc.send_signal(signal.SIGINT)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(min(RESEND_S, max(0.0, deadline - time.monotonic())))
            now_mark = progress_mark(proc.pid)
            if now_mark is not None and now_mark != mark:
                mark, last_progress = now_mark, time.monotonic()
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if proc.poll() is not None:
                break
            proc.send_signal(sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(TERM_WAIT_S)
        return proc.wait()

    def stop(self, timeout_s: float = STOP_STALL_S, drain_s: float = 1.0) -> dict[str, int]:
        """Stop producers first (reverse start order), the recorder last; return exit codes."""
        order = [n.name for n in reversed(self.nodes)
                 if n.name != RECORDER.name and n.name in self.processes]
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
