# dob_tools/bag/play.py - republish a bag's topics (``dob_bag play``); imports rclpy when run.
"""Republish the messages of a rosbag2-compatible bag, like ``ros2 bag play``.

Messages are published as the serialized CDR stored in the bag (``publish`` of raw bytes), at
the recorded timing (``log_time`` spacing) divided by ``rate``, each topic with the QoS its
publishers offered when it was recorded: reliability, durability, liveliness, deadline and
lifespan as recorded; history ``keep_last`` with depth 1000 for volatile topics (depth is not
part of QoS matching; a deep history only makes reliable delivery robust to a slow subscriber)
and the recorded depth (or 1) for transient-local ones, so a late joiner gets what it would have
got. ``--clock HZ`` publishes ``/clock`` with the bag time (the recorded ``log_time``) at that
rate; the bag's own ``/clock`` is then not replayed.

Unlike the rest of :mod:`dob_tools.bag` this module needs rclpy; it imports it only in
:func:`play`, so ``dob_bag info`` and ``recover`` work without ROS.
"""

import importlib
import signal
import time

from dob_tools.bag.reader import BagError, open_bag
from dob_tools.bag.writer import DURATION_INFINITE_NS

__all__ = ['play', 'qos_profile']


def _ns(value):
    if isinstance(value, dict):
        return int(value.get('sec', 0)) * 10**9 + int(value.get('nsec', 0))
    return int(value or 0)


def qos_profile(profiles, topic):
    """Return the rclpy ``QoSProfile`` to republish a topic recorded with ``profiles``.

    Parameters
    ----------
    profiles : list of dict
        Offered QoS of the recorded publishers (rosbag2 v9 dicts).
    topic : str
        For messages.

    Returns
    -------
    (rclpy.qos.QoSProfile, str or None)
        The profile and a warning (publishers offered different QoS) or None.

    """
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)
    warning = None
    base = dict(profiles[0]) if profiles else {}
    if profiles:
        def key(p):
            return (p.get('reliability'), p.get('durability'))
        if any(key(p) != key(base) for p in profiles):
            warning = (f'{topic}: recorded publishers offered different QoS; '
                       f'republishing reliable volatile')
            base = {'reliability': 'reliable', 'durability': 'volatile'}
    reliability = (ReliabilityPolicy.BEST_EFFORT if base.get('reliability') == 'best_effort'
                   else ReliabilityPolicy.RELIABLE)
    latched = base.get('durability') == 'transient_local'
    durability = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
    depth = int(base.get('depth') or 0)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                     depth=max(depth, 1) if latched else max(depth, 1000),
                     reliability=reliability, durability=durability)
    if base.get('liveliness') == 'manual_by_topic':
        qos.liveliness = LivelinessPolicy.MANUAL_BY_TOPIC
    for field in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        ns = _ns(base.get(field))
        if 0 < ns < DURATION_INFINITE_NS:
            setattr(qos, field, Duration(nanoseconds=ns))
    return qos, warning


def _message_class(type_name):
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def play(path, topics=None, rate=1.0, clock_hz=None, delay=0.0, wait_for_subscribers=0.0,
         out=print):
    """Republish a bag; return the number of messages published.

    Parameters
    ----------
    path : str
        Bag directory or ``.mcap`` file.
    topics : list of str, optional
        Only these topics (default all).
    rate : float > 0, optional
        Playback speed factor (2.0 = twice as fast).
    clock_hz : float > 0, optional
        Publish ``/clock`` (bag time) at this rate.
    delay : float >= 0, optional
        Seconds to wait after creating the publishers (for discovery), as ``ros2 bag play
        --delay``.
    wait_for_subscribers : float >= 0, optional
        Wait up to this many seconds until every publisher has a matched subscription.
    out : callable, optional
        Progress printer.

    Raises
    ------
    BagError
        Unreadable bag, unknown topic, no type importable (one line).

    """
    if not rate > 0.0:
        raise ValueError(f'rate must be > 0, got {rate}')
    bag = open_bag(path)
    selected = list(bag.topics) if not topics else list(topics)
    unknown = [t for t in selected if t not in bag.topics]
    if unknown:
        raise BagError(f'{bag.path}: no topic {", ".join(unknown)} in the bag '
                       f'(it has {", ".join(bag.topics) or "none"})')
    if clock_hz and '/clock' in selected:
        selected.remove('/clock')
        out('note: --clock given: the recorded /clock is not replayed')
    stop = []

    def on_signal(signum, frame):
        stop.append(signum)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    sent = 0
    try:
        node = rclpy.create_node('dob_bag_player')
        pubs = {}
        for name in selected:
            info = bag.topics[name]
            try:
                cls = _message_class(info.type)
            except (ImportError, AttributeError, ValueError):
                out(f'warning: {name}: type {info.type} not installed; not replayed')
                continue
            qos, warning = qos_profile(info.qos, name)
            if warning:
                out(f'warning: {warning}')
            pubs[name] = node.create_publisher(cls, name, qos)
        if not pubs:
            raise BagError(f'{bag.path}: no topic to replay')
        clock_pub = node.create_publisher(Clock, '/clock', 10) if clock_hz else None
        if delay > 0.0:
            time.sleep(delay)
        if wait_for_subscribers > 0.0:
            deadline = time.monotonic() + wait_for_subscribers
            while (any(p.get_subscription_count() == 0 for p in pubs.values())
                   and time.monotonic() < deadline and not stop):
                time.sleep(0.01)
            lonely = [n for n, p in pubs.items() if p.get_subscription_count() == 0]
            if lonely:
                out(f'warning: no subscriber after {wait_for_subscribers} s on '
                    + ', '.join(lonely))
        total = sum(bag.topics[n].count for n in pubs)
        out(f'playing {total} messages of {len(pubs)} topics from {bag.path} '
            f'({bag.duration_ns / 1e9:.3f} s at rate {rate:g})')
        t_bag0 = None
        start = time.perf_counter()
        clock_period = 1.0 / clock_hz if clock_hz else None
        next_clock = start
        for topic, log_time, _, data in bag.messages(topics=list(pubs)):
            if t_bag0 is None:
                t_bag0 = log_time
            due = start + (log_time - t_bag0) / 1e9 / rate
            while not stop:
                now = time.perf_counter()
                if clock_pub is not None and now >= next_clock:
                    ns = t_bag0 + int((now - start) * rate * 1e9)
                    msg = Clock()
                    msg.clock.sec, msg.clock.nanosec = divmod(ns, 10**9)
                    clock_pub.publish(msg)
                    next_clock += clock_period
                    continue
                wake = min(due, next_clock) if clock_pub is not None else due
                if now >= due:
                    break
                time.sleep(max(0.0, min(wake - now, 0.05)))
            if stop:
                break
            pubs[topic].publish(bytes(data))
            sent += 1
        for pub in pubs.values():
            if pub.qos_profile.reliability.name == 'RELIABLE':
                pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
        out(f'published {sent} of {total} messages' + (' (stopped)' if stop else ''))
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return sent
