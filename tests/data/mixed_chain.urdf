<?xml version="1.0"?>
<!-- Hand-written test arm for rmms import-urdf: a skewed revolute axis (not normalised), rpy origins,
     a prismatic joint along a non-axis-aligned unit vector, fixed joints in the middle of the chain,
     a continuous joint, and a mesh that must be ignored. -->
<robot name="mixed_chain">
  <link name="base">
    <visual><geometry><mesh filename="package://nowhere/meshes/base.stl"/></geometry></visual>
  </link>
  <link name="l1"/>
  <link name="l1_flange"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="l3_bracket"/>
  <link name="l3_plate"/>
  <link name="l4"/>
  <link name="l5"/>
  <link name="tool"/>

  <joint name="waist" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <origin xyz="0.01 -0.02 0.15" rpy="0 0 0.3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="1"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="l1"/>
    <child link="l1_flange"/>
    <origin xyz="0 0.03 0.05" rpy="0.2 -0.4 1.1"/>
  </joint>
  <joint name="skew" type="revolute">
    <parent link="l1_flange"/>
    <child link="l2"/>
    <origin xyz="0.05 0 0.1" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0.3 -0.5 0.8"/>
    <limit lower="-1.9" upper="2.1" effort="10" velocity="1"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="l2"/>
    <child link="l3"/>
    <origin xyz="0.2 0.01 -0.03" rpy="-0.7 0.25 0"/>
    <axis xyz="0.6 0 0.8"/>
    <limit lower="-0.05" upper="0.25" effort="100" velocity="0.2"/>
  </joint>
  <joint name="bracket" type="fixed">
    <parent link="l3"/>
    <child link="l3_bracket"/>
    <origin xyz="0 0 0.12" rpy="0 1.5707963267948966 0"/>
  </joint>
  <joint name="plate" type="fixed">
    <parent link="l3_bracket"/>
    <child link="l3_plate"/>
    <origin xyz="0.04 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="l3_plate"/>
    <child link="l4"/>
    <origin xyz="0 0.02 0.08" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0" upper="1.0" effort="10" velocity="1"/>
  </joint>
  <joint name="spin" type="continuous">
    <parent link="l4"/>
    <child link="l5"/>
    <origin xyz="0.15 0 0" rpy="0.1 0.2 0.3"/>
    <axis xyz="1 0 0"/>
    <limit effort="5" velocity="2"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="l5"/>
    <child link="tool"/>
    <origin xyz="0.06 0 0.01" rpy="0 0 -0.5"/>
  </joint>
</robot>
