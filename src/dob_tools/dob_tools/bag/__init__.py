# dob_tools/bag/__init__.py - rosbag2-compatible MCAP bags without rosbag2 (ROS-free).
"""Write and recover rosbag2-compatible MCAP bags (``ros2msg`` schemas, ``metadata.yaml``).

Nothing here imports rclpy: :mod:`dob_tools.recorder_node` feeds it serialized CDR bytes.
"""

from dob_tools.bag.recover import recover_bag
from dob_tools.bag.schema import message_definition, MessageNotFoundError, msg_dependencies
from dob_tools.bag.writer import BagWriter, qos_dict

__all__ = ['BagWriter', 'MessageNotFoundError', 'message_definition', 'msg_dependencies',
           'qos_dict', 'recover_bag']
