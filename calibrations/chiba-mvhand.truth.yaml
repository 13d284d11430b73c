# tagan calibration bundle (schema 2). Poses: parent_from_cam maps camera
# coordinates to the parent frame (tool or world); quaternions are [x, y, z, w].
schema_version: 2
rig:
  name: chiba-mvhand
  hash_sha256: 73a95c0584b12766fe0f7348ac2b6b923393dd9107eb43cdc08705b1b15889a7
  fingerprint:
    base_link: base_link
    tool_link: tool
    tool_offset:
      xyz:
      - 0.0
      - 0.0
      - 0.0
      rpy:
      - 0.0
      - 0.0
      - 0.0
    joints:
    - name: j1
      type: revolute
      parent: base_link
      child: shoulder_link
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.2
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.7071067811865475
      - 0.0
      - 0.7071067811865475
      limits:
      - -2.967
      - 2.967
    - name: j2
      type: revolute
      parent: shoulder_link
      child: shoulder_pitch_link
      origin:
        xyz:
        - 0.176776695297
        - 0.0
        - 0.176776695297
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 1.0
      - 0.0
      limits:
      - -2.618
      - 2.618
    - name: j3
      type: revolute
      parent: shoulder_pitch_link
      child: upper_arm_link
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.0
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 0.0
      - 1.0
      limits:
      - -2.967
      - 2.967
    - name: j4
      type: revolute
      parent: upper_arm_link
      child: elbow_link
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.3
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 1.0
      - 0.0
      limits:
      - -0.175
      - 2.618
    - name: j5
      type: revolute
      parent: elbow_link
      child: forearm_link
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.0
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 0.0
      - 1.0
      limits:
      - -2.967
      - 2.967
    - name: j6
      type: revolute
      parent: forearm_link
      child: wrist_pitch_link
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.3
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 1.0
      - 0.0
      limits:
      - -2.618
      - 2.618
    - name: j7
      type: revolute
      parent: wrist_pitch_link
      child: wrist_yaw_link
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.0
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits:
      - -2.618
      - 2.618
    - name: flange_joint
      type: fixed
      parent: wrist_yaw_link
      child: flange
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.06
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: palm_joint
      type: fixed
      parent: flange
      child: palm
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.0
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: tool_joint
      type: fixed
      parent: palm
      child: tool
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.02
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: thumb_base
      type: revolute
      parent: palm
      child: thumb_knuckle
      origin:
        xyz:
        - 0.03
        - 0.0
        - 0.02
        rpy:
        - 0.0
        - 0.0
        - -3.1415926535895866
      axis:
      - 0.0
      - 0.0
      - 1.0
      limits:
      - -0.5
      - 0.5
    - name: thumb_prox
      type: revolute
      parent: thumb_knuckle
      child: thumb_proximal
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.012
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 1.0
      - 0.0
      limits:
      - -0.3
      - 1.8
    - name: thumb_dist
      type: revolute
      parent: thumb_proximal
      child: thumb_distal
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.035
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 1.0
      - 0.0
      limits:
      - -0.2
      - 1.8
    - name: thumb_tip_cam_joint
      type: fixed
      parent: thumb_distal
      child: thumb_tip_cam
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.03
        rpy:
        - 0.0
        - -0.15
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: left_base
      type: revolute
      parent: palm
      child: left_knuckle
      origin:
        xyz:
        - -0.03
        - 0.025
        - 0.02
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 0.0
      - 1.0
      limits:
      - -1.0
      - 1.0
    - name: left_prox
      type: revolute
      parent: left_knuckle
      child: left_proximal
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.012
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 1.0
      - 0.0
      limits:
      - -0.3
      - 1.8
    - name: left_dist
      type: revolute
      parent: left_proximal
      child: left_distal
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.035
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 1.0
      - 0.0
      limits:
      - -0.2
      - 1.8
    - name: left_tip_cam_joint
      type: fixed
      parent: left_distal
      child: left_tip_cam
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.03
        rpy:
        - 0.0
        - -0.15
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: right_base
      type: revolute
      parent: palm
      child: right_knuckle
      origin:
        xyz:
        - -0.03
        - -0.025
        - 0.02
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 0.0
      - 1.0
      limits:
      - -1.0
      - 1.0
    - name: right_prox
      type: revolute
      parent: right_knuckle
      child: right_proximal
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.012
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 1.0
      - 0.0
      limits:
      - -0.3
      - 1.8
    - name: right_dist
      type: revolute
      parent: right_proximal
      child: right_distal
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.035
        rpy:
        - 0.0
        - 0.0
        - 0.0
      axis:
      - 0.0
      - 1.0
      - 0.0
      limits:
      - -0.2
      - 1.8
    - name: right_tip_cam_joint
      type: fixed
      parent: right_distal
      child: right_tip_cam
      origin:
        xyz:
        - 0.0
        - 0.0
        - 0.03
        rpy:
        - 0.0
        - -0.15
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: thumb_pad_cam_joint
      type: fixed
      parent: thumb_proximal
      child: thumb_pad_cam
      origin:
        xyz:
        - 0.006
        - 0.0
        - 0.02
        rpy:
        - 0.0
        - 0.1
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: left_pad_cam_joint
      type: fixed
      parent: left_proximal
      child: left_pad_cam
      origin:
        xyz:
        - 0.006
        - 0.0
        - 0.02
        rpy:
        - 0.0
        - 0.1
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: right_pad_cam_joint
      type: fixed
      parent: right_proximal
      child: right_pad_cam
      origin:
        xyz:
        - 0.006
        - 0.0
        - 0.02
        rpy:
        - 0.0
        - 0.1
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: palm_left_cam_joint
      type: fixed
      parent: palm
      child: palm_left_cam
      origin:
        xyz:
        - -0.018
        - 0.025
        - 0.023
        rpy:
        - 0.0
        - 0.22
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    - name: palm_right_cam_joint
      type: fixed
      parent: palm
      child: palm_right_cam
      origin:
        xyz:
        - -0.018
        - -0.025
        - 0.023
        rpy:
        - 0.0
        - 0.26999999999999996
        - 0.0
      axis:
      - 1.0
      - 0.0
      - 0.0
      limits: null
    hand_preshape:
      left_base: 0.1
      left_dist: 0.3
      left_prox: 0.22
      right_base: -0.1
      right_dist: 0.35
      right_prox: 0.35
      thumb_base: 0.0
      thumb_dist: 0.35
      thumb_prox: 0.3
    cameras:
    - name: thumb_tip
      kind: hand
      link: thumb_tip_cam
      resolution:
      - 320
      - 200
      lens_model: kannala-brandt
    - name: left_tip
      kind: hand
      link: left_tip_cam
      resolution:
      - 320
      - 200
      lens_model: kannala-brandt
    - name: right_tip
      kind: hand
      link: right_tip_cam
      resolution:
      - 320
      - 200
      lens_model: kannala-brandt
    - name: thumb_pad
      kind: hand
      link: thumb_pad_cam
      resolution:
      - 320
      - 200
      lens_model: brown-conrady
    - name: left_pad
      kind: hand
      link: left_pad_cam
      resolution:
      - 320
      - 200
      lens_model: brown-conrady
    - name: right_pad
      kind: hand
      link: right_pad_cam
      resolution:
      - 320
      - 200
      lens_model: brown-conrady
    - name: palm_left
      kind: hand
      link: palm_left_cam
      resolution:
      - 320
      - 200
      lens_model: brown-conrady
    - name: palm_right
      kind: hand
      link: palm_right_cam
      resolution:
      - 320
      - 200
      lens_model: brown-conrady
    - name: stereo_left
      kind: external
      link: null
      resolution:
      - 512
      - 512
      lens_model: brown-conrady
    - name: stereo_right
      kind: external
      link: null
      resolution:
      - 512
      - 512
      lens_model: brown-conrady
    targets:
    - name: hand_board
      mount: world
      board:
        type: checkerboard
        cols: 8
        rows: 5
        square_m: 0.02
    - name: stereo_board
      mount: tool
      board:
        type: checkerboard
        cols: 9
        rows: 6
        square_m: 0.07
