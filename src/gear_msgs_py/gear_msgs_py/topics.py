"""The topic contract: every topic of the gear_twin graph, its type, QoS and meaning.

Names are relative (resolved in the node's namespace, so namespacing and remapping work), except
``/diagnostics`` and ``/clock``, which ROS tools expect at the root. ``docs/topics.md`` documents
each topic for users; this module is the single place code takes names and QoS from.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class Reliability(Enum):
    """DDS reliability kind."""

    RELIABLE = 'reliable'
    BEST_EFFORT = 'best_effort'


class Durability(Enum):
    """DDS durability kind; transient-local is ROS's "latched"."""

    VOLATILE = 'volatile'
    TRANSIENT_LOCAL = 'transient_local'


@dataclass(frozen=True)
class QosSpec:
    """A keep-last QoS profile, independent of rclpy (``ros_interop`` converts it)."""

    depth: int
    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE

    @property
    def latched(self) -> bool:
        """True for transient-local durability (late joiners get the last sample)."""
        return self.durability is Durability.TRANSIENT_LOCAL


#: Latched: reliable, transient local, the last sample kept for late joiners.
LATCHED = QosSpec(depth=1, durability=Durability.TRANSIENT_LOCAL)
#: Data streams: reliable and deep enough to ride out 10 s of 10 ms batches without loss.
STREAM = QosSpec(depth=1000)
#: Status and spectra: reliable, shallow.
STATUS = QosSpec(depth=50)
#: /clock: ROS convention is best effort, depth 1.
CLOCK_QOS = QosSpec(depth=1, reliability=Reliability.BEST_EFFORT)


@dataclass(frozen=True)
class Topic:
    """One topic: name, ROS type, QoS, codec kind and a line of meaning."""

    name: str
    msgtype: str
    qos: QosSpec
    kind: str
    description: str


CONFIG = Topic(
    'rig/config', 'std_msgs/msg/String', LATCHED, 'config',
    'Rig configuration (schema gear_twin/rig_config v1), JSON text.',
)
PINION_EDGES = Topic(
    'encoders/pinion/edges', 'std_msgs/msg/UInt32MultiArray', STREAM, 'edges',
    'Pinion encoder: raw timer counts at successive rising edges.',
)
GEAR_EDGES = Topic(
    'encoders/gear/edges', 'std_msgs/msg/UInt32MultiArray', STREAM, 'edges',
    'Gear encoder: raw timer counts at successive rising edges.',
)
TE = Topic(
    'transmission_error', 'std_msgs/msg/Float64MultiArray', STREAM, 'te',
    'Reconstructed TE, one sample per pinion edge (angular method, Eq. 6).',
)
TRUE_TE = Topic(
    'twin/true_te', 'std_msgs/msg/Float64MultiArray', STREAM, 'true_te',
    "Simulator's ground-truth TE at decimated solver steps.",
)
SPECTRUM = Topic(
    'te_spectrum', 'std_msgs/msg/Float64MultiArray', STATUS, 'spectrum',
    "Amplitude spectrum of each analysed TE window.",
)
DIAGNOSTICS = Topic(
    '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', STATUS, 'diagnostics',
    'Diagnostic results and stream problems of every node (ROS convention).',
)
CLOCK = Topic(
    '/clock', 'rosgraph_msgs/msg/Clock', CLOCK_QOS, 'clock',
    'Simulated time, for use_sim_time consumers when the twin cannot keep real time.',
)

ALL_TOPICS: tuple[Topic, ...] = (
    CONFIG, PINION_EDGES, GEAR_EDGES, TE, TRUE_TE, SPECTRUM, DIAGNOSTICS, CLOCK,
)
EDGE_TOPICS = {'pinion': PINION_EDGES, 'gear': GEAR_EDGES}


def topic_by_name(name: str) -> Topic | None:
    """Return the contract topic whose name equals ``name`` (leading '/' and namespace ignored)."""
    bare = name.lstrip('/')
    for topic in ALL_TOPICS:
        own = topic.name.lstrip('/')
        if bare == own or bare.endswith('/' + own):
            return topic
    return None
