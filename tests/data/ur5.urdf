<?xml version="1.0"?>
<!-- UR5, written by hand for rmms from the published ROS-Industrial ur_description layout
     (ur5.urdf.xacro: shoulder and elbow offsets along y, pi/2 pitches at the shoulder and wrist 1).
     Published DH: d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823.
     Meshes are referenced as in ur_description; rmms ignores them. -->
<robot name="ur5">
  <link name="world"/>
  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="base_link">
    <visual>
      <geometry><mesh filename="package://ur_description/meshes/ur5/visual/base.dae"/></geometry>
    </visual>
    <inertial>
      <mass value="4.0"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <inertia ixx="0.00443333156" ixy="0.0" ixz="0.0" iyy="0.00443333156" iyz="0.0" izz="0.0072"/>
    </inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.089159" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="shoulder_link">
    <visual>
      <geometry><mesh filename="package://ur_description/meshes/ur5/visual/shoulder.dae"/></geometry>
    </visual>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0.0 0.13585 0.0" rpy="0.0 1.5707963267948966 0.0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.15"/>
  </joint>
  <link name="upper_arm_link">
    <visual>
      <geometry><mesh filename="package://ur_description/meshes/ur5/visual/upperarm.dae"/></geometry>
    </visual>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0.0 -0.1197 0.425" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.15"/>
  </joint>
  <link name="forearm_link">
    <visual>
      <geometry><mesh filename="package://ur_description/meshes/ur5/visual/forearm.dae"/></geometry>
    </visual>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0.0 0.0 0.39225" rpy="0.0 1.5707963267948966 0.0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.2"/>
  </joint>
  <link name="wrist_1_link">
    <visual>
      <geometry><mesh filename="package://ur_description/meshes/ur5/visual/wrist1.dae"/></geometry>
    </visual>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0.0 0.093 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.2"/>
  </joint>
  <link name="wrist_2_link">
    <visual>
      <geometry><mesh filename="package://ur_description/meshes/ur5/visual/wrist2.dae"/></geometry>
    </visual>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0.0 0.0 0.09465" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.2"/>
  </joint>
  <link name="wrist_3_link">
    <visual>
      <geometry><mesh filename="package://ur_description/meshes/ur5/visual/wrist3.dae"/></geometry>
    </visual>
  </link>
  <joint name="ee_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="ee_link"/>
    <origin xyz="0.0 0.0823 0.0" rpy="0.0 0.0 1.5707963267948966"/>
  </joint>
  <link name="ee_link"/>

  <!-- ROS-Industrial frames: 'base' (REP-103 base frame, turned by pi about z) and 'tool0' (flange, z out). -->
  <joint name="base_link-base_fixed_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 -3.141592653589793"/>
    <parent link="base_link"/>
    <child link="base"/>
  </joint>
  <link name="base"/>
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <origin xyz="0 0.0823 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
  </joint>
  <link name="tool0"/>
</robot>
