<?xml version="1.0"?>
<robot name="plate">
  <link name="base">
    <inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><origin xyz="0 0 -0.025" rpy="0 0 0"/><geometry><box size="0.5 0.5 0.05"/></geometry></collision>
    <visual><origin xyz="0 0 -0.025" rpy="0 0 0"/><geometry><box size="0.5 0.5 0.05"/></geometry></visual>
  </link>
</robot>
