<?xml version="1.0"?>
<!--
  Universal Robots UR5e with a wrist-mounted RGB-D camera and a near-field light.

  Kinematics: the official UR5e DH parameters published by Universal Robots
  ("DH parameters for calculations of kinematics and dynamics", UR5e column):
      d1 = 0.1625   a2 = -0.425   a3 = -0.3922   d4 = 0.1333   d5 = 0.0997   d6 = 0.0996  (metres)
      alpha1 = pi/2, alpha4 = pi/2, alpha5 = -pi/2, all other a, d, alpha = 0.
  The joint origins below follow the layout of ros-industrial's ur_description
  (ur.urdf.xacro with config/ur5e/default_kinematics.yaml): base_link is the ROS base frame,
  `base` is the UR controller's base frame (base_link turned by pi about z), `tool0` is the
  DH flange frame. FK(base -> tool0) equals the DH product (tests/robot_fk_dh.rs checks this).

  Mount (ours, not UR's): tool0 -> camera_link 0.05 m along the flange axis (a bracket), with
  camera_link in the ROS body convention (x forward = tool0 z). The optical frame follows the
  ROS optical convention (x right, y down, z forward): rpy = (-pi/2, 0, -pi/2) from camera_link.
  light_link: the near-field light 0.072 m off the optical axis (6 cm right, 4 cm up) in the lens
  plane: the default light offset of the simulator (sim::render::DEFAULT_LIGHT_OFFSET_M).

  Visual meshes point at package:// paths that do not exist here; surfmap does not read them.

  Collision shapes (ours, not UR's collision meshes): each moving link is enclosed by
  cylinders (URDF's own shapes, which RViz and MoveIt read too) in the link frames of
  ur_description, sized on the large side of the UR5e's joint housings and tubes: base 76 mm
  radius, shoulder and upper arm 65 mm, elbow 58 mm, forearm tube 50 mm, wrists 45-47 mm; the
  upper arm tube runs 138 mm and the forearm tube 7 mm along the joint axes from the DH line,
  where ur_description's visual origins place them. The camera's collision box is its visual
  box. `surfmap plan` and `simulate inspect` keep these shapes the planner's arm clearance
  (2 cm by default) from the structure at every view and along the moves between views.
-->
<robot name="ur5e_camera">
  <link name="base_link"/>
  <link name="base_link_inertia">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
      <geometry><mesh filename="package://ur_description/meshes/ur5e/visual/base.dae"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.076" length="0.12"/></geometry>
    </collision>
  </link>
  <link name="shoulder_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
      <geometry><mesh filename="package://ur_description/meshes/ur5e/visual/shoulder.dae"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.14"/></geometry>
    </collision>
  </link>
  <link name="upper_arm_link">
    <visual>
      <origin xyz="0 0 0.138" rpy="1.5707963267948966 0 -1.5707963267948966"/>
      <geometry><mesh filename="package://ur_description/meshes/ur5e/visual/upperarm.dae"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.069" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.138"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.065" length="0.425"/></geometry>
    </collision>
  </link>
  <link name="forearm_link">
    <visual>
      <origin xyz="0 0 0.007" rpy="1.5707963267948966 0 -1.5707963267948966"/>
      <geometry><mesh filename="package://ur_description/meshes/ur5e/visual/forearm.dae"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.0725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.058" length="0.131"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.3922"/></geometry>
    </collision>
  </link>
  <link name="wrist_1_link">
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.047" length="0.13"/></geometry>
    </collision>
  </link>
  <link name="wrist_2_link">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.047" length="0.1"/></geometry>
    </collision>
  </link>
  <link name="wrist_3_link">
    <collision>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.1"/></geometry>
    </collision>
  </link>
  <link name="base"/>
  <link name="flange"/>
  <link name="tool0"/>
  <link name="camera_link">
    <visual>
      <origin xyz="-0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.025 0.09 0.025"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.025 0.09 0.025"/></geometry>
    </collision>
  </link>
  <link name="camera_color_optical_frame"/>
  <link name="light_link"/>

  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.14159"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.14159"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.14159"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="6.28319"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.0997 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="6.28319"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0996 0" rpy="1.5707963267948966 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="6.28319"/>
  </joint>
  <joint name="base_link-base_fixed_joint" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <joint name="tool0-camera_link" type="fixed">
    <parent link="tool0"/>
    <child link="camera_link"/>
    <origin xyz="0 0 0.05" rpy="0 -1.5707963267948966 0"/>
  </joint>
  <joint name="camera_link-camera_color_optical_frame" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_color_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <joint name="camera_color_optical_frame-light_link" type="fixed">
    <parent link="camera_color_optical_frame"/>
    <child link="light_link"/>
    <origin xyz="0.06 -0.04 0" rpy="0 0 0"/>
  </joint>
</robot>
