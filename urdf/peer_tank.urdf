<?xml version="1.0"?>
<robot name="peer_tank">
  <link name="base">
    <inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><origin xyz="2 0.75 -0.1" rpy="0 0 0"/><geometry><box size="4.4 1.9 0.2"/></geometry></collision>
    <visual><origin xyz="2 0.75 -0.1" rpy="0 0 0"/><geometry><box size="4.4 1.9 0.2"/></geometry></visual>
    <collision><origin xyz="-0.1 0.75 1.5" rpy="0 0 0"/><geometry><box size="0.2 1.9 3"/></geometry></collision>
    <visual><origin xyz="-0.1 0.75 1.5" rpy="0 0 0"/><geometry><box size="0.2 1.9 3"/></geometry></visual>
    <collision><origin xyz="4.1 0.75 1.5" rpy="0 0 0"/><geometry><box size="0.2 1.9 3"/></geometry></collision>
    <visual><origin xyz="4.1 0.75 1.5" rpy="0 0 0"/><geometry><box size="0.2 1.9 3"/></geometry></visual>
    <collision><origin xyz="2 -0.1 1.5" rpy="0 0 0"/><geometry><box size="4 0.2 3"/></geometry></collision>
    <visual><origin xyz="2 -0.1 1.5" rpy="0 0 0"/><geometry><box size="4 0.2 3"/></geometry></visual>
    <collision><origin xyz="2 1.6 1.5" rpy="0 0 0"/><geometry><box size="4 0.2 3"/></geometry></collision>
    <visual><origin xyz="2 1.6 1.5" rpy="0 0 0"/><geometry><box size="4 0.2 3"/></geometry></visual>
  </link>
</robot>
