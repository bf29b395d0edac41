# dob_tools/bag/readiness.py - wait until a recorder holds every publisher of its topics.
"""Readiness of a running recorder, from the ROS graph and the recorder's ``~/status``.

An experiment must not start its loop before the recorder has matched every publisher of every
topic it records, or the first messages are lost (they are published before the recorder's
subscription exists or before it matched the new publisher). :func:`wait_recorder_ready` asks the
ROS graph how many publishers each topic has and compares with the matched-publisher counts the
recorder publishes in :class:`dob_msgs.msg.RecorderStatus` - no log parsing.

Importing this module does not import rclpy (it is imported inside the function), so the
ROS-free :mod:`dob_tools.bag` package stays usable without ROS.
"""

import time

__all__ = ['DEFAULT_RECORDER', 'missing_topics', 'wait_recorder_ready']

DEFAULT_RECORDER = '/dob_recorder'     # the node name of dob_tools' recorder_node


def _normalize(name):
    return name if name.startswith('/') else '/' + name


def missing_topics(graph_publishers, status):
    """Return the topics that are not ready, each with the reason (pure function).

    Parameters
    ----------
    graph_publishers : dict
        ``{topic: publishers the ROS graph lists}``.
    status : dob_msgs.msg.RecorderStatus or None
        The recorder's latest status (None: none received yet).

    Returns
    -------
    list of str
        ``'<topic> (<reason>)'`` for each topic not ready, in the order of ``graph_publishers``.

    """
    matched = {}
    if status is not None:
        matched = {t.name: t.matched_publishers for t in status.topics}
    out = []
    for topic, n_graph in graph_publishers.items():
        if n_graph < 1:
            out.append(f'{topic} (no publisher in the ROS graph)')
        elif status is None:
            out.append(f'{topic} (no recorder status yet)')
        elif topic not in matched:
            out.append(f'{topic} (not recorded yet, {n_graph} publisher(s) in the graph)')
        elif matched[topic] < n_graph:
            out.append(f'{topic} (recorder matched {matched[topic]} of {n_graph} publishers)')
    return out


def wait_recorder_ready(node, topics, timeout_s, recorder=DEFAULT_RECORDER):
    """Return once the recorder has matched every publisher of every topic in ``topics``.

    Ready means, for every topic: the ROS graph lists at least one publisher
    (``node.get_publishers_info_by_topic``) and the recorder's latest ``<recorder>/status``
    (:class:`dob_msgs.msg.RecorderStatus`, transient local) reports at least as many matched
    publishers for it as the graph lists. Start the loop's publishers (sim, controller, ...)
    first, then call this, then start the loop: every message they publish afterwards reaches
    the bag.

    Parameters
    ----------
    node : rclpy.node.Node
        Any node of the caller. It need not be spun: the function creates a subscription to the
        status on it, takes messages from it directly (and also accepts them from the caller's
        executor if the node is being spun elsewhere), and destroys it before returning.
    topics : iterable of str
        Topics that must be ready (``'joint_states'`` is read as ``'/joint_states'``).
    timeout_s : float
        Give up after this many seconds.
    recorder : str, optional
        Fully qualified node name of the recorder (default ``'/dob_recorder'``, the name of
        ``dob_tools recorder_node`` unless remapped with ``-r __node:=...``).

    Raises
    ------
    TimeoutError
        With a one-line reason naming every missing topic, e.g.
        ``recorder /dob_recorder not ready after 10.0 s: /clock (recorder matched 0 of 1
        publishers)``.

    Notes
    -----
    The graph can list a publisher a moment before the recorder's DDS reader matched it; the
    status is republished on every matched-count change, so the wait ends within one discovery
    round trip of the last match.

    """
    from dob_msgs.msg import RecorderStatus
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    topics = [_normalize(t) for t in topics]
    status_topic = _normalize(recorder).rstrip('/') + '/status'
    latest = []

    def keep(msg):
        latest[:] = [msg]

    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sub = node.create_subscription(RecorderStatus, status_topic, keep, qos)
    deadline = time.monotonic() + float(timeout_s)
    try:
        while True:
            while True:         # take directly: works whether or not the node is spun
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, False)
                if taken is None:
                    break
                keep(taken[0])
            graph = {t: len(node.get_publishers_info_by_topic(t)) for t in topics}
            missing = missing_topics(graph, latest[0] if latest else None)
            if not missing:
                return
            if time.monotonic() >= deadline:
                raise TimeoutError(f'recorder {recorder} not ready after {timeout_s} s: '
                                   + ', '.join(missing))
            time.sleep(0.02)
    finally:
        node.destroy_subscription(sub)
