<?xml version="1.0"?>
<robot name="dam_tank">
  <link name="base">
    <inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><origin xyz="0.3 0.06 -0.025" rpy="0 0 0"/><geometry><box size="0.7 0.22 0.05"/></geometry></collision>
    <visual><origin xyz="0.3 0.06 -0.025" rpy="0 0 0"/><geometry><box size="0.7 0.22 0.05"/></geometry></visual>
    <collision><origin xyz="-0.025 0.06 0.15" rpy="0 0 0"/><geometry><box size="0.05 0.22 0.3"/></geometry></collision>
    <visual><origin xyz="-0.025 0.06 0.15" rpy="0 0 0"/><geometry><box size="0.05 0.22 0.3"/></geometry></visual>
    <collision><origin xyz="0.625 0.06 0.15" rpy="0 0 0"/><geometry><box size="0.05 0.22 0.3"/></geometry></collision>
    <visual><origin xyz="0.625 0.06 0.15" rpy="0 0 0"/><geometry><box size="0.05 0.22 0.3"/></geometry></visual>
    <collision><origin xyz="0.3 -0.025 0.15" rpy="0 0 0"/><geometry><box size="0.6 0.05 0.3"/></geometry></collision>
    <visual><origin xyz="0.3 -0.025 0.15" rpy="0 0 0"/><geometry><box size="0.6 0.05 0.3"/></geometry></visual>
    <collision><origin xyz="0.3 0.145 0.15" rpy="0 0 0"/><geometry><box size="0.6 0.05 0.3"/></geometry></collision>
    <visual><origin xyz="0.3 0.145 0.15" rpy="0 0 0"/><geometry><box size="0.6 0.05 0.3"/></geometry></visual>
  </link>
</robot>
