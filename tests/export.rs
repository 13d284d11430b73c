//! `tagan export` and `tagan import-lens`: every format read back by an
//! independent reader (a YAML or JSON parser, or the URDF parser; never the
//! writer's types) and checked field by field against the shipped bundle;
//! OpenCV and ROS lenses round-tripped through the importer; projections
//! through the exported numbers (the OpenCV formulas written out here)
//! against tagan's; the exported stereo rectification on board corners;
//! the URDF snippet's frames through forward kinematics; bad input.

mod common;

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Matrix3x4, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

use tagan::bundle::{Bundle, CameraStatus};
use tagan::camera::{CameraModel, LensModel};
use tagan::export::{
    ExportFile, ExportOptions, Format, LensFormat, UNSOLVED_MARK, export, import_lens,
};
use tagan::geometry::{Iso3, Vec3};
use tagan::kinematics::Robot;
use tagan::rig::Rig;

use common::{root, scratch, tagan};

const BUNDLE: &str = "calibrations/chiba-mvhand.yaml";

fn rig() -> Rig {
    Rig::load(&root().join("rigs/chiba-mvhand")).unwrap()
}

fn bundle(rig: &Rig) -> Bundle {
    Bundle::load(&root().join(BUNDLE), rig).unwrap()
}

fn files_of(bundle: &Bundle, rig: &Rig, format: Format) -> Vec<ExportFile> {
    export(bundle, rig, format, &ExportOptions::default()).unwrap()
}

fn file<'a>(files: &'a [ExportFile], name: &str) -> &'a str {
    &files
        .iter()
        .find(|f| f.name == name)
        .unwrap_or_else(|| panic!("no {name} in the export"))
        .text
}

/// Any YAML text as a JSON value (serde-saphyr's untyped reading).
fn yaml(text: &str) -> Value {
    serde_saphyr::from_str(text).unwrap_or_else(|e| panic!("not YAML: {e}\n{text}"))
}

/// An OpenCV FileStorage text as YAML, pre-processed here (not by tagan's
/// importer): the `%YAML:1.0` line dropped, the `!!opencv-matrix` tags
/// removed.
fn opencv_yaml(text: &str) -> Value {
    assert!(text.starts_with("%YAML:1.0\n---\n"), "{text}");
    yaml(&text["%YAML:1.0\n".len()..].replace("!!opencv-matrix", ""))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(f).collect()
}

/// A `rows, cols, data` node: its shape and values.
fn matrix(v: &Value) -> (u64, u64, Vec<f64>) {
    (
        v["rows"].as_u64().unwrap(),
        v["cols"].as_u64().unwrap(),
        floats(&v["data"]),
    )
}

fn k_of(m: &CameraModel) -> Vec<f64> {
    vec![m.fx(), 0.0, m.cx(), 0.0, m.fy(), m.cy(), 0.0, 0.0, 1.0]
}

fn model_of(b: &Bundle, name: &str) -> CameraModel {
    let c = b.camera(name).unwrap();
    CameraModel::from_record(&c.lens, c.resolution[0], c.resolution[1]).unwrap()
}

fn pose_of(b: &Bundle, name: &str) -> Iso3 {
    b.camera(name).unwrap().parent_from_cam.to_iso().unwrap()
}

fn rot(m: &[f64]) -> Matrix3<f64> {
    Matrix3::from_row_slice(&m[..9])
}

#[test]
fn opencv_files_read_back_field_by_field_and_round_trip() {
    let rig = rig();
    let b = bundle(&rig);
    let files = files_of(&b, &rig, Format::Opencv);
    assert_eq!(files.len(), b.cameras.len() + b.stereo.len());
    for c in &b.cameras {
        let text = file(&files, &format!("{}.yaml", c.name));
        let v = opencv_yaml(text);
        let m = model_of(&b, &c.name);
        assert_eq!(v["camera_name"], c.name.as_str());
        assert_eq!(v["image_width"], c.resolution[0]);
        assert_eq!(v["image_height"], c.resolution[1]);
        assert_eq!(v["calibration_status"], "ok");
        let model = match m.lens {
            LensModel::BrownConrady => "plumb_bob",
            LensModel::KannalaBrandt => "fisheye",
            other => panic!("the bundled rig has no {other} camera"),
        };
        assert_eq!(v["distortion_model"], model);
        assert_eq!(v["camera_matrix"]["dt"], "d");
        assert_eq!(matrix(&v["camera_matrix"]), (3, 3, k_of(&m)));
        let d = m.distortion().to_vec();
        assert_eq!(
            matrix(&v["distortion_coefficients"]),
            (d.len() as u64, 1, d)
        );
        let back = import_lens(text, LensFormat::Opencv, None, Path::new("x.yaml")).unwrap();
        assert_eq!(back.lens, c.lens, "{}", c.name);
        assert_eq!(back.resolution, Some(c.resolution));
        assert_eq!(back.camera_name.as_deref(), Some(c.name.as_str()));
    }
    let s = &b.stereo[0];
    let v = opencv_yaml(file(&files, &format!("stereo_{}_{}.yaml", s.left, s.right)));
    // x_right = R x_left + T, from the two world poses.
    let right_from_left = pose_of(&b, &s.right).inverse() * pose_of(&b, &s.left);
    let (_, _, r) = matrix(&v["R"]);
    let (rows, cols, t) = matrix(&v["T"]);
    assert_eq!((rows, cols), (3, 1));
    let want_r = right_from_left.rotation.to_rotation_matrix().into_inner();
    let want_t = right_from_left.translation.vector;
    assert!((rot(&r) - want_r).abs().max() < 1e-12);
    assert!((Vector3::from_column_slice(&t) - want_t).abs().max() < 1e-12);
    // E and F: a world point's pinhole images satisfy x_r^T F x_l = 0.
    let (_, _, e) = matrix(&v["E"]);
    let (_, _, fm) = matrix(&v["F"]);
    let (ml, mr) = (model_of(&b, &s.left), model_of(&b, &s.right));
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..20 {
        let p_l = Vec3::new(
            rng.random_range(-0.4..0.4),
            rng.random_range(-0.4..0.4),
            1.8,
        );
        let p_r = right_from_left * nalgebra::Point3::from(p_l);
        let xl = Vector3::new(p_l.x / p_l.z, p_l.y / p_l.z, 1.0);
        let xr = Vector3::new(p_r.x / p_r.z, p_r.y / p_r.z, 1.0);
        assert!((xr.transpose() * rot(&e) * xl)[0].abs() < 1e-12);
        let ul = Vector3::new(ml.fx() * xl.x + ml.cx(), ml.fy() * xl.y + ml.cy(), 1.0);
        let ur = Vector3::new(mr.fx() * xr.x + mr.cx(), mr.fy() * xr.y + mr.cy(), 1.0);
        assert!((ur.transpose() * rot(&fm) * ul)[0].abs() < 1e-9);
    }
}

