"""Analytic runs for graph tests: known TE, exact angles, edges from the encoder model.

The pinion turns at constant speed; the gear angle follows Eq. 6 backwards,
theta2 = (Z1/Z2) (theta1 - TE(theta1)), with TE = mesh harmonics plus, optionally, a sharp-edged
step on one pinion tooth during part of its mesh (what a pit does). Edges come from
``gear_twin_sim.encoder_model`` on these angles, so the TE a consumer reconstructs is known.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from gear_msgs_py.bag import BagWriter
from gear_msgs_py.messages import EdgeBatch
from gear_msgs_py.rig_config import RigConfig, Scenario
from gear_twin_sim.encoder_model import EncoderModel

RB1_M = 0.036 * np.cos(np.radians(20.0))
#: Mesh harmonics 1..6 of a loaded spur TE, um on the base circle -> rad of the pinion.
HARMONICS_RAD = tuple(a * 1e-6 / RB1_M for a in (3.0, 1.0, 0.5, 0.35, 0.45, 0.2))
RAMP_RAD = 2e-3  # width of the defect's edges in pinion angle


@dataclass(frozen=True)
class SyntheticRun:
    """A run's configuration and its edge batches in publication order."""

    config: RigConfig
    batches: list[tuple[int, EdgeBatch]]  # (t_ns, batch)

    def write_bag(self, path: Path) -> Path:
        with BagWriter(path) as writer:
            writer.write_config(self.config, 0)
            for t_ns, batch in self.batches:
                writer.write_edges(batch, t_ns)
        return path

    def stream(self, encoder: str) -> EdgeBatch:
        return EdgeBatch.concatenate([b for _, b in self.batches if b.encoder == encoder])


def te_of(theta1: np.ndarray, z1: int, defect_rad: float, tooth: int) -> tuple[np.ndarray,
                                                                                np.ndarray]:
    """TE(theta1) and dTE/dtheta1."""
    te = np.zeros_like(theta1)
    slope = np.zeros_like(theta1)
    for k, a in enumerate(HARMONICS_RAD, start=1):
        te += a * np.cos(k * z1 * theta1 + 0.3 * k)
        slope -= a * k * z1 * np.sin(k * z1 * theta1 + 0.3 * k)
    if defect_rad:
        pitch = 2 * np.pi / z1
        local = np.mod(theta1, 2 * np.pi) - (tooth + 0.2) * pitch
        width = 0.45 * pitch
        up = 0.5 * (1 + np.tanh(local / RAMP_RAD))
        down = 0.5 * (1 + np.tanh((width - local) / RAMP_RAD))
        te += defect_rad * up * down
        dup = 0.5 / RAMP_RAD * (1 - np.tanh(local / RAMP_RAD) ** 2)
        ddown = -0.5 / RAMP_RAD * (1 - np.tanh((width - local) / RAMP_RAD) ** 2)
        slope += defect_rad * (dup * down + up * ddown)
    return te, slope


def synthetic_run(duration_s: float = 3.0, speed_hz: float = 30.0, defect_rad: float = 0.0,
                  tooth: int = 5, batch_s: float = 0.01, dt_s: float = 1e-5) -> SyntheticRun:
    """Edges of a run of ``duration_s`` at ``speed_hz``, batched every ``batch_s``."""
    name = 'synthetic_pit' if defect_rad else 'synthetic_healthy'
    config = RigConfig.fzg_default(scenario=Scenario(name=name, seed=0))
    config = replace(config, operating_point=replace(config.operating_point,
                                                     pinion_speed_hz=speed_hz))
    z1, z2 = config.gear_pair.pinion_teeth, config.gear_pair.gear_teeth
    models = {e.name: EncoderModel(e, config.timer) for e in config.encoders}
    omega = 2 * np.pi * speed_hz
    batches = []
    steps = round(batch_s / dt_s)
    t0 = 1e-3  # start away from t = 0 so the first line crossing is inside the record
    for k in range(round(duration_s / batch_s)):
        t = t0 + (k * steps + np.arange(1, steps + 1)) * dt_s
        if k == 0:
            t = np.concatenate(([t0], t))
        theta1 = omega * t
        te, slope = te_of(theta1, z1, defect_rad, tooth)
        theta2 = (z1 / z2) * (theta1 - te)
        omega2 = (z1 / z2) * omega * (1 - slope)
        t_ns = round(t[-1] * 1e9)
        batches.append((t_ns, models['pinion'].push(t, theta1, np.full_like(t, omega))))
        batches.append((t_ns, models['gear'].push(t, theta2, omega2)))
    return SyntheticRun(config, batches)


def recorded_counts(bag: Path) -> dict[str, int]:
    """Messages per topic in a bag that may still be being written (0 if unreadable yet)."""
    from gear_msgs_py.bag import read_messages

    counts: dict[str, int] = {}
    try:
        for msg in read_messages(bag):
            counts[msg.topic] = counts.get(msg.topic, 0) + 1
    except Exception:  # the recorder has not flushed a readable chunk yet
        return {}
    return counts


def statuses(bag: Path, name: str) -> list:
    """Every DiagnosticStatus called ``name`` recorded in a bag, in order."""
    from gear_msgs_py import codecs
    from gear_msgs_py.bag import read_messages

    out = []
    for msg in read_messages(bag):
        if msg.topic == '/diagnostics':
            out += [s for s in codecs.decode_diagnostics(msg.data) if s.name == name]
    return out


def wait_for(predicate, timeout_s: float = 120.0) -> bool:
    """Poll ``predicate()`` (exceptions count as False) until it holds or the time is up."""
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if predicate():
                return True
        except Exception:  # a bag being written may not be readable at every instant
            pass
        time.sleep(0.5)
    return False


def te_node_counts(bag: Path) -> dict[str, int]:
    """Edge counts of te_node's last status in a bag (empty before the first status)."""
    found = statuses(bag, 'gear_twin/te_node')
    if not found:
        return {}
    last = found[-1]
    return {name: int(last.value(f'{name}_edges') or 0) for name in ('pinion', 'gear')}
