# dob_tools/bag/recording.py - the recorder's taker and writer threads and its loss counters
"""Taking and writing for :mod:`dob_tools.bag.recorder`: two threads, one queue, loss counters.

- the *taker* thread takes every subscription's queued samples in batches, directly from the
  subscription (``take_message(raw=True)``: serialized CDR, no deserialisation; the
  subscriptions sit in a callback group that no executor runs, so there is no executor round
  trip per message), checks the publishers' sequence numbers for gaps and appends
  ``(topic, cdr, times)`` to an in-memory queue;
- the *writer* thread appends the queue to the MCAP file (:class:`dob_tools.bag.BagWriter`),
  compresses chunks and flushes every ``flush_period``: a slow disk or a compression burst only
  lengthens the queue, DDS reading never waits on it.

Imports only the standard library (the subscriptions are handed in by the node).
"""

import collections
import importlib
import json
import threading
import time

from dob_tools.bag.loss import LOSS_KEY
from dob_tools.bag.writer import qos_dict

__all__ = ['import_message', 'qos_as_dict', 'Recording', 'TopicState']

# [s] the taker sleeps this long when every queue was empty (a pass over the topics costs
# about as much as taking a few messages; the DDS histories hold seconds)
TAKE_PERIOD = 0.005
WRITE_BATCH = 1000              # messages the writer writes in one hold of the writer's lock


