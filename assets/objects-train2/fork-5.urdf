<?xml version="1.0"?>
<robot name="fork-5">
  <link name="base">
    <contact><lateral_friction value="0.5"/></contact>
    <inertial><mass value="0.067"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><mesh filename="fork-5.obj" scale="1 1 1"/></geometry>
      <material name="c"><color rgba="0.53 0.83 0.87 1"/></material></visual>
    <collision><geometry><mesh filename="fork-5.obj" scale="1 1 1"/></geometry></collision>
  </link>
</robot>
