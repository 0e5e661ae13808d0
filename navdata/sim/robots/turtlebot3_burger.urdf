<?xml version="1.0"?>
<!-- TurtleBot3 Burger for navdata's pybullet backend, written for this project from the
     published ROBOTIS dimensions (turtlebot3_description/urdf/turtlebot3_burger.urdf):
     wheel radius 0.033 m, wheel separation 0.160 m, base about 0.14 x 0.14 m, one rear
     caster, LDS lidar about 0.18 m above the ground, about 1 kg in all. No meshes.

     Frames: base_link sits on the wheel axle (the unicycle centre of navdata's kinematic
     model), x forward, z up, at the wheel radius above the ground.
     Collision: the base is a cylinder of radius 0.105 m (navdata's RobotConfig.radius, the
     Burger's footprint radius), so that both backends collide with the same disc; the
     published 0.14 x 0.14 m box is the visual. The lidar link has no collision shape, so
     rays cast from its centre never hit the robot itself. -->
<robot name="turtlebot3_burger">
  <material name="dark"><color rgba="0.3 0.3 0.3 1.0"/></material>
  <material name="light"><color rgba="0.8 0.8 0.8 1.0"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="-0.032 0 0.070" rpy="0 0 0"/>
      <geometry><box size="0.140 0.140 0.143"/></geometry>
      <material name="light"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.047" rpy="0 0 0"/>
      <geometry><cylinder radius="0.105" length="0.120"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.032 0 0.060" rpy="0 0 0"/>
      <mass value="0.825"/>
      <inertia ixx="2.2e-3" ixy="0" ixz="0" iyy="2.2e-3" iyz="0" izz="2.0e-3"/>
    </inertial>
  </link>

  <link name="wheel_left_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <!-- a sphere of the wheel radius: one contact point, so turning does not scrub
           the 18 mm wide tread across the ground (the measured ω stays within a few %) -->
      <geometry><sphere radius="0.033"/></geometry>
    </collision>
    <inertial>
      <mass value="0.0285"/>
      <inertia ixx="1.1e-5" ixy="0" ixz="0" iyy="1.1e-5" iyz="0" izz="2.0e-5"/>
    </inertial>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0 0.080 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="wheel_right_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <!-- a sphere of the wheel radius: one contact point, so turning does not scrub
           the 18 mm wide tread across the ground (the measured ω stays within a few %) -->
      <geometry><sphere radius="0.033"/></geometry>
    </collision>
    <inertial>
      <mass value="0.0285"/>
      <inertia ixx="1.1e-5" ixy="0" ixz="0" iyy="1.1e-5" iyz="0" izz="2.0e-5"/>
    </inertial>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0 -0.080 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="caster_back_link">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.010"/></geometry>
    </collision>
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="2e-7" ixy="0" ixz="0" iyy="2e-7" iyz="0" izz="2e-7"/>
    </inertial>
  </link>
  <joint name="caster_back_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_back_link"/>
    <origin xyz="-0.081 0 -0.023" rpy="0 0 0"/>
  </joint>

  <link name="base_scan">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.040"/></geometry>
      <material name="dark"/>
    </visual>
    <inertial>
      <mass value="0.114"/>
      <inertia ixx="4.4e-5" ixy="0" ixz="0" iyy="4.4e-5" iyz="0" izz="7.0e-5"/>
    </inertial>
  </link>
  <joint name="scan_joint" type="fixed">
    <parent link="base_link"/>
    <child link="base_scan"/>
    <!-- 0.147 m above the axle = 0.180 m above the ground -->
    <origin xyz="0 0 0.147" rpy="0 0 0"/>
  </joint>
</robot>
