<?xml version="1.0"?>
<!--
  Torobo (16 joints), authored for pvrnn-hri from public facts only; no vendor file is copied.
  Spec: docs/spec.md section 1 of this repository. Tags: [P] paper, [R] NRL
  (the paper's reference implementation), [F] public fact listed in spec section 1, [D] our
  decision, [T] tuned by us within the facts so that the vendor's validation targets of spec
  section 1 are met (see docs/torobo-model.md for the derivation and the measured errors).

  Frames: world x forward, y left, z up. q = 0 is the T-pose, arms horizontal and lateral [F].
  All joint frames are parallel to the world at q = 0 (rpy = 0 everywhere).

  Joint names and order [F, R]: left_arm/joint_1..6, right_arm/joint_1..6, torso_head/joint_1..4
  (torso yaw, torso pitch, head pan, head tilt); the movable joints appear in this file in that
  order, which is the order of the q vector.
  Limits [R] (NRL, degrees, written here in rad): arm -65/245, -40/100, -155/155, -45/110,
  -155/155, -100/100; torso -75/75, -20/50; head -85/85, -40/40. Right arm = left arm [R].
  Effort (torque) limits: arm 60/60/25/11/11/5 N m, the single Torobo arm's rating [F]; torso
  100/150 N m and head 10/10 N m [D] (no public figure; above the worst static load, 34.4 N m on
  torso pitch with both arms forward). Velocity limits [D]: arm 3.0/3.0/3.5/3.5/4.0/4.0 rad/s,
  torso 1.5, head 3.0 (metadata; the plant does not enforce them).

  Axes. Arm joint 1 is shoulder pitch, axis along the outstretched arm; joints 2, 4, 6 are
  flexions with parallel axes at q = 0; 3 and 5 roll about the arm; joint 2 = +90 deg lowers the
  arm [F]. Left arm: joint 1, 3, 5 axis (0 -1 0), joint 2, 4, 6 axis (-1 0 0) (so +q2 lowers the
  arm). Right arm: the mirror image through the x-z plane: a rotation axis a maps to
  (-ax, ay, -az), so equal q gives mirror postures and equal gravity torques [D]. The sign of
  joint 1 and of torso pitch (0 1 0, +q leans forward) are fixed by the targets: with arm joints
  1 = 2 = 90 deg the arms point forward, joint 1 holds +17.374 N m and torso pitch -34.365 [F].
  Torso yaw and head pan: axis (0 0 1); head tilt (0 1 0), +q nods forward [D].

  Geometry [F]: torso pitch axis 1.03 m above the floor (yaw axis 0.13 m below it [D]);
  shoulder joint 1 0.285 m above the torso pitch axis and 0.1775 m lateral; joint 1 to joint 2
  0.02 m along the arm with the joint-2 axis 0.021 m below; upper arm (joint 2 to 4) 0.255 m,
  forearm (4 to 6) 0.240 m, joint 6 to flange 0.057 m. Roll joints 3 and 5 sit 0.10 m past
  joint 2 and 0.12 m past joint 4 [D] (their position does not enter the dynamics: every arm
  centre of mass past joint 2 lies on the roll axis). Head pan 0.36 m above the torso pitch
  axis, head tilt 0.08 m above pan [D].

  Masses [F]: arm links 1.2 / 1.6 / 2.2 / 1.2 / 1.0 / 0.5 kg (7.7 kg per arm), chest
  (torso_head/link_2) 8.0 kg, head 1.4 kg = neck (link_3) 0.3 + head (link_4) 1.1 [D split].
  Waist (torso_head/link_1, between yaw and pitch) 1.5 kg [D] (enters only the yaw inertia).

  Centres of mass [T] (from the gravity targets, g = 9.81; all arm COMs on the arm axis):
    link_6: 0.062 / (9.81 * 0.5)                                = 0.01264 m past joint 6
    links 4, 5: 1.2 d4 + 1.0 d5 = 3.999/9.81 - 0.5 (0.24 + d6)    -> d4 = 0.100, d5 = 0.161325 from joint 4
    links 2, 3: 1.6 d2 + 2.2 d3 = 15.903/9.81 - 2.7 * 0.255 - 3.999/9.81
                                                                -> d2 = 0.050, d3 = 0.202253 from joint 2
    link_1: 1.2 z1 = -(17.374/9.81 - 6.5 * 0.021 - 15.903/9.81)   -> z1 = -0.011208 m (below joint 1)
    chest + head: sum m x = -0.384/9.81; head x = 0.230/(9.81 * 1.1) = 0.021314 m in front of
      the tilt axis; chest x = -0.0078236 m.
    The payload target (0.76 kg, 0.046 m past the flange) then follows from the lengths.
  Inertias [T]: diagonal, principal axes parallel to the link frame, triangle inequalities hold;
  chosen together with the armature (robots/torobo.armature.toml) so that the mass-matrix
  diagonal at q = 0 matches the vendor's (0.0130, 0.5787, 0.00511, 0.0897, 0.00186, 0.00456 per
  arm; 3.2511, 1.9316, 0.00360, 0.00453 torso/head) [F targets].
  The d2 / d3 and d4 / d5 splits are the free choices that make the joint-2 and joint-4
  diagonals reachable with 0.011 / 0.010 kg m^2 armature [F: 0.009-0.013].
