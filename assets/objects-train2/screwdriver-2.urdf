<?xml version="1.0"?>
<robot name="screwdriver-2">
  <link name="base">
    <contact><lateral_friction value="0.5"/></contact>
    <inertial><mass value="0.041"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><mesh filename="screwdriver-2.obj" scale="1 1 1"/></geometry>
      <material name="c"><color rgba="0.46 0.86 0.11 1"/></material></visual>
    <collision><geometry><mesh filename="screwdriver-2.obj" scale="1 1 1"/></geometry></collision>
  </link>
</robot>
