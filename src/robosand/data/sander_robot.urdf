<?xml version="1.0"?>
<!--
  robosand's sanding robot (thesis 2.1, Fig. 2.2): a three-axis Cartesian gantry carrying a
  four-degree-of-freedom arm of series elastic actuators, a 6-axis force/torque sensor and a
  5 in random-orbit sander. A LIDAR rides on the gantry bridge (a fixed frame here).

  ALL DIMENSIONS, MASSES, INERTIAS AND LIMITS ARE ILLUSTRATIVE: the thesis gives no link
  lengths, masses or travel. They are plausible values for a table-top cell sanding aircraft
  interior panels (about 1.5 m x 1.0 m), documented in docs/kinematics.md.

  World frame: origin at the corner of the gantry's travel on the table surface, z up.
  Joint order (q): gantry_x, gantry_y, gantry_z (m), arm_yaw, arm_shoulder,
  arm_wrist_pitch, arm_wrist_roll (rad).

  Tool frame `pad`: origin at the centre of the sanding pad's face; its z axis is the sander's
  spin axis pointing from the pad face back into the sander (away from the workpiece). In
  contact, pad z = the surface's outward normal and the pad presses along -z. At q_home the
  pad frame is aligned with the world frame (rotation = identity).

  Inertias: solid boxes / cylinders about each link's centre of mass (I = m/12 (b^2 + c^2) for
  a box, m/12 (3 r^2 + h^2) and m r^2 / 2 for a cylinder).
