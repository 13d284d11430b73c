//! The simulated throw of the paper's catching experiment (sec. 5), and
//! Monte Carlo trials of it.
//!
//! The world is NOT the controller's model ([`world`]): the ball's drag,
//! mass and spin, the site's gravity, the arm's true joint offsets and
//! encoder noise, and every camera's clock, exposure, latency and frame
//! loss are drawn on their own, per throw; the cameras image the ball with
//! the TRUE calibration (a truth bundle, e.g.
//! [`crate::synth::perturbed_truth`]) ([`sensors`]); the controller runs on
//! the bundle it is given. The throws are named [`scenario`]s; the default
//! is the paper's. The catch is judged when the ball reaches the palm
//! (crosses the tool's z = 0 plane near the palm centre): success if the
//! ball centre is within the tolerance (15 mm) of the palm centre (the tool
//! origin, the point the catch plan puts at the ball), it arrives within the
//! fingers' closing window of the planned catch time, and the palm normal is
//! within 10 deg of the normal the catch rule asks for given the ball's
//! true velocity ([`CatchCriteria`]).
//!
//! The study ([`study`]) runs the same throws with the controller's stereo
//! pair and hand cameras each from the truth, a calibrated bundle or the
//! CAD values: what each calibration buys.
//!
//! Everything is seeded: trial `i` uses its own generator from `(seed, i)`,
//! so results do not depend on the number of threads.

pub mod imaging;
pub mod plot;
#[cfg(unix)]
pub mod remote;
pub mod scenario;
pub mod sensors;
pub mod study;
mod throw;
pub mod truth_file;
pub mod world;

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::Serialize;

use crate::bundle::Bundle;
use crate::controller::catch_planner::PlanFailure;
use crate::controller::{CatchController, ControllerConfig, ControllerError};
use crate::geometry::Vec3;
use crate::rig::Rig;

pub use scenario::{Scenario, StartPose, Thrower, ready_pose};
use sensors::World;
pub use truth_file::{TruthFile, TruthSource, find_truth};
use world::WorldSpec;

/// Errors setting up a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The controller could not be built on the given bundle.
    #[error("controller: {0}")]
    Controller(#[from] ControllerError),
    /// The truth bundle lacks a camera of the rig or has bad data.
    #[error("truth bundle: {0}")]
    Truth(String),
    /// Bad options (names the field).
    #[error("simulation options: {0}")]
    Options(String),
    /// Writing a plot failed (names the file).
    #[error("plot: {0}")]
    Plot(String),
}

/// The arm's joint servo: a PD tracker with acceleration and velocity
/// limits (the URDF's), integrated at the control rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmModel {
    /// Position gain (1/s^2).
    pub kp: f64,
    /// Velocity gain (1/s).
    pub kd: f64,
    /// Acceleration limit (rad/s^2, every joint).
    pub accel_limit: f64,
}

impl Default for ArmModel {
    fn default() -> Self {
        ArmModel {
            kp: 2500.0,
            kd: 100.0,
            accel_limit: 60.0,
        }
    }
}

/// What counts as a catch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CatchCriteria {
    /// Ball centre within this of the palm centre (m).
    pub tolerance_m: f64,
    /// Palm normal within this of the catch rule's (deg).
    pub tolerance_deg: f64,
    /// The fingers' closing window: the ball reaches the palm within this
    /// of the planned catch time (s).
    pub closing_window_s: f64,
}

impl Default for CatchCriteria {
    fn default() -> Self {
        CatchCriteria {
            tolerance_m: 0.015,
            tolerance_deg: 10.0,
            closing_window_s: 0.010,
        }
    }
}

/// Everything about one simulated experiment but the bundles.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Number of throws.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// The controller's settings (servo on/off, frozen filter ...).
    pub controller: ControllerConfig,
    /// The thrower.
    pub thrower: Thrower,
    /// The world (its own ball, gravity, arm and camera timing).
    pub world: WorldSpec,
    /// The arm's joint servo.
    pub arm: ArmModel,
    /// Success.
    pub criteria: CatchCriteria,
    /// Simulated time after launch (s).
    pub duration_s: f64,
    /// Where the arm waits.
    pub start: StartPose,
}

impl SimOptions {
    /// The options of a named scenario (200 throws, seed 1).
    pub fn scenario(s: Scenario) -> SimOptions {
        let world = WorldSpec::default();
        SimOptions {
            trials: 200,
            seed: 1,
            controller: s.controller(),
            thrower: s.thrower(),
            world,
            arm: ArmModel::default(),
            criteria: CatchCriteria::default(),
            duration_s: 1.5,
            start: s.start(),
        }
    }
}

