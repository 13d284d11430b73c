//! Tests of the renderer against exactly known truth: a pinhole and a
//! distorted (`k1 = -0.2`) test lens on a 320x200 image, and the poses and
//! board they look at (shared by the submodules).

mod edges;
mod formation;
mod scene;

use super::*;
use crate::geometry::{Iso3, Vec3, so3_exp};
use image::GrayImage;
use nalgebra::Point3;

const W: u32 = 320;
const H: u32 = 200;
const F: f64 = 200.0;
const CX: f64 = 159.5;
const CY: f64 = 99.5;
const K1: f64 = -0.2;

fn pin_project(p: [f64; 3]) -> Option<[f64; 2]> {
    (p[2] > 1e-9).then(|| [F * p[0] / p[2] + CX, F * p[1] / p[2] + CY])
}

fn pin_unproject(u: f64, v: f64) -> Option<[f64; 3]> {
    Some([(u - CX) / F, (v - CY) / F, 1.0])
}

fn dist_project(p: [f64; 3]) -> Option<[f64; 2]> {
    if p[2] <= 1e-9 {
        return None;
    }
    let (x, y) = (p[0] / p[2], p[1] / p[2]);
    let r2 = x * x + y * y;
    if 1.0 + 3.0 * K1 * r2 <= 0.0 {
        return None; // beyond the fold of the distortion
    }
    let s = 1.0 + K1 * r2;
    Some([F * x * s + CX, F * y * s + CY])
}

/// Inverts `rd = r (1 + k1 r^2)` by Newton; `None` beyond the fold.
fn dist_unproject(u: f64, v: f64) -> Option<[f64; 3]> {
    let (xd, yd) = ((u - CX) / F, (v - CY) / F);
    let rd = (xd * xd + yd * yd).sqrt();
    if rd == 0.0 {
        return Some([0.0, 0.0, 1.0]);
    }
    let mut r = rd;
    for _ in 0..50 {
        let deriv = 1.0 + 3.0 * K1 * r * r;
        if deriv <= 1e-9 {
            return None;
        }
        let step = (r * (1.0 + K1 * r * r) - rd) / deriv;
        r -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    let residual = r * (1.0 + K1 * r * r) - rd;
    if residual.abs() > 1e-12 || 1.0 + 3.0 * K1 * r * r <= 0.0 {
        return None;
    }
    Some([xd * r / rd, yd * r / rd, 1.0])
}

fn board() -> Checkerboard {
    Checkerboard {
        cols: 9,
        rows: 6,
        square_m: 0.02,
        margin_squares: 0.6,
    }
}

/// The camera looks at board point `centre` (board frame) from `dist`
/// along its optical axis, with the board rotated by `rotvec`.
fn pose_looking_at(rotvec: Vec3, centre: Vec3, dist: f64) -> Iso3 {
    let q = so3_exp(&rotvec);
    let t = Vec3::new(0.0, 0.0, dist) - q * centre;
    Iso3::from_parts(nalgebra::Translation3::from(t), q)
}

fn board_centre(b: &Checkerboard) -> Vec3 {
    Vec3::new(
        (b.cols as f64 - 1.0) / 2.0 * b.square_m,
        (b.rows as f64 - 1.0) / 2.0 * b.square_m,
        0.0,
    )
}

fn fronto() -> Iso3 {
    let c = board_centre(&board()) + Vec3::new(0.00071, -0.00033, 0.0);
    pose_looking_at(Vec3::zeros(), c, 0.3)
}

fn tilted() -> Iso3 {
    pose_looking_at(Vec3::new(0.45, -0.35, 0.2), board_centre(&board()), 0.3)
}

fn project_board(
    pose: &Iso3,
    project: &dyn Fn([f64; 3]) -> Option<[f64; 2]>,
    x: f64,
    y: f64,
) -> Option<[f64; 2]> {
    let p = pose * Point3::new(x, y, 0.0);
    project([p.x, p.y, p.z])
}

/// A pose from which the camera sees the back of the board (it is on the
/// board's +z side, the board in front of it).
fn from_behind() -> Iso3 {
    let b = board();
    pose_looking_at(
        Vec3::new(0.0, std::f64::consts::PI, 0.0),
        board_centre(&b),
        0.3,
    )
}
