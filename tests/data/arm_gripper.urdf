
<?xml version="1.0"?>
<!-- A 6-DOF arm with a two-jaw gripper and a wrist camera, for the end-effector rule. It starts
     with a blank line before the declaration on purpose (real files do; see test_io_urdf.py).
     The jaws are unnamed prismatic joints (no "finger" in their names): the jaw structure alone
     marks them as fingers. The hand has no tool frame of its own, only the camera's optical
     frame below it, so the importer adds a site at the hand. -->
<robot name="arm_gripper">
  <link name="base"/>
  <link name="link1"/> <link name="link2"/> <link name="link3"/>
  <link name="link4"/> <link name="link5"/> <link name="link6"/>
  <link name="hand">
    <visual><geometry><mesh filename="package://arm/hand.stl" scale="1 1 1 1"/></geometry></visual>
  </link>
  <link name="left_pad"/> <link name="right_pad"/>
  <link name="wrist_camera"/> <link name="wrist_camera_optical"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-2" upper="2"/></joint>
  <joint name="j3" type="revolute"><parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5"/></joint>
  <joint name="j4" type="revolute"><parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.35"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
  <joint name="j5" type="revolute"><parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-2" upper="2"/></joint>
  <joint name="j6" type="revolute"><parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.08"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
  <joint name="hand_mount" type="fixed"><parent link="link6"/><child link="hand"/>
    <origin xyz="0 0 0.05"/></joint>
  <joint name="left_slide" type="prismatic"><parent link="hand"/><child link="left_pad"/>
    <origin xyz="0 0.01 0.06"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04"/></joint>
  <joint name="right_slide" type="prismatic"><parent link="hand"/><child link="right_pad"/>
    <origin xyz="0 -0.01 0.06"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.04"/>
    <mimic joint="left_slide"/></joint>
  <joint name="camera_mount" type="fixed"><parent link="hand"/><child link="wrist_camera"/>
    <origin xyz="0.05 0 0.02"/></joint>
  <joint name="camera_optical" type="fixed"><parent link="wrist_camera"/><child link="wrist_camera_optical"/>
    <origin rpy="-1.5707963267948966 0 -1.5707963267948966"/></joint>
</robot>
