<?xml version='1.0' encoding='UTF-8'?>
<robot name="fpik_paper_8dof_nominal">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="link3"/>
  <link name="link4"/>
  <link name="link5"/>
  <link name="link6"/>
  <link name="link7"/>
  <link name="link8"/>
  <link name="tool"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 1.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="1.0 0.0 1.5" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.7071067811865475 0.0 -0.7071067811865475"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="2.0 0.0 2.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.7071067811865475 0.0 0.7071067811865475"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="2.0 2.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="1.0 -1.5 2.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.5773502691896258 0.5773502691896258 0.5773502691896258"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint8" type="revolute">
    <parent link="link7"/>
    <child link="link8"/>
    <origin xyz="2.0 1.5 -1.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.5773502691896258 -0.5773502691896258 0.5773502691896258"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link8"/>
    <child link="tool"/>
    <origin xyz="2.5 2.5 2.5" rpy="0.0 -0.0 0.0"/>
  </joint>
</robot>
