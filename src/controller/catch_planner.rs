//! The catch point, time and pose (paper sec. 4.1): where the predicted
//! flight meets the hand's catch region, a palm orientation facing the
//! incoming ball, and an allocation-free inverse kinematics for `q_catch`
//! that leaves the rotation about the palm normal free.

use nalgebra::{Matrix6, Matrix6xX, Vector6};

use super::kalman::FlightModel;
use super::{JointVec, MAX_DOF};
use crate::geometry::Vec3;
use crate::kinematics::Chain;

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
