<?xml version="1.0"?>
<robot name="box">
  <mujoco>
    <compiler strippath="false" discardvisual="true" fusestatic="false" />
  </mujoco>
  <link name="bottom">
    <inertial>
      <origin xyz="0 0 0.02497685169" rpy="0 0 0" />
      <mass value="0.964" />
      <inertia ixx="0.002895525359" ixy="0" ixz="0" iyy="0.004181454028" iyz="0" izz="0.006135563011" />
    </inertial>
    <collision name="bottom_000">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_000.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="bottom_001">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_001.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="bottom_002">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_002.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="bottom_003">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_003.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="bottom_004">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_004.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="bottom_005">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_005.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="bottom_006">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_006.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="bottom_007">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_007.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="bottom_008">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_008.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="bottom_009">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_009.obj" scale="1 1 1" />
      </geometry>
    </collision>
  </link>
  <link name="top">
    <inertial>
      <origin xyz="-0.0935 0 0.006" rpy="0 0 0" />
      <mass value="0.13" />
      <inertia ixx="0.0002138933333" ixy="0" ixz="0" iyy="0.0003803908333" iyz="0" izz="0.0005911641667" />
    </inertial>
    <collision name="top_000">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/top_000.obj" scale="1 1 1" />
      </geometry>
    </collision>
  </link>
  <joint name="hinge" type="revolute">
    <origin xyz="0.09 0 0.07" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <parent link="bottom" />
    <child link="top" />
    <limit lower="0" upper="2.6" effort="50" velocity="50" />
    <dynamics damping="0.01" friction="0" />
  </joint>
</robot>
