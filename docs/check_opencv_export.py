"""One-off check (not a test: cv2 is no dependency): does OpenCV's own
FileStorage read tagan's opencv export, do its numbers equal the bundle's,
and how does the exported rectification compare with cv2.stereoRectify?

    tagan export --bundle calibrations/chiba-mvhand.yaml --format opencv --out /tmp/ex/opencv
    python3 docs/check_opencv_export.py calibrations/chiba-mvhand.yaml /tmp/ex/opencv
"""
import sys
import cv2, numpy as np, yaml

BUNDLE, OUT = sys.argv[1], sys.argv[2]
b = yaml.safe_load(open(BUNDLE))
cams = {c['name']: c for c in b['cameras']}
worst = 0.0
for name, c in cams.items():
    fs = cv2.FileStorage(f'{OUT}/{name}.yaml', cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    K = fs.getNode('camera_matrix').mat(); D = fs.getNode('distortion_coefficients').mat().ravel()
    l = c['lens']
    assert fs.getNode('camera_name').string() == name
    assert int(fs.getNode('image_width').real()) == c['resolution'][0] and int(fs.getNode('image_height').real()) == c['resolution'][1]
    want = np.array([[l['fx'],0,l['cx']],[0,l['fy'],l['cy']],[0,0,1]])
    worst = max(worst, abs(K-want).max(), abs(D-np.array(l['distortion'])).max())
    fs.release()
fs = cv2.FileStorage(f'{OUT}/stereo_stereo_left_stereo_right.yaml', cv2.FILE_STORAGE_READ)
assert fs.isOpened()
R, T = fs.getNode('R').mat(), fs.getNode('T').mat()
print('cv2', cv2.__version__, 'read all', len(cams), 'camera files; max |cv2 value - bundle| =', worst)
# cv2's own rectification from the same numbers
l, r = cams['stereo_left']['lens'], cams['stereo_right']['lens']
K1 = np.array([[l['fx'],0,l['cx']],[0,l['fy'],l['cy']],[0,0,1]]); K2 = np.array([[r['fx'],0,r['cx']],[0,r['fy'],r['cy']],[0,0,1]])
D1, D2 = np.array(l['distortion']), np.array(r['distortion'])
R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(K1, D1, K2, D2, (512, 512), R, T, flags=cv2.CALIB_ZERO_DISPARITY, alpha=-1)
print('R1 tagan - cv2 max', abs(fs.getNode('R1').mat() - R1).max(), 'R2', abs(fs.getNode('R2').mat() - R2).max())
print('P1 tagan', fs.getNode('P1').mat()[:2, :3].ravel(), '\nP1 cv2  ', P1[:2, :3].ravel())
print('P2 tagan Tx', fs.getNode('P2').mat()[0, 3], 'cv2', P2[0, 3])
# Rows: corners of a board through both cameras, rectified by tagan's R, P with cv2.undistortPoints
def iso(p):
    x,y,z,w = p['quaternion_xyzw']
    q = np.array([w,x,y,z]); q/=np.linalg.norm(q); w,x,y,z=q
    R = np.array([[1-2*(y*y+z*z),2*(x*y-z*w),2*(x*z+y*w)],[2*(x*y+z*w),1-2*(x*x+z*z),2*(y*z-x*w)],[2*(x*z-y*w),2*(y*z+x*w),1-2*(x*x+y*y)]])
    return R, np.array(p['translation_m'])
Rl, tl = iso(cams['stereo_left']['parent_from_cam']); Rr, tr = iso(cams['stereo_right']['parent_from_cam'])
# points 1.7 m in front of the left camera
pts_l = np.array([[x, y, 1.7] for x in np.linspace(-0.3, 0.3, 9) for y in np.linspace(-0.3, 0.3, 6)])
pw = (Rl @ pts_l.T).T + tl
pr = (Rr.T @ (pw - tr).T).T
ul, _ = cv2.projectPoints(pts_l, np.zeros(3), np.zeros(3), K1, D1)
ur, _ = cv2.projectPoints(pr, np.zeros(3), np.zeros(3), K2, D2)
for tagP in [True, False]:
    RR1, RR2, PP1, PP2 = (fs.getNode('R1').mat(), fs.getNode('R2').mat(), fs.getNode('P1').mat(), fs.getNode('P2').mat()) if tagP else (R1, R2, P1, P2)
    a = cv2.undistortPoints(ul, K1, D1, R=RR1, P=PP1, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)).reshape(-1, 2)
    c = cv2.undistortPoints(ur, K2, D2, R=RR2, P=PP2, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)).reshape(-1, 2)
    print('tagan' if tagP else 'cv2  ', 'rectification, cv2.undistortPoints: max row difference', abs(a[:, 1] - c[:, 1]).max(), 'px')