impl Default for SimOptions {
    /// The paper's experiment ([`Scenario::Paper`]).
    fn default() -> Self {
        SimOptions::scenario(Scenario::Paper)
    }
}

/// Median and extremes of a figure over trials (`null` without data).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread3 {
    /// Median.
    pub median: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// Median and maximum of a figure over trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread2 {
    /// Median.
    pub median: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// The `tagan catch --json` report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CatchReport {
    /// Number of throws.
    pub trials: usize,
    /// Fraction caught.
    pub success_rate: f64,
    /// Ball centre to palm centre when the ball reaches the palm (mm).
    pub catch_error_mm: Spread3,
    /// The filter's estimate of the ball minus the truth at the catch (mm).
    pub estimate_error_mm: Spread3,
    /// |arrival at the palm - planned catch time| (ms).
    pub arrival_error_ms: Spread3,
    /// How far the servo moved the hand from the uncorrected catch pose
    /// at the catch (mm).
    pub correction_mm: Spread2,
    /// Time of the first servo correction after the launch (s).
    pub first_correction_s: Spread2,
}

/// One throw's outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialResult {
    /// Caught.
    pub success: bool,
    /// Ball centre to palm centre at the palm plane, or the closest
    /// approach if it never got there (m).
    pub catch_error_m: f64,
    /// Palm normal error at the catch (deg).
    pub normal_error_deg: f64,
    /// Whether the ball reached the palm plane near the palm.
    pub reached_palm: bool,
    /// Time of the catch (s after launch).
    pub t_catch: Option<f64>,
    /// Arrival at the palm minus the planned catch time (s).
    pub arrival_error_s: Option<f64>,
    /// Hand displacement by the correction at the catch (m).
    pub correction_m: Option<f64>,
    /// First servo correction (s after launch).
    pub first_correction_s: Option<f64>,
    /// Last servo correction before the catch (s after launch).
    pub last_correction_s: Option<f64>,
    /// Filter convergence, i.e. first plan (s after launch).
    pub converged_s: Option<f64>,
    /// Why the controller's first refused planning attempt failed (a plan
    /// may have been made later).
    pub plan_failure: Option<PlanFailure>,
    /// Estimate minus truth of the ball position at the catch (m, world).
    pub estimate_error_at_catch: Option<Vec3>,
    /// Stereo frames delivered with the ball in both images.
    pub stereo_frames: u32,
    /// Hand-camera frames delivered.
    pub hand_frames: u32,
}

impl TrialResult {
    /// A throw not judged yet: no catch, infinitely far.
    pub(crate) fn unjudged() -> TrialResult {
        TrialResult {
            success: false,
            catch_error_m: f64::INFINITY,
            normal_error_deg: f64::NAN,
            reached_palm: false,
            t_catch: None,
            arrival_error_s: None,
            correction_m: None,
            first_correction_s: None,
            last_correction_s: None,
            converged_s: None,
            plan_failure: None,
            estimate_error_at_catch: None,
            stereo_frames: 0,
            hand_frames: 0,
        }
    }
}

/// One recorded control step (for plots like the paper's Fig. 7-8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// Time (s).
    pub t: f64,
    /// True ball position.
    pub ball: Vec3,
    /// The controller's estimate (filter prediction), if any.
    pub estimate: Option<Vec3>,
    /// Tool position (actual).
    pub hand: Vec3,
    /// Tool position of the uncorrected plan.
    pub hand_plan: Vec3,
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// Percentile `p` (0..1) of a sorted slice by
/// [`crate::calibrate::diagnostics::percentile`] (nearest rank); `None`
/// without data.
fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    (!sorted.is_empty()).then(|| crate::calibrate::diagnostics::percentile(sorted, p))
}

/// Median, p95 and maximum of the finite values.
fn spread3(values: impl Iterator<Item = f64>) -> Spread3 {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    Spread3 {
        median: percentile(&v, 0.5),
        p95: percentile(&v, 0.95),
        max: v.last().copied(),
    }
}

/// Median and maximum of the finite values.
fn spread2(values: impl Iterator<Item = f64>) -> Spread2 {
    let s = spread3(values);
    Spread2 {
        median: s.median,
        max: s.max,
    }
}

