"""The flexible-joint arm of eq. (19) and the joint model of eq. (20) (ROS-free)."""
