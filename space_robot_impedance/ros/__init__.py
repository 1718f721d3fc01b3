"""The ROS 2 side (imports rclpy): QoS, message conversions, parameter glue, the node
``main()``, and the nodes ``impedance_controller`` and ``bag_recorder``."""
