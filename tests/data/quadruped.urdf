<?xml version="1.0"?>
<robot name="quad">
  <link name="trunk"><inertial><mass value="5"/></inertial></link>
  <link name="fl_thigh"/><link name="fl_calf"/>
  <link name="hr_thigh"/><link name="hr_calf"/>
  <joint name="fl_hip" type="continuous"><parent link="trunk"/><child link="fl_thigh"/>
    <origin xyz="0.2 0.1 0"/><axis xyz="0 1 0"/></joint>
  <joint name="fl_knee" type="continuous"><parent link="fl_thigh"/><child link="fl_calf"/>
    <origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/></joint>
  <joint name="hr_hip" type="continuous"><parent link="trunk"/><child link="hr_thigh"/>
    <origin xyz="-0.2 -0.1 0"/><axis xyz="0 1 0"/></joint>
  <joint name="hr_knee" type="continuous"><parent link="hr_thigh"/><child link="hr_calf"/>
    <origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/></joint>
</robot>
