<?xml version="1.0"?>
<!-- Barrett WAM 4-DoF, written by tools/make_wam_urdf.py (see its docstring for sources). -->
<!-- Base frame = shoulder centre (DH frame 0): z up along J1, x towards the paper's targets. -->
<robot name="wam4">
  <link name="base"/>
  <joint name="j1_base_yaw" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" velocity="2.39" effort="82.1"/>
    <dynamics damping="1.142" friction="2.516"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="-0.00443 -0.0006599999999999925 -0.12189" rpy="-1.5707963267948966 0.0 0.0"/>
      <mass value="10.7677"/>
      <inertia ixx="0.13488033" ixy="0.00213041" ixz="0.00012485" iyy="0.11328369" iyz="-0.00068555" izz="0.0904633"/>
    </inertial>
  </link>
  <joint name="j2_shoulder_pitch" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" velocity="3.55" effort="109.5"/>
    <dynamics damping="0.946" friction="2.581"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="-0.00237 -0.015419999999999998 0.03106" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="3.8749"/>
      <inertia ixx="0.02140958" ixy="-0.00027172" ixz="-2.461e-05" iyy="0.01377875" iyz="0.0018192" izz="0.01558906"/>
    </inertial>
  </link>
  <joint name="j3_shoulder_twist" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" velocity="5.96" effort="65.2"/>
    <dynamics damping="0.309" friction="2.038"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.006739999999999996 3.0000000000012706e-05 0.34249000000000007" rpy="-1.5707963267948966 0.0 0.0"/>
      <mass value="1.8023"/>
      <inertia ixx="0.05911077" ixy="0.00249612" ixz="-7.38e-06" iyy="0.0032455" iyz="1.767e-05" izz="0.05927043"/>
    </inertial>
  </link>
  <joint name="j4_elbow" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.045 0.0 0.55" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="3.1" velocity="5.57" effort="31.2"/>
    <dynamics damping="0.255" friction="0.956"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.03405 -0.14054 -2.9999999999991395e-05" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="1.0651"/>
      <inertia ixx="0.01848577" ixy="-2.19e-06" ixz="0.00160868" iyy="0.01891658" iyz="-5.15e-06" izz="0.00197517"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link4"/>
    <child link="tool"/>
    <origin xyz="-0.045 -0.36 2.2043642384652358e-17" rpy="1.5707963267948966 0.0 0.0"/>
  </joint>
  <link name="tool"/>
</robot>
