"""Signals of an experiment: references, disturbances and excitation (ROS-free)."""
