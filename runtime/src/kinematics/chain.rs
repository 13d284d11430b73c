//! Serial chains: the movable joints from a base link to a tip link with
//! the constant transforms between them; forward kinematics, the geometric
//! Jacobian, joint-vector checks and limits.

use nalgebra::{Matrix6xX, Unit};

use super::KinematicsError;
use super::joint::{JointKind, joint_motion};
use super::urdf::Robot;
use crate::geometry::{Iso3, Vec3};

/// Links shorter than this (m) have no length error: the joint frames
/// coincide.
pub const MIN_LINK_M: f64 = 1e-3;

#[derive(Clone, Debug)]
pub(super) struct ChainJoint {
    /// Constant transform from the previous joint's moving frame (or the
    /// base) to this joint's frame.
    pub(super) pre: Iso3,
    pub(super) axis: Unit<Vec3>,
    pub(super) prismatic: bool,
}

impl ChainJoint {
    #[inline]
    pub(super) fn motion(&self, q: f64) -> Iso3 {
        joint_motion(&self.axis, self.prismatic, q)
    }
}

/// A serial chain: the movable joints from a base link to a tip link, with
/// the constant transforms between them.
#[derive(Clone, Debug)]
pub struct Chain {
    pub(super) base: String,
    pub(super) tip: String,
    pub(super) joints: Vec<ChainJoint>,
    pub(super) names: Vec<String>,
    pub(super) lower: Vec<f64>,
    pub(super) upper: Vec<f64>,
    pub(super) velocity: Vec<f64>,
    pub(super) kinds: Vec<JointKind>,
    /// `last_joint_frame_from_tip`.
    pub(super) tip_offset: Iso3,
}

impl Robot {
    /// The serial chain from `base_link` down to `tip_link`, which must be a
    /// descendant of `base_link` (or equal to it: a 0-DOF chain). Fixed
    /// joints are folded into constant transforms; the chain's coordinates
    /// are its movable joints, base to tip.
    pub fn chain(&self, base_link: &str, tip_link: &str) -> Result<Chain, KinematicsError> {
        self.check_link(base_link, tip_link, base_link)?;
        self.check_link(base_link, tip_link, tip_link)?;
        let mut path = Vec::new();
        let mut cur = tip_link;
        while cur != base_link {
            match self.parent_joint.get(cur) {
                Some(&ji) => {
                    path.push(ji);
                    cur = &self.joints[ji].parent;
                }
                None => {
                    return Err(KinematicsError::NotDescendant {
                        file: self.source.clone(),
                        base: base_link.into(),
                        tip: tip_link.into(),
                        root: self.root.clone(),
                    });
                }
            }
        }
        path.reverse();
        let mut chain = Chain {
            base: base_link.into(),
            tip: tip_link.into(),
            joints: Vec::new(),
            names: Vec::new(),
            lower: Vec::new(),
            upper: Vec::new(),
            velocity: Vec::new(),
            kinds: Vec::new(),
            tip_offset: Iso3::identity(),
        };
        let mut acc = Iso3::identity();
        for ji in path {
            let j = &self.joints[ji];
            match j.kind {
                JointKind::Fixed => acc *= j.origin,
                JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic => {
                    chain.joints.push(ChainJoint {
                        pre: acc * j.origin,
                        axis: Unit::new_normalize(j.axis),
                        prismatic: j.kind == JointKind::Prismatic,
                    });
                    chain.names.push(j.name.clone());
                    chain.lower.push(j.lower);
                    chain.upper.push(j.upper);
                    chain.velocity.push(j.velocity);
                    chain.kinds.push(j.kind);
                    acc = Iso3::identity();
                }
                other => {
                    return Err(KinematicsError::UnsupportedJoint {
                        file: self.source.clone(),
                        base: base_link.into(),
                        tip: tip_link.into(),
                        joint: j.name.clone(),
                        kind: other.as_str(),
                    });
                }
            }
        }
        chain.tip_offset = acc;
        Ok(chain)
    }
}

impl Chain {
    /// Number of movable joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The base link name.
    pub fn base_link(&self) -> &str {
        &self.base
    }

    /// The tip link name.
    pub fn tip_link(&self) -> &str {
        &self.tip
    }

    /// Movable joint names, base to tip.
    pub fn joint_names(&self) -> &[String] {
        &self.names
    }

