//! OpenCV FileStorage YAML (`%YAML:1.0`, matrices as `!!opencv-matrix`
//! nodes), as `cv::FileStorage` writes and reads it.
//!
//! One `<camera>.yaml` per camera with the keys of OpenCV's calibration
//! sample: `camera_name`, `image_width`, `image_height`, `camera_matrix`
//! (3x3), `distortion_coefficients` (N x 1: `k1 k2 p1 p2 k3` for
//! `cv::projectPoints`, `k1 k2 k3 k4` for `cv::fisheye`), plus
//! `distortion_model` (`plumb_bob` or `fisheye`, so that a reader tells a
//! fisheye `k1..k4` from OpenCV's 4-coefficient `k1 k2 p1 p2`) and
//! `calibration_status` (`ok` or `unsolved`). Per stereo pair
//! `stereo_<left>_<right>.yaml`: `R`, `T` (`x_right = R x_left + T`),
//! `E = [T]x R`, `F = K_right^-T E K_left^-1` (pinhole pixels: for
//! undistorted points), and Bouguet's rectification `R1, R2, P1, P2, Q`
//! ([`super::rectify`]; a pair whose right camera lies to the left is
//! refused).

use nalgebra::{DMatrix, Matrix3, Matrix3x1};

use super::rectify::{Rectification, rectify_pairs};
use super::{
    ExportCamera, ExportError, ExportFile, ExportInput, ExportPair, Format, UNSOLVED_MARK,
    k_matrix, model_names, nums, provenance_comment, require_opencv_model,
};
use crate::geometry::skew;

/// The files of an OpenCV export.
pub fn files(input: &ExportInput) -> Result<Vec<ExportFile>, ExportError> {
    for c in &input.cameras {
        require_opencv_model(c, Format::Opencv)?;
    }
    let mut out: Vec<ExportFile> = input
        .cameras
        .iter()
        .map(|c| ExportFile {
            name: format!("{}.yaml", c.name),
            text: camera_text(input, c),
        })
        .collect();
    for (p, rect) in input.pairs.iter().zip(rectify_pairs(input)?) {
        let (l, r) = (&input.cameras[p.left], &input.cameras[p.right]);
        out.push(ExportFile {
            name: format!("stereo_{}_{}.yaml", l.name, r.name),
            text: stereo_text(input, p, &rect),
        });
    }
    Ok(out)
}

/// An `!!opencv-matrix` node of `rows x cols` doubles, row-major.
pub fn matrix_node(key: &str, rows: usize, cols: usize, data: &[f64]) -> String {
    format!(
        "{key}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {} ]\n",
        nums(data)
    )
}

fn dmatrix_node(key: &str, m: &DMatrix<f64>) -> String {
    let data: Vec<f64> = (0..m.nrows())
        .flat_map(|r| (0..m.ncols()).map(move |c| m[(r, c)]))
        .collect();
    matrix_node(key, m.nrows(), m.ncols(), &data)
}

/// The file header: the directive, the document start and the comments.
fn header(input: &ExportInput, unsolved: &[&ExportCamera]) -> String {
    let mut s = format!("%YAML:1.0\n---\n{}\n", provenance_comment(input.bundle));
    for c in unsolved {
        s.push_str(&format!("# {}: {UNSOLVED_MARK}\n", c.name));
    }
    s
}

fn status(c: &ExportCamera) -> &'static str {
    if c.unsolved { "unsolved" } else { "ok" }
}

/// One camera's file.
fn camera_text(input: &ExportInput, c: &ExportCamera) -> String {
    let unsolved: Vec<&ExportCamera> = [c].into_iter().filter(|c| c.unsolved).collect();
    let m = &c.model;
    let d = m.distortion();
    let mut s = header(input, &unsolved);
    s.push_str(&format!(
        "camera_name: \"{}\"\ncalibration_status: \"{}\"\nimage_width: {}\nimage_height: {}\ndistortion_model: \"{}\"\n",
        c.name,
        status(c),
        m.width,
        m.height,
        model_names(m.lens).map_or("", |n| n.0)
    ));
    s.push_str(&matrix_node(
        "camera_matrix",
        3,
        3,
        &super::row_major(&k_matrix(m)),
    ));
    s.push_str(&matrix_node("distortion_coefficients", d.len(), 1, d));
    s
}

/// A stereo pair's file.
fn stereo_text(input: &ExportInput, p: &ExportPair, rect: &Rectification) -> String {
    let (l, r) = (&input.cameras[p.left], &input.cameras[p.right]);
    let unsolved: Vec<&ExportCamera> = [l, r].into_iter().filter(|c| c.unsolved).collect();
    let rot: Matrix3<f64> = p.right_from_left.rotation.to_rotation_matrix().into_inner();
    let t: Matrix3x1<f64> = p.right_from_left.translation.vector;
    let e = skew(&t) * rot;
    let kl_inv = k_matrix(&l.model)
        .try_inverse()
        .unwrap_or_else(Matrix3::zeros);
    let kr_inv = k_matrix(&r.model)
        .try_inverse()
        .unwrap_or_else(Matrix3::zeros);
    let f = kr_inv.transpose() * e * kl_inv;
    let mut s = header(input, &unsolved);
    s.push_str(&format!(
        "# x_right = R x_left + T (metres); E = [T]x R; F = K_right^-T E K_left^-1;\n# R1, R2, P1, P2, Q: Bouguet's rectification (shared K', zero disparity at infinity).\nleft_camera: \"{}\"\nright_camera: \"{}\"\nimage_width: {}\nimage_height: {}\n",
        l.name, r.name, l.model.width, l.model.height
    ));
    let dm = |rows: usize, cols: usize, col_major: &[f64]| {
        DMatrix::from_column_slice(rows, cols, col_major)
    };
    for (key, m) in [
        ("R", dm(3, 3, rot.as_slice())),
        ("T", dm(3, 1, t.as_slice())),
        ("E", dm(3, 3, e.as_slice())),
        ("F", dm(3, 3, f.as_slice())),
        ("R1", dm(3, 3, rect.r_left.as_slice())),
        ("R2", dm(3, 3, rect.r_right.as_slice())),
        ("P1", dm(3, 4, rect.p_left.as_slice())),
        ("P2", dm(3, 4, rect.p_right.as_slice())),
        ("Q", dm(4, 4, rect.q.as_slice())),
    ] {
        s.push_str(&dmatrix_node(key, &m));
    }
    s
}
