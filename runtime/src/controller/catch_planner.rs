//! The catch point, time and pose (paper sec. 4.1): where the predicted
//! flight meets the hand's catch region, a palm orientation facing the
//! incoming ball, an allocation-free inverse kinematics for `q_catch`
//! that leaves the rotation about the palm normal free, and the check that
//! the quintic toward it respects the arm's velocity and acceleration
//! limits ([`check_limits`]). Why a plan was refused is a [`PlanFailure`].

use nalgebra::{Matrix6, Matrix6xX, Vector6};

use super::kalman::FlightModel;
use super::trajectory::Quintic;
use super::{JointVec, MAX_DOF};
use crate::geometry::Vec3;
use crate::kinematics::Chain;

/// Why a catch plan was refused (fixed-size, allocation-free).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlanFailure {
    /// The predicted flight does not enter the catch region within the
    /// horizon.
    #[error("the predicted flight does not enter the catch region")]
    NoCatchPoint,
    /// The catch would come too soon to move there.
    #[error("the catch is {time_to_catch_s:.3} s away, less than the {min_s:.3} s needed")]
    TooLate {
        /// Time left to the catch (s).
        time_to_catch_s: f64,
        /// The least time accepted (s).
        min_s: f64,
    },
    /// The inverse kinematics found no catch pose within tolerance (out of
    /// reach, or no palm orientation facing the ball there).
    #[error("no catch pose: {position_error_m:.2e} m and {normal_error_rad:.2e} rad off")]
    IkFailed {
        /// Remaining position error (m).
        position_error_m: f64,
        /// Remaining palm-normal error (rad).
        normal_error_rad: f64,
    },
    /// The trajectory would exceed a joint's velocity limit.
    #[error("joint {joint} would need {peak_rad_s:.2} rad/s, its limit is {limit_rad_s:.2}")]
    TooFast {
        /// Joint index.
        joint: usize,
        /// Peak velocity of the trajectory (rad/s).
        peak_rad_s: f64,
        /// The joint's limit (rad/s).
        limit_rad_s: f64,
    },
    /// The trajectory would exceed the joint acceleration limit.
    #[error("joint {joint} would need {peak_rad_s2:.1} rad/s^2, the limit is {limit_rad_s2:.1}")]
    TooHard {
        /// Joint index.
        joint: usize,
        /// Peak acceleration of the trajectory (rad/s^2).
        peak_rad_s2: f64,
        /// The limit (rad/s^2).
        limit_rad_s2: f64,
    },
}

/// Checks the first `dof` joints of `traj` against the velocity limits
/// `vmax` and the acceleration limit `amax` ([`Quintic::peaks`]): the
/// first joint over a limit (velocity before acceleration) is the error.
/// A non-finite peak fails too.
pub fn check_limits(
    traj: &Quintic,
    dof: usize,
    vmax: &JointVec,
    amax: f64,
) -> Result<(), PlanFailure> {
    let (vel, acc) = traj.peaks();
    for joint in 0..dof.min(MAX_DOF) {
        if vel[joint].is_nan() || vel[joint] > vmax[joint] {
            return Err(PlanFailure::TooFast {
                joint,
                peak_rad_s: vel[joint],
                limit_rad_s: vmax[joint],
            });
        }
    }
    for joint in 0..dof.min(MAX_DOF) {
        if acc[joint].is_nan() || acc[joint] > amax {
            return Err(PlanFailure::TooHard {
                joint,
                peak_rad_s2: acc[joint],
                limit_rad_s2: amax,
            });
        }
    }
    Ok(())
}

/// An axis-aligned box in the world frame (the rig's `catch_region`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// Lower corner (m).
    pub min: Vec3,
    /// Upper corner (m).
    pub max: Vec3,
}

impl Region {
    /// Whether `p` is inside.
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    /// The centre.
    pub fn centre(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }
}

