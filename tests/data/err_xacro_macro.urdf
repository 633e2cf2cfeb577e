<?xml version="1.0"?>
<!-- Error case: a xacro macro definition (nothing else of xacro) in a file saved as .urdf. -->
<robot name="err_xacro_macro" xmlns:xacro="http://ros.org/wiki/xacro">
  <link name="base"/><link name="a"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="a"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <xacro:macro name="wrist" params="prefix">
    <link name="${prefix}wrist"/>
  </xacro:macro>
</robot>
