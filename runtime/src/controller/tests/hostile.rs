//! The hostile-input property test: 100,000 seeded steps of throws mixed
//! with garbage (times, joints, stereo and hand frames), checking the
//! command invariants of [`CatchController::step`] after every one.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

/// A number from a hostile menu: NaN, infinities, huge, out of any range,
/// or plausible in `[lo, hi]`.
fn hostile_f64(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    match rng.random_range(0..8) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => {
            (if rng.random_bool(0.5) { 1.0 } else { -1.0 })
                * 10f64.powf(rng.random_range(3.0..300.0))
        }
        4 => rng.random_range(-20.0..20.0),
        _ => rng.random_range(lo..hi),
    }
}

/// The next clock value: mostly 1 ms on, sometimes non-finite, backwards,
/// repeated, or a jump (up to 10^9 s).
fn next_time(rng: &mut ChaCha8Rng, t: f64) -> f64 {
    match rng.random_range(0..1000) {
        0..=4 => f64::NAN,
        5..=7 => f64::INFINITY,
        8..=9 => f64::NEG_INFINITY,
        10..=19 => t - rng.random_range(1e-6..2.0),
        20..=29 => t,
        30 => t + 10f64.powf(rng.random_range(-2.0..9.0)),
        _ => t + 1e-3,
    }
}

/// The joint reading: the command (the arm follows), or garbage: hostile
/// entries, out-of-limit values, a short vector.
fn joint_reading(rng: &mut ChaCha8Rng, cmd: &JointVec, n: usize, out: &mut Vec<f64>) {
    out.clear();
    out.extend_from_slice(&cmd.as_slice()[..n]);
    match rng.random_range(0..100) {
        0..=2 => out
            .iter_mut()
            .for_each(|v| *v = hostile_f64(rng, -3.0, 3.0)),
        3 => {
            let k = rng.random_range(0..n);
            out[k] = hostile_f64(rng, -3.0, 3.0);
        }
        4 => out.truncate(rng.random_range(0..n)),
        _ => {}
    }
}

/// A stereo frame of the throw (restarting every 1.5 s), or garbage.
fn stereo_frame(rng: &mut ChaCha8Rng, th: &Throw, t: f64) -> Option<StereoMeasurement> {
    let t = if t.is_finite() { t } else { 0.0 };
    let s = t.rem_euclid(1.5);
    match rng.random_range(0..100) {
        0..=3 => Some(StereoMeasurement {
            t_img: match rng.random_range(0..4) {
                0 => t - rng.random_range(0.0..1.0),
                1 => t + rng.random_range(0.0..1.0),
                _ => hostile_f64(rng, t - 0.01, t + 1e-9),
            },
            uv_left: [hostile_f64(rng, 0.0, 512.0), hostile_f64(rng, 0.0, 512.0)],
            uv_right: [hostile_f64(rng, 0.0, 512.0), hostile_f64(rng, 0.0, 512.0)],
        }),
        4..=40 => None,
        _ => th.stereo(s).map(|m| StereoMeasurement { t_img: t, ..m }),
    }
}

/// The throw's hand frames at 60 Hz with the tool at `world_from_tool`,
/// plus garbage: unknown cameras, hostile pixels and stamps.
fn hand_frames(
    rng: &mut ChaCha8Rng,
    th: &Throw,
    t: f64,
    world_from_tool: &Iso3,
    out: &mut Vec<HandMeasurement>,
) {
    out.clear();
    let t = if t.is_finite() { t } else { 0.0 };
    let s = t.rem_euclid(1.5);
    if rng.random_range(0..17) == 0 {
        th.hand(s, world_from_tool, out);
        out.iter_mut().for_each(|h| h.t_img = t);
    }
    if rng.random_range(0..10) == 0 {
        for _ in 0..rng.random_range(1..6) {
            out.push(HandMeasurement {
                camera: match rng.random_range(0..4) {
                    0 => usize::MAX,
                    1 => rng.random_range(8..1000),
                    _ => rng.random_range(0..8),
                },
                t_img: match rng.random_range(0..3) {
                    0 => t - rng.random_range(0.0..1.0),
                    1 => t + rng.random_range(0.0..1.0),
                    _ => hostile_f64(rng, t - 0.05, t + 1e-9),
                },
                uv: [hostile_f64(rng, 0.0, 320.0), hostile_f64(rng, 0.0, 200.0)],
            });
        }
    }
}

