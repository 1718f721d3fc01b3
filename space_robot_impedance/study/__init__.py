"""Plant and controller together, without ROS: the in-process closed loop, the stability
report, reading recorded bags, and the paper's figures."""
