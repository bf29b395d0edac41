"""ROS-free core of the flexible two-link arm simulator (Yun & Su 2014, Sec. IV)."""