/// The invariants of one output: finite, within the (encoder-space) limits,
/// unused joints 0, the velocity feed-forward within the limits, and a
/// move of at most `vmax * dt` from the previous command (`None`: none
/// yet); a refused step (`dt = None`) repeats the previous command.
fn check(
    rig: &Rig,
    ctl: &CatchController,
    out: &StepOutput,
    prev: Option<&JointVec>,
    dt: Option<f64>,
) {
    let n = rig.arm.dof();
    for i in 0..MAX_DOF {
        let (q, qd) = (out.q_cmd[i], out.qd_cmd[i]);
        assert!(q.is_finite() && qd.is_finite(), "joint {i}: {q} {qd}");
        if i >= n {
            assert!(q == 0.0 && qd == 0.0);
            continue;
        }
        let off = ctl.joint_offsets()[i];
        let (lo, hi) = (
            rig.arm.lower_limits()[i] - off,
            rig.arm.upper_limits()[i] - off,
        );
        assert!(q >= lo && q <= hi, "joint {i}: {q} outside [{lo}, {hi}]");
        let v = rig.arm.velocity_limits()[i];
        assert!(qd.abs() <= v, "joint {i}: qd {qd}");
        if let Some(p) = prev {
            match dt {
                Some(dt) => assert!((q - p[i]).abs() <= v * dt + 1e-9, "joint {i} jumped"),
                None => assert_eq!(q, p[i], "a refused step moved joint {i}"),
            }
        }
    }
    assert_eq!(out.q_cmd, *ctl.last_command());
}

#[test]
fn hostile_inputs_keep_the_command_finite_bounded_and_smooth() {
    let rig = test_rig();
    let n = rig.arm.dof();
    let nominal = Bundle::nominal(&rig);
    let mut offset_bundle = nominal.clone();
    offset_bundle.joint_offsets = Some(vec![0.02, -0.01, 0.015, -0.02, 0.01, 0.005, -0.01]);
    let th = Throw::new(&rig, &nominal);
    let mut rng = ChaCha8Rng::seed_from_u64(0x7a6761);
    let (mut q, mut hand) = (Vec::with_capacity(8), Vec::with_capacity(16));
    let (mut steps, mut plans, mut used, mut refused) = (0u32, 0u32, 0u32, 0u32);
    for episode in 0..50 {
        let bundle = if episode % 2 == 0 {
            &nominal
        } else {
            &offset_bundle
        };
        let cfg = ControllerConfig {
            freeze_filter_after_convergence: episode % 4 >= 2,
            ..ControllerConfig::default()
        };
        let mut ctl = CatchController::new(&rig, bundle, cfg).unwrap();
        let mut cmd = Throw::ready(&rig) - ctl.joint_offsets();
        let (mut t, mut t_last, mut prev) = (0.0, None::<f64>, None::<JointVec>);
        for _ in 0..2000 {
            let t_in = next_time(&mut rng, t);
            joint_reading(&mut rng, &cmd, n, &mut q);
            let stereo = stereo_frame(&mut rng, &th, t_in);
            let world_from_tool = ctl.world_from_tool(&cmd.as_slice()[..n]);
            hand_frames(&mut rng, &th, t_in, &world_from_tool, &mut hand);
            let before = ctl.phase();
            let out = ctl.step(&StepInput {
                t: t_in,
                q: &q,
                stereo,
                hand: &hand,
            });
            let accepted = t_in.is_finite() && t_last.is_none_or(|tl| t_in >= tl);
            let dt = accepted.then(|| t_last.map_or(0.0, |tl| t_in - tl));
            check(&rig, &ctl, &out, prev.as_ref(), dt);
            if accepted {
                (t, t_last, prev) = (t_in, Some(t_in), Some(out.q_cmd));
            } else {
                refused += 1;
            }
            plans += u32::from(before != Phase::Catching && out.phase == Phase::Catching);
            used += out.cameras_used;
            cmd = out.q_cmd;
            steps += 1;
        }
    }
    println!("hostile: {steps} steps, {refused} refused, {plans} plans, {used} camera rows");
    assert!(steps >= 100_000);
    // The garbage did not stop the controller from working.
    assert!(plans >= 20 && used >= 1000, "{plans} plans, {used} rows");
}
