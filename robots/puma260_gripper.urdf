<?xml version="1.0"?>
<robot name="puma260_gripper">
  <link name="base">
    <inertial><origin xyz="0 0 -0.05"/><mass value="5.0"/><inertia ixx="0.0101667" iyy="0.0101667" izz="0.012" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 -0.06"/><geometry><box size="0.12 0.12 0.12"/></geometry><material name="dark"><color rgba="0.25 0.25 0.28 1"/></material></visual>
    <collision><origin xyz="0 0 -0.06"/><geometry><box size="0.12 0.12 0.12"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 0"/><mass value="2.0"/><inertia ixx="0.0266333" iyy="0.0266333" izz="0.0516333" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><cylinder radius="0.035" length="0.07"/></geometry><material name="grey"><color rgba="0.7 0.7 0.72 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><cylinder radius="0.035" length="0.07"/></geometry></collision>
  </link>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.687807" upper="2.687807" effort="18.0" velocity="3.0"/><dynamics damping="0.0"/></joint>
  <link name="link2">
    <inertial><origin xyz="0.1016 0 0"/><mass value="2.5"/><inertia ixx="0.0270417" iyy="0.034623" izz="0.059623" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.1016 0 0"/><geometry><box size="0.2382 0.07 0.07"/></geometry><material name="orange"><color rgba="0.95 0.55 0.1 1"/></material></visual>
    <collision><origin xyz="0.1016 0 0"/><geometry><box size="0.2382 0.07 0.07"/></geometry></collision>
  </link>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/><limit lower="-2.740167" upper="2.740167" effort="25.0" velocity="3.0"/><dynamics damping="0.0"/></joint>
  <link name="link3">
    <inertial><origin xyz="0 0 0.06295"/><mass value="1.2"/><inertia ixx="0.0170751" iyy="0.0170751" izz="0.03098" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.06295"/><geometry><box size="0.07 0.07 0.1609"/></geometry><material name="orange"><color rgba="0.95 0.55 0.1 1"/></material></visual>
    <collision><origin xyz="0 0 0.06295"/><geometry><box size="0.07 0.07 0.1609"/></geometry></collision>
  </link>
  <joint name="joint3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0.2032 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.548181" upper="2.548181" effort="15.0" velocity="3.0"/><dynamics damping="0.0"/></joint>
  <link name="link4">
    <inertial><origin xyz="0 0 0.1016"/><mass value="0.6"/><inertia ixx="0.0121895" iyy="0.0121895" izz="0.02025" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.1016"/><geometry><box size="0.05 0.05 0.2282"/></geometry><material name="grey"><color rgba="0.7 0.7 0.72 1"/></material></visual>
    <collision><origin xyz="0 0 0.1016"/><geometry><box size="0.05 0.05 0.2282"/></geometry></collision>
  </link>
  <joint name="joint4" type="revolute"><parent link="link3"/><child link="link4"/><origin xyz="0 0 0.1259" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/><limit lower="-5.044002" upper="5.044002" effort="3.0" velocity="5.0"/><dynamics damping="0.0"/></joint>
  <link name="link5">
    <inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.010125" iyy="0.010125" izz="0.020125" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><cylinder radius="0.025" length="0.05"/></geometry><material name="grey"><color rgba="0.7 0.7 0.72 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><cylinder radius="0.025" length="0.05"/></geometry></collision>
  </link>
  <joint name="joint5" type="revolute"><parent link="link4"/><child link="link5"/><origin xyz="0 0 0.2032" rpy="1.5708 0 0"/><axis xyz="0 0 1"/><limit lower="-2.129302" upper="2.129302" effort="3.0" velocity="5.0"/><dynamics damping="0.0"/></joint>
  <link name="link6">
    <inertial><origin xyz="0 0 0.0278"/><mass value="0.1"/><inertia ixx="0.00504659" iyy="0.00504659" izz="0.0100417" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0278"/><geometry><box size="0.05 0.05 0.0806"/></geometry><material name="grey"><color rgba="0.7 0.7 0.72 1"/></material></visual>
    <collision><origin xyz="0 0 0.0278"/><geometry><box size="0.05 0.05 0.0806"/></geometry></collision>
  </link>
  <joint name="joint6" type="revolute"><parent link="link5"/><child link="link6"/><origin xyz="0 0 0" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/><limit lower="-2.617994" upper="2.617994" effort="2.0" velocity="6.0"/><dynamics damping="0.0"/></joint>
  <link name="sensor">
    <inertial><origin xyz="0 0 0.01"/><mass value="0.12"/><inertia ixx="4e-05" iyy="4e-05" izz="7.2e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.01"/><geometry><cylinder radius="0.03" length="0.02"/></geometry><material name="dark"><color rgba="0.25 0.25 0.28 1"/></material></visual>
    <collision><origin xyz="0 0 0.01"/><geometry><cylinder radius="0.03" length="0.02"/></geometry></collision>
  </link>
  <joint name="flange" type="fixed"><parent link="link6"/><child link="sensor"/><origin xyz="0 0 0.0556" rpy="0 0 0"/></joint>
  <link name="palm">
    <inertial><origin xyz="0 0 0.012"/><mass value="0.25"/><inertia ixx="0.000220333" iyy="8.7e-05" izz="0.000283333" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.012"/><geometry><box size="0.06 0.1 0.024"/></geometry><material name="grey"><color rgba="0.7 0.7 0.72 1"/></material></visual>
    <collision><origin xyz="0 0 0.012"/><geometry><box size="0.06 0.1 0.024"/></geometry></collision>
  </link>
  <joint name="ft_sensor" type="fixed"><parent link="sensor"/><child link="palm"/><origin xyz="0 0 0.02"/></joint>
  <link name="finger_left">
    <inertial><origin xyz="0 0.006 0.025"/><mass value="0.03"/><inertia ixx="6.61e-06" iyy="6.89e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.006 0.025"/><geometry><box size="0.016 0.012 0.05"/></geometry><material name="dark"><color rgba="0.25 0.25 0.28 1"/></material></visual>
    <collision><origin xyz="0 0.006 0.025"/><geometry><box size="0.016 0.012 0.05"/></geometry></collision>
  </link>
  <joint name="finger_left_joint" type="prismatic"><parent link="palm"/><child link="finger_left"/><origin xyz="0 0 0.024"/><axis xyz="0 1.0 0"/><limit lower="0" upper="0.03" effort="40" velocity="0.1"/></joint>
  <link name="finger_right">
    <inertial><origin xyz="0 -0.006 0.025"/><mass value="0.03"/><inertia ixx="6.61e-06" iyy="6.89e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 -0.006 0.025"/><geometry><box size="0.016 0.012 0.05"/></geometry><material name="dark"><color rgba="0.25 0.25 0.28 1"/></material></visual>
    <collision><origin xyz="0 -0.006 0.025"/><geometry><box size="0.016 0.012 0.05"/></geometry></collision>
  </link>
  <joint name="finger_right_joint" type="prismatic"><parent link="palm"/><child link="finger_right"/><origin xyz="0 0 0.024"/><axis xyz="0 -1.0 0"/><limit lower="0" upper="0.03" effort="40" velocity="0.1"/></joint>
  <link name="tool"><inertial><mass value="0.001"/><inertia ixx="1e-8" iyy="1e-8" izz="1e-8" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tcp" type="fixed"><parent link="palm"/><child link="tool"/><origin xyz="0 0 0.07100000000000001"/></joint>
</robot>