#[test]
fn ros_camera_info_reads_back_field_by_field_and_round_trips() {
    let rig = rig();
    let b = bundle(&rig);
    let files = files_of(&b, &rig, Format::Ros);
    assert_eq!(files.len(), b.cameras.len());
    let paired = |n: &str| b.stereo.iter().any(|s| s.left == n || s.right == n);
    for c in &b.cameras {
        let text = file(&files, &format!("{}.yaml", c.name));
        let v = yaml(text);
        let m = model_of(&b, &c.name);
        assert_eq!(v["camera_name"], c.name.as_str());
        assert_eq!(v["image_width"], c.resolution[0]);
        assert_eq!(v["image_height"], c.resolution[1]);
        let model = match m.lens {
            LensModel::BrownConrady => "plumb_bob",
            LensModel::KannalaBrandt => "equidistant",
            other => panic!("the bundled rig has no {other} camera"),
        };
        assert_eq!(v["distortion_model"], model);
        assert_eq!(matrix(&v["camera_matrix"]), (3, 3, k_of(&m)));
        let d = m.distortion().to_vec();
        assert_eq!(
            matrix(&v["distortion_coefficients"]),
            (1, d.len() as u64, d)
        );
        let (rr, rc, r) = matrix(&v["rectification_matrix"]);
        let (pr, pc, p) = matrix(&v["projection_matrix"]);
        assert_eq!((rr, rc, pr, pc), (3, 3, 3, 4));
        if !paired(&c.name) {
            assert_eq!(r, vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
            let k = k_of(&m);
            let want = [&k[0..3], &[0.0], &k[3..6], &[0.0], &k[6..9], &[0.0]].concat();
            assert_eq!(p, want);
        } else {
            // A rotation, and P = [K' | K' t'] with K' upper triangular.
            let r = rot(&r);
            assert!((r * r.transpose() - Matrix3::identity()).abs().max() < 1e-12);
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            assert_eq!((p[1], p[4], p[8], p[9], p[10]), (0.0, 0.0, 0.0, 0.0, 1.0));
        }
        let back = import_lens(text, LensFormat::Ros, None, Path::new("x.yaml")).unwrap();
        assert_eq!(back.lens, c.lens, "{}", c.name);
        assert_eq!(back.resolution, Some(c.resolution));
    }
    // The right camera's Tx = -f' * baseline.
    let s = &b.stereo[0];
    let p = matrix(&yaml(file(&files, &format!("{}.yaml", s.right)))["projection_matrix"]).2;
    assert!(
        (p[3] + p[0] * s.baseline_m).abs() < 1e-9,
        "{} vs {}",
        p[3],
        -p[0] * s.baseline_m
    );
}

/// OpenCV's `projectPoints` (plumb_bob) or `fisheye::projectPoints` of a
/// point, from the exported numbers only.
fn opencv_project(model: &str, k: &[f64], d: &[f64], p: &Vec3) -> Vector2<f64> {
    let (a, b) = (p.x / p.z, p.y / p.z);
    let (xd, yd) = match model {
        "plumb_bob" => {
            let (k1, k2, p1, p2, k3) = (d[0], d[1], d[2], d[3], d[4]);
            let r2 = a * a + b * b;
            let radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
            (
                a * radial + 2.0 * p1 * a * b + p2 * (r2 + 2.0 * a * a),
                b * radial + p1 * (r2 + 2.0 * b * b) + 2.0 * p2 * a * b,
            )
        }
        "fisheye" => {
            let r = (a * a + b * b).sqrt();
            let th = r.atan();
            let t2 = th * th;
            let thd =
                th * (1.0 + d[0] * t2 + d[1] * t2 * t2 + d[2] * t2.powi(3) + d[3] * t2.powi(4));
            let s = if r > 1e-12 { thd / r } else { 1.0 };
            (a * s, b * s)
        }
        other => panic!("model {other}"),
    };
    Vector2::new(k[0] * xd + k[2], k[4] * yd + k[5])
}

#[test]
fn projection_through_the_exported_numbers_equals_tagans() {
    let rig = rig();
    let b = bundle(&rig);
    let files = files_of(&b, &rig, Format::Opencv);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for c in &b.cameras {
        let v = opencv_yaml(file(&files, &format!("{}.yaml", c.name)));
        let (model, k, d) = (
            v["distortion_model"].as_str().unwrap().to_string(),
            matrix(&v["camera_matrix"]).2,
            matrix(&v["distortion_coefficients"]).2,
        );
        let m = model_of(&b, &c.name);
        for _ in 0..400 {
            let uv = Vector2::new(
                rng.random_range(0.0..m.width as f64 - 1.0),
                rng.random_range(0.0..m.height as f64 - 1.0),
            );
            let Ok(ray) = m.unproject(&uv) else { continue };
            if ray.z <= 0.05 {
                continue;
            }
            let p = ray * rng.random_range(0.2..3.0);
            let want = m.project(&p).unwrap();
            worst = worst.max((opencv_project(&model, &k, &d, &p) - want).norm());
            n += 1;
        }
    }
    println!(
        "projection through the exported numbers vs tagan: max {worst:.3e} px over {n} points"
    );
    assert!(n > 3000);
    assert!(worst < 1e-9, "{worst}");
}

/// The pinhole point of a plumb_bob pixel, by the fixed-point iteration of
/// `cv::undistortPoints` run to convergence, from the exported numbers.
fn undistort(k: &[f64], d: &[f64], uv: &Vector2<f64>) -> Vector2<f64> {
    let target = Vector2::new((uv.x - k[2]) / k[0], (uv.y - k[5]) / k[4]);
    let distort = |x: &Vector2<f64>| {
        let p = opencv_project(
            "plumb_bob",
            &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            d,
            &Vec3::new(x.x, x.y, 1.0),
        );
        Vector2::new(p.x, p.y)
    };
    let mut x = target;
    for _ in 0..500 {
        x += target - distort(&x);
    }
    assert!((distort(&x) - target).norm() < 1e-14);
    x
}

/// A pixel rectified by `R`, `P` (row-major) and the distortion.
fn rectify(k: &[f64], d: &[f64], r: &[f64], p: &[f64], uv: &Vector2<f64>) -> Vector2<f64> {
    let x = undistort(k, d, uv);
    let q = rot(r) * Vector3::new(x.x, x.y, 1.0);
    let pm = Matrix3x4::from_row_slice(p);
    let h = pm * nalgebra::Vector4::new(q.x, q.y, q.z, 1.0);
    Vector2::new(h.x / h.z, h.y / h.z)
}

/// The exported `K, D, R, P` of a camera_info file.
fn camera_info(files: &[ExportFile], name: &str) -> [Vec<f64>; 4] {
    let v = yaml(file(files, &format!("{name}.yaml")));
    assert_eq!(v["distortion_model"], "plumb_bob");
    [
        "camera_matrix",
        "distortion_coefficients",
        "rectification_matrix",
        "projection_matrix",
    ]
    .map(|k| matrix(&v[k]).2)
}

/// Board poses in front of both stereo cameras (the shipped rig's 9x6,
/// 70 mm stereo board, 1.3 to 2.5 m away, tilted up to ~35 degrees), kept
/// when every corner is inside both images: the corners, world frame.
fn stereo_board_views(rig: &Rig, b: &Bundle, views: usize) -> Vec<Vec<Vec3>> {
    let s = &b.stereo[0];
    let (wl, wr) = (pose_of(b, &s.left), pose_of(b, &s.right));
    let (ml, mr) = (model_of(b, &s.left), model_of(b, &s.right));
    let board = rig.target("stereo_board").unwrap().board.clone();
    let corners = board.corners();
    let mid = (wl.translation.vector + wr.translation.vector) / 2.0;
    let axis = (wl.rotation * Vec3::z() + wr.rotation * Vec3::z()).normalize();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut out = Vec::new();
    while out.len() < views {
        let centre = mid
            + axis * rng.random_range(1.3..2.5)
            + wl.rotation
                * Vec3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    0.0,
                );
        let tilt = Vec3::new(
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.6..0.6),
            rng.random_range(-3.0..3.0),
        );
        // Board z towards the cameras, then tilted.
        let face = nalgebra::UnitQuaternion::rotation_between(&Vec3::z(), &-axis).unwrap();
        let world_from_board = Iso3::from_parts(
            nalgebra::Translation3::from(centre),
            face * nalgebra::UnitQuaternion::from_scaled_axis(tilt),
        );
        let pts: Vec<Vec3> = corners
            .iter()
            .map(|c| (world_from_board * nalgebra::Point3::from(*c)).coords)
            .collect();
        let seen = |w: &Iso3, m: &CameraModel| {
            pts.iter().all(|p| {
                let pc = (w.inverse() * nalgebra::Point3::from(*p)).coords;
                m.project(&pc).is_some_and(|uv| m.in_image(&uv, 0.0))
            })
        };
        if seen(&wl, &ml) && seen(&wr, &mr) {
            out.push(pts);
        }
    }
    out
}

