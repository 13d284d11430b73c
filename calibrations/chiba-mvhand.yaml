# tagan calibration bundle (schema 1). Poses: parent_from_cam maps camera
# coordinates to the parent frame (tool or world); quaternions are [x, y, z, w].
schema_version: 1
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
  created_utc: "2026-12-15T03:05:39Z"
  tool: tagan 0.1.0
  method: tagan calibrate (kinematic bundle adjustment)
  capture_set: target/ship/captures.yaml
  solver: Levenberg-Marquardt (argmin Solver), kinematic bundle adjustment
  iterations: 17
  final_cost: 2.1480524395533607
  notes: null
cameras:
- name: thumb_tip
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: kannala-brandt
    fx: 164.7798667454341
    fy: 164.63409150485612
    cx: 157.14398736416317
    cy: 102.50069644678926
    distortion:
    - 0.02012103004172622
    - -0.006519062626951179
    - -0.0025052092303611308
    - -0.009707868482352706
  parent_from_cam:
    quaternion_xyzw:
    - -0.24295383523983607
    - 0.02136160644146122
    - 0.9697935301541877
    - 0.004198164309957115
    translation_m:
    - 0.0027977664718554784
    - -0.00085253108324038
    - 0.07002578899691976
  status: ok
  notes: []
  residuals:
    rms_px: 0.028092767395562653
    p95_px: 0.05142596218567162
    max_px: 0.07945081707415891
    points: 560
    views: 14
  std:
    cx: 0.020265220242841945
    cy: 0.014095341410091116
    fx: 0.027874424341136034
    fy: 0.027673836508856565
    k1: 0.002039209226449251
    k2: 0.008966895233228992
    k3: 0.015956035322989465
    k4: 0.009852791924633697
    rot_x_deg: 0.004403117459547219
    rot_y_deg: 0.00635324255652548
    rot_z_deg: 0.0005926763292228062
    trans_x_mm: 0.013304513281338338
    trans_y_mm: 0.01123137469213365
    trans_z_mm: 0.02651392891891532
- name: left_tip
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: kannala-brandt
    fx: 168.80408100297956
    fy: 168.79199238284124
    cx: 161.91813066879465
    cy: 97.4760922697184
    distortion:
    - 0.01327898208888198
    - 0.0065938171095057865
    - -0.012798891807405153
    - 0.007287279603394026
  parent_from_cam:
    quaternion_xyzw:
    - -0.019592100160899874
    - 0.18529365700385483
    - 0.043650445396485604
    - 0.9815177272480168
    translation_m:
    - -0.008252828699375762
    - 0.02761088557282833
    - 0.07148890138664729
  status: ok
  notes: []
  residuals:
    rms_px: 0.03013999129248743
    p95_px: 0.0509299169800342
    max_px: 0.08640931066223863
    points: 640
    views: 16
  std:
    cx: 0.019105386960174314
    cy: 0.014660728557808981
    fx: 0.02542936179004918
    fy: 0.02555192957466731
    k1: 0.0014978349377342745
    k2: 0.00565936304861298
    k3: 0.008697821106790885
    k4: 0.004629589155906715
    rot_x_deg: 0.004185101206098253
    rot_y_deg: 0.005647479328191254
    rot_z_deg: 0.0005427113906696081
    trans_x_mm: 0.012611746971973658
    trans_y_mm: 0.012462247372235365
    trans_z_mm: 0.026793921018046063
- name: right_tip
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: kannala-brandt
    fx: 164.85888674616876
    fy: 164.68698003724455
    cx: 154.2009620782065
    cy: 102.75181194411506
    distortion:
    - 0.02702919570449666
    - -0.009570666868393052
    - 0.009130193186373597
    - 0.002671632085980709
  parent_from_cam:
    quaternion_xyzw:
    - 0.014718758581365149
    - 0.2788511487939546
    - -0.054508532139305774
    - 0.9586731533145875
    translation_m:
    - 0.0016840436870176542
    - -0.027725649410846376
    - 0.06865788963692288
  status: ok
  notes: []
  residuals:
    rms_px: 0.02896751812111987
    p95_px: 0.048447829070692734
    max_px: 0.07380533624974821
    points: 640
    views: 16
  std:
    cx: 0.020722961062235732
    cy: 0.015476508061181934
    fx: 0.02270963514886756
    fy: 0.022823361233993086
    k1: 0.0012774325707794285
    k2: 0.004679351388258926
    k3: 0.006904271985449942
    k4: 0.003509732442762956
    rot_x_deg: 0.0045779824548691055
    rot_y_deg: 0.0059215089999232395
    rot_z_deg: 0.0005431215900583021
    trans_x_mm: 0.016039940983830714
    trans_y_mm: 0.012059595895763213
    trans_z_mm: 0.02848555575872361
