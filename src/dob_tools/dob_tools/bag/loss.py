# dob_tools/bag/loss.py - what a bag says about lost messages, for the analysis (ROS-free).
"""Read the loss report a dob_tools recorder leaves in a bag, and find gaps in header stamps.

The recorder (:mod:`dob_tools.bag.recorder`) writes into ``metadata.yaml`` ``custom_data``
(and, at close, into the MCAP file's ``rosbag2`` metadata record):

- ``dob_recorder.loss``: JSON ``{topic: {"lost": n, "dds": n, "sequence": n, "queue": n}}``
  (``dds``: DDS sample-lost events; ``sequence``: gaps in the publisher's sequence numbers while
  one publisher was matched; ``queue``: dropped because the writer fell behind;
  ``lost = max(dds, sequence) + queue``);
- ``dob_recorder.complete``: ``"true"`` once the bag was closed normally (``"false"`` while
  recording, after a write error, and in a bag recovered after a kill - its tail is missing);
- ``dob_recorder.loss_detection``: the detectors used;
- ``dob_recorder.recovered``: set by :func:`dob_tools.bag.recover.recover_bag`.

:func:`require_no_loss` is what an analysis calls before computing metrics: it raises
:class:`BagLossError` (one line) when a topic it needs has lost messages, when the bag is not
complete, or when nothing is known about loss (a bag from another recorder) unless allowed.
:func:`stamp_gaps` is the independent check for periodic topics: gaps in ``header.stamp``
(or ``Clock.clock``) against the expected period, read with :meth:`Bag.columns
<dob_tools.bag.reader.Bag.columns>`.
"""

import json

import numpy as np

from dob_tools.bag.reader import open_bag

__all__ = ['BagLossError', 'COMPLETE_KEY', 'LOSS_KEY', 'LossReport', 'read_loss',
           'require_no_loss', 'stamp_gaps']

LOSS_KEY = 'dob_recorder.loss'
COMPLETE_KEY = 'dob_recorder.complete'
DETECTION_KEY = 'dob_recorder.loss_detection'
RECOVERED_KEY = 'dob_recorder.recovered'


class BagLossError(ValueError):
    """The bag cannot be trusted for metrics (loss, incomplete, unknown): one line."""


class LossReport:
    """Loss report of a bag.

    Attributes
    ----------
    known : bool
        True if the bag carries a dob_tools loss report.
    complete : bool or None
        True if the recorder closed the bag normally; None if unknown.
    topics : dict
        ``{topic: {'lost': n, 'dds': n, 'sequence': n, 'queue': n}}`` (empty if unknown).
    detection : str
        Detectors used (``''`` if unknown).
    recovered : str
        What a recovery kept (``''`` if the bag was not recovered).

    """

    def __init__(self, known, complete, topics, detection='', recovered=''):
        self.known = known
        self.complete = complete
        self.topics = topics
        self.detection = detection
        self.recovered = recovered

    @property
    def total(self):
        """Return the sum of lost messages over all topics (0 if unknown)."""
        return sum(int(v.get('lost', 0)) for v in self.topics.values())

    def lost(self, topic):
        """Return the lost count of ``topic`` (0 if unknown or not listed)."""
        return int(self.topics.get(topic, {}).get('lost', 0))


def _report(custom, where):
    if LOSS_KEY not in custom:
        return LossReport(False, None, {})
    try:
        topics = json.loads(custom[LOSS_KEY])
        if not isinstance(topics, dict):
            raise ValueError('not a mapping')
    except ValueError as err:
        raise BagLossError(f'{where}: custom_data {LOSS_KEY} unreadable ({err})') from None
    complete = str(custom.get(COMPLETE_KEY, '')).lower()
    return LossReport(True, {'true': True, 'false': False}.get(complete), topics,
                      str(custom.get(DETECTION_KEY, '')), str(custom.get(RECOVERED_KEY, '')))


def read_loss(bag):
    """Return the :class:`LossReport` of a bag (directory or ``.mcap`` file).

    Parameters
    ----------
    bag : str or dob_tools.bag.reader.Bag
        Path or an already opened bag.

    Raises
    ------
    dob_tools.bag.reader.BagError
        If the bag cannot be opened.

    """
    bag = open_bag(bag) if not hasattr(bag, 'custom_data') else bag
    return _report(bag.custom_data, bag.path)


def require_no_loss(bag, topics=None, allow_unknown=False, allow_incomplete=False):
    """Raise :class:`BagLossError` unless the bag is complete and lost nothing on ``topics``.

    Parameters
    ----------
    bag : str or Bag
        The bag.
    topics : iterable of str, optional
        Topics the metrics use (default every topic of the bag).
    allow_unknown : bool, optional
        Accept a bag without a dob_tools loss report (written by another recorder).
    allow_incomplete : bool, optional
        Accept a bag that was not closed normally (recovered after a kill, write error).

    Returns
    -------
    LossReport

    """
    bag = open_bag(bag) if not hasattr(bag, 'custom_data') else bag
    report = _report(bag.custom_data, bag.path)
    names = list(bag.topics) if topics is None else list(topics)
    if not report.known:
        if not allow_unknown:
            raise BagLossError(f'{bag.path}: no loss report (not recorded by dob_tools '
                               f'recorder_node): cannot tell whether messages were lost')
        return report
    if report.complete is not True and not allow_incomplete:
        why = f'recovered ({report.recovered})' if report.recovered else 'not closed normally'
        raise BagLossError(f'{bag.path}: bag incomplete, {why}: its tail is missing')
    lost = {t: report.lost(t) for t in names if report.lost(t)}
    if lost:
        raise BagLossError(f'{bag.path}: messages lost while recording: '
                           + ', '.join(f'{t} {n}' for t, n in lost.items()))
    return report


def stamp_gaps(bag, topic, period_ns, tolerance=0.5):
    """Return the gaps in a periodic topic's stamps: ``[(stamp_before_ns, missing), ...]``.

    A step between consecutive stamps larger than ``(1 + tolerance) * period_ns`` is a gap of
    ``round(step / period_ns) - 1`` messages. Repeated stamps (a re-offered state in lockstep)
    and steps back are not gaps. Stamps are simulated time where the publisher uses it, so
    pauses of the wall clock (lockstep waiting) are not gaps.

    Parameters
    ----------
    bag : str or Bag
        The bag.
    topic : str
        A topic whose type has ``header.stamp`` (or is ``rosgraph_msgs/msg/Clock``).
    period_ns : int
        Expected period of the stamps [ns].
    tolerance : float, optional
        Relative slack on the period (default 0.5).

    Raises
    ------
    BagLossError
        No such topic.
    dob_tools.bag.reader.BagError
        A type without ``header.stamp``, or a bag that cannot be read.

    """
    bag = open_bag(bag) if not hasattr(bag, 'custom_data') else bag
    if topic not in bag.topics:
        raise BagLossError(f'{bag.path}: no topic {topic}')
    if not bag.topics[topic].count:
        return []
    field = 'clock' if bag.topics[topic].type == 'rosgraph_msgs/msg/Clock' else 'header.stamp'
    ns = bag.columns(topic, [field])[field]
    last = np.maximum.accumulate(ns)[:-1]          # the latest stamp before each message
    step = ns[1:] - last
    return [(int(last[k]), int(round(int(step[k]) / period_ns)) - 1)
            for k in np.flatnonzero(step > (1.0 + tolerance) * period_ns)]
