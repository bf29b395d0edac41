# dob_tools/bag/__init__.py - rosbag2-compatible MCAP bags without rosbag2 (ROS-free).
"""Write, read, check and recover rosbag2-compatible MCAP bags (``ros2msg`` schemas, metadata).

Nothing here imports rclpy at import time: :mod:`dob_tools.bag.recorder` feeds the writer
serialized CDR bytes; :mod:`dob_tools.bag.play` and :func:`~dob_tools.bag.readiness.
wait_recorder_ready` import rclpy only when called.

- :mod:`~dob_tools.bag.writer` / :mod:`~dob_tools.bag.schema`: the bag format;
- :mod:`~dob_tools.bag.reader`: open any rosbag2 bag (``mcap`` / ``rosbags`` libraries), and
  ``open_bag(path).columns(topic, fields)``: a topic's fields as numpy columns
  (:mod:`~dob_tools.bag.columns`);
- :mod:`~dob_tools.bag.loss`: the recorder's loss report, stamp gaps, :func:`require_no_loss`;
- :mod:`~dob_tools.bag.recover`: make a killed recording complete, never destroying data;
- :mod:`~dob_tools.bag.readiness`: wait until a recorder matched every publisher;
- :mod:`~dob_tools.bag.cli`: ``dob_bag info | play | recover``.
"""

from dob_tools.bag.loss import BagLossError, read_loss, require_no_loss, stamp_gaps
from dob_tools.bag.reader import BagError, open_bag
from dob_tools.bag.recover import recover_bag
from dob_tools.bag.schema import message_definition, MessageNotFoundError, msg_dependencies
from dob_tools.bag.writer import BagWriter, qos_dict

__all__ = ['BagError', 'BagLossError', 'BagWriter', 'MessageNotFoundError',
           'message_definition', 'msg_dependencies', 'open_bag', 'qos_dict', 'read_loss',
           'recover_bag', 'require_no_loss', 'stamp_gaps']
