//! Controller tests: hostile input, dropouts, singular poses, the servo
//! in the simulator; the configuration check ([`config`]), throws and plans
//! ([`throws`]), and the hostile-input property test ([`hostile`]).

use super::*;
use crate::testdata::Throw;

mod config;
mod file;
mod hostile;
mod throws;

/// Checks the command invariants against the previous command.
fn check_command(ctl: &CatchController, out: &StepOutput, prev: &JointVec, dt: f64, rig: &Rig) {
    let n = rig.arm.dof();
    for i in 0..MAX_DOF {
        assert!(out.q_cmd[i].is_finite() && out.qd_cmd[i].is_finite());
        if i < n {
            // The limits bound the model angles, encoder + offset.
            let off = ctl.joint_offsets()[i];
            let (lo, hi) = (
                rig.arm.lower_limits()[i] - off,
                rig.arm.upper_limits()[i] - off,
            );
            assert!(
                out.q_cmd[i] >= lo && out.q_cmd[i] <= hi,
                "joint {i} out of limits"
            );
            let v = rig.arm.velocity_limits()[i];
            assert!(
                (out.q_cmd[i] - prev[i]).abs() <= v * dt + 1e-12,
                "joint {i} too fast"
            );
            assert!(out.qd_cmd[i].abs() <= v + 1e-12);
        } else {
            assert_eq!(out.q_cmd[i], 0.0);
        }
    }
    assert_eq!(out.q_cmd, *ctl.last_command());
}

/// Runs the throw to `t_end` with the arm following the command exactly;
/// `tamper` may rewrite each step's hand measurements and joint reading.
fn run(
    ctl: &mut CatchController,
    rig: &Rig,
    feeder: &Throw,
    t_end: f64,
    mut tamper: impl FnMut(f64, &mut Vec<HandMeasurement>, &mut JointVec),
) -> Vec<StepOutput> {
    let mut q = Throw::ready(rig);
    let mut outs = Vec::new();
    let mut hand = Vec::new();
    let mut prev = q;
    let steps = (t_end * 1e3).round() as usize;
    for k in 0..=steps {
        let t = k as f64 * 1e-3;
        let stereo = if k % 2 == 0 { feeder.stereo(t) } else { None };
        hand.clear();
        if k % 17 == 0 {
            let wt = rig.arm.forward(&q.as_slice()[..rig.arm.dof()]);
            feeder.hand(t, &wt, &mut hand);
        }
        let mut q_meas = q;
        tamper(t, &mut hand, &mut q_meas);
        let out = ctl.step(&StepInput {
            t,
            q: &q_meas.as_slice()[..rig.arm.dof()],
            stereo,
            hand: &hand,
        });
        check_command(ctl, &out, &prev, if k == 0 { 0.0 } else { 1e-3 }, rig);
        prev = out.q_cmd;
        q = out.q_cmd;
        outs.push(out);
    }
    outs
}

#[test]
fn clean_throw_plans_and_servos_without_rejections() {
    let rig = test_rig();
    let bundle = Bundle::nominal(&rig);
    let feeder = Throw::new(&rig, &bundle);
    let mut ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();
    let outs = run(&mut ctl, &rig, &feeder, 0.6, |_, _, _| {});
    let conv = ctl.convergence_time().unwrap();
    let used: u32 = outs.iter().map(|o| o.cameras_used).sum();
    let rej = outs.iter().fold(0, |a, o| {
        a + o.rejected.non_finite
            + o.rejected.stale
            + o.rejected.unknown_camera
            + o.rejected.inconsistent
    });
    let cp = *ctl.catch_point().unwrap();
    let hand = rig.arm.forward(&ctl.last_command().as_slice()[..7]);
    println!(
        "clean throw: converged {conv:.3} s, catch at {:.3} s, {used} camera rows used, hand {:.2} mm from the true ball at the catch, offset {:.2e} rad",
        cp.t,
        (hand.translation.vector - feeder.ball(cp.t)).norm() * 1e3,
        ctl.offset().applied().amax()
    );
    assert!((0.14..0.2).contains(&conv));
    assert!(used > 10, "{used}");
    assert_eq!(rej, 0);
    assert!(outs.iter().any(|o| o.corrected));
    // Exact data, exact calibration: the correction stays tiny and the hand
    // ends on the ball.
    assert!(ctl.offset().applied().amax() < 5e-3);
    assert!((hand.translation.vector - feeder.ball(cp.t)).norm() < 5e-3);
}