#[test]
fn stereo_rectification_puts_corresponding_corners_on_one_row() {
    let rig = rig();
    let b = bundle(&rig);
    let files = files_of(&b, &rig, Format::Ros);
    let s = &b.stereo[0];
    let [kl, dl, rl, pl] = camera_info(&files, &s.left);
    let [kr, dr, rr, pr] = camera_info(&files, &s.right);
    let (wl, wr) = (pose_of(&b, &s.left), pose_of(&b, &s.right));
    let (ml, mr) = (model_of(&b, &s.left), model_of(&b, &s.right));
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for view in stereo_board_views(&rig, &b, 20) {
        for p in &view {
            let to = |w: &Iso3| (w.inverse() * nalgebra::Point3::from(*p)).coords;
            let ul = ml.project(&to(&wl)).unwrap();
            let ur = mr.project(&to(&wr)).unwrap();
            let a = rectify(&kl, &dl, &rl, &pl, &ul);
            let c = rectify(&kr, &dr, &rr, &pr, &ur);
            worst = worst.max((a.y - c.y).abs());
            n += 1;
        }
    }
    println!(
        "rectified row difference, {n} board corners through the shipped stereo pair: max {worst:.3e} px"
    );
    assert!(n >= 20 * 54);
    assert!(worst < 0.1, "{worst}");
}

#[test]
fn stereo_rectification_on_real_corners_of_the_opencv_stereo_samples() {
    // OpenCV's own stereo calibration of its sample pair (vendored
    // reference) and its sub-pixel corners: the exported rectification,
    // through OpenCV's numbers, on real corners. What is left is the
    // calibration's own error (its stereo RMS is 0.44 px), not the export's.
    let Some(r) = tagan_runtime::testdata::opencv_reference("opencv_samples_stereo") else {
        return;
    };
    let st = &r["stereo"]["use_intrinsic_guess_joint_refine"];
    let mat = |v: &Value| -> Vec<f64> { v.as_array().unwrap().iter().flat_map(floats).collect() };
    let model = |k: &[f64], d: Vec<f64>| {
        CameraModel::new(
            LensModel::BrownConrady,
            640,
            480,
            k[0],
            k[4],
            k[2],
            k[5],
            &d,
        )
        .unwrap()
    };
    let (k1, k2) = (mat(&st["K1"]), mat(&st["K2"]));
    let (ml, mr) = (model(&k1, floats(&st["D1"])), model(&k2, floats(&st["D2"])));
    let right_from_left = Iso3::from_parts(
        nalgebra::Translation3::from(Vector3::from_column_slice(&floats(&st["T"]))),
        nalgebra::UnitQuaternion::from_matrix(&rot(&mat(&st["R"]))),
    );
    let rect = tagan::export::rectify::stereo_rectify(&ml, &mr, &right_from_left).unwrap();
    let rows = |m: &Matrix3<f64>| {
        (0..3)
            .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
            .collect::<Vec<_>>()
    };
    let rows34 = |m: &Matrix3x4<f64>| {
        (0..3)
            .flat_map(|i| (0..4).map(move |j| m[(i, j)]))
            .collect::<Vec<_>>()
    };
    let mut diffs = Vec::new();
    for pair in st_pairs(&r) {
        let corners = |side: &str, img: &str| -> Vec<Vector2<f64>> {
            r[side]["per_image"][img]["corners_subpix"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| Vector2::new(f(&c[0]), f(&c[1])))
                .collect()
        };
        for (a, c) in corners("left", &pair.0)
            .iter()
            .zip(corners("right", &pair.1))
        {
            let ra = rectify(
                &k1,
                ml.distortion(),
                &rows(&rect.r_left),
                &rows34(&rect.p_left),
                a,
            );
            let rc = rectify(
                &k2,
                mr.distortion(),
                &rows(&rect.r_right),
                &rows34(&rect.p_right),
                &c,
            );
            diffs.push((ra.y - rc.y).abs());
        }
    }
    diffs.sort_by(f64::total_cmp);
    let median = diffs[diffs.len() / 2];
    let p95 = diffs[diffs.len() * 95 / 100];
    println!(
        "real corners (OpenCV stereo samples, {} pairs): row difference median {median:.3} px, p95 {p95:.3} px",
        diffs.len()
    );
    assert!(diffs.len() > 500);
    assert!(median < 0.15 && p95 < 0.5, "median {median}, p95 {p95}");
}