/// Where and when to catch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CatchPoint {
    /// Catch time (s, the controller's clock).
    pub t: f64,
    /// Predicted ball position at the catch (m): the palm centre's target.
    pub p: Vec3,
    /// Predicted ball velocity at the catch (m/s).
    pub v: Vec3,
    /// Desired palm normal (tool z) at the catch, unit.
    pub z: Vec3,
}

/// The desired palm normal for a ball arriving with velocity `v`: a blend
/// of facing the ball (`-v`) and facing up (`+z`), `face_ball` in [0, 1]
/// (1: straight into the ball's path).
pub fn catch_normal(v: &Vec3, face_ball: f64) -> Vec3 {
    let a = face_ball.clamp(0.0, 1.0);
    let into = -v.try_normalize(1e-9).unwrap_or_else(|| -Vec3::z());
    (into * a + Vec3::z() * (1.0 - a))
        .try_normalize(1e-9)
        .unwrap_or_else(Vec3::z)
}

/// Finds the catch point: the point of the predicted flight from `(p, v)`
/// at time `t` (stepped at `dt` for at most `horizon_s`) inside `region`
/// that is closest to the region's centre, and the ball still descending or
/// moving toward the robot is not required. `None` if the flight never
/// enters the region within the horizon.
#[allow(clippy::too_many_arguments)]
pub fn find_catch(
    model: &FlightModel,
    t: f64,
    p: &Vec3,
    v: &Vec3,
    region: &Region,
    horizon_s: f64,
    dt: f64,
    face_ball: f64,
) -> Option<CatchPoint> {
    if !(dt > 0.0 && horizon_s.is_finite() && horizon_s > 0.0) {
        return None;
    }
    // Coarse pass (5 dt), then a fine pass (dt) around the coarse best:
    // bounds the step time when the plan is refreshed.
    let coarse = 5.0 * dt;
    let steps = ((horizon_s / coarse).ceil() as usize).min(20_000);
    let c = region.centre();
    let (mut pp, mut vv) = (*p, *v);
    let mut prev = (t, pp, vv);
    let mut best: Option<(f64, f64, Vec3, Vec3)> = None;
    let mut before_best = prev;
    for k in 0..=steps {
        let tk = t + k as f64 * coarse;
        if region.contains(&pp) {
            let d = (pp - c).norm_squared();
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, tk, pp, vv));
                before_best = prev;
            }
        } else if best.is_some() {
            break; // left the region again
        }
        prev = (tk, pp, vv);
        (pp, vv) = model.step(&pp, &vv, coarse);
    }
    if best.is_some() {
        let (t0, mut fp, mut fv) = before_best;
        for k in 0..=10 {
            if region.contains(&fp) {
                let d = (fp - c).norm_squared();
                if best.is_none_or(|b| d < b.0) {
                    best = Some((d, t0 + k as f64 * dt, fp, fv));
                }
            }
            (fp, fv) = model.step(&fp, &fv, dt);
        }
    }
    best.map(|(_, t, p, v)| CatchPoint {
        t,
        p,
        v,
        z: catch_normal(&v, face_ball),
    })
}

/// Allocation-free damped least-squares IK for a tool position and palm
/// normal, free about the normal (5 constraints for the 7-DOF arm).
#[derive(Debug, Clone)]
pub struct NormalIk {
    jac: Matrix6xX<f64>,
    dof: usize,
}

/// A solved catch pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkResult {
    /// Joint vector (within limits).
    pub q: JointVec,
    /// Remaining position error (m).
    pub position_error_m: f64,
    /// Remaining normal error (rad).
    pub normal_error_rad: f64,
}

impl NormalIk {
    /// Buffers for `chain` (at most [`MAX_DOF`] joints).
    pub fn new(chain: &Chain) -> NormalIk {
        let dof = chain.dof().min(MAX_DOF);
        NormalIk {
            jac: Matrix6xX::zeros(chain.dof()),
            dof,
        }
    }

