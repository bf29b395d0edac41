"""Shared machinery of the workspace's nodes: parameter tables and the node runner.

- :mod:`dob_common.params` - declarative parameter tables (declaration, validation, README);
- :mod:`dob_common.spinning` - one way to start and stop every executable (signals, refusals).

Nothing here imports rclpy at import time.
"""
