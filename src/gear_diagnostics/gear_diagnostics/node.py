"""`diagnostics_node`: windows the TE stream and publishes each window's diagnosis.

A thin shell: TE batches go into ``live_windows.WindowAccumulator`` (the windows offline
``split_windows`` gives for the recorded stream), each window into ``analysis.analyze_te`` (the
function ``gear-diagnostics analyze`` calls), and the result out as a ``te_spectrum`` message and
a ``DiagnosticArray`` on ``/diagnostics`` (status ``gear_twin/gear_diagnosis``):
level OK = healthy, WARN = fault found, ERROR = the window could not be analysed (with why);
hardware_id = the gear pair; values = mesh frequency, dominant harmonic, sideband counts, mean ESD
(both variants and absolute), metrics, faulty wheel and tooth, verdict, window position.
The service ``capture_baseline`` (std_srvs/Trigger) keeps the last analysed window as the healthy
baseline for later windows.

Parameters:
    window_hunting_periods (int): window length in hunting periods (3..3000, default 10: 30
        pinion revolutions, 1 s at 30 Hz for 16/24).
    hop_hunting_periods (int): hop between window starts (0 = window length, no overlap).
    spectrum_max_harmonic (float): highest mesh harmonic published in te_spectrum (1..100, 12).
"""

from __future__ import annotations

import sys
from collections import deque

import numpy as np
from rclpy.node import Node
from std_srvs.srv import Trigger

from gear_diagnostics.analysis import Analysis, HistoryEntry, analyze_te
from gear_diagnostics.errors import DiagnosticsError
from gear_diagnostics.live_windows import WindowAccumulator
from gear_diagnostics.rig import GearFacts
from gear_diagnostics.windowing import hunting_window_samples
from gear_msgs_py import codecs, topics
from gear_msgs_py.errors import ContractError
from gear_msgs_py.messages import DiagnosticStatusData, Spectrum, TeBatch
from gear_msgs_py.rig_config import RigConfig
from gear_msgs_py.ros_interop import (
    declare,
    publish_status,
    raw_publisher,
    raw_subscription,
    run_node,
)

STATUS_NAME = 'gear_twin/gear_diagnosis'
OK, WARN, ERROR = DiagnosticStatusData.OK, DiagnosticStatusData.WARN, DiagnosticStatusData.ERROR
PENDING_BATCHES = 2000  # TE batches kept while no config has arrived


def status_values(analysis: Analysis, window_samples: int) -> dict[str, str]:
    """The key/values of one window's status.

    They are the analyze JSON keys (strings plain, other values as JSON), the sideband counts
    and the window's position.
    """
    result = analysis.to_dict()
    result['sideband_counts'] = {k: v['count'] for k, v in result['sidebands'].items()}
    result['first_edge_index'] = analysis.first_edge_index
    result['window_samples'] = window_samples
    return dict(codecs.values_to_pairs(result))


