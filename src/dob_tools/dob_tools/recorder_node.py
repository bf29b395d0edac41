# dob_tools/recorder_node.py - record ROS 2 topics into a rosbag2-compatible MCAP bag.
"""Recorder node: raw subscriptions to discovered topics, written with :mod:`dob_tools.bag`.

The node only moves bytes: it finds topics, matches the publishers' QoS, takes the serialized CDR
of every message with its receive info and hands it to :class:`dob_tools.bag.BagWriter`, which
owns the file format. ``ros2 bag record -s mcap`` writes the same layout where rosbag2 exists.
"""

import importlib
import os
import time

from builtin_interfaces.msg import Time
from dob_msgs.msg import RecorderStatus, RecorderTopicStatus
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

from dob_tools.bag import BagWriter, MessageNotFoundError, qos_dict

__all__ = ['RecorderNode', 'main']

NODE_NAME = 'dob_recorder'
SUBSCRIPTION_DEPTH = 1000       # keep_last depth of every recording subscription
STATUS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
STATUS_PERIOD = 1.0             # [s] status also on every change of a matched count


def _import_message(type_name):
    """Return the Python class of ``'pkg/msg/Type'``."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _qos_as_dict(qos):
    return qos_dict(
        history=qos.history.name, depth=qos.depth, reliability=qos.reliability.name,
        durability=qos.durability.name, deadline_ns=qos.deadline.nanoseconds,
        lifespan_ns=qos.lifespan.nanoseconds, liveliness=qos.liveliness.name,
        liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


def _wall_stamp():
    ns = time.time_ns()
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def _normalize(name):
    return name if name.startswith('/') else '/' + name


class RecorderNode(Node):
    """Record topics into ``<output>/<name>_0.mcap`` + ``metadata.yaml`` (rosbag2 layout).

    Topics: subscribes (raw) to every topic it discovers, or to ``topics`` only; ``/clock`` and
    ``/parameter_events`` are recorded like any other topic. Hidden topics (``/_...``) are not.

    Parameters (ROS)
    ----------------
    output : str
        Bag directory (default ``bags/rosbag2_<YYYY_MM_DD-HH_MM_SS>``); must not hold a bag yet.
    topics : string array
        Topics to record; empty (default) = all.
    exclude : string array
        Topics never recorded.
    discovery_period : float > 0 [s]
        Graph re-scan period (default 0.5).
    flush_period : float > 0 [s]
        Period of :meth:`BagWriter.flush` (default 1.0): what a SIGKILL can lose at most.
    progress_period : float > 0 [s]
        Period of the per-topic message count log (default 5.0).

    Notes
    -----
    Subscriptions request ``keep_last(1000)``, reliable only when every publisher offers
    reliable, transient local only when every publisher offers it (rosbag2's adaptation).
    ``log_time`` is the wall-clock reception time (the middleware's ``received_timestamp``,
    else ``time.time_ns()`` in the callback), ``publish_time`` the publisher's
    ``source_timestamp`` - both independent of ``use_sim_time``, which affects logging only.
    Timers run on the steady clock so a stopped ``/clock`` cannot stall discovery or flushing.

    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        stamp = time.strftime('%Y_%m_%d-%H_%M_%S')
        self.declare_parameter('output', f'bags/rosbag2_{stamp}')
        self.declare_parameter('topics', Parameter.Type.STRING_ARRAY)
        self.declare_parameter('exclude', Parameter.Type.STRING_ARRAY)
        self.declare_parameter('discovery_period', 0.5)
        self.declare_parameter('flush_period', 1.0)
        self.declare_parameter('progress_period', 5.0)
        self._only = {_normalize(t) for t in self._string_array('topics')}
        self._exclude = {_normalize(t) for t in self._string_array('exclude')}
        periods = {k: self.get_parameter(k).value
                   for k in ('discovery_period', 'flush_period', 'progress_period')}
        for key, value in periods.items():
            if not value > 0.0:
                raise ValueError(f'{key} must be > 0, got {value}')
        self.output = os.path.abspath(self.get_parameter('output').value)
        self._writer = BagWriter(self.output)
        self._subscriptions_by_topic = {}
        self._skipped = set()
        self._reported = {}
        self._closed = False
        self._matched = {}
        self._lost = {}
        self._status_pub = self.create_publisher(RecorderStatus, '~/status', STATUS_QOS)
        self._status_topic = self._status_pub.topic_name
        self._exclude.add(self._status_topic)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._status_timer = self.create_timer(STATUS_PERIOD, self.publish_status, clock=steady)
        self._discovery_timer = self.create_timer(
            periods['discovery_period'], self._on_discovery_timer, clock=steady)
        self._flush_timer = self.create_timer(
            periods['flush_period'], self._on_flush_timer, clock=steady)
        self._progress_timer = self.create_timer(
            periods['progress_period'], self._on_progress_timer, clock=steady)
        self.get_logger().info(f'recording to {self.output}'
                               + (f' (topics {sorted(self._only)})' if self._only else ''))
        self._on_discovery_timer()

    def _string_array(self, name):
        try:
            return list(self.get_parameter(name).value)
        except ParameterUninitializedException:
            return []

    # -- discovery --------------------------------------------------------------------------
    def _wanted(self, topic):
        if topic in self._exclude or topic in self._skipped:
            return False
        if self._only:
            return topic in self._only
        return not any(part.startswith('_') for part in topic.split('/'))

    def _on_discovery_timer(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subscriptions_by_topic or not self._wanted(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue            # QoS to match is unknown until someone publishes
            self._subscribe(topic, types, publishers)

    def _subscribe(self, topic, types, publishers):
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{topic} has several types {types}: recording {type_name}')
        try:
            msg_class = _import_message(type_name)
        except (ImportError, AttributeError, ValueError) as err:
            self._skip(topic, f'type {type_name} not importable ({err})')
            return
        offered = [p.qos_profile for p in publishers if p.topic_type == type_name]
        type_hash = next((str(p.topic_type_hash) for p in publishers
                          if p.topic_type == type_name), '')
        try:
            self._writer.add_topic(topic, type_name, [_qos_as_dict(q) for q in offered],
                                   type_hash=type_hash)
        except MessageNotFoundError as err:
            self._skip(topic, str(err))
            return
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                        else DurabilityPolicy.VOLATILE))

        def on_message(data, info):
            self._on_message(topic, data, info)

        def on_matched(event):
            self._matched[topic] = event.current_count
            self.get_logger().info(f'{topic}: {event.current_count} publisher(s) matched')
            self.publish_status()

        def on_lost(event):
            self._lost[topic] = event.total_count
            self.get_logger().warning(
                f'{topic}: {event.total_count_change} message(s) lost in DDS '
                f'({event.total_count} so far)')
            self.publish_status()

        self._matched[topic] = 0
        self._lost[topic] = 0
        events = SubscriptionEventCallbacks(matched=on_matched, message_lost=on_lost)
        self._subscriptions_by_topic[topic] = self.create_subscription(
            msg_class, topic, on_message, qos, raw=True, event_callbacks=events)
        self._matched[topic] = self._subscriptions_by_topic[topic].get_publisher_count()
        self.publish_status()
        self.get_logger().info(
            f'subscribed to {topic} [{type_name}] ({qos.reliability.name.lower()}, '
            f'{qos.durability.name.lower()}, {len(offered)} publisher(s))')

    def _skip(self, topic, reason):
        self._skipped.add(topic)
        self.get_logger().warning(f'not recording {topic}: {reason}')

    # -- messages ---------------------------------------------------------------------------
    def _on_message(self, topic, data, info):
        if self._closed:
            return
        received = info.get('received_timestamp') or time.time_ns()
        source = info.get('source_timestamp') or received
        sequence = info.get('publication_sequence_number') or 0
        self._writer.write(topic, data, received, source, sequence)

    def _on_flush_timer(self):
        if not self._closed:
            self._writer.flush()

    def _on_progress_timer(self):
        counts = self._writer.topic_counts()
        # /rosout alone does not count as progress: this very line would feed it forever
        if all(n == self._reported.get(t, 0) for t, n in counts.items() if t != '/rosout'):
            return
        parts = [f'{t} {n} (+{n - self._reported.get(t, 0)})' for t, n in sorted(counts.items())]
        self._reported = counts
        self.get_logger().info(f'recorded {sum(counts.values())}: ' + ', '.join(parts))

    # -- status -----------------------------------------------------------------------------
    def publish_status(self, state=None):
        """Publish :class:`dob_msgs.msg.RecorderStatus` on ``~/status`` (latched)."""
        counts = self._writer.topic_counts()
        msg = RecorderStatus()
        msg.stamp = _wall_stamp()
        msg.output = self.output
        msg.state = state if state is not None else (
            RecorderStatus.STATE_CLOSED if self._closed else RecorderStatus.STATE_RECORDING)
        for topic, sub in self._subscriptions_by_topic.items():
            entry = RecorderTopicStatus()
            entry.name = topic
            entry.type = self._writer.topics.get(topic, '')
            try:
                entry.matched_publishers = sub.get_publisher_count()
            except Exception:       # noqa: B902 - subscription already destroyed
                entry.matched_publishers = self._matched.get(topic, 0)
            entry.received = entry.written = counts.get(topic, 0)
            entry.lost = entry.lost_dds = self._lost.get(topic, 0)
            msg.topics.append(entry)
        msg.received = msg.written = sum(counts.values())
        msg.lost = sum(e.lost for e in msg.topics)
        try:
            self._status_pub.publish(msg)
        except Exception:           # noqa: B902 - context already down at close
            pass

    # -- shutdown ---------------------------------------------------------------------------
    @property
    def writer(self):
        """Return the :class:`~dob_tools.bag.BagWriter` of this recording."""
        return self._writer

    def close(self):
        """Finish the bag (summary, footer, ``metadata.yaml``), then destroy the node."""
        if self._closed:
            return
        self._closed = True
        # take what the middleware already delivered but the executor has not run yet
        drained = self._drain()
        self._writer.close()
        counts = self._writer.topic_counts()
        print(f'[recorder] closed {self.output}: {sum(counts.values())} messages'
              + (f' ({drained} drained at shutdown)' if drained else '')
              + ''.join(f'\n  {t}: {n}' for t, n in sorted(counts.items())), flush=True)
        self.destroy_node()

    def _drain(self):
        """Write every message still queued in the subscriptions; return how many."""
        count = 0
        for topic, sub in self._subscriptions_by_topic.items():
            while True:
                try:
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                except Exception:       # noqa: B902 - context already down: nothing to take
                    break
                if taken is None:
                    break
                data, info = taken
                received = info.get('received_timestamp') or time.time_ns()
                self._writer.write(topic, data, received, info.get('source_timestamp') or received,
                                   info.get('publication_sequence_number') or 0)
                count += 1
        return count


def main(args=None):
    """Run the recorder until SIGINT/SIGTERM, then finish the bag."""
    rclpy.init(args=args)
    node = None
    try:
        node = RecorderNode()
        # Bounded waits: with rclpy 7.1.6 a SIGINT that lands between the executor's context check
        # and its wait can leave an unbounded wait asleep for good (seen in our shutdown tests).
        executor = SingleThreadedExecutor()   # raw subscriptions with message info
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.25)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass                    # SIGINT/SIGTERM: the context is already down
    finally:
        if node is not None:
            node.close()        # drain, finish MCAP + metadata.yaml, then destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
