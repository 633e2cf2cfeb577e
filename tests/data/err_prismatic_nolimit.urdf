<?xml version="1.0"?>
<!-- Error case: a prismatic joint without lower/upper limits. -->
<robot name="err_prismatic_nolimit">
  <link name="base"/><link name="a"/><link name="b"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="endless_slide" type="prismatic">
    <parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.1"/><axis xyz="1 0 0"/>
    <limit effort="1" velocity="1"/>
  </joint>
</robot>