-->
<robot name="robosand_sander">
  <link name="world"/>

  <!-- Gantry X: the bridge, travelling 1.5 m along the table (illustrative). -->
  <joint name="gantry_x" type="prismatic">
    <parent link="world"/>
    <child link="bridge"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="1.5" effort="600" velocity="0.5"/>
  </joint>
  <link name="bridge">
    <!-- 25 kg aluminium beam 0.15 x 1.30 x 0.15 m spanning y, 0.95 m above the table -->
    <inertial>
      <origin xyz="0 0.5 0.95" rpy="0 0 0"/>
      <mass value="25.0"/>
      <inertia ixx="3.5677" ixy="0" ixz="0" iyy="0.09375" iyz="0" izz="3.5677"/>
    </inertial>
  </link>

  <!-- The LIDAR (2.2.1) rides on the bridge, looking down; a frame only (its mass is in the bridge). -->
  <joint name="lidar_mount" type="fixed">
    <parent link="bridge"/>
    <child link="lidar"/>
    <origin xyz="-0.10 0.5 0.90" rpy="0 0 0"/>
  </joint>
  <link name="lidar"/>

  <!-- Gantry Y: the carriage, travelling 1.0 m across the bridge (illustrative). -->
  <joint name="gantry_y" type="prismatic">
    <parent link="bridge"/>
    <child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="1.0" effort="400" velocity="0.5"/>
  </joint>
  <link name="carriage">
    <!-- 8 kg plate and bearing block 0.20 x 0.20 x 0.10 m -->
    <inertial>
      <origin xyz="0 0 0.95" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.033333" ixy="0" ixz="0" iyy="0.033333" iyz="0" izz="0.053333"/>
    </inertial>
  </link>

  <!-- Gantry Z: the vertical ram, 0.5 m of travel; the ram's lower end is 0.30 m above the
       table at q = 0 and 0.80 m at q = 0.5 (illustrative). -->
  <joint name="gantry_z" type="prismatic">
    <parent link="carriage"/>
    <child link="ram"/>
    <origin xyz="0 0 0.30" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.5" effort="400" velocity="0.3"/>
  </joint>
  <link name="ram">
    <!-- 6 kg square tube 0.08 x 0.08 x 0.60 m above its lower end -->
    <inertial>
      <origin xyz="0 0 0.30" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.1832" ixy="0" ixz="0" iyy="0.1832" iyz="0" izz="0.0064"/>
    </inertial>
  </link>

  <!-- Arm joint 1 (SEA): yaw about the ram's vertical axis, swings the upper arm around the ram. -->
  <joint name="arm_yaw" type="revolute">
    <parent link="ram"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="40" velocity="2.0"/>
  </joint>
  <link name="shoulder">
    <!-- 1.2 kg SEA module, cylinder r = 0.045 m, h = 0.10 m hanging below the ram -->
    <inertial>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0016075" ixy="0" ixz="0" iyy="0.0016075" iyz="0" izz="0.001215"/>
    </inertial>
  </link>

  <!-- Arm joint 2 (SEA): shoulder pitch about y; the 0.25 m upper arm is horizontal at q = 0. -->
  <joint name="arm_shoulder" type="revolute">
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 -0.10" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.047" upper="1.047" effort="40" velocity="2.0"/>
  </joint>
  <link name="upper_arm">
    <!-- 1.5 kg SEA and tube, cylinder r = 0.03 m, length 0.25 m along x -->
    <inertial>
      <origin xyz="0.125 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.000675" ixy="0" ixz="0" iyy="0.0081500" iyz="0" izz="0.0081500"/>
    </inertial>
  </link>

  <!-- Arm joint 3 (SEA): wrist pitch about y. With joint 4 it forms a universal joint that tilts
       the sander's axis in any azimuth (singular only at 90 deg of tilt). -->
  <joint name="arm_wrist_pitch" type="revolute">
    <parent link="upper_arm"/>
    <child link="wrist_a"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.745" upper="1.745" effort="20" velocity="3.0"/>
  </joint>
  <link name="wrist_a">
    <!-- 1.0 kg SEA module, cylinder r = 0.04 m, h = 0.08 m -->
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00093333" ixy="0" ixz="0" iyy="0.00093333" iyz="0" izz="0.0008"/>
    </inertial>
  </link>

  <!-- Arm joint 4 (SEA): wrist roll about x, perpendicular to joint 3. -->
  <joint name="arm_wrist_roll" type="revolute">
    <parent link="wrist_a"/>
    <child link="wrist_b"/>
    <origin xyz="0 0 -0.08" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.396" upper="1.396" effort="20" velocity="3.0"/>
  </joint>
  <link name="wrist_b">
    <!-- 0.8 kg SEA module and tool flange, cylinder r = 0.04 m, h = 0.05 m -->
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00048667" ixy="0" ixz="0" iyy="0.00048667" iyz="0" izz="0.00064"/>
    </inertial>
  </link>

  <!-- 6-axis F/T sensor between the arm and the sander (2.1): 80 mm x 30 mm with adapters.
       Its frame is the sensing origin on the arm side; z along the sander's axis. -->
  <joint name="ft_mount" type="fixed">
    <parent link="wrist_b"/>
    <child link="ft_sensor"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
  </joint>
  <link name="ft_sensor">
    <inertial>
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0001425" ixy="0" ixz="0" iyy="0.0001425" iyz="0" izz="0.00024"/>
    </inertial>
  </link>

  <!-- The 5 in random-orbit sander (2.1): body and pad, 0.12 m from the sensor's tool side
       to the pad face, 1.0 kg. -->
  <joint name="sander_mount" type="fixed">
    <parent link="ft_sensor"/>
    <child link="sander"/>
    <origin xyz="0 0 -0.03" rpy="0 0 0"/>
  </joint>
  <link name="sander">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0022081" ixy="0" ixz="0" iyy="0.0022081" iyz="0" izz="0.0020161"/>
    </inertial>
  </link>

  <!-- Tool frame: centre of the pad's face; z = the sander's axis, pointing away from the
       workpiece (the surface's outward normal in contact); the pad presses along -z. -->
  <joint name="pad_joint" type="fixed">
    <parent link="sander"/>
    <child link="pad"/>
    <origin xyz="0 0 -0.12" rpy="0 0 0"/>
  </joint>
  <link name="pad"/>
</robot>
