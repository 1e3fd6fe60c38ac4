<?xml version="1.0"?>
<!-- A grey floor tile for figures; visual only, so it never touches the arm. -->
<robot name="floor">
  <link name="floor">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual>
      <origin xyz="0.2 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="2.0 2.0 0.01"/></geometry>
      <material name="grey"><color rgba="0.82 0.84 0.86 1"/></material>
    </visual>
  </link>
</robot>
