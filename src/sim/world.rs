//! The simulated world, drawn independently of the controller's model.
//!
//! What the controller assumes (its flight model, its arm, its camera
//! timing) is never copied here: each part of the world has its own
//! parameters, and each throw draws its own values around them
//! ([`WorldSpec::draw`]), so a simulation shows whether the method survives
//! its own modelling errors.
//!
//! - The ball ([`BallSpec`]): a sphere of real radius and mass with
//!   quadratic drag `a_d = -rho C_d A / (2 m) |v| v` (C_d and m drawn around
//!   their nominal) and spin, the Magnus force `a_M = rho A C_L / (2 m)
//!   |v|^2 (w x v) / |w x v|` with the lift coefficient `C_L = 1 / (2 + 1/S)`
//!   of the spin ratio `S = r |w| / |v|` (Sawicki et al.'s fit for balls);
//!   spin does not decay over a flight of a second. Gravity is the site's
//!   ([`WorldSpec::gravity`]), not the controller's.
//! - The arm ([`ArmTruth`]): the true joints are the encoder readings plus
//!   the true joint offsets (drawn per throw around the truth bundle's, if
//!   it has any), and the controller reads the encoders with noise.
//! - The cameras ([`CameraLink`]): every camera runs at its rig `rate_hz`
//!   from its own phase, its exposure starts with jitter around the time it
//!   stamps, its frame arrives after a latency with jitter, and frames are
//!   lost at random.
//!
//! Units: metres, seconds, radians; world frame = the robot base, z up.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::controller::JointVec;
use crate::geometry::Vec3;

use super::gauss;
use super::imaging::BallAppearance;

/// Gravity at Chiba (35.6 deg N, near sea level; m/s^2): the world's, which
/// the controller's nominal 9.81 does not know.
pub const CHIBA_GRAVITY: f64 = 9.7994;

/// The thrown ball.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallSpec {
    /// Radius (m).
    pub radius_m: f64,
    /// Nominal mass (kg).
    pub mass_kg: f64,
    /// Relative spread of the mass between balls (uniform +-).
    pub mass_spread: f64,
    /// Nominal drag coefficient C_d.
    pub drag_coefficient: f64,
    /// Relative spread of C_d between throws (uniform +-; surface wear,
    /// seams, air).
    pub drag_spread: f64,
    /// Air density (kg/m^3).
    pub air_density: f64,
    /// Spin rate drawn uniformly in `0..max` (rev/s).
    pub spin_rps_max: f64,
}

impl Default for BallSpec {
    /// A 40 mm foam-core training ball of 15 g.
    fn default() -> Self {
        BallSpec {
            radius_m: 0.02,
            mass_kg: 0.015,
            mass_spread: 0.05,
            drag_coefficient: 0.47,
            drag_spread: 0.2,
            air_density: 1.2,
            spin_rps_max: 12.0,
        }
    }
}

impl BallSpec {
    /// `rho A / (2 m)` for mass `m` (1/m): drag per unit C_d.
    fn area_per_mass(&self, mass_kg: f64) -> f64 {
        let area = std::f64::consts::PI * self.radius_m * self.radius_m;
        self.air_density * area / (2.0 * mass_kg)
    }

    /// The nominal drag coefficient `k = rho C_d A / (2 m)` (1/m) in
    /// `a = g - k |v| v`: what a filter that models drag would be told.
    pub fn nominal_drag_per_m(&self) -> f64 {
        self.drag_coefficient * self.area_per_mass(self.mass_kg)
    }
}

/// The true arm beside the controller's model of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmTruth {
    /// Standard deviation of the true joint offsets around the truth
    /// bundle's (rad, per joint; drawn per throw).
    pub joint_offset_std_rad: f64,
    /// Encoder noise (rad, per joint and reading).
    pub encoder_noise_rad: f64,
}

impl Default for ArmTruth {
    fn default() -> Self {
        ArmTruth {
            joint_offset_std_rad: 2e-4,
            encoder_noise_rad: 2e-5,
        }
    }
}

/// How one class of camera delivers its frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraLink {
    /// Frame rate (Hz); `None`: each camera's rig `rate_hz`.
    pub rate_hz: Option<f64>,
    /// Mean latency from the exposure to the controller (s).
    pub latency_s: f64,
    /// Standard deviation of the latency (s; never below 0.2 ms).
    pub latency_jitter_s: f64,
    /// Standard deviation of the true exposure start around its stamp (s).
    pub exposure_jitter_s: f64,
    /// Exposure time (s): the ball moves while the shutter is open.
    pub exposure_s: f64,
    /// Probability that a frame is lost.
    pub drop: f64,
}

