"""open_bag(path).columns(topic, fields): numpy columns equal to what was published.

Messages are serialised by rclpy (whose padding bytes are not zeroed) and read back through
the layout path and, with it switched off, message by message with rosbags' decoder.
"""

import math

import numpy as np
import pytest

from dob_tools.bag import columns as C
from dob_tools.bag.reader import BagError, open_bag
from dob_tools.bag.writer import BagWriter, qos_dict

pytest.importorskip('dob_msgs.msg')
TOPIC = '/dob_controller/controller_state'
TYPE = 'dob_msgs/msg/ControllerState'
T0 = 1_700_000_000_000_000_000
FIELDS = ['header.stamp', 'header.stamp.nanosec', 'active_profile', 'dob_enabled',
          'joints.name', 'joints.position', 'joints.motor_position', 'states_refused',
          'staged_filters']


def _state(k):
    """Return message k: profile swap at 40, a staged filter from 50, wrist from 70, refusal 90."""
    from dob_msgs.msg import ControllerState, JointControlState
    from rclpy.serialization import serialize_message
    msg = ControllerState()
    ns = T0 + k * 1_000_000
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.active_profile = 'binomial' if k < 40 else 'optimal'
    msg.dob_enabled = bool(k % 3)
    msg.compute_time = 1e-6 * k
    names = ['shoulder', 'elbow'] + (['wrist'] if k >= 70 else [])
    msg.joints = [JointControlState(name=n, position=0.25 * k + i,
                                    motor_position=math.nan if k % 7 == 0 else -float(k),
                                    saturated=(k + i) % 2 == 0)
                  for i, n in enumerate(names)]
    msg.states_refused = 3 * k
    msg.last_refusal = 'stale stamp' * (k // 90)
    msg.staged_filters = ['elbow'] * (k // 50)
    return serialize_message(msg)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = str(tmp_path_factory.mktemp('cols') / 'run')
    writer = BagWriter(path)
    writer.add_topic(TOPIC, TYPE, [qos_dict(depth=10)])
    for k in range(100):
        writer.write(TOPIC, _state(k), T0 + k * 1_000_000)
    writer.close()
    return path


def test_columns_hold_what_was_published(bag):
    cols = open_bag(bag).columns(TOPIC, FIELDS)
    k = np.arange(100)
    np.testing.assert_array_equal(cols['header.stamp'], T0 + k * 1_000_000)
    np.testing.assert_array_equal(cols['header.stamp.nanosec'], (T0 + k * 1_000_000) % 10**9)
    assert list(cols['active_profile']) == ['binomial'] * 40 + ['optimal'] * 60
    np.testing.assert_array_equal(cols['dob_enabled'], k % 3 != 0)
    np.testing.assert_array_equal(cols['states_refused'], 3 * k)
    assert cols['joints.name'].shape == (100, 3)
    assert list(cols['joints.name'][0]) == ['shoulder', 'elbow', '']       # padded
    assert list(cols['joints.name'][99]) == ['shoulder', 'elbow', 'wrist']
    assert cols['staged_filters'].tolist() == [['']] * 50 + [['elbow']] * 50     # [] padded
    pos = cols['joints.position']
    np.testing.assert_array_equal(pos[:, 0], 0.25 * k)
    np.testing.assert_array_equal(pos[:, 1], 0.25 * k + 1)
    np.testing.assert_array_equal(pos[:, 2], np.where(k >= 70, 0.25 * k + 2, np.nan))
    motor = cols['joints.motor_position'][:, 0]
    np.testing.assert_array_equal(motor, np.where(k % 7 == 0, np.nan, -k.astype(float)))


def test_layouts_give_what_rosbags_gives_one_by_one(bag, monkeypatch):
    located = []
    layout = C._layout
    monkeypatch.setattr(C, '_layout', lambda *a: located.append(layout(*a)) or located[-1])
    fast = open_bag(bag).columns(TOPIC, FIELDS)
    # one layout per profile, staged list, joint list and refusal text; each located by rosbags
    assert len(located) == 5 and all(got is not None for got in located)
    monkeypatch.setattr(C, 'MAX_LAYOUTS', 0)
    slow = open_bag(bag).columns(TOPIC, FIELDS)
    for f in FIELDS:
        assert fast[f].dtype == slow[f].dtype, f
        np.testing.assert_array_equal(fast[f], slow[f])


def test_by_name_follows_the_names():
    names = np.array([['a', 'b', ''], ['b', 'c', 'a']], dtype=object)
    values = np.array([[1.0, 2.0, np.nan], [3.0, 4.0, 5.0]])
    got, present = C.by_name(names, values, ['a', 'c'])
    np.testing.assert_array_equal(got, [[1.0, np.nan], [5.0, 4.0]])
    np.testing.assert_array_equal(present, [[True, False], [True, True]])


@pytest.mark.parametrize('topic, fields, needle', [
    ('/nope', ['header.stamp'], 'no message on /nope'),
    (TOPIC, ['joints.effort'], "no field 'effort'"),
    (TOPIC, ['header'], 'not a value'),
    (TOPIC, ['joints.saturated'], 'length differs between messages'),     # no NaN to pad
])
def test_bad_requests_are_one_line(bag, topic, fields, needle):
    with pytest.raises(BagError, match=needle) as err:
        open_bag(bag).columns(topic, fields)
    assert str(bag) in str(err.value) and '\n' not in str(err.value)
