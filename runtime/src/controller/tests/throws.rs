//! Throws and plans: a second throw after the first, refused plans with
//! their reasons, and the bundle's joint offsets.

use super::*;
use crate::controller::catch_planner::CatchPoint;

/// The test throw re-aimed through `aim` at [`Throw::T_AIM`].
fn throw_to(rig: &Rig, bundle: &Bundle, aim: Vec3) -> Throw {
    let mut th = Throw::new(rig, bundle);
    let tf = Throw::T_AIM;
    th.v0 = (aim - th.p0 - th.model.gravity * (0.5 * tf * tf)) / tf;
    th
}

/// One stream of stereo and hand frames, from throws each starting at its
/// own time and seen until it stops; joint readings in encoder space, the
/// world's tool pose with the true joint offsets.
struct Stream<'a> {
    throws: Vec<(f64, f64, &'a Throw)>,
    /// The arm's encoder reading at the start.
    start: JointVec,
    true_offsets: JointVec,
}

impl Stream<'_> {
    fn at(&self, t: f64) -> Option<(f64, &Throw)> {
        self.throws
            .iter()
            .find(|(t0, t1, _)| (*t0..*t1).contains(&t))
            .map(|(t0, _, th)| (t - t0, *th))
    }

    /// Runs `steps` ms from `start` with the arm following the
    /// command exactly; checks every command; returns the outputs and the
    /// catch point of each first plan (tracking -> catching).
    fn run(
        &self,
        ctl: &mut CatchController,
        rig: &Rig,
        steps: usize,
    ) -> (Vec<StepOutput>, Vec<CatchPoint>) {
        let n = rig.arm.dof();
        let mut q = self.start;
        let mut prev = q;
        let (mut outs, mut plans, mut hand) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..=steps {
            let t = k as f64 * 1e-3;
            let mut stereo = None;
            hand.clear();
            if let Some((s, th)) = self.at(t) {
                if k % 2 == 0 {
                    stereo = th.stereo(s).map(|m| StereoMeasurement { t_img: t, ..m });
                }
                if k % 17 == 0 {
                    let wt = rig.arm.forward(&(q + self.true_offsets).as_slice()[..n]);
                    th.hand(s, &wt, &mut hand);
                    hand.iter_mut().for_each(|h| h.t_img = t);
                }
            }
            let before = ctl.phase();
            let out = ctl.step(&StepInput {
                t,
                q: &q.as_slice()[..n],
                stereo,
                hand: &hand,
            });
            check_command(ctl, &out, &prev, if k == 0 { 0.0 } else { 1e-3 }, rig);
            if before == Phase::Tracking && out.phase == Phase::Catching {
                plans.extend(ctl.catch_point().copied());
            }
            prev = out.q_cmd;
            q = out.q_cmd;
            outs.push(out);
        }
        (outs, plans)
    }
}

/// The hand's distance from the ball of `th` at its time `s`, with the
/// arm at `q_enc` and the world's joint offsets `off`.
fn miss_m(rig: &Rig, q_enc: &JointVec, off: &JointVec, th: &Throw, s: f64) -> f64 {
    let q = q_enc + off;
    let pose = rig.arm.forward(&q.as_slice()[..rig.arm.dof()]);
    (pose.translation.vector - th.ball(s)).norm()
}

