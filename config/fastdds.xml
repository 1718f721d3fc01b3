<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the package's nodes (run_scenarios and scenario.launch.py set
  FASTRTPS_DEFAULT_PROFILES_FILE to it unless one is set already). ROS sets the QoS it
  knows (reliability, durability, history, depth); this sets what it does not.

  heartbeatPeriod: a reliable writer announces what it has sent every 0.1 s instead of
  Fast DDS's default 3 s, and a reader that lost samples in transport (a full queue on a
  loaded machine) asks for them again at the next announcement. A recorder stopped at the
  end of a run then has everything within a few tenths of a second (bag_recorder's
  drain_time), and any reader of the package's topics that lost a sample (the controller,
  ros2 bag record) is sent it again within 0.1 s instead of up to 3 s.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="space_robot_impedance_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
