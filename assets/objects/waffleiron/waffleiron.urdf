<?xml version="1.0"?>
<robot name="waffleiron">
  <mujoco>
    <compiler strippath="false" discardvisual="true" fusestatic="false" />
  </mujoco>
  <link name="bottom">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0" />
      <mass value="1.068" />
      <inertia ixx="0.0026077" ixy="0" ixz="0" iyy="0.0020381" iyz="0" izz="0.0045746" />
    </inertial>
    <collision name="bottom_000">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/bottom_000.obj" scale="1 1 1" />
      </geometry>
    </collision>
  </link>
  <link name="top">
    <inertial>
      <origin xyz="-0.07840982089 -2.567284203e-12 0.009079200945" rpy="0 0 0" />
      <mass value="0.145" />
      <inertia ixx="0.0003426620013" ixy="-3.036510593e-14" ixz="9.496890346e-07" iyy="0.0003060177175" iyz="0" izz="0.0006409884973" />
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
    <collision name="top_002">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/top_002.obj" scale="1 1 1" />
      </geometry>
    </collision>
  </link>
  <joint name="hinge" type="revolute">
    <origin xyz="0.075 0 0.02" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <parent link="bottom" />
    <child link="top" />
    <limit lower="0" upper="2.8" effort="50" velocity="50" />
    <dynamics damping="0.01" friction="0" />
  </joint>
</robot>
