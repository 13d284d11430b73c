//! The throws: the thrower, the named scenarios, and where the arm starts.
//!
//! [`Scenario::Paper`] (the default) is the paper's experiment (sec. 5):
//! about 0.9 s of flight from about 3 m, the arm starting from a palm-up
//! waiting posture 0.22 m from the catch region's centre, a palm-up catch, a gravity-only filter frozen once it converges,
//! so the estimate at the catch is off by what the frozen filter cannot
//! know (the ball's drag and spin, the stereo pair's geometry and noise).
//! [`Scenario::Easy`] is the earlier short throw: 0.5 s from 1.1 m into a
//! waiting palm that faces the ball, with a live filter that models drag.

use crate::controller::catch_planner::{NormalIk, catch_normal};
use crate::controller::{ControllerConfig, ControllerPreset, JointVec};
use crate::geometry::Vec3;
use crate::rig::Rig;

use super::world::{TrueFlight, WorldSpec};

/// The thrower: launch point and aim point (both with Gaussian spread) and
/// flight time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thrower {
    /// Mean launch point (m, world).
    pub launch: Vec3,
    /// Per-axis standard deviation of the launch point (m).
    pub launch_std: Vec3,
    /// Mean aim point (m, world).
    pub aim: Vec3,
    /// Per-axis standard deviation of the aim point (m).
    pub aim_std: Vec3,
    /// Mean flight time to the aim point (s).
    pub flight_time_s: f64,
    /// Its standard deviation (s).
    pub flight_time_std_s: f64,
}

/// Where the arm waits for the throw.
#[derive(Debug, Clone, PartialEq)]
pub enum StartPose {
    /// The rig's home joints.
    Home,
    /// Palm up with the palm centre at this point (m, world; IK from the
    /// rig's home joints): the paper's catch-ready posture.
    PalmUpAt(Vec3),
    /// The palm already at the thrower's mean aim point, facing the mean
    /// throw ([`ready_pose`]).
    Ready,
    /// These joints.
    Joints(Vec<f64>),
}

/// A named throw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// The paper's experiment (the default).
    Paper,
    /// The short throw into a waiting palm.
    Easy,
}

impl Scenario {
    /// The thrower of the scenario.
    pub fn thrower(self) -> Thrower {
        match self {
            Scenario::Paper => Thrower {
                launch: Vec3::new(3.2, 0.3, 0.95),
                launch_std: Vec3::new(0.05, 0.05, 0.05),
                aim: Vec3::new(0.47, 0.0, 0.5),
                aim_std: Vec3::new(0.03, 0.04, 0.03),
                flight_time_s: 0.9,
                flight_time_std_s: 0.03,
            },
            Scenario::Easy => Thrower {
                launch: Vec3::new(1.55, 0.0, 0.75),
                launch_std: Vec3::new(0.03, 0.03, 0.03),
                aim: Vec3::new(0.47, 0.0, 0.5),
                aim_std: Vec3::new(0.02, 0.04, 0.03),
                flight_time_s: 0.5,
                flight_time_std_s: 0.02,
            },
        }
    }

    /// The controller's preset of the scenario.
    pub fn preset(self) -> ControllerPreset {
        match self {
            // The paper's filter knows gravity only, and stops taking
            // measurements once it has converged; the palm faces up.
            Scenario::Paper => ControllerPreset::Paper,
            // A filter told the ball's nominal drag, running live.
            Scenario::Easy => ControllerPreset::Easy,
        }
    }

    /// The controller's settings for the scenario (its preset's).
    pub fn controller(self) -> ControllerConfig {
        self.preset().config()
    }

    /// Where the arm starts.
    pub fn start(self) -> StartPose {
        match self {
            // The rig's home faces the palm down at the table (for the
            // calibration views); turning it up in the 0.75 s left after
            // the filter converges needs 8.1-8.7 rad/s of joint 6 (limit
            // 8). The arm waits palm up 0.22 m from the catch region's
            // centre instead.
            Scenario::Paper => StartPose::PalmUpAt(Vec3::new(0.35, -0.15, 0.4)),
            Scenario::Easy => StartPose::Ready,
        }
    }
}

/// The launch velocity that reaches `aim` from `launch` in `t` in `flight`
/// without spin (a few shooting corrections): the thrower aims with the
/// ball's drag but cannot aim its spin.
pub fn aim_velocity(flight: &TrueFlight, launch: &Vec3, aim: &Vec3, t: f64) -> Vec3 {
    let still = TrueFlight {
        spin: Vec3::zeros(),
        ..*flight
    };
    let mut v = (aim - launch - flight.gravity * (0.5 * t * t)) / t;
    for _ in 0..6 {
        let (p, _) = still.propagate(launch, &v, t);
        v += (aim - p) / t;
    }
    v
}

/// The ready pose: the palm centre at the thrower's mean aim point, facing
/// the mean throw (IK from the rig's home joints) with the world's nominal
/// ball.
pub fn ready_pose(rig: &Rig, thrower: &Thrower, world: &WorldSpec, face_ball: f64) -> JointVec {
    let b = &world.ball;
    let flight = world.flight(b.mass_kg, b.drag_coefficient, Vec3::zeros());
    let v0 = aim_velocity(
        &flight,
        &thrower.launch,
        &thrower.aim,
        thrower.flight_time_s,
    );
    let (_, v) = flight.propagate(&thrower.launch, &v0, thrower.flight_time_s);
    let z = catch_normal(&v, face_ball);
    let home = JointVec::from_fn(|i, _| rig.home_joints.get(i).copied().unwrap_or(0.0));
    let mut ik = NormalIk::new(&rig.arm);
    ik.solve(&rig.arm, &thrower.aim, &z, &home, 200).q
}

/// The start joints of a throw.
pub fn start_joints(
    rig: &Rig,
    start: &StartPose,
    thrower: &Thrower,
    world: &WorldSpec,
    face_ball: f64,
) -> JointVec {
    let from = |v: &[f64]| JointVec::from_fn(|i, _| v.get(i).copied().unwrap_or(0.0));
    match start {
        StartPose::Home => from(&rig.home_joints),
        StartPose::PalmUpAt(p) => {
            let mut ik = NormalIk::new(&rig.arm);
            ik.solve(&rig.arm, p, &Vec3::z(), &from(&rig.home_joints), 200)
                .q
        }
        StartPose::Ready => ready_pose(rig, thrower, world, face_ball),
        StartPose::Joints(q) => from(q),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::kalman::NOMINAL_BALL_DRAG_PER_M;

    #[test]
    fn the_easy_preset_is_told_the_worlds_nominal_ball() {
        let k = WorldSpec::default().ball.nominal_drag_per_m();
        assert!(
            (k - NOMINAL_BALL_DRAG_PER_M).abs() <= 1e-12 * k,
            "world {k} vs controller {NOMINAL_BALL_DRAG_PER_M}"
        );
        let easy = Scenario::Easy.controller();
        assert_eq!(easy.filter.model.drag_per_m, NOMINAL_BALL_DRAG_PER_M);
        assert_eq!(easy.face_ball, 1.0);
        let paper = Scenario::Paper.controller();
        assert!(paper.freeze_filter_after_convergence && paper.face_ball == 0.0);
        assert_eq!(paper.filter.model.drag_per_m, 0.0);
    }
}
