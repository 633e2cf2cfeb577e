<?xml version="1.0"?>
<!-- Error case: no xacro namespace and no xacro element, but a ${...} expression left in an
     attribute (a half-expanded file). -->
<robot name="err_xacro_expression">
  <link name="base"/><link name="a"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="a"/>
    <origin xyz="0 0 ${shoulder_height}"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