provenance:
  created_utc: "2026-12-15T03:05:21Z"
  tool: tagan 0.1.0
  method: synthetic-truth
  capture_set: null
  solver: null
  iterations: null
  final_cost: null
  notes: tagan synth instance, seed 1
cameras:
- name: thumb_tip
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: kannala-brandt
    fx: 164.76301350894246
    fy: 164.61895751840416
    cx: 157.1636097576112
    cy: 102.49680685761729
    distortion:
    - 0.021021575747163304
    - -0.007157427117458905
    - -0.003776934245393393
    - -0.008931558685319741
  parent_from_cam:
    quaternion_xyzw:
    - -0.24298871198496275
    - 0.02137551573861282
    - 0.9697844647131076
    - 0.0042029960632912625
    translation_m:
    - 0.002787157861013155
    - -0.0008557718751557765
    - 0.07000113180851722
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
- name: left_tip
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: kannala-brandt
    fx: 168.75385670154242
    fy: 168.73999105997842
    cx: 161.92806841965682
    cy: 97.47440548812312
    distortion:
    - 0.015367543322222723
    - -0.0006380702443155835
    - -0.0022810039064809755
    - 0.001954402869007045
  parent_from_cam:
    quaternion_xyzw:
    - -0.01959087672661044
    - 0.18532170594668343
    - 0.04364781609671165
    - 0.9815125730239432
    translation_m:
    - -0.00823469111153573
    - 0.02761016099857192
    - 0.0715272665415286
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
- name: right_tip
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: kannala-brandt
    fx: 164.85742405788062
    fy: 164.68072228876736
    cx: 154.1854444018535
    cy: 102.75104158766003
    distortion:
    - 0.02637875590938666
    - -0.005946922234816765
    - 0.0032636328326014078
    - 0.005445972301117104
  parent_from_cam:
    quaternion_xyzw:
    - 0.014713078123419095
    - 0.27881594208595717
    - -0.05450847532894136
    - 0.958683483683832
    translation_m:
    - 0.001679820985984202
    - -0.027727026316988212
    - 0.0686757481407608
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
- name: thumb_pad
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 209.24558061802801
    fy: 209.69255439707766
    cx: 161.96332054081702
    cy: 102.95236256253384
    distortion:
    - -0.20017029623729493
    - 0.08496092776094252
    - -0.00010329111876046199
    - 0.00010334383105047184
    - -0.01712341372328966
  parent_from_cam:
    quaternion_xyzw:
    - 0.2037273882854269
    - -0.004187343985028057
    - -0.9790126000357987
    - 0.0034563541333086905
    translation_m:
    - 0.01686825154703311
    - -0.0006731330725710164
    - 0.029113253191842495
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
- name: left_pad
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 219.907301568421
    fy: 220.4274700290375
    cx: 155.19730084397267
    cy: 96.40722360973137
    distortion:
    - -0.27790342016504727
    - 0.09224577606712435
    - -0.0005292334918397493
    - -0.00022866496876017156
    - -0.005049129488958694
  parent_from_cam:
    quaternion_xyzw:
    - -0.0029879172071441895
    - 0.1642150301426179
    - 0.037630666679506194
    - 0.9857019981471469
    translation_m:
    - -0.02119236881325232
    - 0.025935394223373407
    - 0.03188634464989444
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
- name: right_pad
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 214.14632261812739
    fy: 214.654714961537
    cx: 155.56228663938185
    cy: 98.69080029529125
    distortion:
    - -0.15306785547258403
    - 0.1052372738074051
    - -0.00031615111793133975
    - 0.000023103866915516125
    - -0.009806407458486533
  parent_from_cam:
    quaternion_xyzw:
    - -0.00683815144513156
    - 0.22653962190185145
    - -0.05735860601145233
    - 0.9722875241973448
    translation_m:
    - -0.01893123841749652
    - -0.02794207510922623
    - 0.028764717418056442
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
- name: palm_left
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 201.9148766935737
    fy: 201.94418715239848
    cx: 158.797946711407
    cy: 100.32398955999388
    distortion:
    - -0.28707156236973097
    - 0.10087720812849296
    - -0.0003595871908637993
    - 0.0019617591443130368
    - -0.014771645603708302
  parent_from_cam:
    quaternion_xyzw:
    - 0.004665458275050792
    - 0.1229457683185281
    - -0.012938301239920291
    - 0.9923180800089632
    translation_m:
    - -0.017935085181116802
    - 0.02467725144098859
    - 0.005509658699777516
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
- name: palm_right
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 200.90235094807247
    fy: 200.67464653439208
    cx: 162.34071180033254
    cy: 94.40715880669775
    distortion:
    - -0.27544020456056556
    - 0.09529970765971954
    - 0.0002859966411698943
    - 0.00038648161959023046
    - -0.014981096818008396
  parent_from_cam:
    quaternion_xyzw:
    - 0.0006453069716701534
    - 0.12878477042180997
    - -0.0035117833857375297
    - 0.9916661403233274
    translation_m:
    - -0.019436077991253554
    - -0.025912304838855378
    - 0.003028125754499304
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
- name: stereo_left
  parent: world
  resolution:
  - 512
  - 512
  lens:
    model: brown-conrady
    fx: 402.84859771545575
    fy: 402.3936689370759
    cx: 251.95604484623613
    cy: 258.35602017949464
    distortion:
    - -0.08578041793650075
    - 0.10744968058929513
    - 0.0003643619398189375
    - 0.000024104892899461073
    - 0.0005574711534850397
  parent_from_cam:
    quaternion_xyzw:
    - -0.6795488750203224
    - 0.3376837367214319
    - -0.2725365024452487
    - 0.591529268293105
    translation_m:
    - -0.7118412671539779
    - -1.0394822443215572
    - 0.9994267647910497
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
- name: stereo_right
  parent: world
  resolution:
  - 512
  - 512
  lens:
    model: brown-conrady
    fx: 399.996918560052
    fy: 400.52268257222977
    cx: 255.25312741197664
    cy: 257.15520286896106
    distortion:
    - -0.06995348990623357
    - 0.09710347960939963
    - 0.0007373930407502542
    - -0.000057392328296959525
    - 0.000031071318143386114
  parent_from_cam:
    quaternion_xyzw:
    - -0.707610014917128
    - 0.24211731468513203
    - -0.21726881652202829
    - 0.6272651226441336
    translation_m:
    - -0.28908957358373855
    - -1.4615564466027557
    - 0.9991715001017937
  status: ok
  notes:
  - synthetic ground truth
  residuals: null
stereo:
- left: stereo_left
  right: stereo_right
  left_from_right:
    quaternion_xyzw:
    - 0.015067613781983763
    - -0.11380253124891382
    - -0.031986066590363293
    - 0.9928740315066832
    translation_m:
    - 0.5933422755319162
    - -0.027018882588052406
    - 0.06387969832566442
  baseline_m: 0.5973823665022907
targets:
- name: hand_board
  mount: world
  parent_from_board:
    quaternion_xyzw:
    - 0.9999742089512976
    - -0.0007581976091449105
    - -0.005945286814681557
    - 0.003957288630255202
    translation_m:
    - 0.44110229656022654
    - 0.041785326238568336
    - 0.07850956619506451
- name: stereo_board
  mount: tool
  parent_from_board:
    quaternion_xyzw:
    - -0.9999913944227582
    - -0.0009882951111789254
    - 0.0031563613548164287
    - 0.002504343466583916
    translation_m:
    - -0.2806809134361872
    - 0.17717104802244435
    - 0.11841467183250794
joint_offsets: null
