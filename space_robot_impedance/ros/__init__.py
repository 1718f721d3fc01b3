"""ROS 2 glue shared by the nodes: parameter tables and message conversions (imports rclpy)."""
