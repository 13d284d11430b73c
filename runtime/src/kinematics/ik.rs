//! Inverse kinematics of a [`Chain`]: damped least squares on the 6-D pose
//! error with Levenberg-Marquardt damping, an optional posture term in the
//! null space, and deterministic random restarts.

use nalgebra::{DVector, Matrix6, Matrix6xX, Vector6};

use super::KinematicsError;
use super::chain::Chain;
use super::restart_rng::SplitMix64;
use crate::geometry::{Iso3, so3_log};

/// Options of [`Chain::inverse`].
#[derive(Clone, Debug, PartialEq)]
pub struct IkOptions {
    /// Iteration budget of one attempt (each iteration is one FK +
    /// Jacobian and a 6x6 solve).
    pub max_iterations: usize,
    /// Further attempts after the first one stalls or runs out of
    /// iterations, each from a pseudo-random joint vector within the limits
    /// (deterministic: the same call gives the same answer). 0: the seed
    /// only.
    pub restarts: usize,
    /// Converged when the tip position is within this distance (m).
    pub position_tolerance_m: f64,
    /// ... and the tip rotation within this angle (rad).
    pub rotation_tolerance_rad: f64,
    /// Initial damping `lambda` of the damped least squares step
    /// `dq = J^T (J J^T + lambda^2 I)^-1 e` (in the units of the pose error,
    /// m and rad). It is adapted Levenberg-Marquardt style: halved after an
    /// accepted step (down to `damping * 1e-4`), raised 8x after a rejected
    /// one.
    pub damping: f64,
    /// Preferred joint vector for the redundant DOF; the step pulls toward
    /// it inside the null space of the Jacobian. `None`: no posture term.
    pub posture: Option<Vec<f64>>,
    /// Gain of the posture pull per iteration (0..1).
    pub posture_gain: f64,
    /// Largest joint change per iteration (rad or m); larger steps are scaled
    /// down.
    pub max_step: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 100,
            restarts: 4,
            position_tolerance_m: 1e-6,
            rotation_tolerance_rad: 1e-5,
            damping: 0.05,
            posture: None,
            posture_gain: 0.1,
            max_step: 0.5,
        }
    }
}

/// A converged IK solution.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// Joint vector (within limits).
    pub q: Vec<f64>,
    /// Iterations used, over all attempts.
    pub iterations: usize,
    /// Final position error (m).
    pub position_error_m: f64,
    /// Final rotation error (rad).
    pub rotation_error_rad: f64,
}

