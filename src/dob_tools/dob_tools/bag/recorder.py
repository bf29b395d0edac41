# dob_tools/bag/recorder.py - record ROS 2 topics into a rosbag2-compatible MCAP bag.
"""Recorder node (``recorder_node``): raw subscriptions to discovered topics, written to a bag.

The node only moves bytes: it finds topics, matches the publishers' QoS, takes the serialized CDR
of every message with its receive info and hands it to :class:`dob_tools.bag.BagWriter`, which
owns the file format. ``ros2 bag record -s mcap`` writes the same layout where rosbag2 exists.

Three threads, so that taking messages from DDS never waits for Python callbacks or the disk:
the node's executor (discovery, status, progress, the subscriptions' DDS events: matched
publishers, sample lost), and the *taker* and *writer* of :mod:`dob_tools.bag.recording`.

Imports no rclpy at import time; :func:`main` installs the SIGINT/SIGTERM handlers first, so a
signal at any moment ends the recording cleanly (also a SIGINT inherited as ignored).
"""

import dataclasses
import os
import sys
import time

from dob_common import params as common
from dob_common.spinning import install_signal_handlers, run_node

__all__ = ['NODE_NAME', 'SCHEMA', 'RecorderNode', 'main']  # noqa: F822 - RecorderNode: lazy

NODE_NAME = 'dob_recorder'
SUBSCRIPTION_DEPTH = 10000      # keep_last depth of every recording subscription (10 s at 1 kHz)
STATUS_PERIOD = 1.0             # [s] ~/status also on every change of matched counts or losses
EVENT_POLL_PERIOD = 0.1        # [s] subscription events (matched, lost) are run this often
DETECTION = ('dds_message_lost_events; publication sequence gaps on topics that never had more '
             'than one publisher; queue overflow')

_Spec = common.Spec
#: The recorder's parameters (:mod:`dob_common.params` rows; all fixed at start-up).
SCHEMA = (
    _Spec('output', common.STRING, 'bags/rosbag2_{stamp}', 'bag directory (relative to the '
          'working directory); {stamp}: the start time YYYY_MM_DD-HH_MM_SS', read_only=True,
          rule='must not hold a bag'),
    _Spec('topics', common.STRING_ARRAY, [], 'topics to record (`/` prefix optional); empty: '
          'every topic discovered', read_only=True),
    _Spec('exclude', common.STRING_ARRAY, [], 'topics never recorded', read_only=True),
    _Spec('discovery_period', common.DOUBLE, 0.5, 'graph re-scan [s]: new topics are '
          'subscribed as soon as they have a publisher', read_only=True, lo=0.0, lo_open=True),
    _Spec('flush_period', common.DOUBLE, 1.0, 'chunk flush + `metadata.yaml` rewrite [s]: the '
          'most a SIGKILL can lose', read_only=True, lo=0.0, lo_open=True),
    _Spec('progress_period', common.DOUBLE, 5.0, 'log line with the message count per topic '
          '[s]', read_only=True, lo=0.0, lo_open=True),
    _Spec('depth', common.INTEGER, SUBSCRIPTION_DEPTH, '`keep_last` depth of every '
          'subscription (10 s at 1 kHz)', read_only=True, lo=1),
    _Spec('max_queue', common.INTEGER, 1_000_000, 'messages taken but not yet written, at '
          'most; beyond, dropped and counted as lost (`queue`)', read_only=True, lo=1),
    _Spec('compression', common.STRING, 'zstd', 'MCAP chunk compression', read_only=True,
          choices=('zstd', 'lz4', 'none')),
)


def _normalize(name):
    return name if name.startswith('/') else '/' + name


