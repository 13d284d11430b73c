//! The ball filter (paper sec. 4.1): an extended Kalman filter on position
//! and velocity with known gravity and optional quadratic air drag
//! `a = g - k |v| v`, and the flight model used to predict the catch.

use nalgebra::{Matrix3, Matrix3x6, Matrix6, Vector6};

use super::settings::settings;
use crate::geometry::{Mat3, Vec3};

/// A measurement this long (s) after the filter's state restarts it.
pub const MAX_GAP_S: f64 = 0.5;

/// The drag coefficient `k = rho C_d A / (2 m)` (1/m) of the controller's
/// nominal ball: a 40 mm foam training ball of 15 g with `C_d = 0.47` in
/// air of 1.2 kg/m^3 (about 0.0236 / m). The `easy` preset's filter is told
/// it (the simulated world's nominal ball is the same, checked by a test).
pub const NOMINAL_BALL_DRAG_PER_M: f64 =
    0.47 * (1.2 * (std::f64::consts::PI * 0.02 * 0.02) / (2.0 * 0.015));

settings! {
    /// The ball's flight model: gravity and quadratic drag.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct FlightModel / FlightModelPatch {
        /// Gravity in the world frame (m/s^2), e.g. `[0, 0, -9.81]`.
        #[range(Finite)]
        pub gravity: Vec3,
        /// Drag coefficient `k` (1/m) in `a = g - k |v| v`; 0 for none.
        #[range(NonNegative)]
        pub drag_per_m: f64,
    }
}

impl FlightModel {
    /// The acceleration at velocity `v`.
    pub fn accel(&self, v: &Vec3) -> Vec3 {
        self.gravity - v * (self.drag_per_m * v.norm())
    }

    /// d accel / d v = `-k (|v| I + v v^T / |v|)`.
    fn accel_jacobian(&self, v: &Vec3) -> Mat3 {
        let s = v.norm();
        if self.drag_per_m == 0.0 || s < 1e-12 {
            return Mat3::zeros();
        }
        -(Mat3::identity() * s + v * v.transpose() / s) * self.drag_per_m
    }

    /// One RK4 step of `(p, v)` over `dt`.
    pub fn step(&self, p: &Vec3, v: &Vec3, dt: f64) -> (Vec3, Vec3) {
        let a1 = self.accel(v);
        let v2 = v + a1 * (0.5 * dt);
        let a2 = self.accel(&v2);
        let v3 = v + a2 * (0.5 * dt);
        let a3 = self.accel(&v3);
        let v4 = v + a3 * dt;
        let a4 = self.accel(&v4);
        let p_new = p + (v + v2 * 2.0 + v3 * 2.0 + v4) * (dt / 6.0);
        let v_new = v + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt / 6.0);
        (p_new, v_new)
    }

    /// Propagates `(p, v)` by `dt` (either sign) in steps of at most 2 ms
    /// (at most 4000 steps; longer spans are cut there).
    pub fn propagate(&self, p: &Vec3, v: &Vec3, dt: f64) -> (Vec3, Vec3) {
        if !dt.is_finite() || dt == 0.0 {
            return (*p, *v);
        }
        let n = ((dt.abs() / 2e-3).ceil() as usize).clamp(1, 4000);
        let h = dt / n as f64;
        let (mut p, mut v) = (*p, *v);
        for _ in 0..n {
            (p, v) = self.step(&p, &v, h);
        }
        (p, v)
    }
}

settings! {
    /// Options of the [`BallFilter`].
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct FilterOptions / FilterOptionsPatch {
        /// The flight model the filter assumes.
        pub model: FlightModel,
        /// Standard deviation (m, per axis) added to each measurement's own
        /// covariance: what the centroid noise does not explain (calibration
        /// error, centroid bias).
        #[range(Positive)]
        pub measurement_std_m: f64,
        /// White acceleration noise spectral density (m^2/s^3): model error.
        #[range(NonNegative)]
        pub accel_noise: f64,
        /// Initial velocity standard deviation (m/s).
        #[range(Positive)]
        pub initial_velocity_std: f64,
        /// Measurements farther than this Mahalanobis distance squared from the
        /// prediction are rejected as outliers (3 degrees of freedom).
        #[range(Positive)]
        pub gate_chi2: f64,
        /// Converged once this long (s) after the first measurement ...
        #[range(NonNegative)]
        pub convergence_time_s: f64,
        /// ... with at least this many measurements ...
        #[range(Count)]
        pub convergence_min_updates: u32,
        /// ... and a velocity standard deviation (norm over axes) below this.
        #[range(Positive)]
        pub convergence_velocity_std: f64,
    }
}