/// The world of the simulated throws: its own gravity, ball, arm and
/// camera timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldSpec {
    /// Gravity (m/s^2, world frame).
    pub gravity: Vec3,
    /// The ball.
    pub ball: BallSpec,
    /// The true arm.
    pub arm: ArmTruth,
    /// The external stereo pair (Photron class over UDP: short latency).
    pub stereo: CameraLink,
    /// The hand cameras (USB: long latency with jitter).
    pub hand: CameraLink,
    /// How the ball looks to the cameras ([`super::imaging`]; its radius
    /// is replaced by [`BallSpec::radius_m`]).
    pub look: BallAppearance,
    /// Centroid jitter the rendering leaves out (px, per axis): the ball's
    /// shading and texture, flicker of the lighting.
    pub centroid_jitter_px: f64,
    /// The fingers (at the rig's preshape) hide the ball from the hand
    /// cameras.
    pub fingers_occlude: bool,
}

impl Default for WorldSpec {
    fn default() -> Self {
        WorldSpec {
            gravity: Vec3::new(0.0, 0.0, -CHIBA_GRAVITY),
            ball: BallSpec::default(),
            arm: ArmTruth::default(),
            stereo: CameraLink {
                rate_hz: None,
                latency_s: 0.002,
                latency_jitter_s: 0.0003,
                exposure_jitter_s: 2e-5,
                exposure_s: 0.0005,
                drop: 0.01,
            },
            hand: CameraLink {
                rate_hz: None,
                latency_s: 0.02,
                latency_jitter_s: 0.003,
                exposure_jitter_s: 2e-4,
                exposure_s: 0.002,
                drop: 0.05,
            },
            look: BallAppearance::default(),
            centroid_jitter_px: 0.1,
            fingers_occlude: true,
        }
    }
}

/// The ball's true flight: gravity, drag and the Magnus force of its spin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueFlight {
    /// Gravity (m/s^2).
    pub gravity: Vec3,
    /// `k = rho C_d A / (2 m)` of this ball and throw (1/m).
    pub drag_per_m: f64,
    /// `rho A / (2 m)` (1/m): the Magnus force per unit lift coefficient.
    pub lift_per_m: f64,
    /// Spin vector (rad/s).
    pub spin: Vec3,
    /// Ball radius (m).
    pub radius_m: f64,
}

impl TrueFlight {
    /// The acceleration at velocity `v`.
    pub fn accel(&self, v: &Vec3) -> Vec3 {
        let speed = v.norm();
        let mut a = self.gravity - v * (self.drag_per_m * speed);
        let w = self.spin.norm();
        let side = self.spin.cross(v);
        let side_norm = side.norm();
        if speed > 1e-9 && w > 1e-9 && side_norm > 1e-12 {
            let s = self.radius_m * w / speed;
            let c_l = 1.0 / (2.0 + 1.0 / s);
            a += side * (self.lift_per_m * c_l * speed * speed / side_norm);
        }
        a
    }

    /// One RK4 step of `(p, v)` over `dt`.
    pub fn step(&self, p: &Vec3, v: &Vec3, dt: f64) -> (Vec3, Vec3) {
        let k1v = self.accel(v);
        let k1p = *v;
        let k2p = v + k1v * (0.5 * dt);
        let k2v = self.accel(&k2p);
        let k3p = v + k2v * (0.5 * dt);
        let k3v = self.accel(&k3p);
        let k4p = v + k3v * dt;
        let k4v = self.accel(&k4p);
        (
            p + (k1p + k2p * 2.0 + k3p * 2.0 + k4p) * (dt / 6.0),
            v + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0),
        )
    }

    /// `(p, v)` after `t` (s), in steps of at most 1 ms.
    pub fn propagate(&self, p: &Vec3, v: &Vec3, t: f64) -> (Vec3, Vec3) {
        let n = ((t.abs() / 1e-3).ceil() as usize).clamp(1, 100_000);
        let h = t / n as f64;
        let (mut p, mut v) = (*p, *v);
        for _ in 0..n {
            (p, v) = self.step(&p, &v, h);
        }
        (p, v)
    }
}

