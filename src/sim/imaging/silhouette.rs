//! The ball's outline in the image: the tangent cone from the camera to
//! the sphere, its rays projected through the true lens into a polygon,
//! and the outlines during the exposure.

use nalgebra::Vector2;

use super::BallCamera;
use crate::geometry::Vec3;

/// Fewest and most vertices of an outline polygon.
const MIN_VERTICES: usize = 16;
const MAX_VERTICES: usize = 64;

/// Two unit vectors completing `axis` (unit) to a right-handed frame.
pub(super) fn tangent_frame(axis: &Vec3) -> (Vec3, Vec3) {
    let helper = if axis.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let e1 = axis.cross(&helper).normalize();
    (e1, axis.cross(&e1))
}

/// The pixel of the ray `d` (camera frame, any length) through the true
/// lens: the distortion on the normalised plane when `d` is in front of
/// the camera (the same function as [`crate::camera::CameraModel::project`],
/// without its Jacobians), else `project` itself (wide fisheyes).
#[inline]
pub(super) fn project_dir(cam: &BallCamera, d: &Vec3) -> Option<[f64; 2]> {
    let m = &cam.model;
    if d.z > 1e-6 * d.norm() {
        let xd = m.normalized_to_distorted(&Vector2::new(d.x / d.z, d.y / d.z));
        return Some([m.fx() * xd.x + m.cx(), m.fy() * xd.y + m.cy()]);
    }
    m.project(d).map(|uv| [uv.x, uv.y])
}

/// How many vertices an outline of angular radius `alpha` needs (about
/// one per 1/3 px of its circumference, within the limits).
pub(super) fn vertex_count(cam: &BallCamera, alpha: f64) -> usize {
    let r_px = cam.model.fx().max(cam.model.fy()) * alpha.tan();
    ((3.0 * r_px).ceil() as usize).clamp(MIN_VERTICES, MAX_VERTICES)
}

/// The outline of the sphere (`centre`, `radius`; camera frame, the camera
/// outside it) as pixels, one per point `(cos, sin)` of `circle` (from
/// [`unit_circle`]), starting along `e1` (unit, re-orthogonalised
/// to the centre's direction so that consecutive outlines correspond
/// vertex by vertex). Rays beyond the camera's field limit are pulled back
/// onto it along their azimuth: they land just outside the image, which
/// keeps the part of the outline inside the image. `None` if a ray does
/// not project.
pub(super) fn outline(
    cam: &BallCamera,
    centre: &Vec3,
    radius: f64,
    e1: &Vec3,
    circle: &[[f64; 2]],
    out: &mut Vec<[f64; 2]>,
) -> Option<()> {
    out.clear();
    let dist = centre.norm();
    let c = centre / dist;
    let u = (e1 - c * e1.dot(&c)).try_normalize(1e-9)?;
    let v = c.cross(&u);
    let sin_a = radius / dist;
    let cos_a = (1.0 - sin_a * sin_a).sqrt();
    for &[cos, sin] in circle {
        let d = c * cos_a + (u * cos + v * sin) * sin_a;
        out.push(project_dir(cam, &cam.limit_ray(&d))?);
    }
    Some(())
}

/// `n` points evenly around the unit circle, into `out`.
pub(super) fn unit_circle(n: usize, out: &mut Vec<[f64; 2]>) {
    out.clear();
    out.extend((0..n).map(|k| {
        let (s, c) = (std::f64::consts::TAU * k as f64 / n as f64).sin_cos();
        [c, s]
    }));
}

/// The outline at exposure fraction `tau` from the outlines at 0, 1/2 and
/// 1 (quadratic interpolation, vertex by vertex), shifted by `shift` px.
pub(super) fn interpolate(
    key: &[Vec<[f64; 2]>; 3],
    tau: f64,
    shift: [f64; 2],
    out: &mut Vec<[f64; 2]>,
) {
    let l0 = 2.0 * (tau - 0.5) * (tau - 1.0);
    let l1 = -4.0 * tau * (tau - 1.0);
    let l2 = 2.0 * tau * (tau - 0.5);
    out.clear();
    out.extend(key[0].iter().zip(&key[1]).zip(&key[2]).map(|((a, b), c)| {
        [
            l0 * a[0] + l1 * b[0] + l2 * c[0] + shift[0],
            l0 * a[1] + l1 * b[1] + l2 * c[1] + shift[1],
        ]
    }));
}

/// The largest displacement of a vertex between the first and the last
/// outline (px): the length of the motion blur.
pub(super) fn motion_px(key: &[Vec<[f64; 2]>; 3]) -> f64 {
    key[0]
        .iter()
        .zip(&key[2])
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .fold(0.0, f64::max)
}

/// `[u_min, v_min, u_max, v_max]` of the outlines.
pub(super) fn bounds(key: &[Vec<[f64; 2]>; 3]) -> [f64; 4] {
    key.iter().flatten().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        },
    )
}