-->
<robot name="torobo">
  <link name="base_link"/>
  <joint name="left_arm/joint_1" type="revolute">
    <parent link="torso_head/link_2"/>
    <child link="left_arm/link_1"/>
    <origin xyz="0.000000 0.177500 0.285000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.134464" upper="4.276057" effort="60" velocity="3.0"/>
  </joint>
  <link name="left_arm/link_1">
    <inertial>
      <origin xyz="0.000000 0.010000 -0.011208" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0018" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.0018"/>
    </inertial>
  </link>
  <joint name="left_arm/joint_2" type="revolute">
    <parent link="left_arm/link_1"/>
    <child link="left_arm/link_2"/>
    <origin xyz="0.000000 0.020000 -0.021000" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.698132" upper="1.745329" effort="60" velocity="3.0"/>
  </joint>
  <link name="left_arm/link_2">
    <inertial>
      <origin xyz="0.000000 0.050000 0.000000" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.00254" ixy="0" ixz="0" iyy="0.00217" iyz="0" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="left_arm/joint_3" type="revolute">
    <parent link="left_arm/link_2"/>
    <child link="left_arm/link_3"/>
    <origin xyz="0.000000 0.100000 0.000000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.705260" upper="2.705260" effort="25" velocity="3.5"/>
  </joint>
  <link name="left_arm/link_3">
    <inertial>
      <origin xyz="0.000000 0.102253 0.000000" rpy="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0.008" ixy="0" ixz="0" iyy="0.0014" iyz="0" izz="0.008"/>
    </inertial>
  </link>
  <joint name="left_arm/joint_4" type="revolute">
    <parent link="left_arm/link_3"/>
    <child link="left_arm/link_4"/>
    <origin xyz="0.000000 0.155000 0.000000" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.785398" upper="1.919862" effort="11" velocity="3.5"/>
  </joint>
  <link name="left_arm/link_4">
    <inertial>
      <origin xyz="0.000000 0.100000 0.000000" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0045" ixy="0" ixz="0" iyy="0.00085" iyz="0" izz="0.0045"/>
    </inertial>
  </link>
  <joint name="left_arm/joint_5" type="revolute">
    <parent link="left_arm/link_4"/>
    <child link="left_arm/link_5"/>
    <origin xyz="0.000000 0.120000 0.000000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.705260" upper="2.705260" effort="11" velocity="4.0"/>
  </joint>
  <link name="left_arm/link_5">
    <inertial>
      <origin xyz="0.000000 0.041325 0.000000" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00278" ixy="0" ixz="0" iyy="0.00076" iyz="0" izz="0.00278"/>
    </inertial>
  </link>
  <joint name="left_arm/joint_6" type="revolute">
    <parent link="left_arm/link_5"/>
    <child link="left_arm/link_6"/>
    <origin xyz="0.000000 0.120000 0.000000" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-1.745329" upper="1.745329" effort="5" velocity="4.0"/>
  </joint>
  <link name="left_arm/link_6">
    <inertial>
      <origin xyz="0.000000 0.012640 0.000000" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.00248" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0022"/>
    </inertial>
  </link>
  <joint name="left_arm/flange_joint" type="fixed">
    <parent link="left_arm/link_6"/>
    <child link="left_arm/flange"/>
    <origin xyz="0.000000 0.057000 0.000000" rpy="0 0 0"/>
  </joint>
  <link name="left_arm/flange"/>
  <joint name="right_arm/joint_1" type="revolute">
    <parent link="torso_head/link_2"/>
    <child link="right_arm/link_1"/>
    <origin xyz="0.000000 -0.177500 0.285000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.134464" upper="4.276057" effort="60" velocity="3.0"/>
  </joint>
  <link name="right_arm/link_1">
    <inertial>
      <origin xyz="0.000000 -0.010000 -0.011208" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0018" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.0018"/>
    </inertial>
  </link>
  <joint name="right_arm/joint_2" type="revolute">
    <parent link="right_arm/link_1"/>
    <child link="right_arm/link_2"/>
    <origin xyz="0.000000 -0.020000 -0.021000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.698132" upper="1.745329" effort="60" velocity="3.0"/>
  </joint>
  <link name="right_arm/link_2">
    <inertial>
      <origin xyz="0.000000 -0.050000 0.000000" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.00254" ixy="0" ixz="0" iyy="0.00217" iyz="0" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="right_arm/joint_3" type="revolute">
    <parent link="right_arm/link_2"/>
    <child link="right_arm/link_3"/>
    <origin xyz="0.000000 -0.100000 0.000000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.705260" upper="2.705260" effort="25" velocity="3.5"/>
  </joint>
  <link name="right_arm/link_3">
    <inertial>
      <origin xyz="0.000000 -0.102253 0.000000" rpy="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0.008" ixy="0" ixz="0" iyy="0.0014" iyz="0" izz="0.008"/>
    </inertial>
  </link>
  <joint name="right_arm/joint_4" type="revolute">
    <parent link="right_arm/link_3"/>
    <child link="right_arm/link_4"/>
    <origin xyz="0.000000 -0.155000 0.000000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.785398" upper="1.919862" effort="11" velocity="3.5"/>
  </joint>
  <link name="right_arm/link_4">
    <inertial>
      <origin xyz="0.000000 -0.100000 0.000000" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0045" ixy="0" ixz="0" iyy="0.00085" iyz="0" izz="0.0045"/>
    </inertial>
  </link>
  <joint name="right_arm/joint_5" type="revolute">
    <parent link="right_arm/link_4"/>
    <child link="right_arm/link_5"/>
    <origin xyz="0.000000 -0.120000 0.000000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.705260" upper="2.705260" effort="11" velocity="4.0"/>
  </joint>
  <link name="right_arm/link_5">
    <inertial>
      <origin xyz="0.000000 -0.041325 0.000000" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00278" ixy="0" ixz="0" iyy="0.00076" iyz="0" izz="0.00278"/>
    </inertial>
  </link>
  <joint name="right_arm/joint_6" type="revolute">
    <parent link="right_arm/link_5"/>
    <child link="right_arm/link_6"/>
    <origin xyz="0.000000 -0.120000 0.000000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.745329" upper="1.745329" effort="5" velocity="4.0"/>
  </joint>
  <link name="right_arm/link_6">
    <inertial>
      <origin xyz="0.000000 -0.012640 0.000000" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.00248" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0022"/>
    </inertial>
  </link>
  <joint name="right_arm/flange_joint" type="fixed">
    <parent link="right_arm/link_6"/>
    <child link="right_arm/flange"/>
    <origin xyz="0.000000 -0.057000 0.000000" rpy="0 0 0"/>
  </joint>
  <link name="right_arm/flange"/>
  <joint name="torso_head/joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="torso_head/link_1"/>
    <origin xyz="0.000000 0.000000 0.900000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.308997" upper="1.308997" effort="100" velocity="1.5"/>
  </joint>
  <link name="torso_head/link_1">
    <inertial>
      <origin xyz="0.000000 0.000000 0.065000" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="torso_head/joint_2" type="revolute">
    <parent link="torso_head/link_1"/>
    <child link="torso_head/link_2"/>
    <origin xyz="0.000000 0.000000 0.130000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.349066" upper="0.872665" effort="150" velocity="1.5"/>
  </joint>
  <link name="torso_head/link_2">
    <inertial>
      <origin xyz="-0.007824 0.000000 0.200000" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.17" ixy="0" ixz="0" iyy="0.165183" iyz="0" izz="0.15"/>
    </inertial>
  </link>
  <joint name="torso_head/joint_3" type="revolute">
    <parent link="torso_head/link_2"/>
    <child link="torso_head/link_3"/>
    <origin xyz="0.000000 0.000000 0.360000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.483530" upper="1.483530" effort="10" velocity="3.0"/>
  </joint>
  <link name="torso_head/link_3">
    <inertial>
      <origin xyz="0.000000 0.000000 0.040000" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
  <joint name="torso_head/joint_4" type="revolute">
    <parent link="torso_head/link_3"/>
    <child link="torso_head/link_4"/>
    <origin xyz="0.000000 0.000000 0.080000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.698132" upper="0.698132" effort="10" velocity="3.0"/>
  </joint>
  <link name="torso_head/link_4">
    <inertial>
      <origin xyz="0.021314 0.000000 0.040000" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.0017704" iyz="0" izz="0.0023003"/>
    </inertial>
  </link>
</robot>