/// What one throw's world drew.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldDraw {
    /// The ball's flight.
    pub flight: TrueFlight,
    /// True joint offsets: true joint = encoder + offset (rad).
    pub joint_offsets: JointVec,
    /// Each camera's first exposure after the launch (s), in rig order.
    pub phase_s: Vec<f64>,
}

impl WorldSpec {
    /// The flight of a ball with `mass_kg` and drag coefficient `c_d`
    /// spinning at `spin` (rad/s).
    pub fn flight(&self, mass_kg: f64, c_d: f64, spin: Vec3) -> TrueFlight {
        let lift = self.ball.area_per_mass(mass_kg);
        TrueFlight {
            gravity: self.gravity,
            drag_per_m: c_d * lift,
            lift_per_m: lift,
            spin,
            radius_m: self.ball.radius_m,
        }
    }

    /// Draws one throw's world: mass, drag coefficient, spin (about an axis
    /// near the horizontal normal of the throw direction `dir`: backspin
    /// with sidespin), joint offsets around `bundle_offsets` and the
    /// cameras' phases (`periods_s`, rig order).
    pub fn draw(
        &self,
        dir: &Vec3,
        bundle_offsets: &[f64],
        periods_s: &[f64],
        rng: &mut ChaCha8Rng,
    ) -> WorldDraw {
        let b = &self.ball;
        let spread = |s: f64, rng: &mut ChaCha8Rng| 1.0 + s * rng.random_range(-1.0..=1.0);
        let mass = b.mass_kg * spread(b.mass_spread, rng);
        let c_d = b.drag_coefficient * spread(b.drag_spread, rng);
        let back = dir
            .cross(&Vec3::z())
            .try_normalize(1e-9)
            .unwrap_or(Vec3::y());
        let tilt = Vec3::new(gauss(rng), gauss(rng), gauss(rng)) * 0.4;
        let axis = (back + tilt).try_normalize(1e-9).unwrap_or(back);
        let rate = rng.random_range(0.0..=b.spin_rps_max.max(0.0)) * std::f64::consts::TAU;
        let joint_offsets = JointVec::from_fn(|i, _| {
            let base = bundle_offsets.get(i).copied().unwrap_or(0.0);
            base + self.arm.joint_offset_std_rad * gauss(rng)
        });
        let phase_s = periods_s
            .iter()
            .map(|p| rng.random_range(0.0..p.max(1e-6)))
            .collect();
        WorldDraw {
            flight: self.flight(mass, c_d, axis * rate),
            joint_offsets,
            phase_s,
        }
    }
}

