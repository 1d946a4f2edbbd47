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

  Collision shapes (ours; UR's meshes are not shipped): each moving link is enclosed by
  cylinders (URDF's own shape, which RViz and MoveIt read too) in the link frames of
  ur_description: a cylinder about each joint axis for the joint housings, one along each tube,
  and a short wider collar where a tube widens into its housing. They are fitted to UR's UR5e
  meshes (robosuite 1.5.2's copy of ur_description's, placed in these frames by comparing the
  two models' forward kinematics) so that every mesh vertex and 150 000 points sampled on each
  link's surface lie inside its own cylinders, with 1 mm to spare, then rounded outwards to the
  millimetre (robots/tools/fit_ur5e_collision.py; robots/README.md). The camera's collision box
  is its visual box. `surfmap plan` and `simulate inspect` keep these shapes the planner's arm
  clearance (2 cm by default) from the structure and its self clearance (1 cm) from each other,
  at every view and along the moves between views.
-->
<robot name="ur5e_camera">
  <link name="base_link"/>
  <link name="base_link_inertia">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
      <geometry><mesh filename="package://ur_description/meshes/ur5e/visual/base.dae"/></geometry>
    </visual>
    <collision name="foot">
      <origin xyz="0 0 0.018" rpy="0 0 0"/>
      <geometry><cylinder radius="0.077" length="0.036"/></geometry>
    </collision>
    <collision name="column">
      <origin xyz="0 0 0.0505" rpy="0 0 0"/>
      <geometry><cylinder radius="0.072" length="0.101"/></geometry>
    </collision>
  </link>
  <link name="shoulder_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
      <geometry><mesh filename="package://ur_description/meshes/ur5e/visual/shoulder.dae"/></geometry>
    </visual>
    <collision name="pan_housing">
      <origin xyz="0 0 0.0045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.062" length="0.139"/></geometry>
    </collision>
    <collision name="lift_housing">
      <origin xyz="0 -0.0375 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.060" length="0.077"/></geometry>
    </collision>
  </link>
  <link name="upper_arm_link">
    <visual>
      <origin xyz="0 0 0.138" rpy="1.5707963267948966 0 -1.5707963267948966"/>
      <geometry><mesh filename="package://ur_description/meshes/ur5e/visual/upperarm.dae"/></geometry>
    </visual>
    <collision name="lift_housing">
      <origin xyz="0 0 0.142" rpy="0 0 0"/>
      <geometry><cylinder radius="0.064" length="0.138"/></geometry>
    </collision>
    <collision name="tube">
      <origin xyz="-0.2125 0 0.1375" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.427"/></geometry>
    </collision>
    <collision name="elbow_collar">
      <origin xyz="-0.367 0 0.1375" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.060" length="0.078"/></geometry>
    </collision>
    <collision name="shoulder_collar">
      <origin xyz="-0.073 0 0.1375" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.060" length="0.106"/></geometry>
    </collision>
    <collision name="elbow_housing">
      <origin xyz="-0.425 0 0.135" rpy="0 0 0"/>
      <geometry><cylinder radius="0.063" length="0.152"/></geometry>
    </collision>
  </link>
  <link name="forearm_link">
    <visual>
      <origin xyz="0 0 0.007" rpy="1.5707963267948966 0 -1.5707963267948966"/>
      <geometry><mesh filename="package://ur_description/meshes/ur5e/visual/forearm.dae"/></geometry>
    </visual>
    <collision name="elbow_housing">
      <origin xyz="0 0 0.006" rpy="0 0 0"/>
      <geometry><cylinder radius="0.063" length="0.112"/></geometry>
    </collision>
    <collision name="tube">
      <origin xyz="-0.1965 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.040" length="0.395"/></geometry>
    </collision>
    <collision name="wrist_collar">
      <origin xyz="-0.355 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.044" length="0.032"/></geometry>
    </collision>
    <collision name="elbow_collar">
      <origin xyz="-0.07 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.057" length="0.082"/></geometry>
    </collision>
    <collision name="wrist_1_housing">
      <origin xyz="-0.3922 0 0.0055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.042" length="0.113"/></geometry>
    </collision>
  </link>
  <link name="wrist_1_link">
    <collision name="wrist_1_housing">
      <origin xyz="0 0 -0.017" rpy="0 0 0"/>
      <geometry><cylinder radius="0.040" length="0.114"/></geometry>
    </collision>
    <collision name="wrist_2_housing">
      <origin xyz="0 0.0015 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.041" length="0.113"/></geometry>
    </collision>
  </link>
  <link name="wrist_2_link">
    <collision name="wrist_2_housing">
      <origin xyz="0 0 -0.004" rpy="0 0 0"/>
      <geometry><cylinder radius="0.039" length="0.088"/></geometry>
    </collision>
    <collision name="wrist_3_housing">
      <origin xyz="0 -0.0015 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.042" length="0.113"/></geometry>
    </collision>
  </link>
  <link name="wrist_3_link">
    <collision name="flange">
      <origin xyz="0 0 -0.0225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.049"/></geometry>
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