fn st_pairs(r: &Value) -> Vec<(String, String)> {
    r["stereo"]["pairs_used"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p[0].as_str().unwrap().to_string(),
                p[1].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// The bundle with every Brown-Conrady `k3` set to 0 (Kalibr's radtan has
/// none), still valid for the rig.
fn bundle_without_k3(rig: &Rig) -> Bundle {
    let mut b = bundle(rig);
    for c in &mut b.cameras {
        if c.lens.model == LensModel::BrownConrady {
            c.lens.distortion[4] = 0.0;
        }
    }
    b.validate(rig, Path::new("k3-free")).unwrap();
    b
}

#[test]
fn kalibr_camchains_read_back_and_refuse_k3() {
    let rig = rig();
    let err = export(
        &bundle(&rig),
        &rig,
        Format::Kalibr,
        &ExportOptions::default(),
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("thumb_pad") && msg.contains("k3") && msg.contains("radtan"),
        "{msg}"
    );
    let b = bundle_without_k3(&rig);
    let files = files_of(&b, &rig, Format::Kalibr);
    assert_eq!(files.len(), 2);
    for parent in ["tool", "world"] {
        let v = yaml(file(&files, &format!("camchain-{parent}.yaml")));
        let group: Vec<_> = b.cameras.iter().filter(|c| c.parent == parent).collect();
        assert_eq!(v.as_object().unwrap().len(), group.len());
        for (n, c) in group.iter().enumerate() {
            let cam = &v[format!("cam{n}")];
            let m = model_of(&b, &c.name);
            assert_eq!(cam["camera_model"], "pinhole");
            assert_eq!(
                floats(&cam["intrinsics"]),
                vec![m.fx(), m.fy(), m.cx(), m.cy()]
            );
            let (model, d) = match m.lens {
                LensModel::BrownConrady => ("radtan", m.distortion()[..4].to_vec()),
                LensModel::KannalaBrandt => ("equidistant", m.distortion().to_vec()),
                other => panic!("the bundled rig has no {other} camera"),
            };
            assert_eq!(cam["distortion_model"], model);
            assert_eq!(floats(&cam["distortion_coeffs"]), d);
            assert_eq!(
                floats(&cam["resolution"]),
                vec![m.width as f64, m.height as f64]
            );
            assert_eq!(cam["rostopic"], format!("/{}/image_raw", c.name).as_str());
            if n == 0 {
                assert!(cam.get("T_cn_cnm1").is_none());
                continue;
            }
            let t: Vec<f64> = cam["T_cn_cnm1"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(floats)
                .collect();
            let want =
                (pose_of(&b, &c.name).inverse() * pose_of(&b, &group[n - 1].name)).to_homogeneous();
            let got = nalgebra::Matrix4::from_row_slice(&t);
            assert!(
                (got - want).abs().max() < 1e-12,
                "{}: {got} vs {want}",
                c.name
            );
        }
    }
}

/// The rig's URDF with the snippet's links and joints pasted before `</robot>`.
fn merged_urdf(rig: &Rig, snippet: &str) -> String {
    let urdf = String::from_utf8(rig.files.urdf.clone()).unwrap();
    let start = snippet.find("<robot").unwrap();
    let body_start = start + snippet[start..].find('>').unwrap() + 1;
    let body_end = snippet.rfind("</robot>").unwrap();
    let end = urdf.rfind("</robot>").unwrap();
    format!(
        "{}{}{}",
        &urdf[..end],
        &snippet[body_start..body_end],
        &urdf[end..]
    )
}

#[test]
fn urdf_snippet_merged_into_the_rig_puts_each_camera_where_the_bundle_does() {
    let rig = rig();
    let b = bundle(&rig);
    let files = files_of(&b, &rig, Format::Urdf);
    let snippet = file(&files, "cameras.urdf");
    // The snippet alone, by urdf-rs: one fixed joint per camera.
    let alone = urdf_rs::read_from_string(snippet).unwrap();
    assert_eq!(alone.joints.len(), b.cameras.len());
    assert_eq!(alone.links.len(), b.cameras.len());
    let merged = Robot::from_urdf_str(&merged_urdf(&rig, snippet), "merged").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (lo, hi) = (
        rig.arm.lower_limits().to_vec(),
        rig.arm.upper_limits().to_vec(),
    );
    let mut worst: f64 = 0.0;
    let mut worst_rot: f64 = 0.0;
    for _ in 0..20 {
        let q: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| rng.random_range(*l..*h))
            .collect();
        let named: Vec<(&str, f64)> = rig
            .arm
            .joint_names()
            .iter()
            .map(String::as_str)
            .zip(q.iter().copied())
            .collect();
        let world_from_tool = rig.arm.forward(&q);
        for c in &b.cameras {
            let link = format!("{}_optical_frame", c.name);
            let fk = merged
                .relative_pose(&rig.fingerprint.base_link, &link, &named)
                .unwrap();
            let want = match c.parent.as_str() {
                "tool" => world_from_tool * pose_of(&b, &c.name),
                _ => pose_of(&b, &c.name),
            };
            worst = worst.max((fk.translation.vector - want.translation.vector).norm());
            worst_rot = worst_rot.max(fk.rotation.angle_to(&want.rotation));
        }
    }
    println!("URDF FK of the optical frames vs the bundle: max {worst:.3e} m, {worst_rot:.3e} rad");
    assert!(
        worst < 1e-9 && worst_rot < 1e-9,
        "{worst} m, {worst_rot} rad"
    );
}

#[test]
fn launch_list_publishes_the_bundles_transforms() {
    let rig = rig();
    let b = bundle(&rig);
    let files = files_of(&b, &rig, Format::Urdf);
    let text = file(&files, "static_transforms.launch.py");
    let lists: Vec<Vec<String>> = text
        .match_indices("arguments=")
        .map(|(k, _)| {
            let rest = &text[k + "arguments=".len()..];
            let end = rest.find(']').unwrap() + 1;
            serde_json::from_str(&rest[..end]).unwrap()
        })
        .collect();
    assert_eq!(lists.len(), b.cameras.len());
    for (c, args) in b.cameras.iter().zip(&lists) {
        let get = |k: &str| -> &str {
            let i = args.iter().position(|a| a == k).unwrap();
            &args[i + 1]
        };
        let num = |k: &str| get(k).parse::<f64>().unwrap();
        let want = pose_of(&b, &c.name);
        let t = Vec3::new(num("--x"), num("--y"), num("--z"));
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            num("--qw"),
            num("--qx"),
            num("--qy"),
            num("--qz"),
        ));
        assert!((t - want.translation.vector).norm() < 1e-12);
        assert!(q.angle_to(&want.rotation) < 1e-12);
        let parent = if c.parent == "tool" {
            "tool"
        } else {
            "base_link"
        };
        assert_eq!(get("--frame-id"), parent);
        assert_eq!(get("--child-frame-id"), format!("{}_optical_frame", c.name));
    }
}

