<?xml version="1.0"?>
<robot name="carton-4">
  <link name="base">
    <contact><lateral_friction value="0.5"/></contact>
    <inertial><mass value="0.025"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><mesh filename="carton-4.obj" scale="1 1 1"/></geometry>
      <material name="c"><color rgba="0.55 0.32 0.30 1"/></material></visual>
    <collision><geometry><mesh filename="carton-4.obj" scale="1 1 1"/></geometry></collision>
  </link>
</robot>