impl Default for FilterOptions {
    fn default() -> Self {
        FilterOptions {
            model: FlightModel {
                gravity: Vec3::new(0.0, 0.0, -9.81),
                drag_per_m: 0.0,
            },
            measurement_std_m: 2e-3,
            accel_noise: 0.05,
            initial_velocity_std: 5.0,
            gate_chi2: 40.0,
            convergence_time_s: 0.14,
            convergence_min_updates: 20,
            convergence_velocity_std: 0.1,
        }
    }
}

/// Why a measurement was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// A non-finite number.
    NonFinite,
    /// Older than the filter's state (out of order or repeated).
    Stale,
    /// Outside the innovation gate.
    Outlier,
}

/// Extended Kalman filter on `x = (p, v)` (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallFilter {
    opts: FilterOptions,
    initialised: bool,
    t: f64,
    t_first: f64,
    x: Vector6<f64>,
    p: Matrix6<f64>,
    updates: u32,
}

impl BallFilter {
    /// An empty filter (no state until the first measurement).
    pub fn new(opts: FilterOptions) -> BallFilter {
        BallFilter {
            opts,
            initialised: false,
            t: 0.0,
            t_first: 0.0,
            x: Vector6::zeros(),
            p: Matrix6::identity(),
            updates: 0,
        }
    }

    /// The options.
    pub fn options(&self) -> &FilterOptions {
        &self.opts
    }

    /// Whether a measurement has initialised the state.
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// Time of the state (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Number of accepted measurements.
    pub fn updates(&self) -> u32 {
        self.updates
    }

    /// Position and velocity at the filter's time.
    pub fn state(&self) -> (Vec3, Vec3) {
        (
            self.x.fixed_rows::<3>(0).into_owned(),
            self.x.fixed_rows::<3>(3).into_owned(),
        )
    }

    /// The state covariance.
    pub fn covariance(&self) -> &Matrix6<f64> {
        &self.p
    }

    /// The predicted position and velocity at `t` (no state change).
    pub fn predict_at(&self, t: f64) -> (Vec3, Vec3) {
        let (p, v) = self.state();
        self.opts.model.propagate(&p, &v, t - self.t)
    }

    /// Whether the filter has converged (see [`FilterOptions`]).
    pub fn converged(&self) -> bool {
        if !self.initialised {
            return false;
        }
        let vel_var = self.p[(3, 3)] + self.p[(4, 4)] + self.p[(5, 5)];
        self.t - self.t_first >= self.opts.convergence_time_s
            && self.updates >= self.opts.convergence_min_updates
            && vel_var.sqrt() <= self.opts.convergence_velocity_std
    }