#[test]
fn later_throws_are_caught_after_the_first() {
    let rig = test_rig();
    let bundle = Bundle::nominal(&rig);
    let first = Throw::new(&rig, &bundle);
    let blip = Throw::new(&rig, &bundle);
    let second = throw_to(&rig, &bundle, Vec3::new(0.45, 0.06, 0.47));
    let third = throw_to(&rig, &bundle, Vec3::new(0.5, -0.05, 0.52));
    // Throw 1 seen until just after its catch (0.5 s); a ball glimpsed for
    // 40 ms at 0.9 s (tracked, never converged, gone: given up 0.5 s after
    // its last frame); throw 2 at 1.6 s; another glimpse at 2.5 s and,
    // 0.16 s after it, throw 3 (contradicting the filter: given up 0.1 s
    // after the glimpse's last frame accepted, once throw 3's are refused).
    let stream = Stream {
        throws: vec![
            (0.0, 0.52, &first),
            (0.9, 0.94, &blip),
            (1.6, 2.12, &second),
            (2.5, 2.54, &blip),
            (2.7, 3.22, &third),
        ],
        start: Throw::ready(&rig),
        true_offsets: JointVec::zeros(),
    };
    let mut ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();
    // Every command was checked against the velocity limit in `run`.
    let (outs, plans) = stream.run(&mut ctl, &rig, 3300);
    let changes: Vec<(f64, Phase)> = outs
        .windows(2)
        .enumerate()
        .filter(|(_, w)| w[0].phase != w[1].phase)
        .map(|(k, w)| ((k + 1) as f64 * 1e-3, w[1].phase))
        .collect();
    println!("phase changes (s, phase): {changes:?}");
    use Phase::*;
    // The first frame starts tracking at once (step 0).
    let seq: Vec<Phase> = std::iter::once(outs[0].phase)
        .chain(changes.iter().map(|c| c.1))
        .collect();
    let cycle = [Waiting, Tracking, Catching];
    let want: Vec<Phase> = [Tracking, Catching]
        .into_iter()
        .chain([Waiting, Tracking])
        .chain(cycle)
        .chain([Waiting, Tracking])
        .chain(cycle)
        .collect();
    assert_eq!(seq, want, "{changes:?}");
    let at = |i: usize| changes[i].0;
    // Waiting again 0.3 s (settle_s) after the first catch; the glimpse
    // given up 0.5 s after its last frame; the second glimpse at the first
    // frame of throw 3 (0.16 s > 0.1 s after its last accepted frame), and
    // throw 3 tracked from the next frame on.
    assert!((0.79..0.81).contains(&at(1)), "{changes:?}");
    assert!((1.43..1.45).contains(&at(3)), "{changes:?}");
    assert!((2.7..2.702).contains(&at(8)), "{changes:?}");
    assert!((2.7..2.71).contains(&at(9)), "{changes:?}");
    // Each throw planned once tracked, and the hand meets each ball.
    assert_eq!(plans.len(), 3);
    let thrown = [(0.0, &first), (1.6, &second), (2.7, &third)];
    for (cp, (t0, th)) in plans.iter().zip(thrown) {
        // On this throw's flight (exact data), within its time.
        assert!((cp.p - th.ball(cp.t - t0)).norm() < 2e-3, "{cp:?}");
        assert!(cp.t > t0 + 0.3 && cp.t < t0 + 0.6, "{}", cp.t);
        let q = outs[(cp.t * 1e3).round() as usize].q_cmd;
        let miss = miss_m(&rig, &q, &JointVec::zeros(), th, cp.t - t0);
        println!(
            "throw at {t0:.1} s: caught at {:.3} s, hand {:.2} mm from the ball",
            cp.t,
            miss * 1e3
        );
        assert!(miss < 5e-3, "{miss}");
    }
}

/// Runs one throw (seen from 0 to 0.6 s) from `start` for `steps` ms.
fn one_throw(
    rig: &Rig,
    th: &Throw,
    cfg: ControllerConfig,
    start: JointVec,
    steps: usize,
) -> (CatchController, Vec<StepOutput>) {
    let bundle = Bundle::nominal(rig);
    let mut ctl = CatchController::new(rig, &bundle, cfg).unwrap();
    let stream = Stream {
        throws: vec![(0.0, 0.6, th)],
        start,
        true_offsets: JointVec::zeros(),
    };
    let (outs, _) = stream.run(&mut ctl, rig, steps);
    (ctl, outs)
}

#[test]
fn refused_plans_keep_their_reason_and_the_arm_still() {
    let rig = test_rig();
    let bundle = Bundle::nominal(&rig);
    let ready = Throw::ready(&rig);
    let still = |outs: &[StepOutput]| outs.iter().all(|o| o.q_cmd == outs[0].q_cmd);
    // A ball that passes 0.6 m beside the catch region: no catch point.
    let wide = throw_to(&rig, &bundle, Vec3::new(0.47, 0.6, 0.5));
    let (ctl, outs) = one_throw(&rig, &wide, ControllerConfig::default(), ready, 200);
    println!("wide throw: {:?}", ctl.last_plan_failure());
    assert_eq!(ctl.last_plan_failure(), Some(PlanFailure::NoCatchPoint));
    assert_eq!(ctl.phase(), Phase::Tracking);
    assert!(ctl.catch_point().is_none() && still(&outs));
    // Too soon: 0.45 s needed, 0.36 s left at convergence.
    let th = Throw::new(&rig, &bundle);
    let cfg = ControllerConfig {
        min_time_to_catch_s: 0.45,
        ..ControllerConfig::default()
    };
    let (ctl, outs) = one_throw(&rig, &th, cfg, ready, 200);
    let f = ctl.last_plan_failure();
    println!("too soon: {f:?}");
    match f {
        Some(PlanFailure::TooLate {
            time_to_catch_s,
            min_s,
        }) => assert!((0.29..0.31).contains(&time_to_catch_s) && min_s == 0.45),
        other => panic!("{other:?}"),
    }
    assert!(still(&outs));
    // From the home pose the catch pose is too far for 0.36 s.
    let home = JointVec::from_fn(|i, _| rig.home_joints.get(i).copied().unwrap_or(0.0));
    let (ctl, outs) = one_throw(&rig, &th, ControllerConfig::default(), home, 200);
    let f = ctl.last_plan_failure();
    println!("from home: {f:?}");
    match f {
        Some(PlanFailure::TooFast {
            joint,
            peak_rad_s,
            limit_rad_s,
        }) => assert!(peak_rad_s > limit_rad_s && limit_rad_s == rig.arm.velocity_limits()[joint]),
        other => panic!("{other:?}"),
    }
    assert!(still(&outs));
    // 0.05 rad off the ready pose with a 0.5 rad/s^2 acceleration limit.
    let mut near = ready;
    near[0] += 0.05;
    let cfg = ControllerConfig {
        max_joint_accel_rad_s2: 0.5,
        ..ControllerConfig::default()
    };
    let (ctl, outs) = one_throw(&rig, &th, cfg, near, 200);
    let f = ctl.last_plan_failure();
    println!("gentle arm: {f:?}");
    match f {
        Some(PlanFailure::TooHard {
            joint: 0,
            peak_rad_s2,
            limit_rad_s2,
        }) => assert!(peak_rad_s2 > 0.5 && limit_rad_s2 == 0.5),
        other => panic!("{other:?}"),
    }
    assert!(still(&outs));
    // The same with the default limit plans (and clears the failure).
    let (ctl, _) = one_throw(&rig, &th, ControllerConfig::default(), near, 200);
    assert!(ctl.catch_point().is_some() && ctl.last_plan_failure().is_none());
}