/// Checks the world's parameters: finite, positive where a size or time,
/// probabilities in [0, 1]; names the field.
pub fn check(spec: &WorldSpec) -> Result<(), String> {
    let b = &spec.ball;
    let positive = [
        ("world.ball.radius_m", b.radius_m),
        ("world.ball.mass_kg", b.mass_kg),
        ("world.ball.air_density", b.air_density),
        ("world.stereo.exposure_s", spec.stereo.exposure_s),
        ("world.hand.exposure_s", spec.hand.exposure_s),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("{name} must be finite and > 0, got {v}"));
        }
    }
    let non_negative = [
        ("world.ball.drag_coefficient", b.drag_coefficient),
        ("world.ball.spin_rps_max", b.spin_rps_max),
        (
            "world.arm.joint_offset_std_rad",
            spec.arm.joint_offset_std_rad,
        ),
        ("world.arm.encoder_noise_rad", spec.arm.encoder_noise_rad),
        ("world.centroid_jitter_px", spec.centroid_jitter_px),
        ("world.stereo.latency_s", spec.stereo.latency_s),
        (
            "world.stereo.latency_jitter_s",
            spec.stereo.latency_jitter_s,
        ),
        (
            "world.stereo.exposure_jitter_s",
            spec.stereo.exposure_jitter_s,
        ),
        ("world.hand.latency_s", spec.hand.latency_s),
        ("world.hand.latency_jitter_s", spec.hand.latency_jitter_s),
        ("world.hand.exposure_jitter_s", spec.hand.exposure_jitter_s),
    ];
    for (name, v) in non_negative {
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("{name} must be finite and >= 0, got {v}"));
        }
    }
    let fractions = [
        ("world.ball.mass_spread", b.mass_spread),
        ("world.ball.drag_spread", b.drag_spread),
        ("world.stereo.drop", spec.stereo.drop),
        ("world.hand.drop", spec.hand.drop),
    ];
    for (name, v) in fractions {
        if !(0.0..=1.0).contains(&v) || (name.contains("spread") && v >= 1.0) {
            return Err(format!("{name} must be in [0, 1), got {v}"));
        }
    }
    for (name, r) in [
        ("world.stereo.rate_hz", spec.stereo.rate_hz),
        ("world.hand.rate_hz", spec.hand.rate_hz),
    ] {
        if let Some(v) = r.filter(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(format!("{name} must be finite and > 0, got {v}"));
        }
    }
    if !spec.gravity.iter().all(|g| g.is_finite()) {
        return Err("world.gravity must be finite".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn flight_without_spin_or_drag_is_a_parabola() {
        let f = TrueFlight {
            gravity: Vec3::new(0.0, 0.0, -9.8),
            drag_per_m: 0.0,
            lift_per_m: 0.1,
            spin: Vec3::zeros(),
            radius_m: 0.02,
        };
        let (p, v) = f.propagate(&Vec3::zeros(), &Vec3::new(3.0, 0.0, 4.0), 0.9);
        let want = Vec3::new(2.7, 0.0, 4.0 * 0.9 - 0.5 * 9.8 * 0.81);
        assert!((p - want).norm() < 1e-9, "{p:?}");
        assert!((v.z - (4.0 - 9.8 * 0.9)).abs() < 1e-9);
    }

    #[test]
    fn backspin_lifts_and_drag_slows() {
        let spec = WorldSpec::default();
        let v0 = Vec3::new(-3.0, 0.0, 4.0);
        let none = spec.flight(0.015, 0.0, Vec3::zeros());
        let drag = spec.flight(0.015, 0.47, Vec3::zeros());
        // Backspin for a ball flying towards -x: spin about +y... the axis
        // with (w x v) pointing up.
        let back = v0.cross(&Vec3::z()).normalize() * (10.0 * std::f64::consts::TAU);
        let spin = spec.flight(0.015, 0.0, back);
        let (p0, _) = none.propagate(&Vec3::zeros(), &v0, 0.9);
        let (pd, _) = drag.propagate(&Vec3::zeros(), &v0, 0.9);
        let (ps, _) = spin.propagate(&Vec3::zeros(), &v0, 0.9);
        println!(
            "after 0.9 s: drag moves the ball {:.0} mm, 10 rev/s backspin {:.0} mm",
            (pd - p0).norm() * 1e3,
            (ps - p0).norm() * 1e3
        );
        assert!(pd.x > p0.x && pd.z < p0.z, "drag shortens the throw");
        assert!(ps.z > p0.z, "backspin lifts");
        assert!((pd - p0).norm() > 0.05 && (ps - p0).norm() > 0.02);
    }

    #[test]
    fn draws_spread_around_the_nominal_and_differ_per_throw() {
        let spec = WorldSpec::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let k0 = spec.ball.nominal_drag_per_m();
        let draws: Vec<_> = (0..200)
            .map(|_| {
                spec.draw(
                    &Vec3::new(-1.0, 0.0, 0.0),
                    &[],
                    &[1e-3, 1.0 / 120.0],
                    &mut rng,
                )
            })
            .collect();
        let ks: Vec<f64> = draws.iter().map(|d| d.flight.drag_per_m).collect();
        let lo = ks.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = ks.iter().cloned().fold(0.0, f64::max);
        assert!(lo < 0.9 * k0 && hi > 1.1 * k0 && lo > 0.7 * k0 && hi < 1.3 * k0);
        assert!(draws.iter().all(|d| d.phase_s[1] < 1.0 / 120.0));
        assert!(draws.iter().any(|d| d.joint_offsets[0].abs() > 1e-5));
    }

    #[test]
    fn bad_world_parameters_name_the_field() {
        let mut spec = WorldSpec::default();
        spec.ball.mass_kg = f64::NAN;
        assert!(check(&spec).unwrap_err().contains("world.ball.mass_kg"));
        let mut spec = WorldSpec::default();
        spec.hand.drop = 1.5;
        assert!(check(&spec).unwrap_err().contains("world.hand.drop"));
    }
}