/// Summarises trial results into the report.
pub fn summarize(results: &[TrialResult]) -> CatchReport {
    let n = results.len();
    let caught = results.iter().filter(|r| r.success).count();
    CatchReport {
        trials: n,
        success_rate: if n == 0 {
            0.0
        } else {
            caught as f64 / n as f64
        },
        catch_error_mm: spread3(results.iter().map(|r| r.catch_error_m * 1e3)),
        estimate_error_mm: spread3(
            results
                .iter()
                .filter_map(|r| r.estimate_error_at_catch.map(|e| e.norm() * 1e3)),
        ),
        arrival_error_ms: spread3(
            results
                .iter()
                .filter_map(|r| r.arrival_error_s.map(|e| e.abs() * 1e3)),
        ),
        correction_mm: spread2(
            results
                .iter()
                .filter_map(|r| r.correction_m.map(|c| c * 1e3)),
        ),
        first_correction_s: spread2(results.iter().filter_map(|r| r.first_correction_s)),
    }
}

/// Runs `opts.trials` throws in parallel: the world imaged with `truth`,
/// the controller on `bundle`.
pub fn run_trials(
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    opts: &SimOptions,
) -> Result<CatchReport, SimError> {
    run_trials_detailed(rig, truth, bundle, opts).map(|(r, _)| r)
}

/// [`run_trials`] with every trial's result.
pub fn run_trials_detailed(
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    opts: &SimOptions,
) -> Result<(CatchReport, Vec<TrialResult>), SimError> {
    let world = World::from_truth(rig, truth, opts)?;
    // Fail early (and once) on a bundle the controller cannot use.
    CatchController::new(rig, bundle, opts.controller.clone())?;
    check_options(opts)?;
    let results: Vec<TrialResult> = (0..opts.trials)
        .into_par_iter()
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            rng.set_stream(i as u64 + 1);
            throw::simulate(rig, &world, bundle, opts, &mut rng, None)
        })
        .collect::<Result<_, _>>()?;
    Ok((summarize(&results), results))
}

/// One throw with seed `(opts.seed, trial)`, recording every step.
pub fn trace_trial(
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    opts: &SimOptions,
    trial: usize,
) -> Result<(TrialResult, Vec<TraceSample>), SimError> {
    let world = World::from_truth(rig, truth, opts)?;
    check_options(opts)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    rng.set_stream(trial as u64 + 1);
    let mut trace = Vec::new();
    let r = throw::simulate(rig, &world, bundle, opts, &mut rng, Some(&mut trace))?;
    Ok((r, trace))
}

