#!/usr/bin/python3
"""Held-out (cross-validated) reprojection RMS of several lens models on real
checkerboard sets, all on exactly the same corners (tagan's `detect --json`).

For each set, views are sorted by file name, images without a board dropped,
and split into k=5 contiguous folds (view i of n is in fold floor(i*5/n)).
For each fold the lens is fitted on the other folds' views (all corners),
then each held-out view's board pose is solved with the lens (and, for mrcal,
the board warp fitted in training) FIXED, and the held-out corners'
residuals recorded.  Per model we report the median over folds of the fold's
held-out RMS, and the RMS over all held-out corners pooled.

Run with Debian's python (mrcal, python3-opencv):
    /usr/bin/python3 tools/heldout/heldout.py --tagan /tmp/tagan-heldout --out table.json
"""

import argparse
import glob
import json
import os
import subprocess
import sys
import time

import numpy as np
import cv2
import mrcal
import scipy.optimize

K_FOLDS = 5

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))

SETS = [
    dict(name="A_opencv_left",
         glob=os.path.join(REPO, "tests/data/opencv_samples_stereo/left*.jpg"),
         cols=9, rows=6, square=25.0, unit="mm", size=(640, 480), focal=500.0),
    dict(name="B_fisheye_11x8",
         glob="/work/shared/data/fisheye_11x8_1280x960/*.jpg",
         cols=11, rows=8, square=1.0, unit="squares", size=(1280, 960),
         focal=700.0),
]

SPLINED = "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=16_Ny=12_fov_x_deg={fov}"


# ----------------------------------------------------------------- corners

def detect(tagan, s):
    """Views (sorted by file name) with a board: list of (name, (rows,cols,2))."""
    images = sorted(glob.glob(s["glob"]))
    out = subprocess.run([tagan, "detect", "--board", f"{s['cols']}x{s['rows']}",
                          "--json"] + images, check=True, capture_output=True,
                         text=True, env=dict(os.environ, RAYON_NUM_THREADS="1"),
                         cwd="/tmp")
    recs = {r["image"]: r for r in json.loads(out.stdout)}
    views, dropped = [], []
    n = s["cols"] * s["rows"]
    for im in images:
        r = recs[im]
        if not r["found"] or not r["corners"]:
            dropped.append(os.path.basename(im))
            continue
        ids = r.get("ids") or list(range(len(r["corners"])))
        if len(r["corners"]) != n or sorted(ids) != list(range(n)):
            # partial boards are not expected for plain checkerboards
            dropped.append(os.path.basename(im) + " (partial)")
            continue
        q = np.full((n, 2), np.nan)
        q[np.array(ids)] = np.array(r["corners"], float)
        # tagan: id = r*cols + c; pixel origin at the centre of the top-left
        # pixel, the same convention as OpenCV and mrcal: no shift needed.
        views.append((os.path.basename(im), q.reshape(s["rows"], s["cols"], 2)))
    return views, dropped


def board_points(s):
    """(rows*cols,3) board points, id r*cols+c at (c*sq, r*sq, 0) (as mrcal)."""
    return mrcal.ref_calibration_object(s["cols"], s["rows"], s["square"]) \
        .reshape(-1, 3)


# ----------------------------------------------------------------- OpenCV

def rms_px(r):
    """RMS over corners of the residual length, px: sqrt(mean(dx^2+dy^2))."""
    r = np.asarray(r).reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum(r * r, axis=1))))


def cv_fit(s, train, model):
    obj = board_points(s).astype(np.float32)
    ip = [q.reshape(-1, 1, 2).astype(np.float32) for q in train]
    op = [obj.reshape(-1, 1, 3)] * len(train)
    if model == "fisheye":
        flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
        crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
        rms, K, D, rv, tv = cv2.fisheye.calibrate(
            [o.astype(np.float64) for o in op], [i.astype(np.float64) for i in ip],
            s["size"], None, None, flags=flags, criteria=crit)
    else:
        flags = cv2.CALIB_RATIONAL_MODEL if model == "rational" else 0
        rms, K, D, rv, tv = cv2.calibrateCamera(op, ip, s["size"], None, None,
                                                flags=flags)
    lens = dict(K=K, D=D, model=model)
    # training RMS recomputed here (per corner, sqrt(mean(dx^2+dy^2)))
    res = [cv_project(lens, board_points(s), r, t) - q.reshape(-1, 2)
           for r, t, q in zip(rv, tv, train)]
    lens["train_rms"] = rms_px(np.concatenate(res))
    return lens


