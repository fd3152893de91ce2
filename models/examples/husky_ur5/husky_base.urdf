<?xml version="1.0"?>
<!-- A Husky-class skid-steer base (sizes and masses of a Clearpath Husky A200) for ssmm's
     URDF importer; models/examples/husky_ur5/overlay.toml mounts the UR5 of example-robot-data on it. -->
<robot name="husky_base">
  <link name="base_link">
    <inertial><origin xyz="-0.0856 0.0 0.0789" rpy="0 0 0"/><mass value="54.0"/>
      <inertia ixx="1.2195" ixy="-0.0203" ixz="-0.1225" iyy="3.1446" iyz="0.0021" izz="3.5208"/></inertial>
    <visual><origin xyz="0 0 0.0615" rpy="0 0 0"/><geometry><box size="0.9874 0.5709 0.2462"/></geometry></visual>
  </link>
  <link name="top_plate_link"/>
  <joint name="top_plate_joint" type="fixed"><parent link="base_link"/><child link="top_plate_link"/>
    <origin xyz="0.0812 0 0.245" rpy="0 0 0"/></joint>
  <link name="imu_link"/>
  <joint name="imu_joint" type="fixed"><parent link="base_link"/><child link="imu_link"/>
    <origin xyz="0.19 0 0.149" rpy="0 -1.5708 3.1416"/></joint>
  <link name="front_left_wheel_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.6"/>
      <inertia ixx="0.0205269" ixy="0" ixz="0" iyy="0.0353925" iyz="0" izz="0.0205269"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.570795 0 0"/><geometry><cylinder length="0.1143" radius="0.165"/></geometry></visual>
  </link>
  <joint name="front_left_wheel" type="continuous"><parent link="base_link"/><child link="front_left_wheel_link"/>
    <origin xyz="0.256 0.2854 0.03282" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit effort="100.0" velocity="20.0"/></joint>
  <link name="front_right_wheel_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.6"/>
      <inertia ixx="0.0205269" ixy="0" ixz="0" iyy="0.0353925" iyz="0" izz="0.0205269"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.570795 0 0"/><geometry><cylinder length="0.1143" radius="0.165"/></geometry></visual>
  </link>
  <joint name="front_right_wheel" type="continuous"><parent link="base_link"/><child link="front_right_wheel_link"/>
    <origin xyz="0.256 -0.2854 0.03282" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit effort="100.0" velocity="20.0"/></joint>
  <link name="rear_left_wheel_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.6"/>
      <inertia ixx="0.0205269" ixy="0" ixz="0" iyy="0.0353925" iyz="0" izz="0.0205269"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.570795 0 0"/><geometry><cylinder length="0.1143" radius="0.165"/></geometry></visual>
  </link>
  <joint name="rear_left_wheel" type="continuous"><parent link="base_link"/><child link="rear_left_wheel_link"/>
    <origin xyz="-0.256 0.2854 0.03282" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit effort="100.0" velocity="20.0"/></joint>
  <link name="rear_right_wheel_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.6"/>
      <inertia ixx="0.0205269" ixy="0" ixz="0" iyy="0.0353925" iyz="0" izz="0.0205269"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.570795 0 0"/><geometry><cylinder length="0.1143" radius="0.165"/></geometry></visual>
  </link>
  <joint name="rear_right_wheel" type="continuous"><parent link="base_link"/><child link="rear_right_wheel_link"/>
    <origin xyz="-0.256 -0.2854 0.03282" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit effort="100.0" velocity="20.0"/></joint>
</robot>
