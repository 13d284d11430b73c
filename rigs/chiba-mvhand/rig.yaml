# The arm and hand of "Development of Robot Hand with Multi-Vision and Its
# Application to High-Speed Catching" (Chiba University), as tagan models it.
# Nominal (CAD) values: a synthetic or real calibration replaces them.
name: chiba-mvhand
urdf: chiba_mvhand.urdf
base_link: base_link
tool_link: tool
arm_joints: [j1, j2, j3, j4, j5, j6, j7]
home_joints: [0.0, 0.4, 0.0, 1.3, 0.0, 0.9, 0.0]
# Catch pre-shape: a slight cup; every hand camera looks out of the palm.
hand_preshape:
  thumb_base: 0.0
  thumb_prox: 0.30
  thumb_dist: 0.35
  left_base: 0.10
  left_prox: 0.22
  left_dist: 0.30
  right_base: -0.10
  right_prox: 0.35
  right_dist: 0.35
cameras:
  # Fingertips: the widest lenses (equidistant fisheye class).
  - name: thumb_tip
    link: thumb_tip_cam
    lens: {model: kannala-brandt, fx: 170.0, fy: 170.0, cx: 159.5, cy: 99.5, distortion: [0.02, -0.006, 0.001, -0.0002]}
    resolution: [320, 200]
    rate_hz: 120
  - name: left_tip
    link: left_tip_cam
    lens: {model: kannala-brandt, fx: 170.0, fy: 170.0, cx: 159.5, cy: 99.5, distortion: [0.02, -0.006, 0.001, -0.0002]}
    resolution: [320, 200]
    rate_hz: 120
  - name: right_tip
    link: right_tip_cam
    lens: {model: kannala-brandt, fx: 170.0, fy: 170.0, cx: 159.5, cy: 99.5, distortion: [0.02, -0.006, 0.001, -0.0002]}
    resolution: [320, 200]
    rate_hz: 120
  # Finger pads and palm (finger bases): small wide-angle lenses with barrel distortion.
  - name: thumb_pad
    link: thumb_pad_cam
    lens: {model: brown-conrady, fx: 210.0, fy: 210.0, cx: 159.5, cy: 99.5, distortion: [-0.28, 0.09, 0.0, 0.0, -0.012]}
    resolution: [320, 200]
    rate_hz: 120
  - name: left_pad
    link: left_pad_cam
    lens: {model: brown-conrady, fx: 210.0, fy: 210.0, cx: 159.5, cy: 99.5, distortion: [-0.28, 0.09, 0.0, 0.0, -0.012]}
    resolution: [320, 200]
    rate_hz: 120
  - name: right_pad
    link: right_pad_cam
    lens: {model: brown-conrady, fx: 210.0, fy: 210.0, cx: 159.5, cy: 99.5, distortion: [-0.28, 0.09, 0.0, 0.0, -0.012]}
    resolution: [320, 200]
    rate_hz: 120
  - name: palm_left
    link: palm_left_cam
    lens: {model: brown-conrady, fx: 210.0, fy: 210.0, cx: 159.5, cy: 99.5, distortion: [-0.28, 0.09, 0.0, 0.0, -0.012]}
    resolution: [320, 200]
    rate_hz: 120
  - name: palm_right
    link: palm_right_cam
    lens: {model: brown-conrady, fx: 210.0, fy: 210.0, cx: 159.5, cy: 99.5, distortion: [-0.28, 0.09, 0.0, 0.0, -0.012]}
    resolution: [320, 200]
    rate_hz: 120
  # The external high-speed stereo pair: on a bar 1.0 m high, 0.6 m
  # baseline, beside and a little behind the robot (midpoint (-0.5, -1.25,
  # 1.0)), both aimed at (1.35, 0.6, 0.7), i.e. across the workspace towards
  # the thrower. Wide lenses (fx 420 px, 63 deg across) so that both cameras
  # see a 3 m throw from the launch (~4 m away) to the catch and the board in
  # the catch region (~1.7 m away) with room to spare; see the README.
  - name: stereo_left
    world_pose: {quaternion_xyzw: [-0.672039686127, 0.323980883612, -0.289164377535, 0.599819147819], translation_m: [-0.71, -1.04, 1.0]}
    lens: {model: brown-conrady, fx: 420.0, fy: 420.0, cx: 255.5, cy: 255.5, distortion: [-0.08, 0.1, 0.0, 0.0, 0.0]}
    resolution: [512, 512]
    rate_hz: 1000
    bayer: rggb
  - name: stereo_right
    world_pose: {quaternion_xyzw: [-0.704292899063, 0.246114739510, -0.219666094676, 0.628606279141], translation_m: [-0.29, -1.46, 1.0]}
    lens: {model: brown-conrady, fx: 420.0, fy: 420.0, cx: 255.5, cy: 255.5, distortion: [-0.08, 0.1, 0.0, 0.0, 0.0]}
    resolution: [512, 512]
    rate_hz: 1000
    bayer: rggb
targets:
  # On the table in front of the robot, printed side up (board z points down).
  # 8x5 inner corners (9x6 squares): cols + rows odd, so the square colours
  # fix the origin in every view (a 7x5 board looks the same turned 180 deg).
  - name: hand_board
    board: {type: checkerboard, cols: 8, rows: 5, square_m: 0.02}
    mount: world
    pose: {quaternion_xyzw: [1.0, 0.0, 0.0, 0.0], translation_m: [0.44, 0.04, 0.08]}
  # Clipped 0.12 m in front of the palm, printed side facing out of the palm,
  # centred on the palm axis. 9x6 inner corners (10x7 squares of 70 mm,
  # 0.7 x 0.49 m): cols + rows odd, like the hand board. Large squares
  # because the wide stereo lenses see them from ~1.7 m (~18 px a square).
  - name: stereo_board
    board: {type: checkerboard, cols: 9, rows: 6, square_m: 0.07}
    mount: tool
    pose: {quaternion_xyzw: [1.0, 0.0, 0.0, 0.0], translation_m: [-0.28, 0.175, 0.12]}
catch_region: {min_m: [0.35, -0.2, 0.35], max_m: [0.6, 0.2, 0.65]}
