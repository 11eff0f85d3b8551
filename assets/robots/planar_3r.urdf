<?xml version="1.0"?>
<!-- A planar 3R arm (links 0.3, 0.25, 0.15 m, joints about z), for tests and
     small examples of a project-local URDF: robot source "assets/robots/planar_3r.urdf". -->
<robot name="planar_3r">
  <link name="base">
    <visual><geometry><cylinder radius="0.05" length="0.04"/></geometry></visual>
  </link>
  <link name="link1">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.0"/><inertia ixx="0.001" iyy="0.008" izz="0.008" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.02" length="0.3"/></geometry></visual>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.125 0 0"/><mass value="0.8"/><inertia ixx="0.001" iyy="0.005" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.125 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.018" length="0.25"/></geometry></visual>
  </link>
  <link name="link3">
    <inertial><origin xyz="0.075 0 0"/><mass value="0.4"/><inertia ixx="0.0005" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.075 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.015" length="0.15"/></geometry></visual>
  </link>
  <link name="tool"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0.02"/><axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" velocity="2.0" effort="50"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" velocity="2.0" effort="30"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/><origin xyz="0.25 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" velocity="3.0" effort="10"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/><child link="tool"/><origin xyz="0.15 0 0"/>
  </joint>
</robot>