    /// Joint types, base to tip.
    pub fn joint_kinds(&self) -> &[JointKind] {
        &self.kinds
    }

    /// Lower position limits (`-inf` for continuous joints).
    pub fn lower_limits(&self) -> &[f64] {
        &self.lower
    }

    /// Upper position limits (`+inf` for continuous joints).
    pub fn upper_limits(&self) -> &[f64] {
        &self.upper
    }

    /// Velocity limits (`+inf` where the URDF gives none).
    pub fn velocity_limits(&self) -> &[f64] {
        &self.velocity
    }

    /// A copy of the chain with a constant transform appended after the
    /// tip: the new chain's `forward` is `old.forward(q) * tip_from_frame`
    /// (e.g. the Panda's flange -> EE offset of 0.1034 m along z).
    pub fn with_tip_offset(&self, tip_from_frame: Iso3) -> Chain {
        let mut c = self.clone();
        c.tip_offset *= tip_from_frame;
        c
    }

    /// Checks a joint vector: its length, finiteness and limits (continuous
    /// joints are unlimited). Errors name the joint, value and limits.
    pub fn check_joints(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() != self.dof() {
            return Err(KinematicsError::WrongJointCount {
                base: self.base.clone(),
                tip: self.tip.clone(),
                expected: self.dof(),
                got: q.len(),
                names: self.names.join(", "),
            });
        }
        for (i, &v) in q.iter().enumerate() {
            if !v.is_finite() {
                return Err(KinematicsError::NonFinite {
                    joint: self.names[i].clone(),
                    index: i,
                    value: v,
                });
            }
            if v < self.lower[i] || v > self.upper[i] {
                return Err(KinematicsError::OutOfLimits {
                    joint: self.names[i].clone(),
                    value: v,
                    lower: self.lower[i],
                    upper: self.upper[i],
                });
            }
        }
        Ok(())
    }

    /// Clamps a joint vector into the limits, in place (continuous joints
    /// are left alone; NaN entries become the nearest finite limit or 0).
    pub fn clamp_joints(&self, q: &mut [f64]) {
        for (i, v) in q.iter_mut().enumerate().take(self.dof()) {
            if v.is_nan() {
                *v = 0.0_f64.clamp(self.lower[i], self.upper[i]);
            }
            *v = v.clamp(self.lower[i], self.upper[i]);
        }
    }

    /// Forward kinematics: `base_from_tip` at `q`.
    ///
    /// `q` should hold [`Chain::dof`] values; missing values are taken as 0
    /// and extra ones are ignored, so this never panics (the 1 kHz loop
    /// relies on that). No limits or finiteness checks (see
    /// [`Chain::forward_checked`]). Does not allocate.
    pub fn forward(&self, q: &[f64]) -> Iso3 {
        self.forward_with_links(q, &[])
    }

    /// The origin of every joint frame (after its motion), in the base
    /// frame, base first to tip last, then the tip: where the links are at
    /// `q` (`q` as in [`Chain::forward`]).
    pub fn joint_origins(&self, q: &[f64]) -> Vec<Vec3> {
        let mut t = Iso3::identity();
        let mut out = Vec::with_capacity(self.joints.len() + 1);
        for (i, j) in self.joints.iter().enumerate() {
            t *= j.pre;
            t *= j.motion(q.get(i).copied().unwrap_or(0.0));
            out.push(t.translation.vector);
        }
        out.push((t * self.tip_offset).translation.vector);
        out
    }

    /// [`Chain::forward`] with link-length errors: joint `k`'s constant
    /// transform from the previous joint is lengthened by `dl[k]` metres
    /// along its own translation (missing values 0; a joint whose
    /// translation is shorter than [`MIN_LINK_M`] has no length to err).
    pub fn forward_with_links(&self, q: &[f64], dl: &[f64]) -> Iso3 {
        let mut t = Iso3::identity();
        for (i, j) in self.joints.iter().enumerate() {
            let qi = q.get(i).copied().unwrap_or(0.0);
            t *= self.pre(i, dl);
            t *= j.motion(qi);
        }
        t * self.tip_offset
    }

    /// The chain with link-length errors `dl` built in (as in
    /// [`Chain::forward_with_links`]): what a calibration that solved them
    /// hands to the controller.
    pub fn with_link_errors(&self, dl: &[f64]) -> Chain {
        let mut out = self.clone();
        for k in 0..out.joints.len() {
            out.joints[k].pre = self.pre(k, dl);
        }
        out
    }

