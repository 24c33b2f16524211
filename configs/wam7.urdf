<?xml version="1.0"?>
<!-- Barrett WAM 7-DoF, written by tools/make_wam_urdf.py (see its docstring for sources). -->
<!-- Base frame = shoulder centre (DH frame 0): z up along J1, x towards the paper's targets. -->
<robot name="wam7">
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
      <origin xyz="-0.03946592 -0.11927695 6.82200000000073e-05" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="2.17266212"/>
      <inertia ixx="0.01067491" ixy="-4.503e-05" ixz="0.00135557" iyy="0.01058659" iyz="0.00011002" izz="0.00282036"/>
    </inertial>
  </link>
  <joint name="j5_wrist_yaw" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.045 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.76" upper="1.24" velocity="19.83" effort="12.4"/>
    <dynamics damping="0.025" friction="0.323"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="5.483e-05 0.0014849300000000017 0.27113714" rpy="-1.5707963267948966 0.0 0.0"/>
      <mass value="0.35655692"/>
      <inertia ixx="0.00037112" ixy="8e-08" ixz="3e-08" iyy="0.00019434" iyz="1.613e-05" izz="0.00038209"/>
    </inertial>
  </link>
  <joint name="j6_wrist_pitch" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.0 0.0 0.3" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" velocity="19.83" effort="12.4"/>
    <dynamics damping="0.039" friction="0.315"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="-5.923e-05 -0.02419052 -0.01686123" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="0.40915886"/>
      <inertia ixx="0.00054889" ixy="-1.9e-07" ixz="1e-07" iyy="0.00023846" iyz="4.43e-05" izz="0.00045133"/>
    </inertial>
  </link>
  <joint name="j7_palm_twist" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="38.11" effort="2.2"/>
    <dynamics damping="0.004" friction="0.066"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0.00014836 7.252e-05 0.057548150000000006" rpy="0.0 0.0 0.0"/>
      <mass value="0.0754827"/>
      <inertia ixx="3.911e-05" ixy="-1.9e-07" ixz="-0.0" iyy="3.877e-05" iyz="-0.0" izz="7.614e-05"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link7"/>
    <child link="tool"/>
    <origin xyz="0.0 0.0 0.0609" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="tool"/>
</robot>
