<?xml version="1.0"?>
<robot name="closed_tank">
  <link name="base">
    <inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><origin xyz="0.5 0.5 -0.05" rpy="0 0 0"/><geometry><box size="1.2 1.2 0.1"/></geometry></collision>
    <visual><origin xyz="0.5 0.5 -0.05" rpy="0 0 0"/><geometry><box size="1.2 1.2 0.1"/></geometry></visual>
    <collision><origin xyz="-0.05 0.5 0.5" rpy="0 0 0"/><geometry><box size="0.1 1.2 1"/></geometry></collision>
    <visual><origin xyz="-0.05 0.5 0.5" rpy="0 0 0"/><geometry><box size="0.1 1.2 1"/></geometry></visual>
    <collision><origin xyz="1.05 0.5 0.5" rpy="0 0 0"/><geometry><box size="0.1 1.2 1"/></geometry></collision>
    <visual><origin xyz="1.05 0.5 0.5" rpy="0 0 0"/><geometry><box size="0.1 1.2 1"/></geometry></visual>
    <collision><origin xyz="0.5 -0.05 0.5" rpy="0 0 0"/><geometry><box size="1 0.1 1"/></geometry></collision>
    <visual><origin xyz="0.5 -0.05 0.5" rpy="0 0 0"/><geometry><box size="1 0.1 1"/></geometry></visual>
    <collision><origin xyz="0.5 1.05 0.5" rpy="0 0 0"/><geometry><box size="1 0.1 1"/></geometry></collision>
    <visual><origin xyz="0.5 1.05 0.5" rpy="0 0 0"/><geometry><box size="1 0.1 1"/></geometry></visual>
    <collision><origin xyz="0.5 0.5 1.05" rpy="0 0 0"/><geometry><box size="1.2 1.2 0.1"/></geometry></collision>
    <visual><origin xyz="0.5 0.5 1.05" rpy="0 0 0"/><geometry><box size="1.2 1.2 0.1"/></geometry></visual>
  </link>
</robot>
