//! ROS `camera_info` YAML, one `<camera>.yaml` per camera, as
//! `camera_calibration_parsers` writes it (and `camera_info_manager`
//! loads it): `image_width`, `image_height`, `camera_name`,
//! `camera_matrix` (K), `distortion_model` (`plumb_bob` or
//! `equidistant`), `distortion_coefficients` (D, 1 x N),
//! `rectification_matrix` (R) and `projection_matrix` (P, 3x4).
//!
//! A camera outside any stereo pair gets `R = I`, `P = [K | 0]`. The two
//! cameras of a stereo pair get Bouguet's rectification
//! ([`super::rectify`]): `R = R1` or `R2`, `P = P1` or `P2`, so that
//! `image_proc` / `stereo_image_proc` rectify them onto shared rows; the
//! right camera's `P[0][3] = Tx = -f' baseline` (ROS `CameraInfo`); a
//! pair whose right camera lies to the left is refused.

use nalgebra::{Matrix3, Matrix3x4};

use super::rectify::{Rectification, rectify_pairs};
use super::{
    ExportCamera, ExportError, ExportFile, ExportInput, Format, UNSOLVED_MARK, k_matrix,
    model_names, nums, provenance_comment, require_opencv_model, row_major,
};

/// The files of a ROS export.
pub fn files(input: &ExportInput) -> Result<Vec<ExportFile>, ExportError> {
    for c in &input.cameras {
        require_opencv_model(c, Format::Ros)?;
    }
    let rects = rectify_pairs(input)?;
    let mut out = Vec::new();
    for (i, c) in input.cameras.iter().enumerate() {
        let (r, p) = rectification_of(input, &rects, i);
        out.push(ExportFile {
            name: format!("{}.yaml", c.name),
            text: camera_info_text(input, c, &r, &p),
        });
    }
    Ok(out)
}

/// Camera `i`'s `R` and `P`: its pair's rectification (of `rects`, one per
/// pair), or `I`, `[K | 0]`.
fn rectification_of(
    input: &ExportInput,
    rects: &[Rectification],
    i: usize,
) -> (Matrix3<f64>, Matrix3x4<f64>) {
    let Some((k, is_left)) = input.pair_index_of(i) else {
        let mut p = Matrix3x4::zeros();
        p.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&k_matrix(&input.cameras[i].model));
        return (Matrix3::identity(), p);
    };
    let rect = &rects[k];
    if is_left {
        (rect.r_left, rect.p_left)
    } else {
        (rect.r_right, rect.p_right)
    }
}

/// A `rows/cols/data` block as camera_calibration_parsers writes it.
fn block(key: &str, rows: usize, cols: usize, data: &[f64]) -> String {
    format!(
        "{key}:\n  rows: {rows}\n  cols: {cols}\n  data: [{}]\n",
        nums(data)
    )
}

/// One camera's `camera_info` YAML.
fn camera_info_text(
    input: &ExportInput,
    c: &ExportCamera,
    r: &Matrix3<f64>,
    p: &Matrix3x4<f64>,
) -> String {
    let m = &c.model;
    let mut s = format!("{}\n", provenance_comment(input.bundle));
    if c.unsolved {
        s.push_str(&format!("# {}: {UNSOLVED_MARK}\n", c.name));
    }
    s.push_str(&format!(
        "image_width: {}\nimage_height: {}\ncamera_name: {}\n",
        m.width, m.height, c.name
    ));
    s.push_str(&block("camera_matrix", 3, 3, &row_major(&k_matrix(m))));
    s.push_str(&format!(
        "distortion_model: {}\n",
        model_names(m.lens).map_or("", |n| n.1)
    ));
    let d = m.distortion();
    s.push_str(&block("distortion_coefficients", 1, d.len(), d));
    s.push_str(&block("rectification_matrix", 3, 3, &row_major(r)));
    s.push_str(&block("projection_matrix", 3, 4, &row_major(p)));
    s
}