- name: thumb_pad
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 209.24850497689354
    fy: 209.69224623392586
    cx: 162.04184576909145
    cy: 102.9387345722102
    distortion:
    - -0.20025535281143164
    - 0.08462695109326861
    - -0.00010952441841921508
    - 0.00014716697211809805
    - -0.01660348193246881
  parent_from_cam:
    quaternion_xyzw:
    - 0.20392532662238957
    - -0.00420242855227568
    - -0.9789712872206002
    - 0.0034669228223834585
    translation_m:
    - 0.01687389433840524
    - -0.0006583416725785007
    - 0.029117491200884707
  status: ok
  notes: []
  residuals:
    rms_px: 0.029180575695873547
    p95_px: 0.049125368366745595
    max_px: 0.06920433355426166
    points: 320
    views: 8
  std:
    cx: 0.03842541827341315
    cy: 0.02722833328444442
    fx: 0.032222839474477905
    fy: 0.033862979659165154
    k1: 0.0011104425993411218
    k2: 0.0034493988853995876
    k3: 0.0032607781648800183
    p1: 0.00002956420560445519
    p2: 0.00003706076344126995
    rot_x_deg: 0.0078164226226952
    rot_y_deg: 0.0103448431769565
    rot_z_deg: 0.0009446458459101399
    trans_x_mm: 0.021408347169545403
    trans_y_mm: 0.014868240428015891
    trans_z_mm: 0.04758235944342609
- name: left_pad
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 219.8746500004204
    fy: 220.41135626370382
    cx: 155.24081485616605
    cy: 96.42219782987884
    distortion:
    - -0.2769475970474266
    - 0.08980167104961968
    - -0.0005450650358364894
    - -0.0001859791526243742
    - -0.0032842898732515346
  parent_from_cam:
    quaternion_xyzw:
    - -0.0030109918913724725
    - 0.16433051228874263
    - 0.03765190120680594
    - 0.9856818710893808
    translation_m:
    - -0.021193794002726446
    - 0.025947506771615447
    - 0.031901722685491546
  status: ok
  notes: []
  residuals:
    rms_px: 0.029346562307644406
    p95_px: 0.05341334673229024
    max_px: 0.0878873153208982
    points: 280
    views: 7
  std:
    cx: 0.057417085211839684
    cy: 0.041815454125404265
    fx: 0.044659468890099245
    fy: 0.04531812757916126
    k1: 0.0010034637574953531
    k2: 0.0028732597026053094
    k3: 0.002479783207608386
    p1: 0.000022206539232764635
    p2: 0.00002462987689122153
    rot_x_deg: 0.009771024392343937
    rot_y_deg: 0.013871883949758756
    rot_z_deg: 0.0012596025373971718
    trans_x_mm: 0.027718779290207277
    trans_y_mm: 0.023924980113218797
    trans_z_mm: 0.08344963870445087
