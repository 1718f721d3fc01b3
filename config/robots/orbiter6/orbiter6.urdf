<?xml version="1.0"?>
<!-- orbiter6: an example second chaser for "Your own arm" (docs/own_arm.md). A 180 kg bus,
     diag(25, 30, 28) kg m^2, with a six-joint arm (pan, lift, elbow, and a roll-pitch-roll
     wrist) on its top face: no redundancy, other joint, base and tool frame names than the
     package's chaser. Floating root: the bus; serial revolute chain to tool0. -->
<robot name="orbiter6">
  <link name="bus">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="180.0"/>
      <inertia ixx="25.0" ixy="0" ixz="0" iyy="30.0" iyz="0" izz="28.0"/>
    </inertial>
    <visual><geometry><box size="1.2 1.0 1.0"/></geometry></visual>
  </link>
  <joint name="shoulder_pan" type="revolute">
    <parent link="bus"/>
    <child link="shoulder_link"/>
    <origin xyz="0.25 0.1 0.5" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="1.0" effort="150.0"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/>
    </inertial>
    <visual><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.045" length="0.12"/></geometry></visual>
  </link>
  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="1.0" effort="150.0"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/>
    </inertial>
    <visual><origin xyz="0 0 0.3"/><geometry><cylinder radius="0.045" length="0.6"/></geometry></visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 0.60" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" velocity="1.0" effort="90.0"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0075" ixy="0" ixz="0" iyy="0.0075" iyz="0" izz="0.00375"/>
    </inertial>
    <visual><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.045" length="0.5"/></geometry></visual>
  </link>
  <joint name="wrist_1" type="revolute">
    <parent link="forearm"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.50" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="1.0" effort="30.0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.00375" iyz="0" izz="0.001875"/>
    </inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.045" length="0.08"/></geometry></visual>
  </link>
  <joint name="wrist_2" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="1.0" effort="30.0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.00375" iyz="0" izz="0.001875"/>
    </inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.045" length="0.08"/></geometry></visual>
  </link>
  <joint name="wrist_3" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="1.0" effort="30.0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.00125"/>
    </inertial>
    <visual><origin xyz="0 0 0.03"/><geometry><cylinder radius="0.045" length="0.06"/></geometry></visual>
  </link>
  <joint name="flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
