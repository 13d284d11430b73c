<?xml version="1.0"?>
<!--
  chiba_mvhand: the 7-DOF arm and three-fingered multi-vision hand of
  "Development of Robot Hand with Multi-Vision and Its Application to
  High-Speed Catching" (Chiba University), as modelled by tagan.

  Dimensions are nominal (the paper gives no drawings): upper arm 0.30 m,
  forearm 0.30 m, first axis inclined 45 deg in the base x-z plane (toward
  +x, the front), 50:1 fast joints. The hand cameras sit at CAD (nominal)
  poses; their real poses come from tagan's calibration bundle.

  Arm layout (all link frames aligned with base_link at q = 0):
    j1  shoulder, axis (1,0,1)/sqrt2 at (0,0,0.20): inclined 45 deg
    j2  shoulder pitch, axis y   } j1, j2, j3 meet at the shoulder centre,
    j3  upper-arm roll, axis z   } 0.25 m along the j1 axis: (0.1768,0,0.3768)
    j4  elbow pitch, axis y, 0.30 m above the shoulder
    j5  forearm roll, axis z     } j5, j6, j7 meet at the wrist centre,
    j6  wrist pitch, axis y      } 0.30 m beyond the elbow
    j7  wrist yaw, axis x
    flange 0.06 m beyond the wrist centre; palm on the flange; tool at the
    palm surface centre (0.02 m above the flange), z = palm normal (out of
    the palm), x toward the thumb.
  Hand: thumb at the +x edge of the palm, left (+y) and right (-y) fingers
  side by side at the -x edge. Each finger: <f>_base (spread, about the
  palm normal), <f>_prox and <f>_dist (flexion about the finger's local y;
  positive = curl toward the palm centre). Cameras use the optical
  convention (z along the optical axis, x right, y down).