/// 6-D pose error `(target.t - pose.t; log(target.R pose.R^T))`, in the base
/// frame, so that `J dq = e` moves `pose` toward `target`.
#[inline]
fn pose_error(target: &Iso3, pose: &Iso3) -> Vector6<f64> {
    let dp = target.translation.vector - pose.translation.vector;
    let dr = so3_log(&(target.rotation * pose.rotation.inverse()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

#[inline]
fn split_norms(e: &Vector6<f64>) -> (f64, f64) {
    (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
}

impl Chain {
    /// Inverse kinematics: a joint vector within limits whose tip pose is
    /// `target` (`base_from_tip`), starting from `seed`.
    ///
    /// Damped least squares on the 6-D pose error (position in m, rotation
    /// vector in rad, both in the base frame) with Levenberg-Marquardt
    /// damping adaptation: a step is accepted only if it reduces the error.
    /// Every iterate is clamped into the joint limits (continuous joints are
    /// unlimited). With `opts.posture`, a pull `posture_gain * (posture - q)`
    /// projected into the Jacobian's (damped) null space,
    /// `(I - J^+ J)`, resolves the redundancy. The seed is clamped into the
    /// limits first; it must have `dof` finite values.
    pub fn inverse(
        &self,
        target: &Iso3,
        seed: &[f64],
        opts: &IkOptions,
    ) -> Result<IkSolution, KinematicsError> {
        let (posture, gain) = self.check_ik_input(target, seed, opts)?;
        let n = self.dof();
        let mut rng = SplitMix64(0x9e37_79b9_7f4a_7c15 ^ (n as u64));
        let mut q = DVector::from_column_slice(seed);
        let mut best: Option<(f64, DVector<f64>, f64, f64)> = None;
        let mut iterations = 0;
        let mut attempts = 0;
        let mut work = IkWork::new(n);
        for attempt in 0..=opts.restarts {
            attempts += 1;
            if attempt > 0 {
                for i in 0..n {
                    let lo = self.lower[i].max(-std::f64::consts::PI);
                    let hi = self.upper[i].min(std::f64::consts::PI);
                    q[i] = lo + (hi - lo) * rng.next_f64();
                }
            }
            self.clamp_joints(q.as_mut_slice());
            let (converged, cost, ep, er) = self.dls_attempt(
                target,
                &mut q,
                posture.as_ref(),
                gain,
                opts,
                &mut work,
                &mut iterations,
            );
            if converged {
                return Ok(IkSolution {
                    q: q.as_slice().to_vec(),
                    iterations,
                    position_error_m: ep,
                    rotation_error_rad: er,
                });
            }
            if best.as_ref().is_none_or(|b| cost < b.0) {
                best = Some((cost, q.clone(), ep, er));
            }
        }
        let (_, best_q, ep, er) = best.unwrap_or((f64::INFINITY, q, f64::INFINITY, f64::INFINITY));
        Err(KinematicsError::IkDidNotConverge {
            tip: self.tip.clone(),
            iterations,
            attempts,
            position_error_m: ep,
            rotation_error_rad: er,
            position_tolerance_m: opts.position_tolerance_m,
            rotation_tolerance_rad: opts.rotation_tolerance_rad,
            best_q: best_q.as_slice().to_vec(),
        })
    }

    /// Checks the input of [`Chain::inverse`]: the seed (length, finite),
    /// the target (finite), the options; returns the posture as a vector
    /// and the posture gain clamped to `0..=1` (0 if not finite).
    fn check_ik_input(
        &self,
        target: &Iso3,
        seed: &[f64],
        opts: &IkOptions,
    ) -> Result<(Option<DVector<f64>>, f64), KinematicsError> {
        let n = self.dof();
        let bad = |message: String| KinematicsError::IkInput {
            tip: self.tip.clone(),
            message,
        };
        if seed.len() != n {
            return Err(KinematicsError::WrongJointCount {
                base: self.base.clone(),
                tip: self.tip.clone(),
                expected: n,
                got: seed.len(),
                names: self.names.join(", "),
            });
        }
        if let Some((i, &v)) = seed.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(KinematicsError::NonFinite {
                joint: self.names[i].clone(),
                index: i,
                value: v,
            });
        }
        let tv = target.translation.vector;
        let tq = target.rotation.quaternion();
        if !(tv.iter().all(|x| x.is_finite()) && tq.coords.iter().all(|x| x.is_finite())) {
            return Err(bad("the target pose has a non-finite number".into()));
        }
        if !(opts.position_tolerance_m > 0.0 && opts.rotation_tolerance_rad > 0.0) {
            return Err(bad(format!(
                "tolerances must be positive (got {} m, {} rad)",
                opts.position_tolerance_m, opts.rotation_tolerance_rad
            )));
        }
        if !(opts.damping.is_finite() && opts.damping > 0.0) {
            return Err(bad(format!(
                "damping must be positive (got {})",
                opts.damping
            )));
        }
        if !(opts.max_step.is_finite() && opts.max_step > 0.0) {
            return Err(bad(format!(
                "max_step must be positive (got {})",
                opts.max_step
            )));
        }
        let posture = match &opts.posture {
            Some(p) if p.len() != n => {
                return Err(bad(format!(
                    "posture has {} values, the chain {} joints",
                    p.len(),
                    n
                )));
            }
            Some(p) if p.iter().any(|v| !v.is_finite()) => {
                return Err(bad("posture has a non-finite value".into()));
            }
            Some(p) => Some(DVector::from_column_slice(p)),
            None => None,
        };
        let gain = if opts.posture_gain.is_finite() {
            opts.posture_gain.clamp(0.0, 1.0)
        } else {
            0.0
        };
        Ok((posture, gain))
    }

    /// One damped-least-squares descent from `q` (updated in place).
    /// Returns (converged, cost, position error, rotation error).
    #[allow(clippy::too_many_arguments)]
    fn dls_attempt(
        &self,
        target: &Iso3,
        q: &mut DVector<f64>,
        posture: Option<&DVector<f64>>,
        gain: f64,
        opts: &IkOptions,
        work: &mut IkWork,
        iterations: &mut usize,
    ) -> (bool, f64, f64, f64) {
        let IkWork { jac, q_new, dq } = work;
        let pose = self.jacobian_into(q.as_slice(), jac);
        let mut err = pose_error(target, &pose);
        let mut cost = err.norm_squared();
        let lambda_min = opts.damping * 1e-4;
        let mut lambda = opts.damping;
        let mut use_posture = posture.is_some();
        let converged = |e: &Vector6<f64>| {
            let (ep, er) = split_norms(e);
            ep <= opts.position_tolerance_m && er <= opts.rotation_tolerance_rad
        };
        for _ in 0..opts.max_iterations {
            if converged(&err) {
                break;
            }
            *iterations += 1;
            let a = &*jac * jac.transpose() + Matrix6::identity() * (lambda * lambda);
            let Some(chol) = a.cholesky() else {
                lambda *= 8.0;
                continue;
            };
            let y = chol.solve(&err);
            jac.tr_mul_to(&y, dq);
            if use_posture && let Some(p) = posture {
                let z = (p - &*q) * gain;
                let jz = &*jac * &z;
                let back = jac.transpose() * chol.solve(&jz);
                *dq += z - back;
            }
            let max_abs = dq.amax();
            if max_abs > opts.max_step {
                *dq *= opts.max_step / max_abs;
            }
            q_new.copy_from(q);
            *q_new += &*dq;
            self.clamp_joints(q_new.as_mut_slice());
            let pose_new = self.forward(q_new.as_slice());
            let err_new = pose_error(target, &pose_new);
            let cost_new = err_new.norm_squared();
            if cost_new < cost {
                std::mem::swap(q, q_new);
                self.jacobian_into(q.as_slice(), jac);
                err = err_new;
                cost = cost_new;
                lambda = (lambda * 0.5).max(lambda_min);
                use_posture = posture.is_some();
            } else if use_posture {
                // Retry the same damping without the posture pull, whose
                // second-order effect can exceed a small task error.
                use_posture = false;
            } else {
                lambda *= 8.0;
                if lambda > 1e3 {
                    break;
                }
                use_posture = posture.is_some();
            }
        }
        let (ep, er) = split_norms(&err);
        (converged(&err), cost, ep, er)
    }
}

/// Scratch buffers of one IK solve.
struct IkWork {
    jac: Matrix6xX<f64>,
    q_new: DVector<f64>,
    dq: DVector<f64>,
}

impl IkWork {
    fn new(n: usize) -> Self {
        IkWork {
            jac: Matrix6xX::zeros(n),
            q_new: DVector::zeros(n),
            dq: DVector::zeros(n),
        }
    }
}
