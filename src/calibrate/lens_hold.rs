//! What the user trusts: lens parameters held at the rig's nominal values
//! during a rig calibration (a factory calibration of the whole lens, or
//! single parameters such as `k3`).
//!
//! Written at the command line as `--fix-lens CAMERA[,..]` or `--fix-lens
//! all` (whole lenses) and `--fix [CAMERA:]PARAM[,..]` (single parameters;
//! without a camera, every camera whose lens has that parameter).

use super::CalibError;
use crate::rig::{Rig, RigCamera};

/// Which camera a hold applies to.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Cameras {
    Every,
    Named(String),
}

/// Which parameters a hold covers.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Params {
    WholeLens,
    Named(String),
}

/// Lens parameters held at the rig's values, per camera.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LensHold {
    holds: Vec<(Cameras, Params)>,
}

impl LensHold {
    /// Nothing held.
    pub fn none() -> Self {
        Self::default()
    }

    /// Every camera's whole lens held.
    pub fn all_lenses() -> Self {
        Self {
            holds: vec![(Cameras::Every, Params::WholeLens)],
        }
    }

    /// Whether nothing is held.
    pub fn is_empty(&self) -> bool {
        self.holds.is_empty()
    }

    /// Adds whole lenses: camera names, or `all`.
    pub fn fix_lenses(mut self, cameras: &[String]) -> Self {
        for c in cameras {
            let who = if c == "all" {
                Cameras::Every
            } else {
                Cameras::Named(c.clone())
            };
            self.holds.push((who, Params::WholeLens));
        }
        self
    }

    /// Adds single parameters: `PARAM` (every camera that has it) or
    /// `CAMERA:PARAM`.
    pub fn fix_params(mut self, specs: &[String]) -> Self {
        for s in specs {
            let (who, p) = match s.split_once(':') {
                Some((c, p)) => (Cameras::Named(c.to_string()), p),
                None => (Cameras::Every, s.as_str()),
            };
            self.holds.push((who, Params::Named(p.to_string())));
        }
        self
    }

    /// Every hold names a camera of `rig` and a parameter some camera it
    /// applies to has.
    pub fn check(&self, rig: &Rig) -> Result<(), CalibError> {
        for (who, what) in &self.holds {
            let cams: Vec<&RigCamera> = match who {
                Cameras::Every => rig.cameras.iter().collect(),
                Cameras::Named(n) => {
                    let c = rig.cameras.iter().find(|c| &c.name == n).ok_or_else(|| {
                        CalibError::BadHold {
                            hold: n.clone(),
                            why: format!(
                                "rig {} has no camera `{n}` (cameras: {})",
                                rig.name,
                                camera_names(rig)
                            ),
                        }
                    })?;
                    vec![c]
                }
            };
            if let Params::Named(p) = what
                && !cams.iter().any(|c| has_param(c, p))
            {
                let lenses: Vec<String> = cams
                    .iter()
                    .map(|c| c.model.lens.param_names().join(" "))
                    .collect();
                return Err(CalibError::BadHold {
                    hold: p.clone(),
                    why: format!("no such lens parameter (the lenses have: {})", lenses[0]),
                });
            }
        }
        Ok(())
    }

    /// Names of camera `rc`'s lens parameters that are held.
    pub fn held_params(&self, rc: &RigCamera) -> Vec<String> {
        let names = rc.model.lens.param_names();
        let mut out: Vec<String> = Vec::new();
        for (who, what) in &self.holds {
            if let Cameras::Named(n) = who
                && n != &rc.name
            {
                continue;
            }
            let add: Vec<&str> = match what {
                Params::WholeLens => names.to_vec(),
                Params::Named(p) => names.iter().copied().filter(|n| n == p).collect(),
            };
            for a in add {
                if !out.iter().any(|o| o == a) {
                    out.push(a.to_string());
                }
            }
        }
        out
    }
}

fn has_param(c: &RigCamera, p: &str) -> bool {
    c.model.lens.param_names().contains(&p)
}

fn camera_names(rig: &Rig) -> String {
    rig.cameras
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        Rig::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/rigs/chiba-mvhand"
        )))
        .unwrap()
    }

    #[test]
    fn holds_resolve_per_camera_and_bad_names_are_refused() {
        let rig = rig();
        let (a, b) = (&rig.cameras[0], &rig.cameras[1]);
        let h = LensHold::none()
            .fix_lenses(std::slice::from_ref(&a.name))
            .fix_params(&["cx".into(), format!("{}:fy", b.name)]);
        h.check(&rig).unwrap();
        assert_eq!(h.held_params(a).len(), a.model.lens.num_params());
        assert_eq!(h.held_params(b), vec!["cx".to_string(), "fy".to_string()]);
        let all = LensHold::all_lenses();
        assert!(
            rig.cameras
                .iter()
                .all(|c| all.held_params(c).len() == c.model.lens.num_params())
        );
        let e = LensHold::none()
            .fix_lenses(&["nope".into()])
            .check(&rig)
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope") && e.contains(&a.name), "{e}");
        let e = LensHold::none()
            .fix_params(&["k9".into()])
            .check(&rig)
            .unwrap_err()
            .to_string();
        assert!(e.contains("k9"), "{e}");
    }
}
