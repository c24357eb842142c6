<?xml version="1.0"?>
<!-- Kinova Gen3, 7 DoF, without gripper. Kinematic and inertial figures of the vendor's kortex_description
     (BSD-3), as tabulated in shared/robots/kinova_gen3_7dof.md; visual and collision geometry are capsules
     (a cylinder with a sphere at each end; the base has a flat bottom) running from each link's joint
     origin to the next one. -->
<robot name="kinova_gen3_7dof">
  <material name="gen3_grey"><color rgba="0.75 0.75 0.78 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="-0.000648 -0.000166 0.084487" rpy="0 0 0"/>
      <mass value="1.697"/>
      <inertia ixx="0.004622" ixy="9e-06" ixz="6e-05" iyy="0.004495" iyz="9e-06" izz="0.002079"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.078215" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.15643"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.15643" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.078215" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.15643"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.15643" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
  </link>
  <joint name="joint_1" type="continuous">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.15643" rpy="3.1416 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="39" velocity="1.3963"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="-2.3e-05 -0.010364 -0.07336" rpy="0 0 0"/>
      <mass value="1.3773"/>
      <inertia ixx="0.00457" ixy="1e-06" ixz="2e-06" iyy="0.004831" iyz="0.000448" izz="0.001409"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0026875 -0.06419" rpy="-0.0418434542 3.141592654 0"/>
      <geometry><cylinder radius="0.055" length="0.12849247"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0.005375 -0.12838" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.0026875 -0.06419" rpy="-0.0418434542 3.141592654 0"/>
      <geometry><cylinder radius="0.055" length="0.12849247"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.005375 -0.12838" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="shoulder_link"/>
    <child link="half_arm_1_link"/>
    <origin xyz="0 0.005375 -0.12838" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.41" upper="2.41" effort="39" velocity="1.3963"/>
  </joint>
  <link name="half_arm_1_link">
    <inertial>
      <origin xyz="-4.4e-05 -0.09958 -0.013278" rpy="0 0 0"/>
      <mass value="1.1636"/>
      <inertia ixx="0.011088" ixy="5e-06" ixz="0" iyy="0.001072" iyz="-0.000691" izz="0.011255"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.10519 -0.0031875" rpy="1.540503286 3.141592654 0"/>
      <geometry><cylinder radius="0.05" length="0.21047657"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 -0.21038 -0.006375" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.10519 -0.0031875" rpy="1.540503286 3.141592654 0"/>
      <geometry><cylinder radius="0.05" length="0.21047657"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.21038 -0.006375" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="joint_3" type="continuous">
    <parent link="half_arm_1_link"/>
    <child link="half_arm_2_link"/>
    <origin xyz="0 -0.21038 -0.006375" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="39" velocity="1.3963"/>
  </joint>
  <link name="half_arm_2_link">
    <inertial>
      <origin xyz="-4.4e-05 -0.006641 -0.117892" rpy="0 0 0"/>
      <mass value="1.1636"/>
      <inertia ixx="0.010932" ixy="0" ixz="-7e-06" iyy="0.011127" iyz="0.000606" izz="0.001043"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0031875 -0.10519" rpy="-0.03029304038 3.141592654 0"/>
      <geometry><cylinder radius="0.05" length="0.21047657"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0.006375 -0.21038" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.0031875 -0.10519" rpy="-0.03029304038 3.141592654 0"/>
      <geometry><cylinder radius="0.05" length="0.21047657"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.006375 -0.21038" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="half_arm_2_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 0.006375 -0.21038" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.66" upper="2.66" effort="39" velocity="1.3963"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-1.8e-05 -0.075478 -0.015006" rpy="0 0 0"/>
      <mass value="0.9302"/>
      <inertia ixx="0.008147" ixy="-1e-06" ixz="0" iyy="0.000631" iyz="-0.0005" izz="0.008316"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.104215 -0.0031875" rpy="1.540220051 3.141592654 0"/>
      <geometry><cylinder radius="0.045" length="0.20852747"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 -0.20843 -0.006375" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.104215 -0.0031875" rpy="1.540220051 3.141592654 0"/>
      <geometry><cylinder radius="0.045" length="0.20852747"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.20843 -0.006375" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <joint name="joint_5" type="continuous">
    <parent link="forearm_link"/>
    <child link="spherical_wrist_1_link"/>
    <origin xyz="0 -0.20843 -0.006375" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="9" velocity="1.2218"/>
  </joint>
  <link name="spherical_wrist_1_link">
    <inertial>
      <origin xyz="1e-06 -0.009432 -0.063883" rpy="0 0 0"/>
      <mass value="0.6781"/>
      <inertia ixx="0.001596" ixy="0" ixz="0" iyy="0.001607" iyz="0.000256" izz="0.000399"/>
    </inertial>
    <visual>
      <origin xyz="0 8.7525e-05 -0.052965" rpy="-0.001652504868 3.141592654 0"/>
      <geometry><cylinder radius="0.04" length="0.10593014"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0.00017505 -0.10593" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <collision>
      <origin xyz="0 8.7525e-05 -0.052965" rpy="-0.001652504868 3.141592654 0"/>
      <geometry><cylinder radius="0.04" length="0.10593014"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.00017505 -0.10593" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="spherical_wrist_1_link"/>
    <child link="spherical_wrist_2_link"/>
    <origin xyz="0 0.00017505 -0.10593" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.23" upper="2.23" effort="9" velocity="1.2218"/>
  </joint>
  <link name="spherical_wrist_2_link">
    <inertial>
      <origin xyz="1e-06 -0.045483 -0.00965" rpy="0 0 0"/>
      <mass value="0.6781"/>
      <inertia ixx="0.001641" ixy="0" ixz="0" iyy="0.00041" iyz="-0.000278" izz="0.001641"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.052965 -8.7525e-05" rpy="1.569143822 3.141592654 0"/>
      <geometry><cylinder radius="0.04" length="0.10593014"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 -0.10593 -0.00017505" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.052965 -8.7525e-05" rpy="1.569143822 3.141592654 0"/>
      <geometry><cylinder radius="0.04" length="0.10593014"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.10593 -0.00017505" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="joint_7" type="continuous">
    <parent link="spherical_wrist_2_link"/>
    <child link="bracelet_link"/>
    <origin xyz="0 -0.10593 -0.00017505" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="9" velocity="1.2218"/>
  </joint>
  <link name="bracelet_link">
    <inertial>
      <origin xyz="-9.3e-05 0.000132 -0.022905" rpy="0 0 0"/>
      <mass value="0.364"/>
      <inertia ixx="0.000214" ixy="0" ixz="1e-06" iyy="0.000223" iyz="-2e-06" izz="0.00024"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0307625" rpy="0 3.141592654 0"/>
      <geometry><cylinder radius="0.04" length="0.061525"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.061525" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="gen3_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0307625" rpy="0 3.141592654 0"/>
      <geometry><cylinder radius="0.04" length="0.061525"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.061525" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="end_effector" type="fixed">
    <parent link="bracelet_link"/>
    <child link="end_effector_link"/>
    <origin xyz="0 0 -0.061525" rpy="3.14159265 0 0"/>
  </joint>
  <link name="end_effector_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
</robot>