def import_message(type_name):
    """Return the message class of ``pkg/msg/Name`` (ImportError, AttributeError, ValueError)."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def qos_as_dict(qos):
    """Return an ``rclpy.qos.QoSProfile`` as the bag's offered-QoS entry."""
    return qos_dict(
        history=qos.history.name, depth=qos.depth, reliability=qos.reliability.name,
        durability=qos.durability.name, deadline_ns=qos.deadline.nanoseconds,
        lifespan_ns=qos.lifespan.nanoseconds, liveliness=qos.liveliness.name,
        liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


class TopicState:
    """Counters of one recorded topic (taker thread writes, others read)."""

    __slots__ = ('name', 'type', 'sub', 'received', 'written', 'lost_dds', 'lost_sequence',
                 'lost_queue', 'last_seq', 'multi')

    def __init__(self, name, type_name, sub):
        self.name = name
        self.type = type_name
        self.sub = sub
        self.received = 0
        self.written = 0
        self.lost_dds = 0
        self.lost_sequence = 0
        self.lost_queue = 0
        self.last_seq = None
        self.multi = False      # ever more than one publisher: sequence numbers interleave

    @property
    def lost(self):
        # DDS events and sequence gaps may see the same samples: count the larger once
        return max(self.lost_dds, self.lost_sequence) + self.lost_queue

    def loss(self):
        return {'lost': self.lost, 'dds': self.lost_dds, 'sequence': self.lost_sequence,
                'queue': self.lost_queue}

    def publisher_count(self):
        """Return the matched publishers (0 once the subscription is destroyed)."""
        try:
            return self.sub.get_publisher_count()
        except Exception:          # noqa: B902 - destroyed at close
            return 0


class Recording:
    """The taker and writer threads of one bag; :attr:`error` is the write error, or None.

    ``writer``: the open :class:`~dob_tools.bag.BagWriter`; hold :attr:`lock` to use it from
    another thread. ``depth``: the most samples taken from one subscription in a row;
    ``max_queue``: the most messages taken but not written (beyond: dropped, counted ``queue``).
    """

    def __init__(self, writer, depth, max_queue, flush_period):
        self.writer = writer
        self.lock = threading.Lock()
        self.error = None
        self.topics = {}                # name -> TopicState (added by the node's thread)
        self._take_list = ()            # snapshot the taker iterates
        self._depth = depth
        self._max_queue = max_queue
        self._flush_period = float(flush_period)
        self._queue = collections.deque()
        self._queue_event = threading.Event()
        self._stop_taking = threading.Event()
        self._taker_done = threading.Event()
        self._taker = threading.Thread(target=self._take_loop, name='taker', daemon=True)
        self._writer_thread = threading.Thread(target=self._write_loop, name='writer',
                                               daemon=True)

    def start(self):
        """Start both threads."""
        self._taker.start()
        self._writer_thread.start()

    def add(self, state):
        """Record one more topic (:class:`TopicState` with its raw subscription)."""
        self.topics[state.name] = state
        self._take_list = tuple(self.topics.values())

    @property
    def queued(self):
        """Return the messages taken but not yet written."""
        return len(self._queue)

    def stop(self):
        """Take what DDS still holds, write it and end both threads (the bag stays open)."""
        self._stop_taking.set()
        self._taker.join()
        self._writer_thread.join()

    def update_loss_metadata(self):
        """Write the loss counters into the bag's custom data (hold :attr:`lock`)."""
        loss = {s.name: s.loss() for s in self._take_list}
        self.writer.set_custom_data(LOSS_KEY, json.dumps(loss, sort_keys=True))

    # -- taking (taker thread) ------------------------------------------------------------
    def _take_loop(self):
        while not self._stop_taking.is_set():
            if not self._take_all(limit=self._depth):
                self._stop_taking.wait(TAKE_PERIOD)
        self._take_all(limit=2 * self._depth)   # what DDS holds at the signal
        self._taker_done.set()
        self._queue_event.set()

    def _take_all(self, limit):
        """Take what every subscription holds (``limit`` per topic); return the count.

        Per message only a raw take and a few integer operations: the handle is held for the
        whole batch, and the publisher count is asked only at a gap in the sequence numbers
        (those of several publishers interleave: then the topic is left to the DDS events).
        """
        total, queue = 0, self._queue
        for state in self._take_list:
            sub = state.sub
            taken, room = 0, self._max_queue - len(queue)
            check, last = not state.multi, state.last_seq
            try:
                with sub.handle:
                    take, msg_type = sub.handle.take_message, sub.msg_type
                    while taken < limit:
                        item = take(msg_type, True)
                        if item is None:
                            break
                        data, info = item
                        taken += 1
                        received = info['received_timestamp'] or time.time_ns()
                        seq = info['publication_sequence_number']
                        if check:
                            if seq and last is not None and seq > last + 1:
                                if sub.get_publisher_count() > 1:
                                    state.multi, check = True, False
                                else:
                                    state.lost_sequence += seq - last - 1
                            last = seq or None  # a smaller one: a new publisher, no loss
                        if room <= 0:
                            state.lost_queue += 1
                            continue
                        room -= 1
                        queue.append((state, data, received,
                                      info['source_timestamp'] or received, seq))
            except Exception:     # noqa: B902 - destroyed during shutdown: nothing more to take
                pass
            if check:
                state.last_seq = last
            state.received += taken
            total += taken
        if total:
            self._queue_event.set()
        return total

    # -- writing (writer thread) ----------------------------------------------------------
    def _write_loop(self):
        next_flush = time.monotonic() + self._flush_period
        queue, write = self._queue, self.writer.write
        try:
            while True:
                done = self._taker_done.is_set()    # before looking at the queue: then it
                if not queue:                       # holds everything the taker took
                    if done:
                        break
                    self._queue_event.clear()
                    if not queue:
                        self._queue_event.wait(0.05)
                else:
                    with self.lock:                 # what is queued now, in one hold
                        for _ in range(min(len(queue), WRITE_BATCH)):
                            state, data, received, source, seq = queue.popleft()
                            write(state.name, data, received, source, seq)
                            state.written += 1
                if time.monotonic() >= next_flush:
                    next_flush = time.monotonic() + self._flush_period
                    with self.lock:
                        self.update_loss_metadata()
                        self.writer.flush()
        except Exception as err:   # noqa: B902 - disk full, I/O error: stop and report
            reason = getattr(err, 'strerror', None) or str(err)
            where = getattr(err, 'filename', None) or self.writer.mcap_path
            self.error = f'{where}: {reason}'
            self._stop_taking.set()
            self.writer.abort()
