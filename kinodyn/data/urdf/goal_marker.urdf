<?xml version="1.0"?>
<!-- A 2 cm sphere marking a goal position in figures; visual only (no collision, no mass). -->
<robot name="goal_marker">
  <link name="marker">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="red"><color rgba="0.9 0.1 0.1 0.8"/></material>
    </visual>
  </link>
</robot>
