<?xml version="1.0"?>
<!-- Error case: an unexpanded xacro file saved as .urdf. -->
<robot name="err_xacro" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="len" value="0.1"/>
  <link name="base"/><link name="a"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="a"/>
    <origin xyz="0 0 ${len}"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
