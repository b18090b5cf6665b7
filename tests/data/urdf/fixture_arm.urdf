<?xml version="1.0"?>
<!-- Test fixture for `warpcatch convert`: a small tree written the way URDFs from elsewhere are
     (package:// and relative mesh paths, a world link, fixed joints, continuous, prismatic,
     origin rpy, an unnormalised axis, off-diagonal and rotated inertia). The tests copy it
     into a temporary package `fixture_pkg/urdf/` and generate the meshes there with trimesh:
     fixture_pkg/meshes/link1.stl, fixture_pkg/meshes/slider.obj, fixture_pkg/meshes/finger.dae -->
<robot name="fixture_arm">
  <material name="blue"><color rgba="0.1 0.2 0.8 1"/></material>
  <link name="world"/>
  <joint name="world_to_base" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0.1 -0.2 0.05" rpy="0 0 0.3"/>
  </joint>
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.008"/>
    </inertial>
    <visual><geometry><box size="0.2 0.2 0.1"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.2 0.1"/></geometry></collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0.1 -0.2 0.3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.0" effort="40" velocity="2.0"/>
    <dynamics damping="0.5" friction="0.1"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.01 0.02 0.15" rpy="0.3 0.2 -0.1"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.025" iyz="0.0015" izz="0.01"/>
    </inertial>
    <visual><geometry><mesh filename="package://fixture_pkg/meshes/link1.stl"/></geometry></visual>
    <collision><geometry><mesh filename="package://fixture_pkg/meshes/link1.stl" scale="1 1 1.5"/></geometry></collision>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0.05 0.3" rpy="1.5707963267948966 0 0.2"/>
    <axis xyz="0 1 0"/>
    <limit effort="20" velocity="3.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/>
    </inertial>
    <collision><origin xyz="0 0 0.1" rpy="0 0.1 0"/><geometry><cylinder radius="0.04" length="0.2"/></geometry></collision>
  </link>
  <joint name="tip_fixed" type="fixed">
    <parent link="link2"/><child link="link2_tip"/>
    <origin xyz="0 0 0.2" rpy="0.2 0.3 -0.4"/>
  </joint>
  <link name="link2_tip">
    <inertial><mass value="0.2"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="link2_tip"/><child link="slider"/>
    <origin xyz="0.02 0 0.05" rpy="0 -0.5 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.05" upper="0.1" effort="100" velocity="0.5"/>
  </joint>
  <link name="slider">
    <inertial><origin xyz="0.02 0 0"/><mass value="0.3"/><inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/></inertial>
    <visual><geometry><mesh filename="../meshes/slider.obj" scale="0.5"/></geometry></visual>
    <collision><geometry><box size="0.04 0.03 0.02"/></geometry></collision>
  </link>
  <joint name="finger_joint" type="revolute">
    <parent link="slider"/><child link="finger"/>
    <origin xyz="0.05 0.01 0" rpy="-0.3 0.4 1.2"/>
    <axis xyz="0 2 2"/>
    <limit lower="-0.5" upper="1.5" effort="5" velocity="4"/>
  </joint>
  <link name="finger">
    <inertial><origin xyz="0 0 0.02" rpy="0.5 0 0"/><mass value="0.05"/><inertia ixx="2e-5" ixy="1e-6" ixz="0" iyy="3e-5" iyz="0" izz="2.5e-5"/></inertial>
    <visual><geometry><mesh filename="package://fixture_pkg/meshes/finger.dae"/></geometry></visual>
    <collision><geometry><sphere radius="0.01"/></geometry></collision>
  </link>
  <joint name="side_joint" type="revolute">
    <parent link="base"/><child link="side"/>
    <origin xyz="0.1 0 0.05" rpy="0 1.0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
  <link name="side">
    <inertial><mass value="0.4"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
</robot>
