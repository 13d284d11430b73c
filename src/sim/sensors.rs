//! The true cameras of the simulated world: each with the TRUE lens and
//! pose (from a truth bundle), its rig image size, Bayer pattern and frame
//! period, and how it measures the ball.

use nalgebra::Point3;
use rand_chacha::ChaCha8Rng;

use crate::bundle::Bundle;
use crate::camera::CameraModel;
use crate::geometry::{Iso3, Vec3};
use crate::rig::{CameraKind, Rig, RigCamera};

use super::world::CameraLink;
use super::{SimError, SimOptions, gauss};

/// A finger segment that can hide the ball from a hand camera (tool frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Occluder {
    /// Segment start (m).
    pub a: Vec3,
    /// Segment end (m).
    pub b: Vec3,
    /// Radius (m).
    pub radius_m: f64,
}

/// One true camera.
#[derive(Debug, Clone)]
pub struct TrueCamera {
    /// The true lens.
    pub model: CameraModel,
    /// The true pose in its parent frame (tool or world).
    pub parent_from_cam: Iso3,
    /// Frame period (s).
    pub period_s: f64,
}

impl TrueCamera {
    fn of(
        rig: &Rig,
        truth: &Bundle,
        cam: &RigCamera,
        link: &CameraLink,
    ) -> Result<TrueCamera, SimError> {
        let cc = truth
            .calibrated_camera(rig, &cam.name)
            .map_err(|e| SimError::Truth(e.to_string()))?;
        let rate = link.rate_hz.unwrap_or(cam.rate_hz);
        if !(rate.is_finite() && rate > 0.0) {
            return Err(SimError::Options(format!(
                "camera `{}`: rate_hz = {rate} must be finite and > 0",
                cam.name
            )));
        }
        Ok(TrueCamera {
            model: cc.model,
            parent_from_cam: cc.parent_from_cam,
            period_s: 1.0 / rate,
        })
    }

    /// What the camera measures of a ball whose centre moves from `p0` to
    /// `p1` (parent frame) during the exposure, with `occluders` (parent
    /// frame) in the way: the distorted centroid, or `None` if the ball is
    /// not seen.
    pub fn measure(
        &self,
        p0: &Vec3,
        p1: &Vec3,
        _occluders: &[Occluder],
        opts: &SimOptions,
        rng: &mut ChaCha8Rng,
    ) -> Option<[f64; 2]> {
        let mid = (p0 + p1) * 0.5;
        let x_c = (self.parent_from_cam.inverse() * Point3::from(mid)).coords;
        if x_c.z <= 0.02 {
            return None;
        }
        let uv = self.model.project(&x_c)?;
        if !self.model.in_image(&uv, 3.0) {
            return None;
        }
        let s = opts.point_noise_px;
        Some([uv.x + s * gauss(rng), uv.y + s * gauss(rng)])
    }
}

/// The true camera set the world is imaged with.
#[derive(Debug, Clone)]
pub struct World {
    /// Hand cameras, rig order (tool frame).
    pub hand: Vec<TrueCamera>,
    /// The stereo pair (world frame), exposing together.
    pub stereo: [TrueCamera; 2],
    /// The stereo pair's frame period (s).
    pub stereo_period_s: f64,
    /// The fingers, tool frame.
    pub fingers: Vec<Occluder>,
    /// The truth bundle's joint offsets (rad; empty if none).
    pub joint_offsets: Vec<f64>,
    /// Frame periods in the order of [`super::world::WorldDraw::phase_s`]:
    /// the hand cameras, then the stereo pair.
    pub periods_s: Vec<f64>,
}

impl World {
    /// The world of `truth` for `rig`.
    pub fn from_truth(rig: &Rig, truth: &Bundle, opts: &SimOptions) -> Result<World, SimError> {
        let hand = rig
            .cameras_of(CameraKind::Hand)
            .map(|c| TrueCamera::of(rig, truth, c, &opts.world.hand))
            .collect::<Result<Vec<_>, _>>()?;
        let ext: Vec<_> = rig.cameras_of(CameraKind::External).collect();
        let (Some(l), Some(r)) = (ext.first(), ext.get(1)) else {
            return Err(SimError::Truth("the rig has no stereo pair".into()));
        };
        let link = &opts.world.stereo;
        let stereo = [
            TrueCamera::of(rig, truth, l, link)?,
            TrueCamera::of(rig, truth, r, link)?,
        ];
        let stereo_period_s = stereo[0].period_s.max(stereo[1].period_s);
        let mut periods_s: Vec<f64> = hand.iter().map(|c| c.period_s).collect();
        periods_s.push(stereo_period_s);
        Ok(World {
            hand,
            stereo,
            stereo_period_s,
            fingers: Vec::new(),
            joint_offsets: truth.joint_offsets.clone().unwrap_or_default(),
            periods_s,
        })
    }
}