#[test]
fn json_reads_back_as_the_bundle() {
    let rig = rig();
    let b = bundle(&rig);
    let files = files_of(&b, &rig, Format::Json);
    let v: Value = serde_json::from_str(file(&files, "bundle.json")).unwrap();
    assert_eq!(v["schema_version"], b.schema_version);
    assert_eq!(v["rig"]["hash_sha256"], b.rig.hash_sha256.as_str());
    let cams = v["cameras"].as_array().unwrap();
    assert_eq!(cams.len(), b.cameras.len());
    for (j, c) in cams.iter().zip(&b.cameras) {
        assert_eq!(j["name"], c.name.as_str());
        assert_eq!(j["lens"]["fx"].as_f64(), Some(c.lens.fx));
        assert_eq!(floats(&j["lens"]["distortion"]), c.lens.distortion);
        assert_eq!(
            floats(&j["parent_from_cam"]["translation_m"]),
            c.parent_from_cam.translation_m.to_vec()
        );
        assert_eq!(
            floats(&j["parent_from_cam"]["quaternion_xyzw"]),
            c.parent_from_cam.quaternion_xyzw.to_vec()
        );
    }
    let back: Bundle = serde_json::from_value(v).unwrap();
    assert_eq!(back, b);
}

// ---- the command line and bad input ----

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// No entry of `dir` is a leftover temporary folder.
fn no_leftovers(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.contains(".tmp-") && !n.contains(".old-"), "leftover {n}");
    }
}

#[test]
fn cli_refuses_an_unknown_format_listing_the_valid_ones() {
    let d = scratch("export-format");
    let out = tagan(
        &["export", "--bundle", BUNDLE, "--format", "matlab", "--out"]
            .map(String::from)
            .into_iter()
            .chain([d.join("x").display().to_string()])
            .collect::<Vec<_>>(),
    );
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    for f in Format::ALL {
        assert!(e.contains(f.name()), "{e}");
    }
    assert!(!d.join("x").exists());
}

fn unsolved_bundle(dir: &Path) -> PathBuf {
    let rig = rig();
    let mut b = bundle(&rig);
    let c = b.cameras.iter_mut().find(|c| c.name == "left_pad").unwrap();
    c.status = CameraStatus::Unsolved;
    c.notes = vec!["too few views".into()];
    let p = dir.join("unsolved.yaml");
    b.write(&p).unwrap();
    p
}

#[test]
fn cli_refuses_an_unsolved_camera_unless_asked_and_then_marks_it() {
    let d = scratch("export-unsolved");
    let bundle = unsolved_bundle(&d);
    let out_dir = d.join("ros");
    let args = |extra: &[&str]| {
        let mut a: Vec<String> = ["export", "--bundle"].map(String::from).to_vec();
        a.push(bundle.display().to_string());
        a.extend(["--format", "ros", "--out"].map(String::from));
        a.push(out_dir.display().to_string());
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let out = tagan(&args(&[]));
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("left_pad") && stderr(&out).contains("--include-unsolved"),
        "{}",
        stderr(&out)
    );
    assert!(!out_dir.exists());
    no_leftovers(&d);
    // Written, but not usable: exit 3, naming the camera.
    let out = tagan(&args(&["--include-unsolved"]));
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("left_pad: unsolved"),
        "{}",
        stderr(&out)
    );
    let text = std::fs::read_to_string(out_dir.join("left_pad.yaml")).unwrap();
    assert!(text.contains(UNSOLVED_MARK));
    assert!(
        !std::fs::read_to_string(out_dir.join("left_tip.yaml"))
            .unwrap()
            .contains("UNSOLVED")
    );
    // Every format marks it.
    let rig = rig();
    let b = Bundle::load(&bundle, &rig).unwrap();
    let opts = ExportOptions {
        include_unsolved: true,
        cameras: vec!["left_pad".into()],
    };
    for format in [Format::Opencv, Format::Urdf] {
        let files = export(&b, &rig, format, &opts).unwrap();
        assert!(
            files.iter().all(|f| f.text.contains(UNSOLVED_MARK)),
            "{format}"
        );
    }
    let json = &export(&b, &rig, Format::Json, &opts).unwrap()[0].text;
    assert!(json.contains("\"status\": \"unsolved\""));
}

#[test]
fn cli_output_folder_that_cannot_be_written_leaves_nothing() {
    let d = scratch("export-unwritable");
    std::fs::write(d.join("a-file"), b"x").unwrap();
    for out_dir in [d.join("a-file").join("out"), d.join("a-file")] {
        let out = tagan(&[
            "export",
            "--bundle",
            BUNDLE,
            "--format",
            "opencv",
            "--out",
            &out_dir.display().to_string(),
        ]);
        assert_eq!(out.status.code(), Some(1));
        let e = stderr(&out);
        assert!(
            e.contains("cannot write the export") && e.contains("nothing was written"),
            "{e}"
        );
    }
    assert_eq!(std::fs::read(d.join("a-file")).unwrap(), b"x");
    no_leftovers(&d);
    // A non-empty folder is kept as it was unless --force.
    let full = d.join("full");
    std::fs::create_dir(&full).unwrap();
    std::fs::write(full.join("mine.txt"), b"keep").unwrap();
    let run = |extra: Option<&str>| {
        let mut a = vec!["export", "--bundle", BUNDLE, "--format", "json", "--out"];
        let p = full.display().to_string();
        a.push(&p);
        a.extend(extra);
        tagan(&a)
    };
    let out = run(None);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("--force"), "{}", stderr(&out));
    assert!(full.join("mine.txt").exists() && !full.join("bundle.json").exists());
    assert_eq!(run(Some("--force")).status.code(), Some(0));
    assert!(!full.join("mine.txt").exists() && full.join("bundle.json").exists());
    no_leftovers(&d);
}