-->
<robot name="chiba_mvhand">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.20"/></geometry>
    </visual>
  </link>

  <!-- arm -->
  <link name="shoulder_link">
    <visual>
      <origin xyz="0.0884 0 0.0884" rpy="0 0.785398163397 0"/>
      <geometry><cylinder radius="0.05" length="0.25"/></geometry>
    </visual>
  </link>
  <link name="shoulder_pitch_link"/>
  <link name="upper_arm_link">
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.30"/></geometry>
    </visual>
  </link>
  <link name="elbow_link"/>
  <link name="forearm_link">
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.30"/></geometry>
    </visual>
  </link>
  <link name="wrist_pitch_link"/>
  <link name="wrist_yaw_link">
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.06"/></geometry>
    </visual>
  </link>
  <link name="flange"/>

  <joint name="j1" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
    <axis xyz="0.707106781187 0 0.707106781187"/>
    <limit lower="-2.967" upper="2.967" effort="80" velocity="5.0"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="shoulder_link"/>
    <child link="shoulder_pitch_link"/>
    <origin xyz="0.176776695297 0 0.176776695297" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.618" upper="2.618" effort="80" velocity="5.0"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="shoulder_pitch_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="40" velocity="6.0"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="elbow_link"/>
    <origin xyz="0 0 0.30" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.175" upper="2.618" effort="40" velocity="6.0"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="elbow_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="15" velocity="7.0"/>
  </joint>
  <joint name="j6" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_pitch_link"/>
    <origin xyz="0 0 0.30" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.618" upper="2.618" effort="8" velocity="8.0"/>
  </joint>
  <joint name="j7" type="revolute">
    <parent link="wrist_pitch_link"/>
    <child link="wrist_yaw_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.618" upper="2.618" effort="8" velocity="8.0"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_yaw_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>

  <!-- hand -->
  <link name="palm">
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><box size="0.08 0.07 0.02"/></geometry>
    </visual>
  </link>
  <link name="tool"/>
  <joint name="palm_joint" type="fixed">
    <parent link="flange"/>
    <child link="palm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="palm"/>
    <child link="tool"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
  </joint>

  <!-- palm cameras at the left and right finger bases, tilted inward -->
  <link name="palm_left_cam"/>
  <link name="palm_right_cam"/>
  <joint name="palm_left_cam_joint" type="fixed">
    <parent link="palm"/>
    <child link="palm_left_cam"/>
    <origin xyz="-0.018 0.025 0.023" rpy="0 0.22 0"/>
  </joint>
  <joint name="palm_right_cam_joint" type="fixed">
    <parent link="palm"/>
    <child link="palm_right_cam"/>
    <origin xyz="-0.018 -0.025 0.023" rpy="0 0.27 0"/>
  </joint>

  <!-- thumb (+x edge; local x points to the palm centre) -->
  <link name="thumb_knuckle">
    <visual><origin xyz="0 0 0.006"/><geometry><box size="0.016 0.016 0.012"/></geometry></visual>
  </link>
  <link name="thumb_proximal">
    <visual><origin xyz="0 0 0.0175"/><geometry><box size="0.012 0.014 0.035"/></geometry></visual>
  </link>
  <link name="thumb_distal">
    <visual><origin xyz="0 0 0.015"/><geometry><box size="0.011 0.013 0.030"/></geometry></visual>
  </link>
  <link name="thumb_pad_cam"/>
  <link name="thumb_tip_cam"/>
  <joint name="thumb_base" type="revolute">
    <parent link="palm"/>
    <child link="thumb_knuckle"/>
    <origin xyz="0.03 0 0.02" rpy="0 0 3.14159265359"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="1.0" velocity="20.0"/>
  </joint>
  <joint name="thumb_prox" type="revolute">
    <parent link="thumb_knuckle"/>
    <child link="thumb_proximal"/>
    <origin xyz="0 0 0.012" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="1.8" effort="1.0" velocity="20.0"/>
  </joint>
  <joint name="thumb_dist" type="revolute">
    <parent link="thumb_proximal"/>
    <child link="thumb_distal"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="1.8" effort="0.5" velocity="20.0"/>
  </joint>
  <joint name="thumb_pad_cam_joint" type="fixed">
    <parent link="thumb_proximal"/>
    <child link="thumb_pad_cam"/>
    <origin xyz="0.006 0 0.02" rpy="0 0.10 0"/>
  </joint>
  <joint name="thumb_tip_cam_joint" type="fixed">
    <parent link="thumb_distal"/>
    <child link="thumb_tip_cam"/>
    <origin xyz="0 0 0.03" rpy="0 -0.15 0"/>
  </joint>

  <!-- left finger (-x edge, +y side) -->
  <link name="left_knuckle">
    <visual><origin xyz="0 0 0.006"/><geometry><box size="0.016 0.016 0.012"/></geometry></visual>
  </link>
  <link name="left_proximal">
    <visual><origin xyz="0 0 0.0175"/><geometry><box size="0.012 0.014 0.035"/></geometry></visual>
  </link>
  <link name="left_distal">
    <visual><origin xyz="0 0 0.015"/><geometry><box size="0.011 0.013 0.030"/></geometry></visual>
  </link>
  <link name="left_pad_cam"/>
  <link name="left_tip_cam"/>
  <joint name="left_base" type="revolute">
    <parent link="palm"/>
    <child link="left_knuckle"/>
    <origin xyz="-0.03 0.025 0.02" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="1.0" velocity="20.0"/>
  </joint>
  <joint name="left_prox" type="revolute">
    <parent link="left_knuckle"/>
    <child link="left_proximal"/>
    <origin xyz="0 0 0.012" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="1.8" effort="1.0" velocity="20.0"/>
  </joint>
  <joint name="left_dist" type="revolute">
    <parent link="left_proximal"/>
    <child link="left_distal"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="1.8" effort="0.5" velocity="20.0"/>
  </joint>
  <joint name="left_pad_cam_joint" type="fixed">
    <parent link="left_proximal"/>
    <child link="left_pad_cam"/>
    <origin xyz="0.006 0 0.02" rpy="0 0.10 0"/>
  </joint>
  <joint name="left_tip_cam_joint" type="fixed">
    <parent link="left_distal"/>
    <child link="left_tip_cam"/>
    <origin xyz="0 0 0.03" rpy="0 -0.15 0"/>
  </joint>

  <!-- right finger (-x edge, -y side) -->
  <link name="right_knuckle">
    <visual><origin xyz="0 0 0.006"/><geometry><box size="0.016 0.016 0.012"/></geometry></visual>
  </link>
  <link name="right_proximal">
    <visual><origin xyz="0 0 0.0175"/><geometry><box size="0.012 0.014 0.035"/></geometry></visual>
  </link>
  <link name="right_distal">
    <visual><origin xyz="0 0 0.015"/><geometry><box size="0.011 0.013 0.030"/></geometry></visual>
  </link>
  <link name="right_pad_cam"/>
  <link name="right_tip_cam"/>
  <joint name="right_base" type="revolute">
    <parent link="palm"/>
    <child link="right_knuckle"/>
    <origin xyz="-0.03 -0.025 0.02" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="1.0" velocity="20.0"/>
  </joint>
  <joint name="right_prox" type="revolute">
    <parent link="right_knuckle"/>
    <child link="right_proximal"/>
    <origin xyz="0 0 0.012" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="1.8" effort="1.0" velocity="20.0"/>
  </joint>
  <joint name="right_dist" type="revolute">
    <parent link="right_proximal"/>
    <child link="right_distal"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="1.8" effort="0.5" velocity="20.0"/>
  </joint>
  <joint name="right_pad_cam_joint" type="fixed">
    <parent link="right_proximal"/>
    <child link="right_pad_cam"/>
    <origin xyz="0.006 0 0.02" rpy="0 0.10 0"/>
  </joint>
  <joint name="right_tip_cam_joint" type="fixed">
    <parent link="right_distal"/>
    <child link="right_tip_cam"/>
    <origin xyz="0 0 0.03" rpy="0 -0.15 0"/>
  </joint>
</robot>