    /// Solves from `seed`: the tool origin at `p` with its z axis along
    /// `z` (unit). Returns the best iterate (check its errors).
    pub fn solve(
        &mut self,
        chain: &Chain,
        p: &Vec3,
        z: &Vec3,
        seed: &JointVec,
        iterations: usize,
    ) -> IkResult {
        let n = self.dof;
        let lo = chain.lower_limits();
        let hi = chain.upper_limits();
        let mut q = *seed;
        clamp_into(&mut q, lo, hi, n);
        let mut lambda = 0.02;
        let (mut err, mut cost) = self.error(chain, &q, p, z);
        for _ in 0..iterations {
            if err.fixed_rows::<3>(0).norm() < 1e-6 && err.fixed_rows::<3>(3).norm() < 1e-6 {
                break;
            }
            let world_from_tool =
                chain.jacobian_into(q.as_slice().get(..n).unwrap_or(&[]), &mut self.jac);
            // Project the angular rows onto the plane normal to the current
            // tool z: rotation about the normal is free.
            let zc = world_from_tool.rotation * Vec3::z();
            let proj = nalgebra::Matrix3::identity() - zc * zc.transpose();
            let mut jj = Matrix6::zeros();
            let mut cols = [Vector6::zeros(); MAX_DOF];
            for (k, col) in self.jac.column_iter().take(n).enumerate() {
                let w = proj * Vec3::new(col[3], col[4], col[5]);
                let c = Vector6::new(col[0], col[1], col[2], w.x, w.y, w.z);
                jj += c * c.transpose();
                if let Some(slot) = cols.get_mut(k) {
                    *slot = c;
                }
            }
            let a = jj + Matrix6::identity() * (lambda * lambda);
            let Some(chol) = a.cholesky() else {
                lambda *= 4.0;
                continue;
            };
            let y = chol.solve(&err);
            let mut q_new = q;
            let mut max_step: f64 = 0.0;
            let mut dq = JointVec::zeros();
            for k in 0..n {
                dq[k] = cols[k].dot(&y);
                max_step = max_step.max(dq[k].abs());
            }
            if max_step > 0.3 {
                dq *= 0.3 / max_step;
            }
            q_new += dq;
            clamp_into(&mut q_new, lo, hi, n);
            let (e_new, c_new) = self.error(chain, &q_new, p, z);
            if c_new < cost {
                q = q_new;
                err = e_new;
                cost = c_new;
                lambda = (lambda * 0.5).max(1e-5);
            } else {
                lambda *= 4.0;
                if lambda > 10.0 {
                    break;
                }
            }
        }
        IkResult {
            q,
            position_error_m: err.fixed_rows::<3>(0).norm(),
            normal_error_rad: err.fixed_rows::<3>(3).norm().min(1.0).asin(),
        }
    }

    /// `(p - p(q); z(q) x z)` and its squared norm.
    fn error(&self, chain: &Chain, q: &JointVec, p: &Vec3, z: &Vec3) -> (Vector6<f64>, f64) {
        let pose = chain.forward(q.as_slice().get(..self.dof).unwrap_or(&[]));
        let dp = p - pose.translation.vector;
        let zc = pose.rotation * Vec3::z();
        let mut dr = zc.cross(z);
        if zc.dot(z) < 0.0 {
            // Beyond 90 deg: keep pushing at full strength.
            dr = dr
                .try_normalize(1e-12)
                .unwrap_or_else(|| zc.cross(&Vec3::x()));
        }
        let e = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
        let c = e.norm_squared();
        (e, if c.is_finite() { c } else { f64::INFINITY })
    }
}

