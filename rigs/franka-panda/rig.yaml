# Franka Emika Panda with one wrist camera (Intel RealSense, 1280x720), the
# rig of the public hand-eye set kvasios/franka-handeye. The URDF is the
# plain Panda URDF (MIT, see README.txt beside it).
name: franka-panda
urdf: panda.urdf
base_link: panda_link0
tool_link: panda_hand
# O_T_EE: the end effector is 0.1034 m along the hand's z axis.
tool_offset: {quaternion_xyzw: [0.0, 0.0, 0.0, 1.0], translation_m: [0.0, 0.0, 0.1034]}
arm_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
home_joints: [0.0, -0.2, 0.0, -2.4, 0.0, 2.2, 0.7]
cameras:
  - name: wrist
    # Nominal (CAD-like) mounting: 90 deg about the EE z axis, 5 cm off axis.
    tool_pose: {quaternion_xyzw: [0.0, 0.0, 0.7071067811865476, 0.7071067811865476], translation_m: [0.05, 0.01, -0.04]}
    # RealSense factory intrinsics as recorded with the data set.
    lens:
      model: brown-conrady
      fx: 634.578369140625
      fy: 634.056396484375
      cx: 641.9505615234375
      cy: 358.99456787109375
      distortion: [-0.06063492223620415, 0.07267043739557266, -0.000246976938797161, 0.0005311704007908702, -0.02355414256453514]
    resolution: [1280, 720]
    rate_hz: 30
targets:
  - name: charuco
    board: {type: charuco, squares_x: 5, squares_y: 7, square_m: 0.034, marker_m: 0.028, dictionary: DICT_6X6_250}
    mount: world
    # Roughly on the table below the home pose, printed side up.
    pose: {quaternion_xyzw: [1.0, 0.0, 0.0, 0.0], translation_m: [0.5, 0.1, 0.0]}
