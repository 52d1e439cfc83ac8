<?xml version="1.0"?>
<!-- A made-up 7-joint arm for the dynamics checks: rpy origins, off-diagonal inertias,
     a fixed joint (a flange merged into link 3), a prismatic joint, axes off z. -->
<robot name="arm7">
  <link name="base">
    <inertial><origin xyz="0 0 0.05"/><mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.04"/></inertial>
  </link>
  <link name="l1">
    <inertial><origin xyz="0.01 -0.02 0.1" rpy="0.1 0.2 -0.3"/><mass value="3.2"/>
      <inertia ixx="0.031" ixy="0.002" ixz="-0.001" iyy="0.028" iyz="0.0015" izz="0.012"/></inertial>
  </link>
  <link name="l2">
    <inertial><origin xyz="0.15 0.01 0.0" rpy="0 0.3 0"/><mass value="4.1"/>
      <inertia ixx="0.012" ixy="-0.001" ixz="0.002" iyy="0.061" iyz="0.0005" izz="0.058"/></inertial>
  </link>
  <link name="l3">
    <inertial><origin xyz="0.12 0.0 0.02"/><mass value="2.3"/>
      <inertia ixx="0.006" ixy="0.0008" ixz="0" iyy="0.031" iyz="-0.0004" izz="0.029"/></inertial>
  </link>
  <link name="flange3">
    <inertial><origin xyz="0.02 0.03 -0.01" rpy="0.5 0 0.2"/><mass value="0.7"/>
      <inertia ixx="0.0012" ixy="0.0001" ixz="0.0002" iyy="0.0015" iyz="0" izz="0.0011"/></inertial>
  </link>
  <link name="l4">
    <inertial><origin xyz="0 0 0.08"/><mass value="1.5"/>
      <inertia ixx="0.004" ixy="0" ixz="0.0003" iyy="0.004" iyz="0" izz="0.0015"/></inertial>
  </link>
  <link name="l5">
    <inertial><origin xyz="0.0 0.03 0.04" rpy="-0.2 0.1 0.4"/><mass value="1.1"/>
      <inertia ixx="0.0021" ixy="0.0002" ixz="0" iyy="0.0018" iyz="0.0001" izz="0.0012"/></inertial>
  </link>
  <link name="l6">
    <inertial><origin xyz="0.01 0 0.02"/><mass value="0.6"/>
      <inertia ixx="0.0008" ixy="0" ixz="0.0001" iyy="0.0009" iyz="0" izz="0.0005"/></inertial>
  </link>
  <link name="l7">
    <inertial><origin xyz="0 0.005 0.03" rpy="0 0 0.7"/><mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0.00002" ixz="0" iyy="0.0005" iyz="0.00003" izz="0.0003"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="3"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.02 0 0.2" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="100" velocity="3"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0.01 0" rpy="0.1 -0.2 0.05"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-2" upper="2" effort="100" velocity="3"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="l3"/><child link="flange3"/>
    <origin xyz="0.25 0 0" rpy="0 0.4 0"/>
  </joint>
  <joint name="j4" type="prismatic">
    <parent link="flange3"/><child link="l4"/>
    <origin xyz="0.02 0 0.01" rpy="0 -0.3 0.2"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-0.1" upper="0.2" effort="100" velocity="1"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="l4"/><child link="l5"/>
    <origin xyz="0 0 0.15" rpy="-1.2 0.3 0.1"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <joint name="j6" type="revolute">
    <parent link="l5"/><child link="l6"/>
    <origin xyz="0 0.05 0.08" rpy="0.3 0.3 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <joint name="j7" type="revolute">
    <parent link="l6"/><child link="l7"/>
    <origin xyz="0.01 0 0.06" rpy="0 0 0"/><axis xyz="0.2 -0.3 0.9"/>
    <limit lower="-3" upper="3" effort="20" velocity="3"/>
  </joint>
</robot>