def _node_class():
    """Define :class:`RecorderNode` (imports rclpy: called after the signal handlers exist)."""
    from builtin_interfaces.msg import Time
    from dob_msgs.msg import RecorderStatus, RecorderTopicStatus
    from rclpy.callback_groups import CallbackGroup
    from rclpy.clock import Clock, ClockType
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.node import Node
    from rclpy.qos import qos_policy_name_from_kind
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.subscription import Subscription

    from dob_tools.bag import BagWriter, MessageNotFoundError
    from dob_tools.bag.loss import COMPLETE_KEY, DETECTION_KEY
    from dob_tools.bag.recording import import_message, qos_as_dict, Recording, TopicState

    status_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)

    def wall_stamp():
        ns = time.time_ns()
        return Time(sec=ns // 10**9, nanosec=ns % 10**9)

    class TakenByRecorder(CallbackGroup):
        """Subscriptions here are taken by the taker thread, never by an executor.

        Their event handlers (matched, message lost, incompatible QoS or type) run in the
        executor only while :attr:`polling` is set (:meth:`RecorderNode.poll_events`, a few
        times a second), so they are not in the executor's wait set the rest of the time:
        with rmw_fastrtps a wait set holding a subscription's events wakes at every message of
        that subscription, and the executor rebuilt its wait set for each of them (60 % of
        the recorder's CPU in ``benchmarks/bench_loop_cost.py``).
        """

        def __init__(self):
            super().__init__()
            self.polling = False

        def can_execute(self, entity):
            return self.polling and not isinstance(entity, Subscription)

        def beginning_execution(self, entity):
            return self.can_execute(entity)

        def ending_execution(self, entity):
            pass

    class RecorderNode(Node):
        """Record topics into ``<output>/<name>_0.mcap`` + ``metadata.yaml`` (rosbag2 layout).

        Topics: subscribes (raw) to every topic it discovers, or to ``topics`` only; ``/clock``
        and ``/parameter_events`` are recorded like any other topic. Hidden topics (``/_...``)
        and the recorder's own ``~/status`` are not.

        Parameters: the table :data:`SCHEMA` (the package README renders it), all read-only:
        a bad value refuses the start with one line, nothing written.

        Notes
        -----
        Subscriptions request ``keep_last(depth)``, reliable only when every publisher offers
        reliable, transient local only when every publisher offers it (rosbag2's adaptation).
        ``log_time`` is the wall-clock reception time (the middleware's ``received_timestamp``),
        ``publish_time`` the publisher's ``source_timestamp``. Timers run on the steady clock.

        """

        #: its own executor (also in the container ``compose``: the EventsExecutor ignores
        #: callback groups and would take the recorded messages itself), spun in bounded
        #: spins of EVENT_POLL_PERIOD, each followed by :meth:`between`
        EXECUTOR = 'single'
        EXECUTOR_PERIOD = EVENT_POLL_PERIOD

        def __init__(self, **kwargs):
            super().__init__(NODE_NAME, **kwargs)
            stamp = time.strftime('%Y_%m_%d-%H_%M_%S')
            values = {}
            for spec in SCHEMA:
                if spec.name == 'output':
                    spec = dataclasses.replace(spec, default=spec.default.format(stamp=stamp))
                common.declare(self, spec)
                values[spec.name] = common.read(self, spec)
            # a given output may name {stamp} too (the launch file's default bag does)
            values['output'] = str(values['output']).replace('{stamp}', stamp)
            reasons = common.check_rows(SCHEMA, values)
            if reasons:
                raise ValueError('; '.join(f'parameter {r}' for r in reasons))
            self._only = {_normalize(t) for t in values['topics']}
            self._exclude = {_normalize(t) for t in values['exclude']}
            periods = {k: values[k]
                       for k in ('discovery_period', 'flush_period', 'progress_period')}
            self._depth = values['depth']
            self.output = os.path.abspath(str(values['output']))
            writer = BagWriter(self.output, compression=values['compression'])  # OSError: caller
            writer.set_custom_data(DETECTION_KEY, DETECTION)
            writer.set_custom_data(COMPLETE_KEY, 'false')
            self._rec = Recording(writer, self._depth, values['max_queue'],
                                  periods['flush_period'])
            self._topics = self._rec.topics     # name -> TopicState (this thread adds)
            self._error = None
            self._state = RecorderStatus.STATE_RECORDING
            self._skipped = set()
            self._reported = {}
            self._reported_lost = {}
            self._last_status_key = None
            self._closed = False
            self._group = TakenByRecorder()
            self._events_run = 0                # event callbacks run (matched, lost, ...)
            self._status_pub = self.create_publisher(RecorderStatus, '~/status', status_qos)
            self._exclude.add(self._status_pub.topic_name)
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(periods['discovery_period'], self._on_discovery_timer,
                              clock=steady)
            self.create_timer(periods['progress_period'], self._on_progress_timer, clock=steady)
            self.create_timer(STATUS_PERIOD, self.publish_status, clock=steady)
            self._rec.start()
            self.get_logger().info(f'recording to {self.output}'
                                   + (f' (topics {sorted(self._only)})' if self._only else ''))
            self._on_discovery_timer()
            self.publish_status()

        def between(self, executor):
            """After a bounded spin: events, status on a change; True: a write error, stop."""
            # the change check has no timer: each wake rebuilds the whole wait set in Python
            self.poll_events(executor)
            self._on_change()
            return self.error is not None

        def finish(self):
            """Finish the bag (also after a signal); return the exit status (0, or 1)."""
            error = self.close()
            if error is None:
                return 0
            print(f'recorder_node: write error, recording stopped: {error}', file=sys.stderr,
                  flush=True)
            return 1

        def poll_events(self, executor):
            """Run the subscriptions' ready event callbacks (main thread, between spins).

            The event handlers join the executor's wait set only here (see
            :class:`TakenByRecorder`); each ``spin_once(0)`` runs one ready callback, and the
            loop ends at the first spin that ran no event callback (a timer that was due
            counts as that too: the rest waits for the next poll).
            """
            self._group.polling = True
            try:
                for _ in range(3 * len(self._topics) + 1):
                    before = self._events_run
                    executor.spin_once(timeout_sec=0.0)
                    if self._events_run == before:
                        break
            finally:
                self._group.polling = False

        # -- discovery ----------------------------------------------------------------------
        def _wanted(self, topic):
            if topic in self._exclude or topic in self._skipped:
                return False
            if self._only:
                return topic in self._only
            return not any(part.startswith('_') for part in topic.split('/'))

        def _on_discovery_timer(self):
            if self._closed or self.error:
                return
            for topic, types in self.get_topic_names_and_types():
                if topic in self._topics or not self._wanted(topic):
                    continue
                publishers = self.get_publishers_info_by_topic(topic)
                if not publishers:
                    continue            # QoS to match is unknown until someone publishes
                self._subscribe(topic, types, publishers)

        def _subscribe(self, topic, types, publishers):
            type_name = types[0]
            if len(types) > 1:
                self.get_logger().warning(
                    f'{topic} has several types {types}: recording {type_name}')
            try:
                msg_class = import_message(type_name)
            except (ImportError, AttributeError, ValueError) as err:
                self._skip(topic, f'type {type_name} not importable ({err})')
                return
            offered = [p.qos_profile for p in publishers if p.topic_type == type_name]
            type_hash = next((str(p.topic_type_hash) for p in publishers
                              if p.topic_type == type_name), '')
            try:
                # the writer thread is the only other user of the writer: hold it still
                with self._rec.lock:
                    self._rec.writer.add_topic(topic, type_name,
                                               [qos_as_dict(q) for q in offered],
                                               type_hash=type_hash)
            except MessageNotFoundError as err:
                self._skip(topic, str(err))
                return
            except ValueError:
                return                  # the writer failed meanwhile: the loop ends
            reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
            latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=self._depth,
                reliability=(ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                            else DurabilityPolicy.VOLATILE))

            def on_matched(event):
                self._events_run += 1
                self.get_logger().info(
                    f'{topic}: {event.current_count} publisher(s) matched')
                self.publish_status()

            def on_lost(event):
                self._events_run += 1
                state = self._topics.get(topic)
                if state is not None:
                    state.lost_dds = int(event.total_count)
                self.get_logger().warning(
                    f'{topic}: {event.total_count_change} message(s) lost in DDS '
                    f'({event.total_count} so far)')
                self.publish_status()

            def on_incompatible_qos(event):
                self._events_run += 1
                self.get_logger().warning(
                    f'{topic}: a publisher offers incompatible QoS '
                    f'({qos_policy_name_from_kind(event.last_policy_kind)}): not recorded')

            def on_incompatible_type(event):
                self._events_run += 1
                self.get_logger().warning(f'{topic}: a publisher of another type: not recorded')

            events = SubscriptionEventCallbacks(
                matched=on_matched, message_lost=on_lost, incompatible_qos=on_incompatible_qos,
                incompatible_type=on_incompatible_type, use_default_callbacks=False)
            sub = self.create_subscription(msg_class, topic, lambda *_: None, qos, raw=True,
                                           callback_group=self._group,
                                           event_callbacks=events)
            self._rec.add(TopicState(topic, type_name, sub))
            self.get_logger().info(
                f'subscribed to {topic} [{type_name}] ({qos.reliability.name.lower()}, '
                f'{qos.durability.name.lower()}, {len(offered)} publisher(s))')
            self.publish_status()

        def _skip(self, topic, reason):
            self._skipped.add(topic)
            self.get_logger().warning(f'not recording {topic}: {reason}')

        # -- status -------------------------------------------------------------------------
        @property
        def error(self):
            """Return the write error that stopped the recording, or None."""
            return self._error or self._rec.error

        def _status_key(self):
            return (self._state, self.error,
                    tuple((s.name, s.publisher_count(), s.lost)
                          for s in self._topics.values()))

        def _on_change(self):
            if self._status_key() != self._last_status_key:
                self.publish_status()
            for state in self._topics.values():
                lost = state.lost
                if lost != self._reported_lost.get(state.name, 0):
                    self.get_logger().warning(
                        f'{state.name}: {lost} message(s) lost so far ({state.loss()})')
                    self._reported_lost[state.name] = lost

        def publish_status(self):
            """Publish :class:`dob_msgs.msg.RecorderStatus` on ``~/status`` (latched)."""
            self._last_status_key = self._status_key()
            msg = RecorderStatus()
            msg.stamp = wall_stamp()
            msg.output = self.output
            msg.state = self._state
            msg.error = self.error or ''
            for state in self._topics.values():
                entry = RecorderTopicStatus()
                entry.name = state.name
                entry.type = state.type
                entry.matched_publishers = state.publisher_count()
                entry.received = state.received
                entry.written = state.written
                entry.lost = state.lost
                entry.lost_dds = state.lost_dds
                entry.lost_sequence = state.lost_sequence
                entry.lost_queue = state.lost_queue
                msg.topics.append(entry)
            msg.received = sum(e.received for e in msg.topics)
            msg.written = sum(e.written for e in msg.topics)
            msg.queued = self._rec.queued
            msg.lost = sum(e.lost for e in msg.topics)
            self._status_pub.publish(msg)

        def _on_progress_timer(self):
            counts = {s.name: s.written for s in self._topics.values()}
            # /rosout alone does not count as progress: this very line would feed it forever
            if all(n == self._reported.get(t, 0) for t, n in counts.items() if t != '/rosout'):
                return
            parts = [f'{t} {n} (+{n - self._reported.get(t, 0)})'
                     for t, n in sorted(counts.items())]
            self._reported = counts
            self.get_logger().info(f'recorded {sum(counts.values())}: ' + ', '.join(parts)
                                   + f' (queued {self._rec.queued})')

        # -- shutdown -----------------------------------------------------------------------
        @property
        def writer(self):
            """Return the :class:`~dob_tools.bag.BagWriter` of this recording."""
            return self._rec.writer

        def close(self):
            """Take what DDS holds, write it, finish the bag, report; then destroy the node.

            Returns
            -------
            str or None
                The error that ended the recording (bag left recoverable), or None.

            """
            if self._closed:
                return self.error
            self._closed = True
            self._rec.stop()
            self._error = self._rec.error
            if self._error is None:
                try:
                    self._rec.update_loss_metadata()
                    self.writer.set_custom_data(COMPLETE_KEY, 'true')
                    self.writer.close()
                    self._state = RecorderStatus.STATE_CLOSED
                except Exception as err:   # noqa: B902 - disk full at the very end
                    self._error = (f'{getattr(err, "filename", None) or self.output}: '
                                   f'{getattr(err, "strerror", None) or err}')
                    self.writer.abort()
            if self._error is not None:
                self._state = RecorderStatus.STATE_FAILED
            try:
                self.publish_status()
            except Exception:          # noqa: B902 - context already down
                pass
            counts = {s.name: s.written for s in self._topics.values()}
            lost = {s.name: s.loss() for s in self._topics.values() if s.lost}
            verdict = ('closed' if self._error is None
                       else 'FAILED (bag left recoverable: dob_bag recover)')
            print(f'[{NODE_NAME}] {verdict} {self.output}: {sum(counts.values())} messages, '
                  f'{sum(s.lost for s in self._topics.values())} lost'
                  + ''.join(f'\n  {t}: {n}' + (f' (lost {lost[t]["lost"]}: {lost[t]})'
                                               if t in lost else '')
                            for t, n in sorted(counts.items())), flush=True)
            self.destroy_node()
            return self._error

    return RecorderNode