#[test]
fn a_catch_region_out_of_reach_fails_the_ik() {
    let mut rig = test_rig();
    // The throw crosses x = 1.1 m (z about 0.94 m) at t = 0.21 s, ~0.9 m
    // from the shoulder: beyond the arm's reach.
    rig.catch_region = Some(crate::rig::CatchRegion {
        min_m: [0.95, -0.2, 0.8],
        max_m: [1.25, 0.2, 1.1],
    });
    let bundle = Bundle::nominal(&rig);
    let th = Throw::new(&rig, &bundle);
    let cfg = ControllerConfig {
        min_time_to_catch_s: 0.0,
        ..ControllerConfig::default()
    };
    let (ctl, outs) = one_throw(&rig, &th, cfg, Throw::ready(&rig), 180);
    let f = ctl.last_plan_failure();
    println!("out of reach: {f:?}");
    match f {
        Some(PlanFailure::IkFailed {
            position_error_m, ..
        }) => assert!(position_error_m > 0.1, "{position_error_m}"),
        other => panic!("{other:?}"),
    }
    assert!(outs.iter().all(|o| o.phase != Phase::Catching));
}

#[test]
fn bundle_joint_offsets_are_applied() {
    let rig = test_rig();
    let n = rig.arm.dof();
    let offsets = vec![0.01, -0.02, 0.015, 0.01, -0.01, 0.02, -0.015];
    let mut bundle = Bundle::nominal(&rig);
    bundle.joint_offsets = Some(offsets.clone());
    let off = joint_vec(&offsets, 0.0);
    let cfg = ControllerConfig {
        servo: false,
        ..ControllerConfig::default()
    };
    let ctl = CatchController::new(&rig, &bundle, cfg.clone()).unwrap();
    assert_eq!(*ctl.joint_offsets(), off);
    // The model's tool pose for encoder readings: q_model = q_enc + offset.
    let q_enc = Throw::ready(&rig);
    let pose = ctl.world_from_tool(&q_enc.as_slice()[..n]);
    let want = rig.arm.forward(&(q_enc + off).as_slice()[..n]);
    let plain = rig.arm.forward(&q_enc.as_slice()[..n]);
    let d = (pose.translation.vector - want.translation.vector).norm();
    assert!(
        d < 1e-12 && pose.rotation.angle_to(&want.rotation) < 1e-12,
        "{d}"
    );
    assert!((plain.translation.vector - want.translation.vector).norm() > 5e-3);
    // A world whose joints are off by the offsets, no servo: the controller
    // with them puts the hand on the ball, the one without misses.
    let th = Throw::new(&rig, &bundle);
    let mut misses = Vec::new();
    for with in [true, false] {
        let mut b = bundle.clone();
        if !with {
            b.joint_offsets = None;
        }
        let mut ctl = CatchController::new(&rig, &b, cfg.clone()).unwrap();
        let stream = Stream {
            throws: vec![(0.0, 0.6, &th)],
            start: Throw::ready(&rig) - off,
            true_offsets: off,
        };
        let (outs, plans) = stream.run(&mut ctl, &rig, 520);
        let cp = plans[0];
        let q = outs[(cp.t * 1e3).round() as usize].q_cmd;
        misses.push(miss_m(&rig, &q, &off, &th, cp.t));
    }
    println!(
        "joint offsets: hand {:.2} mm from the ball with them, {:.1} mm without",
        misses[0] * 1e3,
        misses[1] * 1e3
    );
    assert!(misses[0] < 1e-3 && misses[1] > 10.0 * misses[0].max(1e-4));
    // Offsets that do not fit the arm are refused.
    bundle.joint_offsets = Some(vec![0.0; n - 1]);
    let e = CatchController::new(&rig, &bundle, cfg.clone()).unwrap_err();
    assert!(matches!(e, ControllerError::JointOffsets { .. }), "{e}");
    bundle.joint_offsets = Some(vec![f64::NAN; n]);
    let e = CatchController::new(&rig, &bundle, cfg).unwrap_err();
    assert!(e.to_string().contains("joint_offsets"), "{e}");
}
