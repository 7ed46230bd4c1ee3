<?xml version="1.0"?>
<robot name="bad">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l1"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 nan"/>
    <axis xyz="0 0"/>
    <limit lower="1" upper="-1"/>
  </joint>
  <joint name="j2" type="screw">
    <parent link="l1"/><child link="l2"/>
  </joint>
  <joint name="j3" type="fixed">
    <parent link="ghost"/><child link="l2"/>
  </joint>
</robot>