- name: right_pad
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 214.17260359544213
    fy: 214.67046360068213
    cx: 155.5429239277515
    cy: 98.70083381799799
    distortion:
    - -0.15368184759521952
    - 0.10726960206995388
    - -0.0002995939428208397
    - -0.000024572597857193064
    - -0.011790434372503109
  parent_from_cam:
    quaternion_xyzw:
    - -0.006859798033181546
    - 0.22648587235852174
    - -0.05735790304610136
    - 0.9722999350771846
    translation_m:
    - -0.018927214096549325
    - -0.0279306701348268
    - 0.028750320704829524
  status: ok
  notes:
  - "right_pad: no corners in the bottom-left region(s) of the image: the distortion fit there is an extrapolation; add views with the board there"
  residuals:
    rms_px: 0.028067264837159944
    p95_px: 0.04778887700106842
    max_px: 0.08167807020389638
    points: 320
    views: 8
  std:
    cx: 0.07105153563264084
    cy: 0.042780150921787836
    fx: 0.03614728581022476
    fy: 0.03838039048939792
    k1: 0.0016681409431346273
    k2: 0.0064387711248044205
    k3: 0.007509935189019387
    p1: 0.000049988664624677596
    p2: 0.00007687148555860495
    rot_x_deg: 0.01122808147896887
    rot_y_deg: 0.018896801441923856
    rot_z_deg: 0.0015204323585864261
    trans_x_mm: 0.015679262718106157
    trans_y_mm: 0.014307317050282825
    trans_z_mm: 0.041786441748341265
- name: palm_left
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 201.9121911645779
    fy: 201.95391800266955
    cx: 158.78800085754577
    cy: 100.33824504784482
    distortion:
    - -0.2871671632759433
    - 0.1015174273028591
    - -0.0003524846745996464
    - 0.0019859269620253026
    - -0.015434198184314487
  parent_from_cam:
    quaternion_xyzw:
    - 0.004647082085944259
    - 0.12294996163811577
    - -0.012926342152964747
    - 0.9923178025410087
    translation_m:
    - -0.01795511893728089
    - 0.024691533172665352
    - 0.005503903689921971
  status: ok
  notes: []
  residuals:
    rms_px: 0.031485310591619374
    p95_px: 0.05397756836795341
    max_px: 0.0831188427570322
    points: 480
    views: 12
  std:
    cx: 0.04241553561598054
    cy: 0.02633882274951126
    fx: 0.02253903156535812
    fy: 0.022515907613575397
    k1: 0.000488015079126327
    k2: 0.0011583615212102812
    k3: 0.0008192672721389371
    p1: 0.00001744200966790978
    p2: 0.000011942799427203951
    rot_x_deg: 0.006691924875735186
    rot_y_deg: 0.011657678123933339
    rot_z_deg: 0.0009760432087917631
    trans_x_mm: 0.015598479083131899
    trans_y_mm: 0.015962266436535512
    trans_z_mm: 0.04331591725315873
- name: palm_right
  parent: tool
  resolution:
  - 320
  - 200
  lens:
    model: brown-conrady
    fx: 200.86862464283834
    fy: 200.6528761054174
    cx: 162.4146161908632
    cy: 94.4465453928255
    distortion:
    - -0.2754681404294054
    - 0.09558268612869575
    - 0.00025084444404199606
    - 0.0004037894432093918
    - -0.01538224916731684
  parent_from_cam:
    quaternion_xyzw:
    - 0.000579252125768239
    - 0.12896032249366815
    - -0.0034995167174167834
    - 0.9916434102398144
    translation_m:
    - -0.019411373901834523
    - -0.02588954043904207
    - 0.0030902631503171747
  status: ok
  notes: []
  residuals:
    rms_px: 0.032751457666893455
    p95_px: 0.05811890856863064
    max_px: 0.13330542151002642
    points: 600
    views: 15
  std:
    cx: 0.031355026145196266
    cy: 0.02121177025575259
    fx: 0.02158900738375833
    fy: 0.02040995679400914
    k1: 0.0004661923768638895
    k2: 0.0010979977497874401
    k3: 0.0007661974318495601
    p1: 0.000015305199322098957
    p2: 0.000012759728228703125
    rot_x_deg: 0.005455439537580613
    rot_y_deg: 0.00885481882325257
    rot_z_deg: 0.0006913266261911356
    trans_x_mm: 0.014106503298397204
    trans_y_mm: 0.013467394418292512
    trans_z_mm: 0.03649214571147126