    /// Moves the state to `t` (EKF prediction; `t` before the state's time
    /// is ignored).
    pub fn predict(&mut self, t: f64) {
        let dt = t - self.t;
        if !(self.initialised && dt.is_finite() && dt > 0.0) {
            return;
        }
        let n = ((dt / 2e-3).ceil() as usize).clamp(1, 4000);
        let h = dt / n as f64;
        let q = self.opts.accel_noise.max(0.0);
        for _ in 0..n {
            let (p, v) = self.state();
            let j = self.opts.model.accel_jacobian(&v);
            let mut f = Matrix6::identity();
            f.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&(Mat3::identity() * h));
            f.fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&(Mat3::identity() + j * h));
            let mut qm = Matrix6::zeros();
            qm.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&(Mat3::identity() * (q * h * h * h / 3.0)));
            qm.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&(Mat3::identity() * (q * h * h / 2.0)));
            qm.fixed_view_mut::<3, 3>(3, 0)
                .copy_from(&(Mat3::identity() * (q * h * h / 2.0)));
            qm.fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&(Mat3::identity() * (q * h)));
            let (p2, v2) = self.opts.model.step(&p, &v, h);
            self.x = Vector6::new(p2.x, p2.y, p2.z, v2.x, v2.y, v2.z);
            self.p = f * self.p * f.transpose() + qm;
        }
        self.t = t;
    }

    /// Predicts to `t` and fuses a triangulated position `z` (world frame)
    /// with covariance `z_cov` (m^2; the filter adds
    /// [`FilterOptions::measurement_std_m`] per axis).
    /// The first measurement initialises the state with zero velocity and
    /// [`FilterOptions::initial_velocity_std`]; so does one more than
    /// [`MAX_GAP_S`] after the state (the ball was lost; this also bounds
    /// the prediction work of one update).
    pub fn update(&mut self, t: f64, z: &Vec3, z_cov: &Mat3) -> Result<(), Rejection> {
        if !(t.is_finite() && z.iter().chain(z_cov.iter()).all(|v| v.is_finite())) {
            return Err(Rejection::NonFinite);
        }
        let r = z_cov + Mat3::identity() * self.opts.measurement_std_m.powi(2);
        if !self.initialised || t - self.t > MAX_GAP_S {
            self.x = Vector6::new(z.x, z.y, z.z, 0.0, 0.0, 0.0);
            self.p = Matrix6::zeros();
            self.p.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            self.p
                .fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&(Mat3::identity() * self.opts.initial_velocity_std.powi(2)));
            self.t = t;
            self.t_first = t;
            self.initialised = true;
            self.updates = 1;
            return Ok(());
        }
        if t <= self.t {
            return Err(Rejection::Stale);
        }
        let prior = (self.x, self.p, self.t);
        self.predict(t);
        let mut h = Matrix3x6::<f64>::zeros();
        h.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        let y = z - self.x.fixed_rows::<3>(0);
        let s: Matrix3<f64> = h * self.p * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else {
            (self.x, self.p, self.t) = prior;
            return Err(Rejection::Outlier);
        };
        let d2 = (y.transpose() * s_inv * y)[(0, 0)];
        if !(d2.is_finite() && d2 <= self.opts.gate_chi2) {
            // Keep the prediction: the time has moved on either way.
            return Err(Rejection::Outlier);
        }
        let k = self.p * h.transpose() * s_inv;
        let x_new = self.x + k * y;
        let ikh = Matrix6::identity() - k * h;
        // Joseph form keeps P symmetric positive definite.
        let p_new = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        if !(x_new.iter().all(|v| v.is_finite()) && p_new.iter().all(|v| v.is_finite())) {
            (self.x, self.p, self.t) = prior;
            return Err(Rejection::NonFinite);
        }
        self.x = x_new;
        self.p = p_new;
        self.updates = self.updates.saturating_add(1);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn filter_tracks_a_drag_flight_and_converges() {
        let model = FlightModel {
            gravity: Vec3::new(0.0, 0.0, -9.81),
            drag_per_m: 0.02,
        };
        let opts = FilterOptions {
            model,
            measurement_std_m: 0.0,
            ..FilterOptions::default()
        };
        let mut f = BallFilter::new(opts);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(0.0, 2e-3).unwrap();
        let r = Mat3::identity() * 4e-6;
        let (mut p, mut v) = (Vec3::new(1.6, 0.0, 0.8), Vec3::new(-2.0, 0.1, 2.0));
        let mut converged_at = None;
        for k in 0..150 {
            let t = k as f64 * 2e-3;
            let z = p + Vec3::from_fn(|_, _| noise.sample(&mut rng));
            f.update(t, &z, &r).unwrap();
            if converged_at.is_none() && f.converged() {
                converged_at = Some(t);
            }
            (p, v) = model.propagate(&p, &v, 2e-3);
        }
        let t_end = 150.0 * 2e-3;
        let (pe, ve) = f.predict_at(t_end);
        println!(
            "filter: converged at {converged_at:?} s, position error {:.2} mm, velocity error {:.1} mm/s",
            (pe - p).norm() * 1e3,
            (ve - v).norm() * 1e3
        );
        assert!(converged_at.is_some_and(|t| (0.14..0.2).contains(&t)));
        assert!((pe - p).norm() < 2e-3);
        assert!((ve - v).norm() < 0.05);
        // Hostile input: rejected, state untouched.
        let before = f;
        assert_eq!(
            f.update(t_end + 0.002, &Vec3::new(f64::NAN, 0.0, 0.0), &r),
            Err(Rejection::NonFinite)
        );
        assert_eq!(
            f.update(t_end + 0.002, &p, &(r * f64::NAN)),
            Err(Rejection::NonFinite)
        );
        assert_eq!(f.update(0.1, &p, &r), Err(Rejection::Stale));
        assert_eq!(f, before);
        assert_eq!(
            f.update(t_end + 0.002, &(p + Vec3::new(0.5, 0.0, 0.0)), &r),
            Err(Rejection::Outlier)
        );
        // A measurement after a long gap restarts the filter (ball lost).
        assert_eq!(f.update(t_end + 2.0, &p, &r), Ok(()));
        assert_eq!(f.updates(), 1);
        assert!(!f.converged());
    }

    #[test]
    fn propagation_matches_fine_integration() {
        let model = FlightModel {
            gravity: Vec3::new(0.0, 0.0, -9.81),
            drag_per_m: 0.05,
        };
        let (p0, v0) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(3.0, 0.0, 3.0));
        let (pa, _) = model.propagate(&p0, &v0, 0.8);
        let (mut p, mut v) = (p0, v0);
        for _ in 0..80_000 {
            let a = model.accel(&v);
            p += v * 1e-5 + a * 0.5e-10;
            v += a * 1e-5;
        }
        assert!((pa - p).norm() < 1e-5, "{}", (pa - p).norm());
        // Backward propagation returns to the start.
        let (pa2, va2) = model.propagate(&p0, &v0, 0.3);
        let (pb, vb) = model.propagate(&pa2, &va2, -0.3);
        assert!((pb - p0).norm() < 1e-9 && (vb - v0).norm() < 1e-9);
    }
}