#[test]
fn hostile_measurements_are_rejected_and_the_command_stays_safe() {
    let rig = test_rig();
    let bundle = Bundle::nominal(&rig);
    let feeder = Throw::new(&rig, &bundle);
    let mut ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();

    let outs = run(&mut ctl, &rig, &feeder, 0.6, |t, hand, q| {
        let k = (t * 1e3).round() as i64;
        if (300..320).contains(&k) {
            // NaN and infinite centroids, unknown cameras, stale and future stamps.
            hand.push(HandMeasurement {
                camera: 0,
                t_img: t,
                uv: [f64::NAN, 50.0],
            });
            hand.push(HandMeasurement {
                camera: 1,
                t_img: t,
                uv: [f64::INFINITY, 50.0],
            });
            hand.push(HandMeasurement {
                camera: 99,
                t_img: t,
                uv: [100.0, 50.0],
            });
            hand.push(HandMeasurement {
                camera: 2,
                t_img: t - 0.5,
                uv: [100.0, 50.0],
            });
            hand.push(HandMeasurement {
                camera: 2,
                t_img: t + 0.5,
                uv: [100.0, 50.0],
            });
            hand.push(HandMeasurement {
                camera: 2,
                t_img: f64::NAN,
                uv: [100.0, 50.0],
            });
        }
        if (320..330).contains(&k) {
            q[3] = f64::NAN;
        }
    });
    let sum = |f: fn(&Rejections) -> u32| outs.iter().map(|o| f(&o.rejected)).sum::<u32>();
    let (nf, st, un) = (
        sum(|r| r.non_finite),
        sum(|r| r.stale),
        sum(|r| r.unknown_camera),
    );
    println!("hostile: rejected non-finite {nf}, stale {st}, unknown camera {un}");
    assert!(nf >= 40 + 10, "{nf}");
    assert!(st >= 40, "{st}");
    assert!(un >= 20, "{un}");
    // The controller still planned and caught up with the clean frames.
    assert!(ctl.catch_point().is_some());
    // A non-finite clock is refused without moving the command.
    let before = *ctl.last_command();
    let out = ctl.step(&StepInput {
        t: f64::NAN,
        q: &[0.0; 7],
        stereo: None,
        hand: &[],
    });
    assert_eq!(out.q_cmd, before);
    assert_eq!(out.rejected.non_finite, 1);
    // Time going backwards is refused too; a short joint vector is survived.
    let out = ctl.step(&StepInput {
        t: 0.1,
        q: &[0.0; 7],
        stereo: None,
        hand: &[],
    });
    assert_eq!(out.q_cmd, before);
    let out = ctl.step(&StepInput {
        t: 0.7,
        q: &[0.0; 2],
        stereo: None,
        hand: &[],
    });
    assert!(out.q_cmd.iter().all(|v| v.is_finite()) && out.rejected.non_finite == 1);
}

#[test]
fn a_camera_missing_from_the_bundle_is_unavailable_not_fatal() {
    let rig = test_rig();
    let full = Bundle::nominal(&rig);
    let mut bundle = full.clone();
    bundle.cameras.retain(|c| c.name != "left_tip");
    let feeder = Throw::new(&rig, &full);
    let mut ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();
    let idx = ctl
        .hand_camera_names()
        .iter()
        .position(|n| n == "left_tip")
        .unwrap();
    assert!(!ctl.hand_camera_available(idx));
    let outs = run(&mut ctl, &rig, &feeder, 0.6, |_, _, _| {});
    let unknown: u32 = outs.iter().map(|o| o.rejected.unknown_camera).sum();
    let used: u32 = outs.iter().map(|o| o.cameras_used).sum();
    println!("left_tip missing: {unknown} of its frames rejected, {used} rows from the others");
    assert!(unknown > 0 && used > 0);
    // An external camera missing is an error naming it.
    let mut no_stereo = full.clone();
    no_stereo.cameras.retain(|c| c.name != "stereo_right");
    let e = CatchController::new(&rig, &no_stereo, ControllerConfig::default()).unwrap_err();
    assert!(e.to_string().contains("stereo_right"), "{e}");
    // Selecting a camera the rig does not have is a configuration error.
    let cfg = ControllerConfig {
        hand_cameras: Some(vec!["nose_cam".into()]),
        ..ControllerConfig::default()
    };
    assert!(matches!(
        CatchController::new(&rig, &full, cfg),
        Err(ControllerError::UnknownHandCamera { .. })
    ));
}

#[test]
fn a_ball_behind_the_cameras_gives_no_rows() {
    let rig = test_rig();
    let bundle = Bundle::nominal(&rig);
    let feeder = Throw::new(&rig, &bundle);
    // Keep catching long after the catch (no settle into waiting).
    let cfg = ControllerConfig {
        settle_s: 1.0,
        ..ControllerConfig::default()
    };
    let mut ctl = CatchController::new(&rig, &bundle, cfg).unwrap();
    // Long after the catch the estimate has fallen far below the palm,
    // behind every camera; report a centroid anyway.
    let outs = run(&mut ctl, &rig, &feeder, 1.0, |t, hand, _| {
        if t > 0.8 {
            hand.clear();
            for camera in 0..8 {
                hand.push(HandMeasurement {
                    camera,
                    t_img: t,
                    uv: [160.0, 100.0],
                });
            }
        }
    });
    let late = &outs[801..];
    let geo: u32 = late.iter().map(|o| o.rejected.geometry).sum();
    assert!(late.iter().all(|o| o.cameras_used == 0 && !o.corrected));
    assert!(geo >= 8 * 150, "{geo}");
}