- name: stereo_left
  parent: world
  resolution:
  - 512
  - 512
  lens:
    model: brown-conrady
    fx: 403.03045229932434
    fy: 402.54884024063927
    cx: 252.01330241162546
    cy: 258.3353264494787
    distortion:
    - -0.09126275960289834
    - 0.13761681183397956
    - 0.0006952087902952951
    - 0.00014871534078107404
    - -0.07357383051973959
  parent_from_cam:
    quaternion_xyzw:
    - -0.6795376259597319
    - 0.33772905527951125
    - -0.2726118603619296
    - 0.5914815920339607
    translation_m:
    - -0.7122652981080965
    - -1.0397270193066799
    - 0.9996149074056535
  status: ok
  notes:
  - "stereo_left: no corners in the top-left, top, top-right region(s) of the image: the distortion fit there is an extrapolation; add views with the board there"
  residuals:
    rms_px: 0.025668885370554194
    p95_px: 0.04504995140458075
    max_px: 0.0630009522985391
    points: 648
    views: 12
  std:
    cx: 0.13676225149926194
    cy: 0.17370088924833335
    fx: 0.09257300585619534
    fy: 0.08996815537877702
    k1: 0.002441636375401626
    k2: 0.021797450767030747
    k3: 0.06903350317153852
    p1: 0.00017941325539447208
    p2: 0.00007764611630013273
    rot_x_deg: 0.02434560305482457
    rot_y_deg: 0.019029635329649745
    rot_z_deg: 0.0021000958282103447
    trans_x_mm: 0.06139348066724326
    trans_y_mm: 0.08548584720380198
    trans_z_mm: 0.3565175151978638
- name: stereo_right
  parent: world
  resolution:
  - 512
  - 512
  lens:
    model: brown-conrady
    fx: 399.9624765057068
    fy: 400.4867034344956
    cx: 255.3047531915474
    cy: 257.22828975478967
    distortion:
    - -0.067020960985121
    - 0.08731811081868887
    - 0.0006137912837206699
    - 0.00009587541936476577
    - 0.016725629163219694
  parent_from_cam:
    quaternion_xyzw:
    - -0.7076548620835172
    - 0.24216865576650876
    - -0.2173078268016692
    - 0.6271811913191719
    translation_m:
    - -0.28905912604330486
    - -1.4615089203722775
    - 0.9991769775082642
  status: ok
  notes:
  - "stereo_right: no corners in the top-left, top, top-right, right, bottom-right region(s) of the image: the distortion fit there is an extrapolation; add views with the board there"
  residuals:
    rms_px: 0.025568374631563924
    p95_px: 0.045566035447256445
    max_px: 0.0710573441413235
    points: 648
    views: 12
  std:
    cx: 0.1425131365214406
    cy: 0.21028209918305996
    fx: 0.09929100262747727
    fy: 0.09248164021288133
    k1: 0.001857401026613575
    k2: 0.012383638077028622
    k3: 0.02884277819731823
    p1: 0.00015579468131751841
    p2: 0.00009991059052851779
    rot_x_deg: 0.029460520411138412
    rot_y_deg: 0.0200984588031947
    rot_z_deg: 0.0035884924679114734
    trans_x_mm: 0.08266386425949873
    trans_y_mm: 0.09727467555876201
    trans_z_mm: 0.3749161256652051
stereo:
- left: stereo_left
  right: stereo_right
  left_from_right:
    quaternion_xyzw:
    - 0.015001512640610629
    - -0.11382527289928099
    - -0.031989442622546965
    - 0.9928723167802579
    translation_m:
    - 0.5933912112346894
    - -0.026895899740005946
    - 0.06455314809862123
  baseline_m: 0.5974978057891416
targets:
- name: hand_board
  mount: world
  parent_from_board:
    quaternion_xyzw:
    - 0.9999741563280684
    - -0.0007592209990367297
    - -0.005960317561698467
    - 0.003947768231198108
    translation_m:
    - 0.4410990859861159
    - 0.04179316375846168
    - 0.07851396085041625
- name: stereo_board
  mount: tool
  parent_from_board:
    quaternion_xyzw:
    - -0.9999912598942844
    - -0.000998973009012737
    - 0.0031904916426177153
    - 0.0025105678734181985
    translation_m:
    - -0.28068121675126195
    - 0.1771637485700392
    - 0.11842046869881069
joint_offsets: null
