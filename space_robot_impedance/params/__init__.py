"""Parameter tables of the nodes, their validation, and the scenario files (ROS-free)."""