_CLASS = []


def __getattr__(name):
    """Build :class:`RecorderNode` on first use (keeps ``import`` free of rclpy)."""
    if name == 'RecorderNode':
        if not _CLASS:
            _CLASS.append(_node_class())
        return _CLASS[0]
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def main(args=None):
    """Run the recorder until SIGINT/SIGTERM, then finish the bag; return the exit status.

    0: bag complete. 1: a write error (one line on stderr; the bag stays recoverable).
    2: bad parameters or unusable output (one line on stderr, nothing written).

    The node runs under :func:`dob_common.spinning.run_node` like every node of the
    workspace: a SingleThreadedExecutor in bounded spins of ``EVENT_POLL_PERIOD``, each
    followed by :meth:`RecorderNode.between`; a signal during the construction lets the
    bag be created and closed (a complete, empty bag).
    """
    # first thing: also replaces an inherited SIG_IGN (background job of a non-interactive shell)
    install_signal_handlers()
    return run_node('dob_tools.bag.recorder:RecorderNode', args, executor='single',
                    period=EVENT_POLL_PERIOD, between=lambda node, ex: node.between(ex),
                    finish=lambda node: node.finish(),
                    user_errors=(OSError,), shield_construction=True)


if __name__ == '__main__':
    sys.exit(main())