class DiagnosticsNode(Node):
    """Move TE windows into the analysis and diagnoses out."""

    def __init__(self) -> None:
        super().__init__('diagnostics')
        self.window_periods = declare(self, 'window_hunting_periods', 10,
                                      'window length, hunting periods', low=3, high=3000,
                                      read_only=True)
        self.hop_periods = declare(self, 'hop_hunting_periods', 0,
                                   'hop between windows, hunting periods (0: window)', low=0,
                                   high=3000, read_only=True)
        self.max_harmonic = declare(self, 'spectrum_max_harmonic', 12.0,
                                    'highest mesh harmonic in te_spectrum', low=1.0, high=100.0,
                                    read_only=True)
        self.config: RigConfig | None = None
        self.windows: WindowAccumulator | None = None
        self.baseline: Analysis | None = None
        self.last: Analysis | None = None
        self.history: list[HistoryEntry] = []
        self.pending: deque[TeBatch] = deque(maxlen=PENDING_BATCHES)
        self.analysed = 0
        self.joined_reported = False
        self.spectrum_pub = raw_publisher(self, topics.SPECTRUM)
        self.diag_pub = raw_publisher(self, topics.DIAGNOSTICS)
        self._subs = [
            raw_subscription(self, topics.CONFIG, self.on_config),
            raw_subscription(self, topics.TE, self.on_te),
        ]
        self.create_service(Trigger, 'capture_baseline', self.capture_baseline)

    def on_config(self, data: bytes) -> None:
        """Take a (new) rig configuration: windows restart, the baseline is kept if compatible."""
        try:
            config = codecs.decode_config(data)
            facts = GearFacts.from_config(config)
            window = hunting_window_samples(facts, self.window_periods)
            hop = window if self.hop_periods == 0 else self.hop_periods * facts.hunting_samples
        except (ContractError, DiagnosticsError) as exc:
            self.report(ERROR, f'rejected rig config: {exc}')
            return
        if config == self.config:
            return
        if self.config is not None and GearFacts.from_config(self.config) != facts:
            self.baseline = None
        self.config = config
        self.windows = WindowAccumulator(window, hop)
        self.history.clear()
        self.report(OK, f'rig config received: windows of {window} samples, hop {hop}')
        while self.pending:
            self.on_te_batch(self.pending.popleft())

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
        if self.windows is None or self.config is None:
            if not self.pending:
                self.report(WARN, 'TE arrives before any rig config: kept until one arrives')
            if len(self.pending) == self.pending.maxlen:
                self.report(WARN, 'TE arrives but no rig config yet: oldest samples dropped')
            self.pending.append(te)
            return
        if self.windows.pending == 0 and self.windows.gaps == 0 and len(te) and \
                self.analysed == 0 and not self.joined_reported and te.edge_index[0] > 1:
            self.joined_reported = True
            self.report(WARN, f'joined the TE stream mid-way (pinion edge {te.edge_index[0]}): '
                              'windows start there')
        restarts = self.windows.restarts
        windows = self.windows.push(te)
        if self.windows.restarts > restarts:
            self.report(WARN, 'TE stream went back in edge index (an upstream restart or a '
                              'repeated message): the current window restarts')
        for window in windows:
            self.analyse(window)

    def analyse(self, window: object) -> None:
        """Diagnose one window and publish spectrum and status."""
        assert self.config is not None
        try:
            analysis = analyze_te(window, self.config, self.baseline, self.history)
        except DiagnosticsError as exc:
            self.report(ERROR, f'window not analysed: {exc}')
            return
        except Exception as exc:  # a core defect must not take the node down: say it, go on
            self.report(ERROR, f'window not analysed (internal error): {type(exc).__name__}: '
                               f'{exc}')
            return
        self.analysed += 1
        self.last = analysis
        self.history.append(analysis.history_entry())  # NA4's history, as the CLI keeps it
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
        self._publish(level, message, status_values(analysis, len(window)))

    def capture_baseline(self, request: Trigger.Request, response: Trigger.Response
                         ) -> Trigger.Response:
        """Keep the last analysed window as the healthy baseline."""
        if self.last is None:
            response.success = False
            response.message = 'no window analysed yet'
        else:
            self.baseline = self.last
            response.success = True
            response.message = f'baseline = window at pinion edge {self.last.first_edge_index}'
        self.report(OK if response.success else WARN, response.message)
        return response

    def report(self, level: int, message: str) -> None:
        """Publish a status about the node itself (config, bad input, baseline)."""
        if level != OK:
            self.get_logger().warning(message)
        self._publish(level, message, {'windows_analysed': str(self.analysed)})

    def _publish(self, level: int, message: str, values: dict[str, str]) -> None:
        hardware = 'gear_pair_unknown' if self.config is None else self.config.hardware_id
        publish_status(self, self.diag_pub, STATUS_NAME, level, message, hardware, values)


def main(args: list[str] | None = None) -> int:
    """Entry point: ``ros2 run gear_diagnostics diagnostics_node``."""
    return run_node(DiagnosticsNode, args, __doc__)


if __name__ == '__main__':
    sys.exit(main())
