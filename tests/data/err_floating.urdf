<?xml version="1.0"?>
<!-- Error case: a floating joint (6 DOF) between the world and the arm. -->
<robot name="err_floating">
  <link name="world"/><link name="base"/><link name="a"/>
  <joint name="free_flyer" type="floating">
    <parent link="world"/><child link="base"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
