//! The configuration check: every numeric field, named by its path.

use super::*;

type Setter = fn(&mut ControllerConfig, f64);

/// Every numeric field of the configuration, by path, with a setter.
fn fields() -> Vec<(&'static str, Setter)> {
    vec![
        ("filter.model.gravity[0]", |c, v| {
            c.filter.model.gravity.x = v
        }),
        ("filter.model.gravity[1]", |c, v| {
            c.filter.model.gravity.y = v
        }),
        ("filter.model.gravity[2]", |c, v| {
            c.filter.model.gravity.z = v
        }),
        ("filter.model.drag_per_m", |c, v| {
            c.filter.model.drag_per_m = v
        }),
        ("filter.measurement_std_m", |c, v| {
            c.filter.measurement_std_m = v
        }),
        ("filter.accel_noise", |c, v| c.filter.accel_noise = v),
        ("filter.initial_velocity_std", |c, v| {
            c.filter.initial_velocity_std = v
        }),
        ("filter.gate_chi2", |c, v| c.filter.gate_chi2 = v),
        ("filter.convergence_time_s", |c, v| {
            c.filter.convergence_time_s = v
        }),
        ("filter.convergence_velocity_std", |c, v| {
            c.filter.convergence_velocity_std = v
        }),
        ("offset.max_step_rad", |c, v| c.offset.max_step_rad = v),
        ("offset.max_total_rad", |c, v| c.offset.max_total_rad = v),
        ("offset.max_rate_rad_s", |c, v| c.offset.max_rate_rad_s = v),
        ("offset.extrapolate_s", |c, v| c.offset.extrapolate_s = v),
        ("face_ball", |c, v| c.face_ball = v),
        ("stereo_max_age_s", |c, v| c.stereo_max_age_s = v),
        ("hand_max_age_s", |c, v| c.hand_max_age_s = v),
        ("max_ray_gap_m", |c, v| c.max_ray_gap_m = v),
        ("orientation_weight_px", |c, v| c.orientation_weight_px = v),
        ("damping_px_per_rad", |c, v| c.damping_px_per_rad = v),
        ("max_servo_step_rad", |c, v| c.max_servo_step_rad = v),
        ("max_residual_px", |c, v| c.max_residual_px = v),
        ("replan_period_s", |c, v| c.replan_period_s = v),
        ("replan_stop_s", |c, v| c.replan_stop_s = v),
        ("min_time_to_catch_s", |c, v| c.min_time_to_catch_s = v),
        ("ik_tolerance_m", |c, v| c.ik_tolerance_m = v),
        ("horizon_s", |c, v| c.horizon_s = v),
        ("max_joint_accel_rad_s2", |c, v| {
            c.max_joint_accel_rad_s2 = v
        }),
        ("settle_s", |c, v| c.settle_s = v),
        ("ball_lost_s", |c, v| c.ball_lost_s = v),
    ]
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
    for (path, set) in fields() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut cfg = ControllerConfig::default();
            set(&mut cfg, bad);
            let (field, msg) = refused(&rig, &bundle, cfg);
            assert_eq!(field, path, "{msg}");
            assert!(msg.contains(path) && msg.contains("out of range"), "{msg}");
        }
    }
    // Integer fields: iteration and update counts of at least 1.
    type Count = fn(&mut ControllerConfig);
    let counts: [(&str, Count); 4] = [
        ("ik_iterations", |c| c.ik_iterations = 0),
        ("replan_ik_iterations", |c| c.replan_ik_iterations = 0),
        ("ik_iterations", |c| c.ik_iterations = 1_000_000),
        ("filter.convergence_min_updates", |c| {
            c.filter.convergence_min_updates = 0
        }),
    ];
    for (path, set) in counts {
        let mut cfg = ControllerConfig::default();
        set(&mut cfg);
        assert_eq!(refused(&rig, &bundle, cfg).0, path);
    }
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
