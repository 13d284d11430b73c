//! The configuration check: every numeric field, named by its path.

use super::*;
use crate::controller::config::{Num, numbers_mut};

type Setter = fn(&mut ControllerConfig, f64);

/// Sets the numeric field at `path` (one of [`numbers_mut`]'s).
fn set(c: &mut ControllerConfig, path: &str, v: f64) -> Result<(), String> {
    let n = numbers_mut(c).into_iter().find(|n| n.path == path);
    n.expect(path).value.set(v)
}

/// The field a refused configuration names (panics if it was accepted).
fn refused(rig: &Rig, bundle: &Bundle, cfg: ControllerConfig) -> (&'static str, String) {
    match CatchController::new(rig, bundle, cfg) {
        Err(e @ ControllerError::Config { field, .. }) => (field, e.to_string()),
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn every_numeric_field_refuses_nan_and_infinity_by_name() {
    let rig = test_rig();
    let bundle = Bundle::nominal(&rig);
    assert!(CatchController::new(&rig, &bundle, ControllerConfig::default()).is_ok());
    // Every number the `settings!` declarations list, by its key path.
    let mut c = ControllerConfig::default();
    let all: Vec<(&str, bool)> = numbers_mut(&mut c)
        .iter()
        .map(|n| (n.path, matches!(n.value, Num::Real(_))))
        .collect();
    for (path, real) in all {
        // A count cannot hold NaN: 0 breaks its rule instead.
        let bad: &[f64] = if real {
            &[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]
        } else {
            &[0.0]
        };
        for &v in bad {
            let mut cfg = ControllerConfig::default();
            set(&mut cfg, path, v).unwrap();
            let (field, msg) = refused(&rig, &bundle, cfg);
            assert_eq!(field, path, "{msg}");
            assert!(msg.contains(path) && msg.contains("out of range"), "{msg}");
        }
    }
    let mut cfg = ControllerConfig::default();
    set(&mut cfg, "ik_iterations", 1_000_000.0).unwrap();
    assert_eq!(refused(&rig, &bundle, cfg).0, "ik_iterations");
}

#[test]
fn nan_and_negative_limits_are_refused_with_a_readable_message() {
    let rig = test_rig();
    let bundle = Bundle::nominal(&rig);
    let mut cfg = ControllerConfig::default();
    cfg.offset.max_total_rad = f64::NAN;
    let (_, msg) = refused(&rig, &bundle, cfg);
    assert_eq!(
        msg,
        "controller configuration: offset.max_total_rad = NaN is out of range (must be finite and > 0)"
    );
    let negative: [(&str, Setter); 8] = [
        ("offset.max_step_rad", |c, v| c.offset.max_step_rad = v),
        ("offset.max_total_rad", |c, v| c.offset.max_total_rad = v),
        ("offset.max_rate_rad_s", |c, v| c.offset.max_rate_rad_s = v),
        ("offset.extrapolate_s", |c, v| c.offset.extrapolate_s = v),
        ("min_time_to_catch_s", |c, v| c.min_time_to_catch_s = v),
        ("filter.model.drag_per_m", |c, v| {
            c.filter.model.drag_per_m = v
        }),
        ("max_joint_accel_rad_s2", |c, v| {
            c.max_joint_accel_rad_s2 = v
        }),
        ("settle_s", |c, v| c.settle_s = v),
    ];
    for (path, set) in negative {
        let mut cfg = ControllerConfig::default();
        set(&mut cfg, -0.01);
        let (field, msg) = refused(&rig, &bundle, cfg);
        assert_eq!(field, path, "{msg}");
        assert!(msg.contains("= -0.01 is out of range"), "{msg}");
    }
    // Zero where a positive value is needed; face_ball outside [0, 1].
    let cfg = ControllerConfig {
        replan_period_s: 0.0,
        ..ControllerConfig::default()
    };
    assert_eq!(refused(&rig, &bundle, cfg).0, "replan_period_s");
    let cfg = ControllerConfig {
        face_ball: 1.5,
        ..ControllerConfig::default()
    };
    let (field, msg) = refused(&rig, &bundle, cfg);
    assert_eq!(field, "face_ball");
    assert!(msg.ends_with("(must be in [0, 1])"), "{msg}");
    // Zero is fine where the rule is >= 0.
    let mut cfg = ControllerConfig::default();
    cfg.offset.extrapolate_s = 0.0;
    cfg.min_time_to_catch_s = 0.0;
    cfg.settle_s = 0.0;
    assert!(CatchController::new(&rig, &bundle, cfg).is_ok());
}
