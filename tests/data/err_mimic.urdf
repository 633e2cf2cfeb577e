<?xml version="1.0"?>
<!-- Error case: a mimic joint on the serial path. -->
<robot name="err_mimic">
  <link name="base"/><link name="a"/><link name="b"/>
  <joint name="leader" type="revolute">
    <parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="follower" type="revolute">
    <parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="leader" multiplier="-1"/>
  </joint>
</robot>
