<?xml version="1.0"?>
<robot name="box_with_hole">
  <link name="base">
    <inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><origin xyz="0 0.11 0" rpy="0 0 0"/><geometry><box size="0.3 0.08 0.3"/></geometry></collision>
    <visual><origin xyz="0 0.11 0" rpy="0 0 0"/><geometry><box size="0.3 0.08 0.3"/></geometry></visual>
    <collision><origin xyz="0 -0.11 0" rpy="0 0 0"/><geometry><box size="0.3 0.08 0.3"/></geometry></collision>
    <visual><origin xyz="0 -0.11 0" rpy="0 0 0"/><geometry><box size="0.3 0.08 0.3"/></geometry></visual>
    <collision><origin xyz="0 0 0.11" rpy="0 0 0"/><geometry><box size="0.3 0.14 0.08"/></geometry></collision>
    <visual><origin xyz="0 0 0.11" rpy="0 0 0"/><geometry><box size="0.3 0.14 0.08"/></geometry></visual>
    <collision><origin xyz="0 0 -0.11" rpy="0 0 0"/><geometry><box size="0.3 0.14 0.08"/></geometry></collision>
    <visual><origin xyz="0 0 -0.11" rpy="0 0 0"/><geometry><box size="0.3 0.14 0.08"/></geometry></visual>
  </link>
</robot>