def cv_project(lens, obj, rvec, tvec):
    if lens["model"] == "fisheye":
        p, _ = cv2.fisheye.projectPoints(obj.reshape(-1, 1, 3), rvec, tvec,
                                         lens["K"], lens["D"])
    else:
        p, _ = cv2.projectPoints(obj, rvec, tvec, lens["K"], lens["D"])
    return p.reshape(-1, 2)


def cv_heldout(s, lens, q):
    """Residuals (N,2) of one held-out view, pose solved with the lens fixed."""
    obj = board_points(s)
    q = q.reshape(-1, 2)
    if lens["model"] == "fisheye":
        # seed: PnP on undistorted normalized points; then LM on pixel residuals
        un = cv2.fisheye.undistortPoints(q.reshape(-1, 1, 2), lens["K"], lens["D"])
        ok, rvec, tvec = cv2.solvePnP(obj, un.reshape(-1, 2), np.eye(3), None)

        def f(p):
            return (cv_project(lens, obj, p[:3], p[3:]) - q).ravel()
        res = scipy.optimize.least_squares(
            f, np.concatenate([rvec.ravel(), tvec.ravel()]), method="lm",
            xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000)
        rvec, tvec = res.x[:3], res.x[3:]
    else:
        ok, rvec, tvec = cv2.solvePnP(obj, q, lens["K"], lens["D"])
        rvec, tvec = cv2.solvePnPRefineLM(
            obj, q, lens["K"], lens["D"], rvec, tvec,
            criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-14))
    return cv_project(lens, obj, rvec, tvec) - q


# ----------------------------------------------------------------- mrcal

def mr_obs(views):
    obs = np.ones((len(views),) + views[0].shape[:2] + (3,))
    obs[..., :2] = np.array(views)
    return obs


def mr_indices(n):
    return np.array([(i, 0, -1) for i in range(n)], dtype=np.int32)


def mr_fit(s, train, lensmodel, warp, outlier_rejection=False):
    """mrcal-calibrate-cameras' staged solve (stereographic seed, core solve,
    full solve with regularization, then with the board warp if `warp`)."""
    obs = mr_obs(train)
    n = len(train)
    imagersizes = np.array([s["size"]], dtype=np.int32)
    ifc = np.array([(i, 0) for i in range(n)], dtype=np.int32)
    intr, extr, frames = mrcal.seed_stereographic(
        imagersizes=imagersizes, focal_estimate=s["focal"],
        indices_frame_camera=ifc, observations=obs,
        object_spacing=s["square"])
    common = dict(points=None, observations_board=obs,
                  indices_frame_camintrinsics_camextrinsics=mr_indices(n),
                  observations_point=None,
                  indices_point_camintrinsics_camextrinsics=None,
                  imagersizes=imagersizes,
                  calibration_object_spacing=s["square"], verbose=False)
    for core in (False, True):
        mrcal.optimize(intrinsics=intr, extrinsics_rt_fromref=extr,
                       frames_rt_toref=frames, lensmodel="LENSMODEL_STEREOGRAPHIC",
                       do_optimize_intrinsics_core=core,
                       do_optimize_intrinsics_distortions=False,
                       do_optimize_calobject_warp=False,
                       do_apply_outlier_rejection=False,
                       do_apply_regularization=False, **common)
    nnew = mrcal.lensmodel_num_params(lensmodel) - intr.shape[-1]
    rng = np.random.default_rng(0)
    new = (rng.random((1, nnew)) - 0.5) * 2e-6
    if "OPENCV" in lensmodel and mrcal.lensmodel_num_params(lensmodel) >= 12:
        new[:, 5:8] *= 1e-3
    intr = np.ascontiguousarray(np.concatenate([intr, new], axis=-1))
    splined = lensmodel.startswith("LENSMODEL_SPLINED")
    oi = dict(intrinsics=intr, extrinsics_rt_fromref=extr, frames_rt_toref=frames,
              lensmodel=lensmodel, calobject_warp=None,
              do_optimize_intrinsics_core=not splined,
              do_optimize_intrinsics_distortions=True,
              do_optimize_extrinsics=True, do_optimize_frames=True,
              do_optimize_calobject_warp=False,
              do_apply_outlier_rejection=outlier_rejection,
              do_apply_regularization=True, **common)
    stats = mrcal.optimize(**oi)
    if warp:
        oi["calobject_warp"] = np.zeros(2)
        oi["do_optimize_calobject_warp"] = True
        stats = mrcal.optimize(**oi)
    lens = dict(lensmodel=lensmodel, intrinsics=oi["intrinsics"][0].copy(),
                warp=None if oi["calobject_warp"] is None else oi["calobject_warp"].copy(),
                mrcal_rms_per_coordinate=float(stats["rms_reproj_error__pixels"]),
                noutliers=int(stats.get("Noutliers", 0)))
    # training RMS per corner over ALL corners (outliers included), same
    # definition as the held-out figures
    res = [mr_project_view(s, lens, rt) - q.reshape(-1, 2)
           for rt, q in zip(oi["frames_rt_toref"], train)]
    lens["train_rms"] = rms_px(np.concatenate(res))
    return lens