#[test]
fn singular_arm_pose_keeps_the_step_bounded() {
    let rig = test_rig();
    let bundle = Bundle::nominal(&rig);
    let feeder = Throw::new(&rig, &bundle);
    let mut ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();
    // The stretched arm (all joints 0) is singular: check it.
    let q_sing = JointVec::zeros();
    let (_, j) = rig.arm.jacobian(&q_sing.as_slice()[..7]);
    let sv = j.svd(false, false).singular_values;
    let smallest = sv.iter().copied().fold(f64::INFINITY, f64::min);
    println!("singular pose: smallest singular value of J_tool {smallest:.2e}");
    assert!(smallest < 1e-9);
    // Claim the arm sits there while frames arrive.
    let outs = run(&mut ctl, &rig, &feeder, 0.6, |t, _, q| {
        if t > 0.3 {
            *q = q_sing;
        }
    });
    let late_used: u32 = outs[300..].iter().map(|o| o.cameras_used).sum();
    println!("singular pose: {late_used} camera rows used after 0.3 s");
    // Every command passed the invariant checks in `run`; the offset is
    // bounded by its limits.
    let lim = ControllerConfig::default().offset;
    assert!(ctl.offset().applied().amax() <= lim.max_total_rad + 1e-12);
}

#[test]
fn offset_is_held_through_a_vision_dropout() {
    let rig = test_rig();
    let bundle = Bundle::nominal(&rig);
    let feeder = Throw::new(&rig, &bundle);
    // Bias the hand-camera centroids so the servo has something to correct.
    let mut ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();

    let outs = run(&mut ctl, &rig, &feeder, 0.5, |t, hand, _| {
        for h in hand.iter_mut() {
            h.uv[0] += 6.0;
        }
        if (0.3..0.45).contains(&t) {
            hand.clear(); // dropout
        }
    });

    let corrected_late = outs[300..450].iter().any(|o| o.corrected);
    assert!(!corrected_late);
    assert!(ctl.offset().updates() > 3);
    // During the dropout the command is the plan plus a constant offset:
    // re-run the same throw and sample the offset. Held at once by eq.
    // (15)-(16); with the trend extrapolated (the default), held once the
    // extrapolation time after the last image (0.289 s) has passed.
    for (extrapolate_s, from) in [(0.0, 0.34), (0.03, 0.38)] {
        let mut cfg = ControllerConfig::default();
        cfg.offset.extrapolate_s = extrapolate_s;
        // Small per-image steps, so that the applied offset has caught up
        // with the measured one when the sampling starts.
        cfg.offset.max_step_rad = 0.05;
        let samples = dropout_offsets(&rig, &bundle, &feeder, cfg, from);
        let first = samples[0].0;
        assert!(first.amax() > 1e-4, "the bias produced no offset");
        for (off, diff) in &samples {
            assert!(
                (off - first).amax() < 1e-15,
                "offset moved during the dropout (extrapolate_s {extrapolate_s})"
            );
            assert!((diff - first).amax() < 1e-9, "command is not plan + offset");
        }
    }
}

/// The throw with a 6 px bias in every hand image until 0.3 s, then none:
/// the applied offset and the command minus the plan at each step after
/// `from` (to 0.45 s).
fn dropout_offsets(
    rig: &Rig,
    bundle: &Bundle,
    feeder: &Throw,
    cfg: ControllerConfig,
    from: f64,
) -> Vec<(JointVec, JointVec)> {
    let mut ctl = CatchController::new(rig, bundle, cfg).unwrap();
    let mut q = Throw::ready(rig);
    let mut hand = Vec::new();
    let mut samples = Vec::new();
    for k in 0..=450 {
        let t = k as f64 * 1e-3;
        hand.clear();
        if k % 17 == 0 && t < 0.3 {
            let wt = rig.arm.forward(&q.as_slice()[..7]);
            feeder.hand(t, &wt, &mut hand);
            for h in hand.iter_mut() {
                h.uv[0] += 6.0;
            }
        }
        let stereo = if k % 2 == 0 { feeder.stereo(t) } else { None };
        let out = ctl.step(&StepInput {
            t,
            q: &q.as_slice()[..7],
            stereo,
            hand: &hand,
        });
        q = out.q_cmd;
        if t > from {
            samples.push((*ctl.offset().applied(), out.q_cmd - ctl.plan_at(t).q));
        }
    }
    samples
}
