"""Record topics to a rosbag2-format MCAP file, like ``ros2 bag record -s mcap``, from rclpy.

:class:`TopicRecorder` adds raw subscriptions to a node it is given (``main`` makes one; the demo
runs ``main`` as a process of its own beside the nodes) and hands the serialised messages to a
:class:`~snake_shape_ros.bag.writer.McapBagWriter`.  Like rosbag2 it looks for new topics every
0.1 s of wall time, asks for the QoS the publishers offer (reliable / transient local only when
every publisher offers it), stores their offered QoS and type hash with the topic, and leaves out
hidden topics (a name part starting with ``_``, such as an action's ``_action/feedback``) unless
told otherwise.  Messages are stamped with the node's clock on arrival (MCAP log time) and with
the time their publisher sent them (the DDS source timestamp, MCAP publish time).

Stand-alone, a recorder for a machine without ``ros2 bag`` (the demo runs one per run)::

    python -m snake_shape_ros.nodes.bag_recorder_node --out run.mcap [--topics T ...] [--use-sim-time]
        [--include-hidden] [--metadata NAME JSON]

It records until SIGINT or SIGTERM, then writes the file's summary and exits 0.
"""

from __future__ import annotations

import importlib
import json
import resource
import sys
import threading

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from snake_shape_ros.apps import cli
from snake_shape_ros.bag.writer import McapBagWriter, message_definition, qos_yaml

DISCOVERY_PERIOD_S = 0.1
QUEUE_DEPTH = 500  # per topic: joint states come at 100 Hz, in lockstep in bursts of a chunk


def message_class(type_name: str):
    """Return the class of ``pkg/msg/Type`` (or ``pkg/action/...``), None when not importable."""
    parts = type_name.split('/')
    if len(parts) != 3:
        return None
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError):
        return None


def is_hidden(topic: str) -> bool:
    """Tell whether a topic is hidden: one of its name parts starts with an underscore."""
    return any(part.startswith('_') for part in topic.split('/') if part)


def request_qos(offers) -> QoSProfile:
    """Return the subscription QoS that connects to every publisher in ``offers`` (rosbag2's rule)."""
    reliable = bool(offers) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    latched = bool(offers) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=QUEUE_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class TopicRecorder:
    """Record the topics seen by ``node`` into ``writer``; see the module docstring.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that gets the subscriptions and whose clock stamps the messages.
    writer : McapBagWriter
        Where the messages go; :meth:`close` closes it.
    topics : list of str, optional
        Record only these (fully qualified or relative to the node's namespace); default every topic.
    include_hidden : bool
        Record hidden topics too.
    """

    def __init__(self, node: Node, writer: McapBagWriter, topics=None, include_hidden: bool = False):
        self.node = node
        self.writer = writer
        self.include_hidden = include_hidden
        self._wanted = None if not topics else {node.resolve_topic_name(t) for t in topics}
        self._subscriptions: dict[str, object] = {}
        self._skipped: set[str] = set()
        self._lock = threading.Lock()
        self._closed = False
        # Wall time: a sim-time timer would stand still until /clock comes.
        self._timer = node.create_timer(
            DISCOVERY_PERIOD_S, self.discover, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.discover()

    def _wants(self, topic: str) -> bool:
        if self._wanted is not None:
            return topic in self._wanted
        return self.include_hidden or not is_hidden(topic)

    def discover(self) -> None:
        """Subscribe to topics that appeared since the last call."""
        with self._lock:
            if self._closed:
                return
            for topic, types in self.node.get_topic_names_and_types():
                if topic in self._subscriptions or topic in self._skipped or not self._wants(topic):
                    continue
                offers = self.node.get_publishers_info_by_topic(topic)
                if not offers:
                    continue  # only subscribers so far: wait for a publisher's QoS
                cls = message_class(types[0])
                if cls is None:
                    self.node.get_logger().warning(
                        f'bag: not recording {topic}: type {types[0]} not importable'
                    )
                    self._skipped.add(topic)
                    continue
                profiles = [info.qos_profile for info in offers]
                self.writer.add_topic(
                    topic,
                    types[0],
                    message_definition(cls),
                    qos_yaml(profiles),
                    str(offers[0].topic_type_hash),
                )
                self._subscriptions[topic] = self.node.create_subscription(
                    cls, topic, self._writer_for(topic), request_qos(profiles), raw=True
                )

    def _writer_for(self, topic: str):
        clock, write = self.node.get_clock(), self.writer.write

        def on_message(data: bytes, info) -> None:
            write(topic, clock.now().nanoseconds, data, info['source_timestamp'])

        return on_message

    def close(self) -> None:
        """Stop recording: drop the subscriptions and the timer, close the file (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self.node.destroy_timer(self._timer)
            for subscription in self._subscriptions.values():
                self.node.destroy_subscription(subscription)
            self._subscriptions.clear()
        self.writer.close()


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='bag_recorder', description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', required=True, help='the .mcap file to write')
    parser.add_argument('--topics', nargs='+', help='topics to record (default: every topic)')
    parser.add_argument('--include-hidden', action='store_true', help='record hidden topics too')
    parser.add_argument('--use-sim-time', action='store_true', help='stamp messages with /clock time')
    parser.add_argument(
        '--metadata',
        nargs=2,
        action='append',
        default=[],
        metavar=('NAME', 'JSON'),
        help='add a metadata record NAME with the string keys and values of a JSON object',
    )
    return parser


def main(args=None) -> int:
    """Record until Ctrl-C or SIGTERM; see the module docstring."""
    argv = sys.argv[1:] if args is None else list(args)
    options = build_parser().parse_args(rclpy.utilities.remove_ros_args(['bag_recorder', *argv])[1:])
    rclpy.init(args=['bag_recorder', *argv])
    node = Node('bag_recorder', parameter_overrides=[Parameter('use_sim_time', value=options.use_sim_time)])
    writer = McapBagWriter(options.out)
    for name, data in options.metadata:
        writer.add_metadata(name, json.loads(data))
    recorder = TopicRecorder(node, writer, options.topics, options.include_hidden)
    node.get_logger().info(f'recording to {options.out}')
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        recorder.close()
        counts = recorder.writer.message_counts()
        usage = resource.getrusage(resource.RUSAGE_SELF)
        size_mb, cpu_s = recorder.writer.path.stat().st_size / 1e6, usage.ru_utime + usage.ru_stime
        # The context may be shut down by now (SIGINT): print, not log to /rosout.
        print(
            f'bag_recorder: wrote {sum(counts.values())} messages on {len(counts)} topics to '
            f'{options.out} ({size_mb:.2f} MB; CPU {cpu_s:.1f} s)',
            flush=True,
        )
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