def mr_project_view(s, lens, rt, with_warp=True):
    obj = mrcal.ref_calibration_object(s["cols"], s["rows"], s["square"],
                                       calobject_warp=lens["warp"] if with_warp else None)
    return mrcal.project(mrcal.transform_point_rt(rt, obj.reshape(-1, 3)),
                         lens["lensmodel"], lens["intrinsics"])


def mr_heldout(s, lens, q):
    """Held-out residuals: frame pose solved by mrcal with intrinsics and the
    training warp fixed."""
    qf = q.reshape(-1, 2)
    v = mrcal.unproject(np.ascontiguousarray(qf), lens["lensmodel"], lens["intrinsics"])
    un = v[:, :2] / v[:, 2:3]
    ok, rvec, tvec = cv2.solvePnP(board_points(s), un, np.eye(3), None)
    frames = np.concatenate([rvec.ravel(), tvec.ravel()])[None, :].copy()
    obs = mr_obs([q])
    intr = lens["intrinsics"][None, :].copy()
    stats = mrcal.optimize(
        intrinsics=intr, extrinsics_rt_fromref=np.zeros((0, 6)),
        frames_rt_toref=frames, points=None, observations_board=obs,
        indices_frame_camintrinsics_camextrinsics=mr_indices(1),
        observations_point=None, indices_point_camintrinsics_camextrinsics=None,
        lensmodel=lens["lensmodel"], imagersizes=np.array([s["size"]], dtype=np.int32),
        calobject_warp=None if lens["warp"] is None else lens["warp"].copy(),
        calibration_object_spacing=s["square"],
        do_optimize_intrinsics_core=False, do_optimize_intrinsics_distortions=False,
        do_optimize_extrinsics=False, do_optimize_frames=True,
        do_optimize_calobject_warp=False, do_apply_outlier_rejection=False,
        do_apply_regularization=False, verbose=False)
    assert np.allclose(intr[0], lens["intrinsics"])
    return mr_project_view(s, lens, frames[0]) - qf


# ----------------------------------------------------------------- driver

def models_for(s, with_splined):
    m = [
        ("opencv5", lambda tr: cv_fit(s, tr, "default"), cv_heldout),
        ("opencv_rational8", lambda tr: cv_fit(s, tr, "rational"), cv_heldout),
        ("opencv_fisheye", lambda tr: cv_fit(s, tr, "fisheye"), cv_heldout),
        ("mrcal_OPENCV8_warp", lambda tr: mr_fit(s, tr, "LENSMODEL_OPENCV8", True), mr_heldout),
        ("mrcal_OPENCV8_nowarp", lambda tr: mr_fit(s, tr, "LENSMODEL_OPENCV8", False), mr_heldout),
        ("mrcal_OPENCV5_warp", lambda tr: mr_fit(s, tr, "LENSMODEL_OPENCV5", True), mr_heldout),
        ("mrcal_OPENCV8_warp_outlierrej", lambda tr: mr_fit(s, tr, "LENSMODEL_OPENCV8", True, True), mr_heldout),
    ]
    if with_splined:
        lm = SPLINED.format(fov=s["splined_fov"])
        m.append(("mrcal_splined_16x12_warp", lambda tr: mr_fit(s, tr, lm, True), mr_heldout))
    return m


