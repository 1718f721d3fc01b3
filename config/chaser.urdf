<?xml version="1.0"?>
<!-- Chaser of Abiko et al., Table I: 140 kg base, diag(18, 20, 22) kg m^2; seven 3.3 kg links,
     0.0056 kg m^2 isotropic about each link centre of mass. Geometry (the paper gives none):
     a 1 m cube base, an S-R-S (yaw-pitch-roll-pitch-roll-pitch-roll) arm on its top face,
     shoulder-elbow 0.66225 m and elbow-wrist 0.46225 m (the DEOS main link lengths).
     See README "Robot model". -->
<robot name="chaser">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="140.0"/>
      <inertia ixx="18.0" ixy="0" ixz="0" iyy="20.0" iyz="0" izz="22.0"/>
    </inertial>
    <visual><geometry><box size="1.0 1.0 1.0"/></geometry></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.30 0 0.55" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" velocity="1.0" effort="170.0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.05" length="0.100"/></geometry></visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09" upper="2.09" velocity="1.0" effort="170.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.165" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual><origin xyz="0 0 0.165"/><geometry><cylinder radius="0.05" length="0.330"/></geometry></visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.33" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" velocity="1.0" effort="100.0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.166" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual><origin xyz="0 0 0.166"/><geometry><cylinder radius="0.05" length="0.332"/></geometry></visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.33225" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09" upper="2.09" velocity="1.0" effort="100.0"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.115" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual><origin xyz="0 0 0.115"/><geometry><cylinder radius="0.05" length="0.230"/></geometry></visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.23" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" velocity="1.0" effort="50.0"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.116" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual><origin xyz="0 0 0.116"/><geometry><cylinder radius="0.05" length="0.232"/></geometry></visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.23225" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09" upper="2.09" velocity="1.0" effort="50.0"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.05" length="0.100"/></geometry></visual>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" velocity="1.0" effort="50.0"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.05" length="0.100"/></geometry></visual>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="link7"/>
    <child link="ee"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <link name="ee"/>
</robot>