/// `--plot DIR`: throw `trial` twice with the same seed, with and without
/// servoing, and writes the Fig. 7/8 plots of [`plot::write_plots`].
pub fn plot_trial(
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    opts: &SimOptions,
    trial: usize,
    dir: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, SimError> {
    let mut on = opts.clone();
    on.controller.servo = true;
    let mut off = opts.clone();
    off.controller.servo = false;
    let (_, with) = trace_trial(rig, truth, bundle, &on, trial)?;
    let (_, without) = trace_trial(rig, truth, bundle, &off, trial)?;
    plot::write_plots(dir, &with, &without)
}

fn check_options(opts: &SimOptions) -> Result<(), SimError> {
    let c = &opts.criteria;
    for (name, v) in [
        ("duration_s", opts.duration_s),
        ("criteria.tolerance_m", c.tolerance_m),
        ("criteria.tolerance_deg", c.tolerance_deg),
        ("criteria.closing_window_s", c.closing_window_s),
        ("thrower.flight_time_s", opts.thrower.flight_time_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(SimError::Options(format!(
                "{name} must be finite and > 0, got {v}"
            )));
        }
    }
    world::check(&opts.world).map_err(SimError::Options)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/chiba-mvhand"));
        match Rig::load(path) {
            Ok(r) => r,
            Err(e) => panic!("the default rig is missing or broken: {e}"),
        }
    }

    fn opts(trials: usize, servo: bool, freeze: bool) -> SimOptions {
        let mut o = SimOptions {
            trials,
            seed: 7,
            ..SimOptions::scenario(Scenario::Easy)
        };
        o.controller.servo = servo;
        o.controller.freeze_filter_after_convergence = freeze;
        o
    }

    #[test]
    fn truth_bundle_catches_at_least_as_well_as_the_nominal_one() {
        let rig = rig();
        let truth = crate::synth::perturbed_truth(&rig, 1);
        let nominal = Bundle::nominal(&rig);
        let o = opts(60, true, false);
        let t = run_trials(&rig, &truth, &truth, &o).unwrap();
        let n = run_trials(&rig, &truth, &nominal, &o).unwrap();
        println!(
            "60 throws, servo on: truth bundle {:.0} % (median {:.1} mm), nominal bundle {:.0} % (median {:.1} mm)",
            t.success_rate * 100.0,
            t.catch_error_mm.median.unwrap_or(f64::NAN),
            n.success_rate * 100.0,
            n.catch_error_mm.median.unwrap_or(f64::NAN)
        );
        assert!(t.success_rate >= 0.98, "{t:?}");
        assert!(t.success_rate >= n.success_rate);
        assert!(t.catch_error_mm.median < n.catch_error_mm.median);
    }

    #[test]
    fn servo_corrects_a_frozen_estimate() {
        let rig = rig();
        let truth = crate::synth::perturbed_truth(&rig, 1);
        let on = run_trials_detailed(&rig, &truth, &truth, &opts(40, true, true)).unwrap();
        let off = run_trials_detailed(&rig, &truth, &truth, &opts(40, false, true)).unwrap();
        let (a, b) = (
            on.0.catch_error_mm.median.unwrap(),
            off.0.catch_error_mm.median.unwrap(),
        );
        println!(
            "frozen filter, truth bundle: catch error median {a:.2} mm with servo, {b:.2} mm without"
        );
        assert!(a < 0.6 * b, "{a} vs {b}");
        assert!(on.0.correction_mm.median.is_some() && off.0.correction_mm.median.is_none());
        // Same seed, same throws (the two runs see the same estimate error).
        for (x, y) in on.1.iter().zip(&off.1) {
            assert_eq!(x.converged_s, y.converged_s);
        }
    }

    #[test]
    fn report_json_has_exactly_the_documented_keys_and_runs_are_reproducible() {
        let rig = rig();
        let truth = crate::synth::perturbed_truth(&rig, 2);
        let o = opts(8, true, false);
        let a = run_trials(&rig, &truth, &truth, &o).unwrap();
        let b = run_trials(&rig, &truth, &truth, &o).unwrap();
        assert_eq!(a, b);
        let v = serde_json::to_value(&a).unwrap();
        let keys = |v: &serde_json::Value| {
            let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        assert_eq!(
            keys(&v),
            [
                "arrival_error_ms",
                "catch_error_mm",
                "correction_mm",
                "estimate_error_mm",
                "first_correction_s",
                "success_rate",
                "trials"
            ]
        );
        assert_eq!(keys(&v["catch_error_mm"]), ["max", "median", "p95"]);
        assert_eq!(keys(&v["correction_mm"]), ["max", "median"]);
        assert_eq!(keys(&v["first_correction_s"]), ["max", "median"]);
        assert_eq!(v["trials"], 8);
        let mut bad = o.clone();
        bad.world.hand.drop = 1.5;
        assert!(matches!(
            run_trials(&rig, &truth, &truth, &bad),
            Err(SimError::Options(_))
        ));
    }

    #[test]
    fn the_world_is_drawn_apart_from_the_controllers_model() {
        let rig = rig();
        let truth = crate::synth::perturbed_truth(&rig, 1);
        let o = SimOptions::scenario(Scenario::Easy);
        let w = World::from_truth(&rig, &truth, &o).unwrap();
        let filter = o.controller.filter.model;
        // Gravity: the site's, not the controller's.
        assert!((o.world.gravity - filter.gravity).norm() > 5e-3);
        // Camera clocks: each camera at its rig rate.
        let hand_rates: Vec<f64> = rig
            .cameras_of(crate::rig::CameraKind::Hand)
            .map(|c| c.rate_hz)
            .collect();
        for (c, r) in w.hand.iter().zip(&hand_rates) {
            assert!((c.period_s * r - 1.0).abs() < 1e-12);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let dir = o.thrower.aim - o.thrower.launch;
        let mut rel = Vec::new();
        for _ in 0..100 {
            let d = o.world.draw(&dir, &w.joint_offsets, &w.periods_s, &mut rng);
            // Drag and spin: drawn per throw, never the filter's.
            assert!(d.flight.drag_per_m != filter.drag_per_m);
            rel.push(d.flight.drag_per_m / filter.drag_per_m - 1.0);
            // The true arm: encoder + offsets, not the controller's chain.
            let q = crate::controller::JointVec::from_fn(|i, _| {
                rig.home_joints.get(i).copied().unwrap_or(0.0)
            });
            let n = rig.arm.dof();
            let model = rig.arm.forward(&q.as_slice()[..n]);
            let truth_q = q + d.joint_offsets;
            let real = rig.arm.forward(&truth_q.as_slice()[..n]);
            assert!((model.translation.vector - real.translation.vector).norm() > 1e-5);
        }
        let spread = rel.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        println!(
            "drawn drag vs the filter's: up to {:.0} % apart",
            spread * 100.0
        );
        assert!(spread > 0.1 && spread <= 0.35);
    }
}