def run_set(s, tagan, with_splined):
    views, dropped = detect(tagan, s)
    n = len(views)
    fold = [i * K_FOLDS // n for i in range(n)]
    names = [v[0] for v in views]
    qs = [v[1] for v in views]
    print(f"\n=== {s['name']}: {n} views, dropped {dropped}; folds {fold}",
          flush=True)
    out = dict(views=names, dropped=dropped, folds=fold, models={})
    for mname, fit, held in models_for(s, with_splined):
        t0 = time.time()
        per_fold, pooled, per_view = [], [], {}
        train_rms = []
        for k in range(K_FOLDS):
            train = [q for q, f in zip(qs, fold) if f != k]
            test = [(nm, q) for nm, q, f in zip(names, qs, fold) if f == k]
            lens = fit(train)
            train_rms.append(lens["train_rms"])
            res = []
            for nm, q in test:
                r = held(s, lens, q)
                per_view[nm] = rms_px(r)
                res.append(r)
            res = np.concatenate(res)
            per_fold.append(rms_px(res))
            pooled.append(res)
        full = fit(qs)
        entry = dict(median_fold_rms_px=float(np.median(per_fold)),
                     pooled_rms_px=rms_px(np.concatenate(pooled)),
                     per_fold_rms_px=per_fold, per_view_rms_px=per_view,
                     train_rms_px_per_fold=train_rms,
                     full_set_train_rms_px=full["train_rms"],
                     seconds=time.time() - t0)
        if "warp" in full and full["warp"] is not None:
            entry["full_set_warp"] = [float(x) for x in full["warp"]]
            entry["warp_unit"] = s["unit"]
        if full.get("noutliers"):
            entry["full_set_noutliers"] = full["noutliers"]
        if "K" in full:
            entry["full_set_K"] = full["K"].tolist()
            entry["full_set_dist"] = full["D"].ravel().tolist()
        else:
            entry["full_set_intrinsics"] = full["intrinsics"].tolist()
        out["models"][mname] = entry
        w = f"  warp={entry['full_set_warp']} {s['unit']}" if "full_set_warp" in entry else ""
        print(f"  {mname:32s} median-fold {entry['median_fold_rms_px']:.4f}  pooled "
              f"{entry['pooled_rms_px']:.4f}  (full-set fit rms "
              f"{entry['full_set_train_rms_px']:.4f}){w}  [{entry['seconds']:.1f}s]",
              flush=True)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tagan", required=True, help="tagan binary (a copy)")
    ap.add_argument("--out", required=True, help="output JSON")
    ap.add_argument("--splined", action="store_true",
                    help="also LENSMODEL_SPLINED_STEREOGRAPHIC 16x12 (slower)")
    ap.add_argument("--sets", default=None, help="comma list of set names (default all)")
    a = ap.parse_args()
    SETS[0]["splined_fov"] = 70
    SETS[1]["splined_fov"] = 120
    table = dict(k_folds=K_FOLDS, cv2=cv2.__version__,
                 note="held-out RMS in px; median over folds of fold RMS, and "
                      "pooled RMS over all held-out corners", sets={})
    for s in SETS:
        if a.sets and s["name"] not in a.sets.split(","):
            continue
        table["sets"][s["name"]] = run_set(s, a.tagan, a.splined)
    with open(a.out, "w") as f:
        json.dump(table, f, indent=1)
    print("\n%-32s" % "model" + "".join("%26s" % k for k in table["sets"]))
    mnames = list(next(iter(table["sets"].values()))["models"])
    for m in mnames:
        row = "%-32s" % m
        for k, v in table["sets"].items():
            e = v["models"].get(m)
            row += "%26s" % (f"{e['median_fold_rms_px']:.4f} / {e['pooled_rms_px']:.4f}"
                             if e else "-")
        print(row)
    print(f"\nwrote {a.out}")


if __name__ == "__main__":
    main()
