"""`twin_sim_node`: runs the dynamic model and the encoders, publishes what a rig would.

A thin shell around ``gear_twin_sim.simulation.Simulation``: every ``batch_s`` of simulated time
it advances the model and publishes both encoders' edge batches (raw timer counts), the
decimated ground-truth TE and, latched, the rig configuration. Paced to the wall clock by
default; as fast as possible with ``real_time:=false``. Whenever it runs behind the wall clock (or
is not paced) it also publishes ``/clock`` with the simulated time, for ``use_sim_time`` nodes.
Changing the operating point or scenario at runtime rebuilds the twin cleanly (edge streams
restart at index 0) and republishes the config. The new twin is built inside the set_parameters
call, so a value it cannot take (a pit file that is not TOML, an imperfection that is null or a
string) refuses the set with the reason and the old scenario runs on; at start-up the same
errors end the node with one line, exit 2. Status ``gear_twin/twin_sim`` on /diagnostics:
state (waiting for subscribers, starting, running, running behind real time, finished),
real-time factor (once measured), simulated time, edges published, rebuilds, errors and
``events`` (recent rebuilds and refused sets; the newest in the message for 30 s).

Parameters (ranges enforced; a rejected set_parameters leaves the node as it was):
    scenario_file (str, default ''): a scenario TOML (docs/scenario.md) that describes the
        run; '' is the default scenario (paper pit on pinion tooth 0, 30 Hz, load stage 7).
        With a file, the scenario parameters below override it only when they are given: at
        start-up, with a value other than their default (so a parameter file that lists the
        defaults, like config/twin.yaml, leaves the file's scenario alone); at run time, by
        any set. Setting scenario_file starts afresh from the new file, with the parameters
        set in the same call. Without a file, every scenario parameter applies, as its
        default or its value (the defaults are the default scenario).
    gear_file (str, default ''): gear pair, packaged name (fzg_c, ...) or path ('' the
        scenario's).
    rig_file (str, default ''): rig structure, packaged name (fzg_rig, ...) or path ('' the
        scenario's).
    load_stage (int, 4..10, default 7): FZG load stage (Table 2 pinion torque).
    pinion_torque_nm (float, 0..5000, default 0): > 0 overrides the load stage's torque.
    speed_hz (float, 0.5..100, default 30): pinion speed (range: PINION_SPEED_RANGE_HZ of
        gear_msgs_py.rig_config, shared with the simulate CLI and the rig config).
    speed_profile (str, default ''): pinion speed against time for a run-up or coast-down,
        ``T:F,T:F,...`` (s:Hz pairs, first at t = 0, times increasing, linear between them,
        held after the last; speeds in the speed_hz range), e.g. ``0:10,6:50``; '' = none
        (constant speed_hz). Given, it replaces the scenario's speed; a start with a
        speed_hz other than its default beside it is refused (one would be ignored), and while
        one is set, a set of speed_hz alone is refused (set speed_profile '' with it).
    pit (str, default 'paper'): 'none', 'paper' or a pit TOML file.
    solver (str, default 'fast'): the time integration, 'fast' (modal coordinates, grouped
        contact cells) or 'reference' (the full-DOF Newmark loop); not part of the scenario,
        it applies with or without a scenario file; changing it rebuilds the twin.
    encoder_imperfections (str, default ''): JSON object of EncoderImperfections fields.
    seed (int, 0..2**31-1, default 0): scenario seed.
    duration_s (float, 0..1e7, default 0): stop stepping after this simulated time (0: never).
    batch_s (float, 0.001..1, default 0.01): simulated time per published batch.
    real_time (bool, default true): pace to the wall clock.
    min_subscribers (int, 0..100, default 0): wait until both edge topics have this many
        subscribers before the first step (so nothing is published into the void).
    wait_for_subscribers_s (float, default 10): longest such wait, s.
    start_delay_s (float, default 0): extra wait after that, s, so that the rest of the graph
        (a recorder of TE and diagnoses) is connected too.
    exit_when_done (bool, default false): end the process once duration_s is simulated
        (exit 0), or when the twin stops on an error before (status ERROR, one log line,
        exit 2); without it the node stays up with the ERROR status.
"""

from __future__ import annotations

import sys
import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter

