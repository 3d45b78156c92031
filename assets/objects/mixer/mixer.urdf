<?xml version="1.0"?>
<robot name="mixer">
  <mujoco>
    <compiler strippath="false" discardvisual="true" fusestatic="false" />
  </mujoco>
  <link name="bottom">
    <inertial>
      <origin xyz="0.01236098295 0 0.04433136294" rpy="0 0 0" />
      <mass value="0.59" />
      <inertia ixx="0.001025559243" ixy="0" ixz="-0.0003564049084" iyy="0.00221551567" iyz="0" izz="0.001925022655" />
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
  </link>
  <link name="top">
    <inertial>
      <origin xyz="-0.09022026426 0 0.02955946793" rpy="0 0 0" />
      <mass value="0.183" />
      <inertia ixx="0.0001553913327" ixy="0" ixz="-1.997660912e-06" iyy="0.0005493968152" iyz="0" izz="0.0005875349411" />
    </inertial>
    <collision name="top_000">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/top_000.obj" scale="1 1 1" />
      </geometry>
    </collision>
    <collision name="top_001">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/top_001.obj" scale="1 1 1" />
      </geometry>
    </collision>
  </link>
  <joint name="hinge" type="revolute">
    <origin xyz="0.09 0 0.13" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <parent link="bottom" />
    <child link="top" />
    <limit lower="0" upper="3.141592654" effort="50" velocity="50" />
    <dynamics damping="0.01" friction="0" />
  </joint>
</robot>