fn clamp_into(q: &mut JointVec, lo: &[f64], hi: &[f64], n: usize) {
    for i in 0..n {
        let (l, h) = (
            lo.get(i).copied().unwrap_or(f64::NEG_INFINITY),
            hi.get(i).copied().unwrap_or(f64::INFINITY),
        );
        if !q[i].is_finite() {
            q[i] = 0.0;
        }
        q[i] = q[i].clamp(l, h);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::test_rig;
    use crate::controller::trajectory::JointState;

    #[test]
    fn limits_refuse_a_fast_or_hard_trajectory_naming_the_joint() {
        let rest = JointState {
            q: JointVec::zeros(),
            qd: JointVec::zeros(),
            qdd: JointVec::zeros(),
        };
        let vmax = JointVec::from_element(5.0);
        // Joint 2 moves 1 rad in 0.5 s: peak 3.75 rad/s, 23.1 rad/s^2.
        let mut q1 = JointVec::zeros();
        q1[2] = 1.0;
        let tr = Quintic::new(0.0, 0.5, &rest, &q1);
        assert_eq!(check_limits(&tr, 7, &vmax, 60.0), Ok(()));
        match check_limits(&tr, 7, &vmax, 20.0) {
            Err(PlanFailure::TooHard {
                joint: 2,
                peak_rad_s2,
                limit_rad_s2,
            }) => assert!(peak_rad_s2 > 23.0 && peak_rad_s2 < 23.1 && limit_rad_s2 == 20.0),
            other => panic!("{other:?}"),
        }
        // In 0.3 s: 6.25 rad/s, over joint 2's limit of 5.
        let fast = Quintic::new(0.0, 0.3, &rest, &q1);
        match check_limits(&fast, 7, &vmax, 1e3) {
            Err(PlanFailure::TooFast {
                joint: 2,
                peak_rad_s,
                limit_rad_s,
            }) => assert!((peak_rad_s - 6.25).abs() < 1e-9 && limit_rad_s == 5.0),
            other => panic!("{other:?}"),
        }
        // Joints past `dof` are not checked; NaN fails.
        assert_eq!(check_limits(&fast, 2, &vmax, 1e3), Ok(()));
        let mut nan = q1;
        nan[0] = f64::NAN;
        let bad = Quintic::new(0.0, 0.3, &rest, &nan);
        assert!(matches!(
            check_limits(&bad, 7, &vmax, 1e3),
            Err(PlanFailure::TooFast { joint: 0, .. })
        ));
    }

    #[test]
    fn catch_point_and_ik_for_a_throw_into_the_region() {
        let rig = test_rig();
        let region = rig.catch_region.map(|r| Region {
            min: Vec3::from(r.min_m),
            max: Vec3::from(r.max_m),
        });
        let region = region.unwrap();
        let model = FlightModel {
            gravity: Vec3::new(0.0, 0.0, -9.81),
            drag_per_m: 0.0,
        };
        // A ball that passes the region centre at t = 0.5.
        let (pc, vc) = (region.centre(), Vec3::new(-2.0, 0.0, -2.0));
        let (p0, v0) = model.propagate(&pc, &vc, -0.5);
        let cp = find_catch(&model, 0.0, &p0, &v0, &region, 2.0, 1e-3, 1.0).unwrap();
        assert!((cp.t - 0.5).abs() < 2e-3, "{}", cp.t);
        assert!((cp.p - pc).norm() < 5e-3);
        assert!((cp.z - Vec3::new(1.0, 0.0, 1.0).normalize()).norm() < 1e-2);
        // Missing the region: no catch.
        let away = find_catch(
            &model,
            0.0,
            &(p0 + Vec3::new(0.0, 2.0, 0.0)),
            &v0,
            &region,
            2.0,
            1e-3,
            1.0,
        );
        assert!(away.is_none());
        // IK reaches the catch pose from home without allocating.
        let mut ik = NormalIk::new(&rig.arm);
        let seed = JointVec::from_fn(|i, _| rig.home_joints.get(i).copied().unwrap_or(0.0));
        let sol = ik.solve(&rig.arm, &cp.p, &cp.z, &seed, 200);
        println!(
            "catch IK: {:.2e} m, {:.2e} rad",
            sol.position_error_m, sol.normal_error_rad
        );
        assert!(sol.position_error_m < 1e-5 && sol.normal_error_rad < 1e-5);
        assert!(rig.arm.check_joints(&sol.q.as_slice()[..7]).is_ok());
        let pose = rig.arm.forward(&sol.q.as_slice()[..7]);
        assert!((pose.translation.vector - cp.p).norm() < 1e-5);
        assert!((pose.rotation * Vec3::z() - cp.z).norm() < 1e-5);
    }
}