    /// Joint `k`'s constant transform with its link-length error.
    #[inline]
    fn pre(&self, k: usize, dl: &[f64]) -> Iso3 {
        let j = &self.joints[k];
        let e = dl.get(k).copied().unwrap_or(0.0);
        match self.link_direction(k) {
            Some(u) if e != 0.0 => {
                let mut p = j.pre;
                p.translation.vector += e * u;
                p
            }
            _ => j.pre,
        }
    }

    /// Unit direction of joint `k`'s translation from the previous joint's
    /// frame (in that frame), if it is at least [`MIN_LINK_M`] long.
    pub fn link_direction(&self, k: usize) -> Option<Vec3> {
        let t = self.joints.get(k)?.pre.translation.vector;
        (t.norm() >= MIN_LINK_M).then(|| t.normalize())
    }

    /// [`Chain::forward`] after [`Chain::check_joints`].
    pub fn forward_checked(&self, q: &[f64]) -> Result<Iso3, KinematicsError> {
        self.check_joints(q)?;
        Ok(self.forward(q))
    }

    /// Geometric Jacobian of the tip in the base frame, written into `jac`
    /// (rows `(v; w)`: linear velocity of the tip origin, then angular
    /// velocity, both in base coordinates, so `(v; w) = J dq`); returns
    /// `base_from_tip`.
    ///
    /// Does not allocate when `jac` already has `dof` columns (it is resized
    /// otherwise). `q` as in [`Chain::forward`].
    pub fn jacobian_into(&self, q: &[f64], jac: &mut Matrix6xX<f64>) -> Iso3 {
        self.jacobian_with_links_into(q, &[], jac, None)
    }

    /// [`Chain::jacobian_into`] with link-length errors `dl` (as in
    /// [`Chain::forward_with_links`]); with `links`, also the tip's twist
    /// per metre of each joint's link-length error (a pure translation
    /// along the link's world direction; zero for joints without a link).
    pub fn jacobian_with_links_into(
        &self,
        q: &[f64],
        dl: &[f64],
        jac: &mut Matrix6xX<f64>,
        mut links: Option<&mut Matrix6xX<f64>>,
    ) -> Iso3 {
        let n = self.dof();
        if jac.ncols() != n {
            *jac = Matrix6xX::zeros(n);
        }
        if let Some(l) = links.as_deref_mut() {
            *l = Matrix6xX::zeros(n);
        }
        // First pass: joint origins (rows 0..3) and world axes (rows 3..6).
        let mut t = Iso3::identity();
        for (i, j) in self.joints.iter().enumerate() {
            let qi = q.get(i).copied().unwrap_or(0.0);
            if let (Some(l), Some(u)) = (links.as_deref_mut(), self.link_direction(i)) {
                let d = t.rotation * u;
                l.fixed_view_mut::<3, 1>(0, i).copy_from(&d);
            }
            t *= self.pre(i, dl);
            let axis_w = t.rotation * j.axis.into_inner();
            let p = t.translation.vector;
            let mut col = jac.column_mut(i);
            col[0] = p.x;
            col[1] = p.y;
            col[2] = p.z;
            col[3] = axis_w.x;
            col[4] = axis_w.y;
            col[5] = axis_w.z;
            t *= j.motion(qi);
        }
        let tip = t * self.tip_offset;
        let p_tip = tip.translation.vector;
        for (i, j) in self.joints.iter().enumerate() {
            let mut col = jac.column_mut(i);
            let p = Vec3::new(col[0], col[1], col[2]);
            let a = Vec3::new(col[3], col[4], col[5]);
            let (v, w) = if j.prismatic {
                (a, Vec3::zeros())
            } else {
                (a.cross(&(p_tip - p)), a)
            };
            col[0] = v.x;
            col[1] = v.y;
            col[2] = v.z;
            col[3] = w.x;
            col[4] = w.y;
            col[5] = w.z;
        }
        tip
    }

    /// `(base_from_tip, J)`; allocating convenience over
    /// [`Chain::jacobian_into`].
    pub fn jacobian(&self, q: &[f64]) -> (Iso3, Matrix6xX<f64>) {
        let mut jac = Matrix6xX::zeros(self.dof());
        let t = self.jacobian_into(q, &mut jac);
        (t, jac)
    }
}
