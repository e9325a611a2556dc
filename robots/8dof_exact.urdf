<?xml version='1.0' encoding='UTF-8'?>
<robot name="fpik_paper_8dof_exact">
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
    <origin xyz="0.0 0.0 1.2" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.17902957342582418 -0.1954595680531579 0.964232321121544"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.2 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.9992001066609779 0.03998933418663416"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1.2 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="-0.139292012382117 0.9890893157107244 0.04795894946129493"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="1.2 0.0 1.8" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.6151271336292627 0.18107434383783255 -0.767353042267212"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="2.2 0.0 2.2" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.7141896055736022 0.028998117317728698 0.6993513541008195"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="2.2 2.2 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="-0.11968826564553231 0.990878557461232 0.06192255994637576"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="1.2 -1.8 2.2" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.5436719779145239 0.59542925734634 0.5915105915590149"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="joint8" type="revolute">
    <parent link="link7"/>
    <child link="link8"/>
    <origin xyz="2.2 1.8 -1.2" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.6919536255915423 -0.49473893963236215 0.5257694947809028"/>
    <limit effort="100.0" velocity="10.0" lower="-100.0" upper="100.0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link8"/>
    <child link="tool"/>
    <origin xyz="2.6 2.4 2.3" rpy="0.0 -0.0 0.0"/>
  </joint>
</robot>