from gear_msgs_py import codecs, topics
from gear_msgs_py.messages import DiagnosticStatusData
from gear_msgs_py.rig_config import LOAD_STAGE_RANGE, PINION_SPEED_RANGE_HZ
from gear_msgs_py.ros_interop import (
    RecentEvents,
    SubscriberGate,
    declare,
    publish_status,
    raw_publisher,
    run_node,
)
from gear_twin_sim.dynamics.errors import SolverError
from gear_twin_sim.errors import GearTwinSimError
from gear_twin_sim.node_parameters import (
    OVERRIDE_DEFAULTS,
    SCENARIO_PARAMETERS,
    SOLVER_DEFAULTS,
    check_start_values,
    given_at_start,
    new_twin,
)
from gear_twin_sim.numba_cache import prepare_kernels
from gear_twin_sim.scenario import (
    MAX_SEED,
    MAX_TORQUE_NM,
)
from gear_twin_sim.simulation import (
    MAX_DURATION_S,
    Simulation,
    scenario_name,
)

STATUS_NAME = 'gear_twin/twin_sim'
OK, WARN, ERROR = DiagnosticStatusData.OK, DiagnosticStatusData.WARN, DiagnosticStatusData.ERROR
#: Wall time one timer tick may spend stepping when not paced, s (keeps the node responsive).
FAST_TICK_S = 0.05
#: Period of the status on /diagnostics, s; also the shortest run that gives a real-time factor.
STATUS_PERIOD_S = 1.0
#: Longest wait, per publisher, for the subscribers' acknowledgements before the node exits, s.
ACK_TIMEOUT_S = 10.0
class TwinSimNode(Node):
    """Advance the twin in batches and publish config, edges and ground truth."""

    def __init__(self) -> None:
        super().__init__('twin_sim')
        prepare_kernels()  # once per process, before the twin's first kernel call
        declare(self, 'scenario_file', '', "scenario TOML ('': the default scenario)")
        d = OVERRIDE_DEFAULTS
        declare(self, 'gear_file', d['gear_file'],
                "gear pair: packaged name or path ('': the scenario's)")
        declare(self, 'rig_file', d['rig_file'],
                "rig structure: packaged name or path ('': the scenario's)")
        declare(self, 'load_stage', d['load_stage'], 'FZG load stage', low=LOAD_STAGE_RANGE[0],
                high=LOAD_STAGE_RANGE[1])
        declare(self, 'pinion_torque_nm', d['pinion_torque_nm'],
                'pinion torque override, N m (0: stage)', low=0.0, high=MAX_TORQUE_NM)
        declare(self, 'speed_hz', d['speed_hz'], 'pinion speed, Hz',
                low=PINION_SPEED_RANGE_HZ[0], high=PINION_SPEED_RANGE_HZ[1])
        declare(self, 'speed_profile', d['speed_profile'],
                "pinion speed against time, T:F,T:F,... s:Hz ('': constant speed_hz)")
        declare(self, 'pit', d['pit'], "pit scenario: none, paper or a TOML file")
        declare(self, 'solver', SOLVER_DEFAULTS['solver'],
                "time integration: 'fast' or 'reference'")
        declare(self, 'encoder_imperfections', d['encoder_imperfections'],
                'JSON of EncoderImperfections fields')
        declare(self, 'seed', d['seed'], 'scenario seed', low=0, high=MAX_SEED)
        self.duration_s = declare(self, 'duration_s', 0.0, 'simulated time to run, s (0: all)',
                                  low=0.0, high=MAX_DURATION_S)
        self.batch_s = declare(self, 'batch_s', 0.01, 'simulated time per batch, s',
                               low=0.001, high=1.0, read_only=True)
        self.real_time = declare(self, 'real_time', True, 'pace to the wall clock')
        self.min_subscribers = declare(self, 'min_subscribers', 0,
                                       'edge subscribers to wait for before stepping', low=0,
                                       high=100, read_only=True)
        self.wait_s = declare(self, 'wait_for_subscribers_s', 10.0,
                              'longest wait for those subscribers, s', low=0.0, high=600.0,
                              read_only=True)
        self.start_delay_s = declare(self, 'start_delay_s', 0.0,
                                     'extra wait after the subscribers are there, s', low=0.0,
                                     high=600.0, read_only=True)
        self.waiting_since: float | None = time.monotonic() if self.min_subscribers else None
        self.ready_at: float | None = None
        self.exit_when_done = declare(self, 'exit_when_done', False,
                                      'end the process once duration_s is simulated',
                                      read_only=True)
        self.config_pub = raw_publisher(self, topics.CONFIG)
        self.edge_pubs = {name: raw_publisher(self, t) for name, t in topics.EDGE_TOPICS.items()}
        self.true_te_pub = raw_publisher(self, topics.TRUE_TE)
        self.clock_pub = raw_publisher(self, topics.CLOCK)
        self.diag_pub = raw_publisher(self, topics.DIAGNOSTICS)
        self.gate = SubscriberGate([(name, p, self.min_subscribers)
                                    for name, p in self.edge_pubs.items()], self.wait_s)
        self.gate.start()
        self.sim: Simulation | None = None
        self.hardware_id = 'gear_pair_unknown'
        self.rebuilds = 0
        self.edges_published = {'pinion': 0, 'gear': 0}
        self.last_error = ''
        self.events = RecentEvents()
        self.next_twin: Simulation | None = None  # built by a set_parameters, run from next tick
        #: override parameters given (start-up: not at their default; then every set one)
        start = self._scenario_values()
        check_start_values(start)
        self.given = given_at_start(start)
        self.activate(new_twin(start, self.given))
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.timer = self.create_timer(self.batch_s, self.step)
        self.create_timer(STATUS_PERIOD_S, self.publish_status)

    def _scenario_values(self, changes: dict[str, object] | None = None) -> dict[str, object]:
        values = {name: self.get_parameter(name).value for name in SCENARIO_PARAMETERS}
        values.update(changes or {})
        return values

    def activate(self, sim: Simulation) -> None:
        """Run ``sim`` from now on and publish its configuration, latched."""
        config = sim.config
        self.sim = sim
        self.wall_start = time.monotonic()
        self.sim_start = self.sim.time_s
        rig = self.sim.rig_config()
        self.hardware_id = rig.hardware_id
        self.config_pub.publish(codecs.encode_config(rig))
        self.get_logger().info(f'twin ready: {scenario_name(self.sim.scenario)}, '
                               f'{config.pinion_speed_hz} Hz, '
                               f'{self.sim.system.pinion_torque_nm} N m, dt {self.sim.dt_s} s')

    def on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Accept a scenario change only once the new twin is built; it runs from the next tick.

        Any error while building (a pit file that is not TOML, a bad imperfection value, a
        model the solver refuses) refuses the whole set with the reason; the old twin runs on.
        """
        changes = {p.name: p.value for p in params if p.name in SCENARIO_PARAMETERS}
        profile = str(self._scenario_values(changes).get('speed_profile', '')).strip()
        if 'speed_hz' in changes and 'speed_profile' not in changes and profile:
            return self._refuse(changes, f'speed_profile is set ({profile!r}) and gives the '
                                "speed; set speed_profile to '' with it for a constant speed")
        if changes:
            given = set(changes) - {'scenario_file'} if 'scenario_file' in changes \
                else self.given | set(changes)
            try:
                twin = new_twin(self._scenario_values(changes), given)
            except (GearTwinSimError, ValueError) as exc:  # every documented error
                return self._refuse(changes, str(exc))
            except Exception as exc:  # a core defect must not take the node down either
                return self._refuse(changes, f'internal error: {type(exc).__name__}: {exc}')
            self.next_twin, self.given = twin, given
            self.events.add('scenario changed (' + ', '.join(
                f'{k}={v!r}' for k, v in sorted(changes.items())) + '): twin rebuilt, edge '
                'streams restart at index 0')
        for p in params:
            if p.name == 'real_time':
                self.real_time = bool(p.value)
            if p.name == 'duration_s':
                self.duration_s = float(p.value)
        return SetParametersResult(successful=True)

    def _refuse(self, changes: dict[str, object], reason: str) -> SetParametersResult:
        """Refuse a scenario change, say so in the log and the status; the old twin runs on."""
        names = ', '.join(sorted(changes))
        reason = f'{names} not set, the running scenario is kept: {reason}'
        self.get_logger().warning(reason)
        self.events.add(reason, WARN)
        return SetParametersResult(successful=False, reason=reason)

    def _wait_for_acknowledgements(self) -> None:
        """Let every matched reliable subscriber acknowledge the last batches before exiting.

        Without it the process could end while the last batch is still in flight, and a
        recorder would miss it without a word.
        """
        publishers = {**{f'{name} edges': pub for name, pub in self.edge_pubs.items()},
                      'true TE': self.true_te_pub, 'rig config': self.config_pub}
        for name, publisher in publishers.items():
            if not publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S)):
                self.get_logger().warning(
                    f'{name}: not every subscriber acknowledged within {ACK_TIMEOUT_S:g} s')

    def step(self) -> None:
        """Advance one batch (or several when running as fast as possible) and publish it."""
        if self.next_twin is not None:
            twin, self.next_twin = self.next_twin, None
            self.rebuilds += 1
            self.activate(twin)
        sim = self.sim
        if self._done() and self.exit_when_done:
            self.publish_status()
            self._wait_for_acknowledgements()
            self.get_logger().info(f'simulated {sim.time_s:.3f} s: done')
            raise SystemExit(0)
        if sim is None or self._done() or self._waiting_for_subscribers():
            return
        # Paced: catch up with the wall clock; not paced: step on. Either way several batches
        # per tick when there is work, because a timer whose callback overruns its period only
        # fires again at the next period boundary (a twin just behind real time would idle half
        # of the time otherwise); FAST_TICK_S keeps the node responsive to services.
        tick_end = time.monotonic() + FAST_TICK_S
        while (self.sim is not None and time.monotonic() < tick_end and not self._done()
               and not (self.real_time and self._ahead_of_wall_clock())):
            self.advance_and_publish(self.sim)

    def _waiting_for_subscribers(self) -> bool:
        """True until every edge topic has min_subscribers subscribers (or the wait timed out)."""
        if self.waiting_since is None:
            return False
        now = time.monotonic()
        if self.ready_at is None:
            if not self.gate.poll():
                return True
            if self.gate.missing:
                self.last_error = f'started without {self.min_subscribers} edge subscribers'
                self.get_logger().warning(self.last_error)
            self.ready_at = now
        if now - self.ready_at < self.start_delay_s:
            return True
        self.waiting_since = None
        self.wall_start = now
        return False

    def _done(self) -> bool:
        return (self.sim is not None and self.duration_s > 0
                and self.sim.time_s >= self.duration_s - 1e-12)

    def advance_and_publish(self, sim: Simulation) -> None:
        """Advance one batch and publish its edges, ground truth and (if needed) /clock."""
        try:
            chunk = sim.advance(self.batch_s)
        except (GearTwinSimError, SolverError) as exc:  # the model, solver or encoder model
            self.last_error = f'solver stopped: {exc}'
            self.get_logger().error(self.last_error)
            self.sim = None
            if self.exit_when_done:  # a run that cannot finish ends: status ERROR, exit 2
                self.publish_status()
                raise SystemExit(2) from None
            return
        for name, batch in chunk.edges.items():
            self.edge_pubs[name].publish(codecs.encode_edges(batch))
            self.edges_published[name] += len(batch)
        if len(chunk.true_te):
            self.true_te_pub.publish(codecs.encode_true_te(chunk.true_te))
        if not self.real_time or self._behind_wall_clock():
            self.clock_pub.publish(codecs.encode_clock(round(sim.time_s * 1e9)))

    def _simulated_since_start(self) -> float:
        assert self.sim is not None
        return self.sim.time_s - self.sim_start

    def _ahead_of_wall_clock(self) -> bool:
        return self._simulated_since_start() > time.monotonic() - self.wall_start

    def _behind_wall_clock(self) -> bool:
        return self._simulated_since_start() < time.monotonic() - self.wall_start - self.batch_s

    def publish_status(self) -> None:
        """Real-time factor, simulated time, counts, recent events; ERROR after a failure.

        While waiting for subscribers, and until the twin has stepped for one status period,
        there is no real-time factor to report: the status says so instead of a factor 0.
        """
        if self.sim is None:
            level, message, values = ERROR, self.last_error or 'no twin', {}
        else:
            level, message, values = OK, self._state(), {
                'simulated_s': f'{self.sim.time_s:.3f}', 'time_step_s': str(self.sim.dt_s)}
            wall = time.monotonic() - self.wall_start
            if message in ('running', 'finished') and wall >= STATUS_PERIOD_S:
                rtf = self._simulated_since_start() / wall
                values['real_time_factor'] = f'{rtf:.3f}'
                if self.real_time and rtf < 0.95 and message == 'running':
                    level = WARN
                    message = f'running behind real time (x{rtf:.2f}): /clock published'
        values.update({f'{k}_edges': str(v) for k, v in self.edges_published.items()})
        values['rebuilds'] = str(self.rebuilds)
        values.update(self.events.values())
        fresh = self.events.fresh()
        if fresh is not None:  # a refused set stays a WARN while it is in the message
            level = max(level, fresh[0])
        publish_status(self, self.diag_pub, STATUS_NAME, level, self.events.message(message),
                       self.hardware_id, values)

    def _state(self) -> str:
        """'waiting for ...', 'starting', 'running' or 'finished'."""
        if self._done():
            return 'finished'
        if self.waiting_since is not None:
            if self.ready_at is None:
                return f'waiting for {self.min_subscribers} subscribers of each edge topic'
            return f'waiting {self.start_delay_s:g} s for the rest of the graph (start_delay_s)'
        if self._simulated_since_start() <= 0.0:
            return 'starting'
        return 'running'


def main(args: list[str] | None = None) -> int:
    """Entry point: ``ros2 run gear_twin_sim twin_sim_node``."""
    return run_node(TwinSimNode, args, __doc__, startup_errors=(GearTwinSimError,))


if __name__ == '__main__':
    sys.exit(main())
