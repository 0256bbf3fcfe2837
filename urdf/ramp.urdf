<?xml version="1.0"?>
<robot name="ramp">
  <link name="base">
    <inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><origin xyz="0 0 0"/><geometry><mesh filename="meshes/ramp.obj" scale="1 1 1"/></geometry></collision>
    <visual><origin xyz="0 0 0"/><geometry><mesh filename="meshes/ramp.obj" scale="1 1 1"/></geometry></visual>
  </link>
</robot>
