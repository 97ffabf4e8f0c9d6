"""`diagnostics_node`: windows the TE stream and publishes each window's diagnosis.

A thin shell: TE batches go into ``windowed.WindowedAnalyzer``, the core that
``gear-diagnostics analyze --window-revs`` runs too (the windows offline ``split_windows`` gives
for the recorded stream, each diagnosed by ``analysis.analyze_te`` with the run's history), and
the result out as a ``te_spectrum`` message and
a ``DiagnosticArray`` on ``/diagnostics`` (status ``gear_twin/gear_diagnosis``):
level OK = healthy, WARN = fault found, ERROR = the window could not be analysed (with why;
among the reasons a rig config that contradicts the TE, checked by
``gear_encoders.consistency.check_te_stream`` before any diagnosis: the pinion speed from the
sample rate against the configured one, a TE peak-to-peak of more than a tenth of a base pitch;
such a window gets no verdict);
hardware_id = the gear pair; values = mesh frequency, dominant harmonic, sideband counts, mean ESD
(both variants and absolute), metrics, faulty wheel and tooth, verdict, window position and
number (``window``). Every status also carries ``baseline`` ('none' or the window it came from)
and ``events``, the node's recent notable events (joined the TE stream mid-way, the TE stream
went back, rig config changed, baseline captured or cleared); the newest is appended to every
status message for 30 s, and while it is that fresh the node repeats it on its own every second,
so a monitor that subscribed late still sees it.

Services (std_srvs/Trigger, private to the node):
    ~/capture_baseline: the last window becomes the healthy baseline that later windows are
        compared with; refused, with the reason, when that window's verdict is fault or it could
        not be analysed (or no window has arrived yet).
    ~/clear_baseline: drop the baseline. A changed rig config clears it too (and says so).

Parameters:
    window_hunting_periods (int): window length in hunting periods (3..3000, default 10: 30
        pinion revolutions, 1 s at 30 Hz for 16/24). Windows are pinion revolutions (TE
        samples, one per pinion edge), never seconds: in a run-up a window of 30 revolutions
        lasts 3 s at 10 Hz and 0.6 s at 50 Hz, and the spectrum, sidebands, TSA and faulty
        tooth of each are in the angle domain, valid while the speed changes. Its speed is
        checked against the rig config's speed_profile at the revolutions it covers; its Hz
        values are at its mean speed (status values ``pinion_speed_min_hz`` /
        ``pinion_speed_max_hz`` give the range).
    hop_hunting_periods (int): hop between window starts (0 = window length, no overlap).
    spectrum_max_harmonic (float): highest mesh harmonic published in te_spectrum (1..100, 12).
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from std_srvs.srv import Trigger

from gear_diagnostics.analysis import Analysis
from gear_diagnostics.errors import DiagnosticsError
from gear_diagnostics.windowed import WindowedAnalyzer, WindowResult
from gear_encoders.consistency import check_te_stream
from gear_msgs_py import codecs, topics
from gear_msgs_py.errors import ContractError
from gear_msgs_py.messages import DiagnosticStatusData, Spectrum, TeBatch
from gear_msgs_py.rig_config import RigConfig
from gear_msgs_py.ros_interop import (
    ConfigLatch,
    RecentEvents,
    declare,
    publish_status,
    raw_publisher,
    raw_subscription,
    run_node,
)

STATUS_NAME = 'gear_twin/gear_diagnosis'
OK, WARN, ERROR = DiagnosticStatusData.OK, DiagnosticStatusData.WARN, DiagnosticStatusData.ERROR
PENDING_BATCHES = 2000  # TE batches kept while no config has arrived
EVENT_REPEAT_S = 1.0  # period of the status that repeats a fresh event, s


#: What became of one window (the name it had here before the windowing moved to the core).
WindowOutcome = WindowResult


def _config_contradicts(window: TeBatch, config: RigConfig) -> str:
    """Why the rig config does not describe this TE window ('' when it does)."""
    consistency = check_te_stream(config, window.edge_index, window.time_s, window.te_rad)
    return '' if consistency.ok else f'rig config contradicts the TE: {consistency.line()}'


def status_values(analysis: Analysis, window_samples: int) -> dict[str, str]:
    """The key/values of one window's status.

    They are the analyze JSON keys (strings plain, other values as JSON), the sideband counts
    and the window's position.
    """
    result = analysis.to_dict()
    result['sideband_counts'] = {k: v['count'] for k, v in result['sidebands'].items()}
    result['first_edge_index'] = analysis.first_edge_index
    result['window_samples'] = window_samples
    # a window is whole pinion revolutions, not seconds: at a varying speed its Hz values are
    # at its mean speed, and these say over which speeds it was measured
    result['pinion_speed_min_hz'], result['pinion_speed_max_hz'] = analysis.speed_range_hz
    return dict(codecs.values_to_pairs(result))


class DiagnosticsNode(Node):
    """Move TE windows into the analysis and diagnoses out."""

    def __init__(self) -> None:
        super().__init__('diagnostics_node')
        self.window_periods = declare(self, 'window_hunting_periods', 10,
                                      'window length, hunting periods', low=3, high=3000,
                                      read_only=True)
        self.hop_periods = declare(self, 'hop_hunting_periods', 0,
                                   'hop between windows, hunting periods (0: window)', low=0,
                                   high=3000, read_only=True)
        self.max_harmonic = declare(self, 'spectrum_max_harmonic', 12.0,
                                    'highest mesh harmonic in te_spectrum', low=1.0, high=100.0,
                                    read_only=True)
        self.latch = ConfigLatch(PENDING_BATCHES)  # TE kept while no config has arrived
        self.analyzer: WindowedAnalyzer | None = None
        self.baseline: WindowResult | None = None
        self.last: WindowResult | None = None
        self.events = RecentEvents()
        self.joined_reported = False
        self.spectrum_pub = raw_publisher(self, topics.SPECTRUM)
        self.diag_pub = raw_publisher(self, topics.DIAGNOSTICS)
        self._subs = [
            raw_subscription(self, topics.CONFIG, self.on_config),
            raw_subscription(self, topics.TE, self.on_te),
        ]
        self.create_service(Trigger, '~/capture_baseline', self.capture_baseline)
        self.create_service(Trigger, '~/clear_baseline', self.clear_baseline)
        self.create_timer(EVENT_REPEAT_S, self.repeat_fresh_event)

    @property
    def config(self) -> RigConfig | None:
        """The rig configuration in use (None until one arrived)."""
        return self.latch.config

    @property
    def analysed(self) -> int:
        """Windows analysed since the node started."""
        return 0 if self.analyzer is None else self.analyzer.analysed

    def on_config(self, data: bytes) -> None:
        """Take a (new) rig configuration: windows restart, a baseline is cleared (and said)."""
        try:
            config = codecs.decode_config(data)
            analyzer = WindowedAnalyzer.of_hunting_periods(config, self.window_periods,
                                                           self.hop_periods, _config_contradicts)
        except (ContractError, DiagnosticsError) as exc:
            self.report(ERROR, f'rejected rig config: {exc}')
            return
        kind = self.latch.take(config)
        if kind == ConfigLatch.SAME:
            return
        if self.analyzer is not None:  # windows are numbered and counted over the node's life
            analyzer.windows_seen, analyzer.analysed = (self.analyzer.windows_seen,
                                                        self.analyzer.analysed)
        self.analyzer = analyzer
        window, hop = analyzer.window_samples, analyzer.hop_samples
        if kind == ConfigLatch.CHANGED:
            self.event(OK, f'rig config changed: windows of {window} samples, hop {hop} restart')
        else:
            self.report(OK, f'rig config received: windows of {window} samples, hop {hop}')
        self.last = None  # a window of the old config is no baseline for the new one
        if kind == ConfigLatch.CHANGED and self.baseline is not None:
            # another scenario or operating point: the old healthy reference no longer applies
            was, self.baseline = self.baseline.name, None
            self.event(OK, f'baseline cleared: rig config changed (it was {was})')
        for te in self.latch.release():
            self.on_te_batch(te)

    def on_te(self, data: bytes) -> None:
        """Decode a TE message and take its samples."""
        try:
            te = codecs.decode_te(data)
        except ContractError as exc:
            self.report(ERROR, f'rejected TE message: {exc}')
            return
        self.on_te_batch(te)

    def on_te_batch(self, te: TeBatch) -> None:
        """Add TE samples; analyse every window they complete (kept until a config arrives)."""
        if self.analyzer is None:
            if not self.latch.held:
                self.report(WARN, 'TE arrives before any rig config: kept until one arrives')
            if self.latch.full:
                self.report(WARN, 'TE arrives but no rig config yet: oldest samples dropped')
            self.latch.hold(te)
            return
        windows = self.analyzer.windows
        if windows.pending == 0 and windows.gaps == 0 and len(te) and \
                self.analysed == 0 and not self.joined_reported and te.edge_index[0] > 1:
            self.joined_reported = True
            self.event(WARN, f'joined the TE stream mid-way (pinion edge {te.edge_index[0]}): '
                             'windows start there')
        restarts = windows.restarts
        cut = self.analyzer.cut(te)
        if windows.restarts > restarts:
            self.event(WARN, 'TE stream went back in edge index (an upstream restart or a '
                             'repeated message): the current window restarts')
        for window in cut:
            self.analyse(window)

    def analyse(self, window: TeBatch) -> None:
        """Diagnose one window (``WindowedAnalyzer``) and publish spectrum and status."""
        assert self.analyzer is not None
        try:
            result = self.analyzer.analyse(window)
        except Exception as exc:  # a core defect must not take the node down: say it, go on
            problem = f'internal error: {type(exc).__name__}: {exc}'
            self.last = WindowResult(self.analyzer.windows_seen, int(window.edge_index[0]),
                                     int(window.edge_index[-1]), len(window), problem=problem)
            self.report(ERROR, f'window not analysed ({problem})')
            return
        self.last = result
        analysis = result.analysis
        if analysis is None:
            self.report(ERROR, f'window not analysed: {result.problem}')
            return
        spectrum = analysis.spectrum
        native = spectrum.native_amplitude
        orders = np.arange(len(native)) / spectrum.record_revs
        keep = orders <= self.max_harmonic * analysis.facts.pinion_teeth
        self.spectrum_pub.publish(codecs.encode_spectrum(Spectrum.of_window(
            orders[keep] * spectrum.pinion_rotation_hz, native[keep],
            analysis.first_edge_index)))
        level = OK if analysis.verdict == 'healthy' else WARN
        message = (f'{analysis.verdict}' + (f': {analysis.faulty_wheel} tooth '
                                            f'{analysis.faulty_tooth}'
                                            if analysis.faulty_wheel else ''))
        values = status_values(analysis, len(window))
        values['window'] = str(result.number)
        self._publish(level, message, values)

    def capture_baseline(self, request: Trigger.Request, response: Trigger.Response
                         ) -> Trigger.Response:
        """Make the last window the healthy baseline, unless it is not healthy."""
        refusal = ('no window has arrived yet' if self.last is None
                   else self.last.baseline_refusal())
        if refusal:
            response.success = False
            response.message = f'baseline not captured: {refusal}; a baseline must be a ' \
                               'healthy window'
            self.report(WARN, response.message)
        else:
            self.baseline = self.last
            self._use_baseline()
            response.success = True
            response.message = f'baseline captured from {self.last.name}'
            self.event(OK, response.message)
        return response

    def clear_baseline(self, request: Trigger.Request, response: Trigger.Response
                       ) -> Trigger.Response:
        """Drop the baseline (later windows are diagnosed without one)."""
        response.success = True
        if self.baseline is None:
            response.message = 'no baseline was active'
            self.report(OK, response.message)
        else:
            response.message = f'baseline cleared (it was {self.baseline.name})'
            self.baseline = None
            self._use_baseline()
            self.event(OK, response.message)  # published without the baseline
        return response

    def _use_baseline(self) -> None:
        """Later windows are compared with the baseline now set (or with none)."""
        if self.analyzer is not None:
            self.analyzer.baseline = None if self.baseline is None else self.baseline.analysis

    def event(self, level: int, message: str) -> None:
        """Log and publish a notable event; later statuses repeat it (``events``)."""
        self.events.add(message, level)
        if level == OK:
            self.get_logger().info(message)
        self.report(level, message)

    def repeat_fresh_event(self) -> None:
        """Publish the newest event again while it is fresh (a late monitor still sees it)."""
        fresh = self.events.fresh()
        if fresh is not None:
            self._publish(fresh[0], fresh[1], {'windows_analysed': str(self.analysed)})

    def report(self, level: int, message: str) -> None:
        """Publish a status about the node itself (config, bad input, baseline)."""
        if level != OK:
            self.get_logger().warning(message)
        self._publish(level, message, {'windows_analysed': str(self.analysed)})

    def _publish(self, level: int, message: str, values: dict[str, str]) -> None:
        """Publish one status with the baseline and the recent events added."""
        hardware = 'gear_pair_unknown' if self.config is None else self.config.hardware_id
        values = {**values, 'baseline': 'none' if self.baseline is None else self.baseline.name,
                  **self.events.values()}
        publish_status(self, self.diag_pub, STATUS_NAME, level, self.events.message(message),
                       hardware, values)


def main(args: list[str] | None = None) -> int:
    """Entry point: ``ros2 run gear_diagnostics diagnostics_node``."""
    return run_node(DiagnosticsNode, args, __doc__)


if __name__ == '__main__':
    sys.exit(main())