#[test]
fn cli_import_lens_writes_the_rigs_nominal_lens_atomically() {
    let d = scratch("import-lens");
    let rig_dir = d.join("rig");
    rig().write_to(&rig_dir).unwrap();
    for format in ["ros", "opencv"] {
        let out = tagan(&[
            "export",
            "--bundle",
            BUNDLE,
            "--format",
            format,
            "--out",
            &d.join(format).display().to_string(),
        ]);
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    }
    let exported = d.join("ros");
    let b = bundle(&rig());
    for (name, format) in [
        ("thumb_tip", "ros"),
        ("palm_left", "opencv"),
        ("right_tip", "opencv"),
    ] {
        let f = d.join(format).join(format!("{name}.yaml"));
        let out = tagan(&[
            "import-lens",
            "--format",
            format,
            &f.display().to_string(),
            "--rig",
            &rig_dir.display().to_string(),
            "--write",
        ]);
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        let written = Rig::load(&rig_dir).unwrap();
        let cam = written.camera(name).unwrap();
        assert_eq!(cam.model.to_record(), b.camera(name).unwrap().lens);
        no_leftovers(&rig_dir);
    }
    // The file's camera into another camera of a different image size.
    let f = exported.join("stereo_left.yaml");
    let before = std::fs::read(rig_dir.join("rig.yaml")).unwrap();
    let out = tagan(&[
        "import-lens",
        "--format",
        "ros",
        &f.display().to_string(),
        "--camera",
        "thumb_pad",
        "--rig",
        &rig_dir.display().to_string(),
        "--write",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("thumb_pad") && stderr(&out).contains("512x512"),
        "{}",
        stderr(&out)
    );
    assert_eq!(std::fs::read(rig_dir.join("rig.yaml")).unwrap(), before);
}

#[test]
fn import_refuses_lenses_without_a_tagan_equivalent() {
    let ros = |model: &str, d: &str, k: &str| {
        format!(
            "image_width: 640\nimage_height: 480\ncamera_name: c\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{k}]\ndistortion_model: {model}\ndistortion_coefficients:\n  rows: 1\n  cols: 8\n  data: [{d}]\n"
        )
    };
    let k = "500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0";
    let p = Path::new("cam.yaml");
    // rational_polynomial with k4..k6 = 0 is plumb_bob.
    let ok = import_lens(
        &ros(
            "rational_polynomial",
            "-0.1, 0.01, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0",
            k,
        ),
        LensFormat::Ros,
        None,
        p,
    )
    .unwrap();
    assert_eq!(ok.lens.model, LensModel::BrownConrady);
    assert_eq!(ok.lens.distortion, vec![-0.1, 0.01, 0.0, 0.0, 0.001]);
    // With k4..k6 it is OpenCV's rational model.
    let rational = import_lens(
        &ros(
            "rational_polynomial",
            "-0.1, 0.01, 0.0, 0.0, 0.001, 0.2, 0.0, 0.0",
            k,
        ),
        LensFormat::Ros,
        None,
        p,
    )
    .unwrap();
    assert_eq!(rational.lens.model, LensModel::OpencvRational);
    assert_eq!(
        rational.lens.distortion,
        vec![-0.1, 0.01, 0.0, 0.0, 0.001, 0.2, 0.0, 0.0]
    );
    let e = import_lens(
        &ros(
            "rational_polynomial",
            "-0.1, 0.01, 0.0, 0.0, 0.001, 0.2, 0.0, 0.0",
            k,
        ),
        LensFormat::Ros,
        Some(LensModel::BrownConrady),
        p,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("past k3") && e.contains("opencv8"), "{e}");
    for (model, d, k, needle) in [
        (
            "double_sphere",
            "0.1, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0",
            k,
            "double_sphere",
        ),
        (
            "plumb_bob",
            "-0.1, 0.01, 0.0, 0.0, 0.001",
            "500.0, 1.5, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0",
            "skew",
        ),
    ] {
        let e = import_lens(&ros(model, d, k), LensFormat::Ros, None, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cam.yaml") && e.contains(needle), "{e}");
    }
    // An OpenCV file as OpenCV itself writes it (`%YAML:1.0`, ints in
    // the matrix) without a distortion_model: 5 coefficients.
    let cv = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 5.3607e+02, 0, 3.4237e+02, 0, 536.02, 235.54, 0, 0, 1 ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n   data: [ -0.2651, -0.0467, 0.0018, -0.0003, 0.2523 ]\n";
    let l = import_lens(cv, LensFormat::Opencv, None, p).unwrap();
    assert_eq!(l.lens.model, LensModel::BrownConrady);
    assert_eq!((l.lens.fx, l.lens.cx), (536.07, 342.37));
    assert_eq!(l.camera_name, None);
    let e = import_lens("camera_name: x\n", LensFormat::Ros, None, p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("camera_matrix") && e.contains("missing"), "{e}");
}

/// What `cv2.fisheye.calibrate`'s `K, D` look like written with
/// `cv::FileStorage`: `K` 3x3, `D` 4x1 and no model key.
const CV_FISHEYE: &str = "%YAML:1.0\n---\nK: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1.7213e+02, 0., 1.6012e+02, 0., 1.7198e+02, 9.987e+01, 0., 0., 1. ]\nD: !!opencv-matrix\n   rows: 4\n   cols: 1\n   dt: d\n   data: [ 2.1e-02, -6.3e-03, 1.1e-03, -2.1e-04 ]\n";

/// A ROS camera_info text of a lens (no image size).
fn ros_lens(model: &str, k: &str, d: &str) -> String {
    let n = d.split(',').count();
    format!(
        "camera_name: thumb_tip\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{k}]\ndistortion_model: {model}\ndistortion_coefficients:\n  rows: 1\n  cols: {n}\n  data: [{d}]\n"
    )
}

#[test]
fn import_takes_the_model_from_the_file_and_asks_when_it_cannot_say() {
    let p = Path::new("fisheye.yaml");
    let d = vec![2.1e-02, -6.3e-03, 1.1e-03, -2.1e-04];
    // 4 coefficients, no model key: k1 k2 p1 p2 or cv::fisheye's k1..k4.
    let e = import_lens(CV_FISHEYE, LensFormat::Opencv, None, p)
        .unwrap_err()
        .to_string();
    for needle in [
        "fisheye.yaml",
        "distortion_model",
        "--model",
        "kannala-brandt",
    ] {
        assert!(e.contains(needle), "{needle}: {e}");
    }
    let kb = import_lens(
        CV_FISHEYE,
        LensFormat::Opencv,
        Some(LensModel::KannalaBrandt),
        p,
    )
    .unwrap();
    assert_eq!(kb.lens.model, LensModel::KannalaBrandt);
    assert_eq!(
        (kb.lens.fx, kb.lens.distortion.clone()),
        (172.13, d.clone())
    );
    let brown = import_lens(
        CV_FISHEYE,
        LensFormat::Opencv,
        Some(LensModel::BrownConrady),
        p,
    )
    .unwrap();
    assert_eq!(brown.lens.model, LensModel::BrownConrady);
    assert_eq!(brown.lens.distortion, [&d[..], &[0.0]].concat());
    // A model the file names wins over nothing, and contradicting it is refused.
    let k = "170.0, 0.0, 159.5, 0.0, 170.0, 99.5, 0.0, 0.0, 1.0";
    let eq = ros_lens("equidistant", k, "0.02, -0.006, 0.001, -0.0002");
    let l = import_lens(&eq, LensFormat::Ros, None, p).unwrap();
    assert_eq!(l.lens.model, LensModel::KannalaBrandt);
    let e = import_lens(&eq, LensFormat::Ros, Some(LensModel::BrownConrady), p)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("equidistant") && e.contains("--model brown5"),
        "{e}"
    );
    // tagan's own OpenCV files name the model: a fisheye camera reads back
    // as one, without --model.
    let rig = rig();
    let files = files_of(&bundle(&rig), &rig, Format::Opencv);
    let text = file(&files, "thumb_tip.yaml");
    let back = import_lens(text, LensFormat::Opencv, None, p).unwrap();
    assert_eq!(back.lens.model, LensModel::KannalaBrandt);
    let e = import_lens(text, LensFormat::Opencv, Some(LensModel::BrownConrady), p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`fisheye`"), "{e}");
}

#[test]
fn cli_import_lens_never_changes_a_rig_cameras_model_unasked() {
    let d = scratch("import-lens-model");
    let rig_dir = d.join("rig");
    rig().write_to(&rig_dir).unwrap();
    let fisheye = d.join("fisheye.yaml");
    std::fs::write(&fisheye, CV_FISHEYE).unwrap();
    let brown = d.join("brown.yaml");
    let k = "210.0, 0.0, 159.5, 0.0, 210.0, 99.5, 0.0, 0.0, 1.0";
    std::fs::write(
        &brown,
        ros_lens("plumb_bob", k, "-0.28, 0.09, 0.0, 0.0, -0.012"),
    )
    .unwrap();
    let run = |format: &str, f: &Path, extra: &[&str]| {
        let f = f.display().to_string();
        let r = rig_dir.display().to_string();
        let mut a = vec![
            "import-lens",
            "--format",
            format,
            &f,
            "--camera",
            "thumb_tip",
        ];
        a.extend(["--rig", &r]);
        a.extend(extra);
        tagan(&a)
    };
    let before = std::fs::read(rig_dir.join("rig.yaml")).unwrap();
    // The cv::fisheye file: the model is asked for, nothing is written.
    for extra in [&[][..], &["--write"]] {
        let out = run("opencv", &fisheye, extra);
        assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
        assert!(stderr(&out).contains("--model"), "{}", stderr(&out));
        assert_eq!(std::fs::read(rig_dir.join("rig.yaml")).unwrap(), before);
    }
    // A brown-conrady lens into the kannala-brandt camera: refused unless
    // --model names the new model.
    let out = run("ros", &brown, &["--write"]);
    assert_eq!(out.status.code(), Some(1));
    let e = stderr(&out);
    assert!(
        e.contains("thumb_tip") && e.contains("kannala-brandt") && e.contains("--model brown5"),
        "{e}"
    );
    assert_eq!(std::fs::read(rig_dir.join("rig.yaml")).unwrap(), before);
    let out = run("ros", &brown, &["--write", "--model", "brown5"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let said = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        said.contains("from kannala-brandt to brown-conrady"),
        "{said}"
    );
    let cam = Rig::load(&rig_dir)
        .unwrap()
        .camera("thumb_tip")
        .unwrap()
        .model;
    assert_eq!(cam.lens, LensModel::BrownConrady);
    // And back, the fisheye file read as what --model says.
    let out = run(
        "opencv",
        &fisheye,
        &["--write", "--model", "kannala-brandt"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let cam = Rig::load(&rig_dir)
        .unwrap()
        .camera("thumb_tip")
        .unwrap()
        .model;
    assert_eq!(cam.lens, LensModel::KannalaBrandt);
    assert_eq!(cam.distortion(), [2.1e-02, -6.3e-03, 1.1e-03, -2.1e-04]);
    no_leftovers(&rig_dir);
}

#[test]
fn import_refuses_a_non_finite_zero_or_negative_lens_without_an_image_size() {
    let d4 = "0.02, -0.006, 0.001, -0.0002";
    let k = |fx: &str, cx: &str| format!("{fx}, 0.0, {cx}, 0.0, 170.0, 99.5, 0.0, 0.0, 1.0");
    let dir = scratch("import-lens-bad");
    for (name, text, field, needle) in [
        (
            "nan",
            ros_lens("equidistant", &k(".nan", "159.5"), d4),
            "camera_matrix",
            "fx",
        ),
        (
            "inf",
            ros_lens("equidistant", &k(".inf", "159.5"), d4),
            "camera_matrix",
            "fx",
        ),
        (
            "neg",
            ros_lens("equidistant", &k("-170.0", "159.5"), d4),
            "camera_matrix",
            "fx",
        ),
        (
            "zero",
            ros_lens("equidistant", &k("0.0", "159.5"), d4),
            "camera_matrix",
            "fx",
        ),
        (
            "cx",
            ros_lens("equidistant", &k("170.0", "-.inf"), d4),
            "camera_matrix",
            "cx",
        ),
        (
            "dist",
            ros_lens(
                "equidistant",
                &k("170.0", "159.5"),
                "0.02, .nan, 0.001, -0.0002",
            ),
            "distortion_coefficients",
            "k2",
        ),
    ] {
        let p = dir.join(format!("{name}.yaml"));
        let e = import_lens(&text, LensFormat::Ros, None, &p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&p.display().to_string()) && e.contains(field) && e.contains(needle),
            "{name}: {e}"
        );
        std::fs::write(&p, &text).unwrap();
        let out = tagan(&["import-lens", "--format", "ros", &p.display().to_string()]);
        assert_eq!(out.status.code(), Some(1), "{name}");
        let e = stderr(&out);
        assert!(
            e.contains(field) && e.trim().lines().count() == 1,
            "{name}: {e}"
        );
        assert!(out.stdout.is_empty(), "{name}");
    }
    // OpenCV spells them `.Nan`, `.Inf`: read as such, then refused.
    let kb = Some(LensModel::KannalaBrandt);
    for bad in [".Nan", ".Inf", "-.Inf"] {
        let text = CV_FISHEYE.replace("1.7213e+02", bad);
        let e = import_lens(&text, LensFormat::Opencv, kb, Path::new("cv.yaml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("camera_matrix: camera parameter fx is not finite"),
            "{bad}: {e}"
        );
    }
    // A file the parser refuses: still one line.
    let text = CV_FISHEYE.replace("1.7213e+02", "oops");
    let e = import_lens(&text, LensFormat::Opencv, kb, Path::new("cv.yaml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("cv.yaml: (file): not readable") && e.lines().count() == 1,
        "{e}"
    );
}

/// The shipped bundle with its stereo pair's left and right swapped (the
/// pose inverted to match): the "right" camera then sits on the left.
fn swapped_stereo(b: &Bundle) -> Bundle {
    let mut b = b.clone();
    let s = &mut b.stereo[0];
    std::mem::swap(&mut s.left, &mut s.right);
    let right_from_left = s.left_from_right.to_iso().unwrap().inverse();
    s.left_from_right = tagan::geometry::PoseRecord::from_iso(&right_from_left);
    b
}

#[test]
fn a_stereo_pair_whose_right_camera_is_on_the_left_is_refused_in_every_format_writing_it() {
    let rig = rig();
    // Without k3, so that Kalibr takes every camera.
    let b = swapped_stereo(&bundle_without_k3(&rig));
    let opts = ExportOptions::default();
    for format in [Format::Ros, Format::Opencv] {
        let e = export(&b, &rig, format, &opts).unwrap_err().to_string();
        for needle in [
            "stereo pair stereo_right/stereo_left",
            "`stereo_left` lies",
            "to the left of `stereo_right`",
            "Tx",
            "list `stereo_left` before `stereo_right`",
        ] {
            assert!(e.contains(needle), "{format}: {needle}: {e}");
        }
    }
    // Formats without a left and a right still export the pair.
    for format in [Format::Kalibr, Format::Urdf, Format::Json] {
        export(&b, &rig, format, &opts).unwrap();
    }
    // The command: exit 1, one line naming both, nothing written.
    let d = scratch("export-stereo-order");
    let p = d.join("swapped.yaml");
    b.write(&p).unwrap();
    let out_dir = d.join("ros");
    let out = tagan(&[
        "export",
        "--bundle",
        &p.display().to_string(),
        "--format",
        "ros",
        "--out",
        &out_dir.display().to_string(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let e = stderr(&out);
    assert!(
        e.contains("stereo_left") && e.contains("stereo_right") && e.trim().lines().count() == 1,
        "{e}"
    );
    assert!(!out_dir.exists());
    no_leftovers(&d);
}

/// The hand cameras on finger links in the rig's URDF, and their link.
const FINGER_CAMERAS: [(&str, &str); 6] = [
    ("thumb_tip", "thumb_distal"),
    ("left_tip", "left_distal"),
    ("right_tip", "right_distal"),
    ("thumb_pad", "thumb_proximal"),
    ("left_pad", "left_proximal"),
    ("right_pad", "right_proximal"),
];

#[test]
fn cameras_on_finger_links_are_noted_as_rigid_at_the_preshape_only() {
    let rig = rig();
    let b = bundle_without_k3(&rig);
    let opts = ExportOptions::default();
    let note = |camera: &str, link: &str| {
        format!("camera `{camera}` is on finger link `{link}` but exported rigid on `tool`")
    };
    for (format, file_name) in [
        (Format::Urdf, "cameras.urdf"),
        (Format::Urdf, "static_transforms.launch.py"),
        (Format::Kalibr, "camchain-tool.yaml"),
    ] {
        let done = tagan::export::export_with_notes(&b, &rig, format, &opts).unwrap();
        let text = file(&done.files, file_name);
        assert_eq!(done.notes.len(), FINGER_CAMERAS.len(), "{:?}", done.notes);
        for (camera, link) in FINGER_CAMERAS {
            let n = note(camera, link);
            assert!(
                text.contains(&format!("NOTE: {n}")),
                "{file_name}: {n}\n{text}"
            );
            assert!(
                done.notes.iter().any(|x| x.starts_with(&n)),
                "{:?}",
                done.notes
            );
        }
        assert!(!text.contains("`palm_left` is on finger"), "{text}");
    }
    // The pre-shape it holds at, from the rig.
    let done = tagan::export::export_with_notes(&b, &rig, Format::Urdf, &opts).unwrap();
    let thumb = done
        .notes
        .iter()
        .find(|n| n.contains("`thumb_tip`"))
        .unwrap();
    assert!(
        thumb.contains("thumb_base = 0, thumb_prox = 0.3, thumb_dist = 0.35 rad"),
        "{thumb}"
    );
    let ros = tagan::export::export_with_notes(&b, &rig, Format::Ros, &opts).unwrap();
    assert!(ros.notes.is_empty());
    // The command says it on stderr, one line per camera.
    let d = scratch("export-fingers");
    let out = tagan(&[
        "export",
        "--bundle",
        BUNDLE,
        "--format",
        "urdf",
        "--out",
        &d.join("urdf").display().to_string(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let e = stderr(&out);
    for (camera, link) in FINGER_CAMERAS {
        assert!(e.contains(&format!("note: {}", note(camera, link))), "{e}");
    }
}

/// The bundle with three hand cameras given the models labs expect
/// beside the rig's: OpenCV's rational model, the double sphere, EUCM.
fn bundle_with_new_models(rig: &Rig) -> (Bundle, [String; 3]) {
    let mut b = bundle(rig);
    let lenses = [
        (
            LensModel::OpencvRational,
            vec![-0.25, 0.08, 0.001, -0.0005, -0.01, 0.05, 0.01, 0.002],
        ),
        (LensModel::DoubleSphere, vec![-0.2, 0.59]),
        (LensModel::Eucm, vec![0.6, 1.1]),
    ];
    let mut names: [String; 3] = Default::default();
    for (k, (model, d)) in lenses.into_iter().enumerate() {
        let c = &mut b.cameras[k];
        c.lens.model = model;
        c.lens.distortion = d;
        names[k] = c.name.clone();
    }
    (b, names)
}

fn only(b: &Bundle, rig: &Rig, format: Format, camera: &str) -> Result<Vec<ExportFile>, String> {
    let opts = ExportOptions {
        cameras: vec![camera.to_string()],
        ..ExportOptions::default()
    };
    export(b, rig, format, &opts).map_err(|e| e.to_string())
}

/// OpenCV's rational model reads back from OpenCV and ROS files exactly
/// (ROS `rational_polynomial`); the double sphere and EUCM are Kalibr's
/// `ds` and `eucm`; what a format cannot express is refused naming the
/// camera.
#[test]
fn new_models_map_to_the_formats_that_have_them() {
    let rig = rig();
    let (b, [rational, ds, eucm]) = bundle_with_new_models(&rig);
    for (format, lf, model) in [
        (Format::Opencv, LensFormat::Opencv, "rational_polynomial"),
        (Format::Ros, LensFormat::Ros, "rational_polynomial"),
    ] {
        let files = only(&b, &rig, format, &rational).unwrap();
        let text = file(&files, &format!("{rational}.yaml"));
        assert!(text.contains(model), "{text}");
        let back = import_lens(text, lf, None, Path::new("x.yaml")).unwrap();
        assert_eq!(&back.lens, &b.camera(&rational).unwrap().lens);
        for other in [&ds, &eucm] {
            let e = only(&b, &rig, format, other).unwrap_err();
            assert!(e.contains(other.as_str()) && e.contains("kalibr"), "{e}");
        }
    }
    let e = only(&b, &rig, Format::Kalibr, &rational).unwrap_err();
    assert!(
        e.contains(rational.as_str()) && e.contains("rational"),
        "{e}"
    );
    for (name, kalibr, head) in [(&ds, "ds", [-0.2, 0.59]), (&eucm, "eucm", [0.6, 1.1])] {
        let files = only(&b, &rig, Format::Kalibr, name).unwrap();
        assert_eq!(files.len(), 1);
        let v = yaml(&files[0].text);
        let cam = &v["cam0"];
        assert_eq!(cam["camera_model"], kalibr);
        assert_eq!(cam["distortion_model"], "none");
        let m = model_of(&b, name);
        assert_eq!(
            floats(&cam["intrinsics"]),
            vec![head[0], head[1], m.fx(), m.fy(), m.cx(), m.cy()]
        );
    }
}
