"""`te_node`: reconstructs TE from the two encoder edge streams (angular method, Eq. 6).

A thin shell around ``gear_encoders.stream_guard.StreamGuard`` (which checks each batch against
the rig config, watches the speed and the streams' restarts, and feeds a
``StreamingReconstructor`` the batches of the stream it follows): it subscribes (raw CDR) to the
latched rig config and both edge topics, hands each batch to the core and publishes the TE
samples and the statuses the core's findings give. Edges that come before the config are held
(``ros_interop.ConfigLatch``) and TE is held at start-up until its subscribers are there
(``ros_interop.SubscriberGate``). Every problem goes to ``/diagnostics`` (status
``gear_twin/te_node``): bad messages, edges before any config, missing/spurious edges, gaps and
counter problems found by the core, a changed config (the reconstruction restarts), and joining
a stream mid-way (after a restart of this node: it resynchronises and says so), wild stream
indices (a first_index the counts cannot hold), a second producer on the edge topics (its
batches are ignored), streams that start again (a restarted producer: the reconstruction
restarts on the new stream once it goes on alone, and says so), edges that stop (speed zero) and
a shaft far from the configured speed (WARN: a stop or a reversal looks like that; with a
``speed_profile`` in the config, the profile's speed at the batch's edge indices, so a run-up
that follows its profile gives no warning). A rig config
that contradicts the edges (``gear_encoders.consistency``: the gear/pinion edge-rate ratio
against z1 N2 / (z2 N1), the counter, a speed the rig cannot run) is an ERROR naming both
numbers, and the TE of those edges is withheld (counted in ``withheld_samples``) until the edges
agree again (a new config). It never publishes TE computed from bad data, and never stops on bad
input. Repeated problems of one kind give at most one log line and status a second, with their
count; every status carries the recent stream events in its value ``events`` (the newest also in
the message for 30 s).

Parameters:
    interpolation (str): 'linear' (the paper, default) or 'cubic' gear-angle interpolation.
    status_period_s (float): period of the summary status, s (0.1..60, default 1).
    max_pending_batches (int): edge batches kept while no config has arrived (default 2000).
    min_subscribers (int): at start-up, hold TE until this many subscribers listen (default 0),
        so that the diagnostics and a recorder get it from the first sample.
    wait_for_subscribers_s (float): longest such hold, s (default 15).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from rclpy.node import Node

from gear_encoders.angular_method import INTERPOLATIONS
from gear_encoders.errors import EncoderDataError
from gear_encoders.stream import ConfigCheck, StreamUpdate
from gear_encoders.stream_guard import KIND_RESYNC, STREAM_KINDS, StreamGuard
from gear_msgs_py import codecs, topics
from gear_msgs_py.errors import ContractError
from gear_msgs_py.messages import DiagnosticStatusData, EdgeBatch, TeBatch
from gear_msgs_py.ros_interop import (
    ConfigLatch,
    RecentEvents,
    SubscriberGate,
    declare,
    publish_status,
    raw_publisher,
    raw_subscription,
    run_node,
)
from gear_msgs_py.throttle import RepeatThrottle

STATUS_NAME = 'gear_twin/te_node'
OK, WARN, ERROR = DiagnosticStatusData.OK, DiagnosticStatusData.WARN, DiagnosticStatusData.ERROR


class TeNode(Node):
    """Move edge batches into the streaming reconstruction and TE batches out."""

    def __init__(self) -> None:
        super().__init__('te_node')
        self.interpolation = declare(self, 'interpolation', 'linear',
                                     "gear angle interpolation: 'linear' or 'cubic'",
                                     read_only=True)
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f'interpolation must be one of {INTERPOLATIONS}, '
                             f'got {self.interpolation!r}')
        period = declare(self, 'status_period_s', 1.0, 'summary status period, s',
                         low=0.1, high=60.0, read_only=True)
        self.status_period_s = period
        pending = declare(self, 'max_pending_batches', 2000,
                          'edge batches kept until a config arrives', low=1, high=100000,
                          read_only=True)
        self.min_subscribers = declare(self, 'min_subscribers', 0,
                                       'TE subscribers to wait for before publishing', low=0,
                                       high=100, read_only=True)
        self.wait_s = declare(self, 'wait_for_subscribers_s', 15.0,
                              'longest such wait (TE is held meanwhile), s', low=0.0,
                              high=600.0, read_only=True)
        self.held_te: list[TeBatch] = []
        self.latch = ConfigLatch(pending)  # edge batches kept while no config has arrived
        self.core: StreamGuard | None = None
        self.counts = {'pinion_edges': 0, 'gear_edges': 0, 'te_samples': 0, 'bad_messages': 0,
                       'dropped_before_config': 0, 'missing': 0, 'spurious': 0, 'gap': 0,
                       'non_monotonic': 0, 'excluded_samples': 0, 'stream_restarts': 0,
                       'wild_index': 0, 'second_producer': 0, 'inconsistent_batches': 0,
                       'withheld_samples': 0}
        self.last_problem = ''
        self.inconsistent = ''  # the mismatch while the config contradicts the edges
        self.events = RecentEvents()  # notable stream events, carried by every status
        self.throttle = RepeatThrottle()  # one line a second per kind of problem
        self.te_pub = raw_publisher(self, topics.TE)
        self.diag_pub = raw_publisher(self, topics.DIAGNOSTICS)
        self.gate = (SubscriberGate([(topics.TE.name, self.te_pub, self.min_subscribers)],
                                    self.wait_s) if self.min_subscribers else None)
        self._subs = [
            raw_subscription(self, topics.CONFIG, self.on_config),
            raw_subscription(self, topics.PINION_EDGES, self._edges_callback('pinion')),
            raw_subscription(self, topics.GEAR_EDGES, self._edges_callback('gear')),
        ]
        self._summary_at: float | None = None  # monotonic time of the last summary
        self.create_timer(period, self.publish_summary)
        self.create_timer(0.1, self._release_held_te)
        self.create_timer(0.2, self._say_repeats)

    # --- message handling --------------------------------------------------------------------

    def on_config(self, data: bytes) -> None:
        """Take a (new) rig configuration; restart the reconstruction if it changed."""
        try:
            config = codecs.decode_config(data)
            core = StreamGuard(config, self.interpolation, check_config=True)
        except (ContractError, EncoderDataError) as exc:
            self.report(ERROR, f'rejected rig config: {exc}')
            return
        kind = self.latch.take(config)
        if kind == ConfigLatch.SAME:
            return
        if self.core is not None:  # a stream silent before the change is still silent
            core.last_batch_at.update(self.core.last_batch_at)
        self.core, self.inconsistent = core, ''
        self.report(OK, ('rig config changed: TE reconstruction restarted'
                         if kind == ConfigLatch.CHANGED else 'rig config received'))
        for batch in self.latch.release():
            self.push(batch)

    def _edges_callback(self, encoder: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            try:
                batch = codecs.decode_edges(data)
            except ContractError as exc:
                self.counts['bad_messages'] += 1
                self.report(ERROR, f'rejected {encoder} edge message: {exc}')
                return
            if batch.encoder != encoder:
                self.counts['bad_messages'] += 1
                self.report(ERROR, f'{batch.encoder} edges arrived on the {encoder} topic')
                return
            if self.core is None:
                dropped = self.latch.hold(batch)
                if dropped is not None:
                    self.counts['dropped_before_config'] += len(dropped)
                    self.report(WARN, 'edges arrive but no rig config yet: oldest batches dropped')
                return
            self.push(batch)

        return callback

    def push(self, batch: EdgeBatch) -> None:
        """Hand one batch to the core; publish TE and report what it found."""
        assert self.core is not None
        self.counts[f'{batch.encoder}_edges'] += len(batch)
        try:
            update: StreamUpdate = self.core.push(batch)
        except EncoderDataError as exc:
            self._say_check(self.core.checked)
            self.counts['bad_messages'] += 1
            self.report(ERROR, f'{batch.encoder} edges rejected: {exc}')
            return
        except Exception as exc:  # a core defect must not take the node down: say it, go on
            self.counts['bad_messages'] += 1
            self.report(ERROR, f'internal error on {batch.encoder} edges '
                               f'{batch.first_index}..: {type(exc).__name__}: {exc}')
            return
        self._say_check(update.check)
        self.counts['withheld_samples'] += update.withheld_samples
        if len(update.te):
            self.publish_te(update.te)
        self.counts['excluded_samples'] += len(update.excluded_edge_index)
        edge_events = [e for e in update.events if e.kind not in STREAM_KINDS]
        for event in update.events:
            if event.kind in self.counts:
                self.counts[event.kind] += 1
            if event.kind == KIND_RESYNC:
                self.counts['stream_restarts'] += 1
            if event.kind in STREAM_KINDS:  # said on its own, and kept in every status
                self.report(WARN, event.message, notable=True)
        if edge_events:
            self.report(WARN, '; '.join(e.message for e in edge_events[:5]))

    def publish_te(self, te: TeBatch | None) -> None:
        """Publish TE, holding it while fewer than min_subscribers listen (start-up only).

        ``None`` only re-checks the hold (a timer does, so TE held at the end of a short
        stream is released once the subscribers are there or the wait is over).
        """
        if self.gate is not None and not self.gate.is_open:
            if not self.gate.poll():
                if te is not None:
                    self.held_te.append(te)
                return
            if self.gate.missing:
                self.report(WARN, f'publishing TE without {self.min_subscribers} subscribers')
        for batch in [*self.held_te, *([] if te is None else [te])]:
            self.te_pub.publish(codecs.encode_te(batch))
            self.counts['te_samples'] += len(batch)
        self.held_te.clear()

    def _release_held_te(self) -> None:
        if self.held_te:
            self.publish_te(None)

    def _say_check(self, check: ConfigCheck | None) -> None:
        """Say what the core's config check found (``StreamGuard(check_config=True)``).

        A speed off the configured one alone is a WARN, said when it starts: a stop or a
        reversal looks like that (a single-channel encoder cannot see the direction: a reversal
        shows only as the speed falling towards zero and rising again). Any other mismatch
        means the config does not describe these edges: ERROR, and TE is withheld.
        """
        if check is None:
            return
        if check.contradiction or check.judged:  # an unjudged batch leaves the verdict as it is
            self.inconsistent = check.contradiction
        if check.contradiction:
            self.counts['inconsistent_batches'] += 1
            self.report(ERROR, f'rig config contradicts the edges: {check.contradiction}; TE '
                               'withheld')
        elif check.speed_off_started:
            self.report(WARN, f'{check.speed_off} (slowing to a stop or reversing? a '
                              'single-channel encoder cannot see the direction)')

    # --- diagnostics -------------------------------------------------------------------------

    def report(self, level: int, message: str, notable: bool = False) -> None:
        """Log and publish one status now, or count it if its kind was said < 1 s ago.

        Problems are remembered for the summary; ``notable`` ones (stream events) also go into
        the recent events that every later status carries.
        """
        if level != OK:
            self.last_problem = message
        for line in self.throttle.offer(level, message, notable):
            self._say(*line)

    def _say_repeats(self) -> None:
        """Say the counted repeats whose second is over (timer)."""
        for line in self.throttle.due():
            self._say(*line)

    def _say(self, level: int, text: str, notable: bool) -> None:
        if notable:
            self.events.add(text, level)
        if level != OK:
            self.get_logger().warning(text)
        if self.inconsistent and level < ERROR:
            # while the config contradicts the edges no status may read better than ERROR
            level, text = ERROR, f'{text} (rig config contradicts the edges: TE withheld)'
        self._publish(level, text)

    def publish_summary(self) -> None:
        """Periodic status: counts since start; WARN while problems were seen.

        A stream event (joined mid-way, resynchronised, a second producer, a wild index) keeps
        the summary at WARN and stays in its message for 30 s, so a monitor that subscribed
        late still sees it.
        """
        if self.core is None:
            self._publish(WARN, 'waiting for the rig config on rig/config')
            return
        if self.inconsistent:
            self._publish(ERROR, f'rig config contradicts the edges: {self.inconsistent}; '
                                 'TE withheld')
            return
        # A summary that runs late found the node busy (a long batch, kernels loading): the
        # edges of that time wait in the queue, so a silence that short is the node's own
        now = time.monotonic()
        behind = 0.0 if self._summary_at is None else \
            max(0.0, now - self._summary_at - self.status_period_s)
        self._summary_at = now
        silent = [f'{name} {s:.1f} s' for name, s in
                  sorted(self.core.silent(self.status_period_s + 0.5 + behind).items())]
        if silent:
            self._publish(WARN, f'no edges for {", ".join(silent)}: shaft at speed zero or '
                                'encoder silent')
            return
        problems = sum(self.counts[k] for k in ('bad_messages', 'dropped_before_config',
                                                'missing', 'spurious', 'gap', 'non_monotonic',
                                                'wild_index', 'second_producer'))
        level = OK if problems == 0 else WARN
        message = 'reconstructing TE' if problems == 0 else f'last problem: {self.last_problem}'
        fresh = self.events.fresh()
        self._publish(max(level, fresh[0]) if fresh else level, message)

    def _publish(self, level: int, message: str) -> None:
        """One status with the counts and the recent events (the newest in the message)."""
        values = {k: str(v) for k, v in self.counts.items()}
        values['interpolation'] = self.interpolation
        values.update(self.events.values())
        config = self.latch.config
        hardware = 'gear_pair_unknown' if config is None else config.hardware_id
        publish_status(self, self.diag_pub, STATUS_NAME, level, self.events.message(message),
                       hardware, values)


def main(args: list[str] | None = None) -> int:
    """Entry point: ``ros2 run gear_encoders te_node``."""
    return run_node(TeNode, args, __doc__)


if __name__ == '__main__':
    sys.exit(main())
