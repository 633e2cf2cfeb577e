<?xml version="1.0"?>
<!-- Hand-written tree: a 3-joint arm whose last link carries a camera and a two-finger gripper
     (the second finger mimics the first). Only the path base_link -> palm is an arm. -->
<robot name="branching">
  <link name="base_link"/>
  <link name="a1"/>
  <link name="a2"/>
  <link name="palm"/>
  <link name="camera"/>
  <link name="finger_left"/>
  <link name="finger_right"/>

  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="a1"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="a1"/><child link="a2"/>
    <origin xyz="0 0 0.2" rpy="0 0.5 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="a2"/><child link="palm"/>
    <origin xyz="0 0 0.25"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="camera_mount" type="fixed">
    <parent link="a2"/><child link="camera"/>
    <origin xyz="0.05 0 0.1" rpy="0 -1.5707963267948966 0"/>
  </joint>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="palm"/><child link="finger_left"/>
    <origin xyz="0 0.02 0.05"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="1" velocity="0.1"/>
  </joint>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="palm"/><child link="finger_right"/>
    <origin xyz="0 -0.02 0.05"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="1" velocity="0.1"/>
    <mimic joint="finger_left_joint" multiplier="1" offset="0"/>
  </joint>
</robot>
