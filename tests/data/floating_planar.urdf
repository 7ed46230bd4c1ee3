<?xml version="1.0"?>
<robot name="odd_joints">
  <link name="world_anchor"/>
  <link name="body"><inertial><origin xyz="0.1 0 0"/><mass value="2"/></inertial></link>
  <link name="puck"><inertial><mass value="1"/></inertial></link>
  <link name="leg"/>
  <joint name="float" type="floating">
    <parent link="world_anchor"/><child link="body"/>
    <origin xyz="0 0 1"/>
  </joint>
  <joint name="slide_plane" type="planar">
    <parent link="body"/><child link="puck"/>
    <origin xyz="0.2 0 0" rpy="0 0.3 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="hip" type="revolute">
    <parent link="body"/><child link="leg"/>
    <origin xyz="0 0 -0.1"/>
    <axis xyz="1 0 0"/>
    <limit effort="1" velocity="1"/>
    <dynamics damping="0.1"/>
  </joint>
</robot>
