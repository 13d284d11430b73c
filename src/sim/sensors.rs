//! The true cameras of the simulated world: each with the TRUE lens and
//! pose (from a truth bundle), its rig image size, Bayer pattern and frame
//! period, and how it measures the ball.

use rand_chacha::ChaCha8Rng;

use crate::bundle::Bundle;
use crate::geometry::Vec3;
use crate::rig::{CameraKind, Rig, RigCamera};

use super::imaging::{BallAppearance, BallCamera, BallImager, Capsule, finger_capsules};
use super::world::CameraLink;
use super::{SimError, SimOptions, gauss};

/// One true camera.
#[derive(Debug, Clone)]
pub struct TrueCamera {
    /// The true lens and pose in its parent frame (tool or world), and the
    /// sensor's Bayer pattern.
    pub camera: BallCamera,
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
            camera: BallCamera::new(cc.model, &cc.parent_from_cam, cam.bayer),
            period_s: 1.0 / rate,
        })
    }

    /// What the camera measures of a ball whose centre moves from `p0` to
    /// `p1` (parent frame) during the exposure, with `occluders` (parent
    /// frame) in the way: the ball imaged through the true lens and
    /// measured by the controller's centroid ([`super::imaging`]), plus
    /// the centroid jitter the rendering leaves out; `None` if not seen,
    /// cut by the image border or partly hidden by a finger.
    pub fn measure(
        &self,
        imager: &mut BallImager,
        look: &BallAppearance,
        (p0, p1): (&Vec3, &Vec3),
        occluders: &[Capsule],
        jitter_px: f64,
        rng: &mut ChaCha8Rng,
    ) -> Option<[f64; 2]> {
        self.measure_blob(imager, look, (p0, p1), occluders, jitter_px, rng)
            .map(|(uv, _)| uv)
    }

    /// [`TrueCamera::measure`] with the blob's area (pixels above the
    /// tracker's threshold; 2x2 cells on a mosaic count 4).
    pub fn measure_blob(
        &self,
        imager: &mut BallImager,
        look: &BallAppearance,
        (p0, p1): (&Vec3, &Vec3),
        occluders: &[Capsule],
        jitter_px: f64,
        rng: &mut ChaCha8Rng,
    ) -> Option<([f64; 2], f64)> {
        let m = imager.measure(&self.camera, look, p0, p1, occluders, rng)?;
        // The camera's tracker drops a blob cut by the image border or
        // partly hidden by a finger (its centroid is pulled by pixels).
        if m.touches_border || m.occluded {
            return None;
        }
        let area = if self.camera.bayer.is_some() {
            4.0 * m.count as f64
        } else {
            m.count as f64
        };
        let uv = [
            m.uv[0] + jitter_px * gauss(rng),
            m.uv[1] + jitter_px * gauss(rng),
        ];
        Some((uv, area))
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
    pub fingers: Vec<Capsule>,
    /// The ball as the cameras see it (the world's ball radius).
    pub look: BallAppearance,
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
            fingers: if opts.world.fingers_occlude {
                finger_capsules(rig).map_err(|e| SimError::Truth(e.to_string()))?
            } else {
                Vec::new()
            },
            look: BallAppearance {
                radius_m: opts.world.ball.radius_m,
                ..opts.world.look
            },
            joint_offsets: truth.joint_offsets.clone().unwrap_or_default(),
            periods_s,
        })
    }
}
