<?xml version="1.0"?>
<!-- Franka Emika Panda for qlmpvic, written by assets/panda/make_urdf.py: published kinematics,
     limits, masses and centres of mass; our own primitive geometry and plausible inertias. -->
<robot name="panda">
  <material name="panda_white"><color rgba="0.93 0.93 0.92 1"/></material>
  <material name="panda_dark"><color rgba="0.16 0.16 0.18 1"/></material>
  <link name="panda_link0">
    <inertial>
      <origin xyz="-0.0410 -0.0001 0.0500" rpy="0.000000 0.000000 0.000000"/>
      <mass value="0.629769"/>
      <inertia ixx="0.002456" ixy="0" ixz="0" iyy="0.002456" iyz="0" izz="0.002551"/>
    </inertial>
    <visual>
      <origin xyz="-0.0400 0.0000 0.0100" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.26 0.2 0.02"/></geometry>
      <material name="panda_dark"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 0.0750" rpy="-0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.09" length="0.11"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 0.1300" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.09"/></geometry>
      <material name="panda_white"/>
    </visual>
  </link>
  <link name="panda_link1">
    <inertial>
      <origin xyz="0.0039 0.0021 -0.1750" rpy="0.000000 0.000000 0.000000"/>
      <mass value="4.970684"/>
      <inertia ixx="0.030363" ixy="0" ixz="0" iyy="0.030363" iyz="0" izz="0.008947"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 -0.1250" rpy="-0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 -0.2000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 -0.0500" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.068" length="0.14"/></geometry>
      <material name="panda_dark"/>
    </visual>
  </link>
  <link name="panda_link2">
    <inertial>
      <origin xyz="-0.0031 -0.0287 0.0035" rpy="0.000000 0.000000 0.000000"/>
      <mass value="0.646926"/>
      <inertia ixx="0.002739" ixy="0" ixz="0" iyy="0.002739" iyz="0" izz="0.001164"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 -0.1150 0.0000" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 -0.0400 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 -0.1900 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.065" length="0.12"/></geometry>
      <material name="panda_dark"/>
    </visual>
  </link>
  <link name="panda_link3">
    <inertial>
      <origin xyz="0.0275 0.0393 -0.0665" rpy="0.000000 0.000000 0.000000"/>
      <mass value="3.228604"/>
      <inertia ixx="0.013204" ixy="0" ixz="0" iyy="0.013204" iyz="0" izz="0.004883"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 -0.0850" rpy="-0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.055" length="0.11"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 -0.1400" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 -0.0300" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0413 0.0000 -0.0200" rpy="-0.000000 1.570796 0.000000"/>
      <geometry><cylinder radius="0.05" length="0.0825"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 -0.0200" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0825 0.0000 -0.0200" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0825 0.0000 0.0000" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.061" length="0.13"/></geometry>
      <material name="panda_dark"/>
    </visual>
  </link>
  <link name="panda_link4">
    <inertial>
      <origin xyz="-0.0532 0.1044 0.0275" rpy="0.000000 0.000000 0.000000"/>
      <mass value="3.587895"/>
      <inertia ixx="0.029623" ixy="0" ixz="0" iyy="0.029623" iyz="0" izz="0.005427"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.061" length="0.12"/></geometry>
      <material name="panda_dark"/>
    </visual>
    <visual>
      <origin xyz="-0.0413 0.0650 0.0000" rpy="-0.544864 -1.570796 0.000000"/>
      <geometry><cylinder radius="0.05" length="0.0965"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0400 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="-0.0825 0.0900 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="-0.0825 0.1300 0.0000" rpy="-1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.055" length="0.08"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="-0.0825 0.0900 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="-0.0825 0.1700 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="panda_white"/>
    </visual>
  </link>
  <link name="panda_link5">
    <inertial>
      <origin xyz="-0.0120 0.0411 -0.0384" rpy="0.000000 0.000000 0.000000"/>
      <mass value="1.225946"/>
      <inertia ixx="0.007151" ixy="0" ixz="0" iyy="0.007151" iyz="0" izz="0.001532"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 -0.1400" rpy="-0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.055" length="0.16"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 -0.2200" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 -0.0600" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0400 -0.0700" rpy="-0.000000 3.141593 0.000000"/>
      <geometry><cylinder radius="0.045" length="0.06"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0400 -0.0400" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0400 -0.1000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.053" length="0.11"/></geometry>
      <material name="panda_dark"/>
    </visual>
  </link>
  <link name="panda_link6">
    <inertial>
      <origin xyz="0.0601 -0.0141 -0.0105" rpy="0.000000 0.000000 0.000000"/>
      <mass value="1.666555"/>
      <inertia ixx="0.003041" ixy="0" ixz="0" iyy="0.003041" iyz="0" izz="0.002083"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.053" length="0.1"/></geometry>
      <material name="panda_dark"/>
    </visual>
    <visual>
      <origin xyz="0.0490 0.0000 0.0000" rpy="-0.000000 1.570796 0.000000"/>
      <geometry><cylinder radius="0.045" length="0.078"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0100 0.0000 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0880 0.0000 0.0000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0880 0.0000 0.0000" rpy="1.570796 0.000000 0.000000"/>
      <geometry><cylinder radius="0.048" length="0.1"/></geometry>
      <material name="panda_dark"/>
    </visual>
  </link>
  <link name="panda_link7">
    <inertial>
      <origin xyz="0.0105 -0.0043 0.0616" rpy="0.000000 0.000000 0.000000"/>
      <mass value="0.735522"/>
      <inertia ixx="0.000985" ixy="0" ixz="0" iyy="0.000985" iyz="0" izz="0.000745"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0500" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 0.1000" rpy="0.000000 0.000000 0.000000"/>
      <geometry><cylinder radius="0.04" length="0.014"/></geometry>
      <material name="panda_dark"/>
    </visual>
  </link>
  <link name="panda_link8"/>
  <link name="panda_hand">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0400" rpy="0.000000 0.000000 0.000000"/>
      <mass value="0.73"/>
      <inertia ixx="0.000681" ixy="0" ixz="0" iyy="0.000681" iyz="0" izz="0.000584"/>
    </inertial>
    <!-- The hand's shell: a bar 0.2 m across with rounded ends (a box and two
         cylinders along x), as the Franka hand looks from the front. -->
    <visual>
      <origin xyz="0.0000 0.0000 0.0350" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.05 0.135 0.065"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0675 0.0350" rpy="0.000000 1.570796 0.000000"/>
      <geometry><cylinder radius="0.0325" length="0.05"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 -0.0675 0.0350" rpy="0.000000 1.570796 0.000000"/>
      <geometry><cylinder radius="0.0325" length="0.05"/></geometry>
      <material name="panda_white"/>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 0.0050" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.06 0.06 0.01"/></geometry>
      <material name="panda_dark"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0000 0.0350" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.05 0.2 0.065"/></geometry>
    </collision>
  </link>
  <link name="panda_leftfinger">
    <inertial>
      <origin xyz="0.0000 0.0100 0.0200" rpy="0.000000 0.000000 0.000000"/>
      <mass value="0.015"/>
      <inertia ixx="0.000002" ixy="0" ixz="0" iyy="0.000002" iyz="0" izz="0.000001"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 0.0085 0.0250" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.02 0.017 0.05"/></geometry>
      <material name="panda_dark"/>
    </visual>
    <collision>
      <origin xyz="0.0000 0.0085 0.0250" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.02 0.017 0.05"/></geometry>
    </collision>
  </link>
  <link name="panda_rightfinger">
    <inertial>
      <origin xyz="0.0000 -0.0100 0.0200" rpy="0.000000 0.000000 0.000000"/>
      <mass value="0.015"/>
      <inertia ixx="0.000002" ixy="0" ixz="0" iyy="0.000002" iyz="0" izz="0.000001"/>
    </inertial>
    <visual>
      <origin xyz="0.0000 -0.0085 0.0250" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.02 0.017 0.05"/></geometry>
      <material name="panda_dark"/>
    </visual>
    <collision>
      <origin xyz="0.0000 -0.0085 0.0250" rpy="0.000000 0.000000 0.000000"/>
      <geometry><box size="0.02 0.017 0.05"/></geometry>
    </collision>
  </link>
  <link name="panda_tcp"/>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0.0000000000 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963268 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963268 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963268 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963268 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963268 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963268 0.0000000000 0.0000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0.0000000000 0.0000000000 0.0000000000"/>
  </joint>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/>
    <child link="panda_hand"/>
    <origin xyz="0 0 0" rpy="0.0000000000 0.0000000000 -0.7853981634"/>
  </joint>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0.0000000000 0.0000000000 0.0000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0.0000000000 0.0000000000 0.0000000000"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <joint name="panda_hand_tcp_joint" type="fixed">
    <parent link="panda_hand"/>
    <child link="panda_tcp"/>
    <origin xyz="0 0 0.1034" rpy="0.0000000000 0.0000000000 0.0000000000"/>
  </joint>
</robot>
