"""The physics and the control laws: numpy and Pinocchio only, no ROS, no files."""
