//! Kalibr `camchain` YAML: one `camchain-<parent>.yaml` per rigid camera
//! group (the hand cameras move with the `tool`, the external ones stand in
//! the `world`; Kalibr chains only cameras fixed to each other).
//!
//! `camN`: `camera_model: pinhole`, `intrinsics: [fu, fv, pu, pv]`,
//! `distortion_model: radtan | equidistant`, `distortion_coeffs`,
//! `resolution: [w, h]`, `rostopic: /<camera>/image_raw`, `cam_overlaps`
//! (the other camera of its stereo pair), and for `N >= 1` `T_cn_cnm1`
//! (4x4, `camN_from_cam(N-1)`): the bundle's stereo pose where the two
//! form a stereo pair, else from their `parent_from_cam`. A camera on a
//! finger link gets a `NOTE` comment: its chain holds at the rig's hand
//! pre-shape only.
//!
//! Kalibr's `radtan` is `k1 k2 p1 p2` (no `k3`): a Brown-Conrady camera
//! with `k3 != 0` has no equivalent and is refused, naming it, as is
//! OpenCV's rational model. The double sphere and EUCM models are Kalibr's
//! own `camera_model: ds` (`intrinsics: [xi, alpha, fu, fv, pu, pv]`) and
//! `eucm` (`[alpha, beta, fu, fv, pu, pv]`), `distortion_model: none`.

use super::{
    ExportCamera, ExportError, ExportFile, ExportInput, FingerCamera, Format, UNSOLVED_MARK, nums,
    provenance_comment,
};
use crate::camera::LensModel;
use crate::geometry::Iso3;

/// The files of a Kalibr export.
pub fn files(input: &ExportInput) -> Result<Vec<ExportFile>, ExportError> {
    for c in &input.cameras {
        distortion_of(c)?;
    }
    let fingers = input.finger_cameras()?;
    let mut parents: Vec<&str> = Vec::new();
    for c in &input.cameras {
        if !parents.contains(&c.parent.as_str()) {
            parents.push(&c.parent);
        }
    }
    parents
        .into_iter()
        .map(|parent| {
            let group: Vec<usize> = (0..input.cameras.len())
                .filter(|&i| input.cameras[i].parent == parent)
                .collect();
            Ok(ExportFile {
                name: format!("camchain-{parent}.yaml"),
                text: chain_text(input, parent, &group, &fingers),
            })
        })
        .collect()
}

/// Kalibr's distortion model name and coefficients of a camera.
fn distortion_of(c: &ExportCamera) -> Result<(&'static str, Vec<f64>), ExportError> {
    let d = c.model.distortion();
    match c.model.lens {
        LensModel::KannalaBrandt => Ok(("equidistant", d.to_vec())),
        LensModel::DoubleSphere | LensModel::Eucm => Ok(("none", Vec::new())),
        LensModel::OpencvRational => Err(ExportError::NoEquivalent {
            camera: c.name.clone(),
            format: Format::Kalibr,
            why: "opencv-rational (k1..k6, p1, p2), but Kalibr has no rational distortion (export to opencv or ros: rational_polynomial)".into(),
        }),
        LensModel::BrownConrady if d[4] == 0.0 => Ok(("radtan", d[..4].to_vec())),
        LensModel::BrownConrady => Err(ExportError::NoEquivalent {
            camera: c.name.clone(),
            format: Format::Kalibr,
            why: format!(
                "brown-conrady with k3 = {:e}, but Kalibr's radtan takes k1 k2 p1 p2 only (export to opencv or ros, or recalibrate with k3 held at 0)",
                d[4]
            ),
        }),
    }
}

/// Kalibr's `camera_model` and `intrinsics` of a lens: `pinhole [fu, fv,
/// pu, pv]`, `ds [xi, alpha, fu, fv, pu, pv]` or `eucm [alpha, beta, fu,
/// fv, pu, pv]`.
fn camera_model_of(m: &crate::camera::CameraModel) -> (&'static str, Vec<f64>) {
    let k = [m.fx(), m.fy(), m.cx(), m.cy()];
    match m.lens {
        LensModel::DoubleSphere => ("ds", m.distortion().iter().chain(&k).copied().collect()),
        LensModel::Eucm => ("eucm", m.distortion().iter().chain(&k).copied().collect()),
        _ => ("pinhole", k.to_vec()),
    }
}

/// `cam_b_from_cam_a` of two cameras of one group.
fn relative(input: &ExportInput, a: usize, b: usize) -> Iso3 {
    for p in &input.pairs {
        if p.left == a && p.right == b {
            return p.right_from_left;
        }
        if p.left == b && p.right == a {
            return p.right_from_left.inverse();
        }
    }
    input.cameras[b].parent_from_cam.inverse() * input.cameras[a].parent_from_cam
}

/// One group's camchain.
fn chain_text(
    input: &ExportInput,
    parent: &str,
    group: &[usize],
    fingers: &[FingerCamera],
) -> String {
    let mut s = format!(
        "{}\n# Cameras fixed in `{parent}`; T_cn_cnm1 = camN_from_cam(N-1) (metres).\n",
        provenance_comment(input.bundle)
    );
    for (n, &i) in group.iter().enumerate() {
        let c = &input.cameras[i];
        let m = &c.model;
        let (model, d) = distortion_of(c).unwrap_or(("radtan", Vec::new()));
        let (camera_model, intrinsics) = camera_model_of(m);
        if c.unsolved {
            s.push_str(&format!("# {}: {UNSOLVED_MARK}\n", c.name));
        }
        if let Some(f) = fingers.iter().find(|f| f.camera == c.name) {
            s.push_str(&format!("# NOTE: {}\n", f.note()));
        }
        s.push_str(&format!(
            "cam{n}:\n  camera_model: {camera_model}\n  intrinsics: [{}]\n  distortion_model: {model}\n  distortion_coeffs: [{}]\n  resolution: [{}, {}]\n  rostopic: /{}/image_raw\n",
            nums(&intrinsics),
            nums(&d),
            m.width,
            m.height,
            c.name
        ));
        let overlaps: Vec<String> = input
            .pair_of(i)
            .map(|(p, left)| if left { p.right } else { p.left })
            .and_then(|o| group.iter().position(|&g| g == o))
            .map(|k| k.to_string())
            .into_iter()
            .collect();
        s.push_str(&format!("  cam_overlaps: [{}]\n", overlaps.join(", ")));
        if n > 0 {
            let t = relative(input, group[n - 1], i).to_homogeneous();
            s.push_str("  T_cn_cnm1:\n");
            for r in 0..4 {
                let row: Vec<f64> = (0..4).map(|k| t[(r, k)]).collect();
                s.push_str(&format!("  - [{}]\n", nums(&row)));
            }
        }
    }
    s
}
