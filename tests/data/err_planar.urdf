<?xml version="1.0"?>
<!-- Error case: a planar joint (2 DOF) on the path. -->
<robot name="err_planar">
  <link name="base"/><link name="cart"/><link name="a"/>
  <joint name="table_xy" type="planar">
    <parent link="base"/><child link="cart"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="cart"/><child link="a"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
