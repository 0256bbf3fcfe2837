<?xml version="1.0"?>
<robot name="cylinder">
  <link name="base">
    <inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><geometry><cylinder radius="0.08" length="0.4"/></geometry></collision>
    <visual><geometry><cylinder radius="0.08" length="0.4"/></geometry></visual>
  </link>
</robot>
