//! Hostile use through the ABI: every wrong call gets a status and a
//! message, never a crash; a fuzz of 100,000 random input structs keeps
//! every output finite and inside the joint limits.

mod common;

use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};

use rand::{Rng, SeedableRng};
use tagan_capi::*;

fn c(s: &str) -> CString {
    CString::new(s).unwrap()
}

fn last_error() -> String {
    // SAFETY: the library returns a valid NUL-terminated string.
    unsafe { CStr::from_ptr(tagan_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn message(h: *const TaganController) -> String {
    // SAFETY: as above.
    unsafe { CStr::from_ptr(tagan_message(h)) }
        .to_string_lossy()
        .into_owned()
}

/// A handle on the bundled rig and its shipped calibration.
fn handle() -> *mut TaganController {
    let (rig_dir, bundle, ..) = common::rig_and_bundles();
    let (r, b) = (c(rig_dir.to_str().unwrap()), c(bundle.to_str().unwrap()));
    let mut h = null_mut();
    // SAFETY: valid strings and out pointer.
    let s = unsafe { tagan_create(r.as_ptr(), b.as_ptr(), null(), &mut h) };
    assert_eq!(s, TaganStatus::Ok, "{}", last_error());
    h
}

fn input(t: f64, q: &[f64]) -> TaganStepInput {
    TaganStepInput {
        t,
        q: q.as_ptr(),
        n_q: q.len(),
        stereo: null(),
        hand: null(),
        n_hand: 0,
    }
}

#[test]
fn wrong_creates_name_what_is_wrong() {
    let (rig_dir, bundle, ..) = common::rig_and_bundles();
    let (r, b) = (c(rig_dir.to_str().unwrap()), c(bundle.to_str().unwrap()));
    let mut h = null_mut();
    // NULL strings and out.
    // SAFETY: NULLs are allowed by the contract.
    unsafe {
        assert_eq!(
            tagan_create(null(), b.as_ptr(), null(), &mut h),
            TaganStatus::NullPointer
        );
        assert!(
            h.is_null() && last_error().contains("rig_dir"),
            "{}",
            last_error()
        );
        assert_eq!(
            tagan_create(r.as_ptr(), b.as_ptr(), null(), null_mut()),
            TaganStatus::NullPointer
        );
    }
    // A missing bundle file: named.
    let missing = c("/nonexistent/bundle.yaml");
    // SAFETY: valid strings.
    let s = unsafe { tagan_create(r.as_ptr(), missing.as_ptr(), null(), &mut h) };
    assert_eq!(s, TaganStatus::LoadFailed);
    assert!(
        h.is_null() && last_error().contains("/nonexistent/bundle.yaml"),
        "{}",
        last_error()
    );
    // A bundle of another rig.
    let franka = c(common::root().join("rigs/franka-panda").to_str().unwrap());
    // SAFETY: valid strings.
    let s = unsafe { tagan_create(franka.as_ptr(), b.as_ptr(), null(), &mut h) };
    assert_eq!(s, TaganStatus::LoadFailed);
    println!("a bundle of another rig: {}", last_error());
    assert!(
        h.is_null() && last_error().contains("rig"),
        "{}",
        last_error()
    );
    // Not UTF-8.
    let bad = CString::new(vec![0xff, 0xfe]).unwrap();
    // SAFETY: valid NUL-terminated bytes.
    let s = unsafe { tagan_create(bad.as_ptr(), b.as_ptr(), null(), &mut h) };
    assert_eq!(s, TaganStatus::NotUtf8);
    // A controller file with a value out of range, from strings.
    let rig_yaml = std::fs::read_to_string(rig_dir.join("rig.yaml")).unwrap();
    let urdf = std::fs::read_to_string(rig_dir.join("chiba_mvhand.urdf")).unwrap();
    let bundle_yaml = std::fs::read_to_string(&bundle).unwrap();
    let (ry, u, by) = (c(&rig_yaml), c(&urdf), c(&bundle_yaml));
    let bad_cfg = c("preset: paper\nface_ball: 7\n");
    // SAFETY: valid strings.
    let s = unsafe {
        tagan_create_from_strings(
            ry.as_ptr(),
            u.as_ptr(),
            by.as_ptr(),
            bad_cfg.as_ptr(),
            &mut h,
        )
    };
    assert_eq!(s, TaganStatus::LoadFailed);
    println!("a bad controller file: {}", last_error());
    assert!(last_error().contains("controller.yaml"), "{}", last_error());
    // And the same texts without it make a controller equal to the folder's.
    // SAFETY: valid strings.
    let s =
        unsafe { tagan_create_from_strings(ry.as_ptr(), u.as_ptr(), by.as_ptr(), null(), &mut h) };
    assert_eq!(s, TaganStatus::Ok, "{}", last_error());
    // SAFETY: live handle.
    unsafe {
        assert_eq!(tagan_dof(h), 7);
        assert_eq!(tagan_hand_camera_count(h), 8);
        let name = CStr::from_ptr(tagan_hand_camera_name(h, 0))
            .to_str()
            .unwrap();
        assert_eq!(name, "thumb_tip");
        assert!(tagan_hand_camera_name(h, 8).is_null());
        tagan_free(h);
        tagan_free(null_mut());
    }
}

#[test]
fn wrong_steps_get_a_status_and_a_message_and_the_handle_goes_on() {
    let h = handle();
    let q = [0.0; 7];
    let mut out = std::mem::MaybeUninit::<TaganStepOutput>::zeroed();
    // SAFETY: every pointer is valid or NULL as the test intends.
    unsafe {
        assert_eq!(
            tagan_step(null_mut(), &input(0.0, &q), out.as_mut_ptr()),
            TaganStatus::NullPointer
        );
        assert_eq!(
            tagan_step(h, null(), out.as_mut_ptr()),
            TaganStatus::NullPointer
        );
        assert_eq!(
            tagan_step(h, &input(0.0, &q), null_mut()),
            TaganStatus::NullPointer
        );
        // A wrong joint count.
        assert_eq!(
            tagan_step(h, &input(0.0, &q[..6]), out.as_mut_ptr()),
            TaganStatus::InvalidArgument
        );
        assert!(message(h).contains("n_q is 6"), "{}", message(h));
        // NULL q.
        let mut i = input(0.0, &q);
        i.q = null();
        assert_eq!(
            tagan_step(h, &i, out.as_mut_ptr()),
            TaganStatus::NullPointer
        );
        // Too many hand rows, and rows claimed with NULL.
        let mut i = input(0.0, &q);
        i.n_hand = TAGAN_MAX_HAND_ROWS + 1;
        let rows = vec![
            TaganHand {
                camera: 0,
                t_img: 0.0,
                uv: [0.0; 2]
            };
            TAGAN_MAX_HAND_ROWS + 1
        ];
        i.hand = rows.as_ptr();
        assert_eq!(
            tagan_step(h, &i, out.as_mut_ptr()),
            TaganStatus::InvalidArgument
        );
        i.hand = null();
        i.n_hand = 3;
        assert_eq!(
            tagan_step(h, &i, out.as_mut_ptr()),
            TaganStatus::NullPointer
        );
        // A NaN joint and an infinite time: refused, the output still valid.
        let nan = [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(
            tagan_step(h, &input(0.0, &nan), out.as_mut_ptr()),
            TaganStatus::InputsRejected
        );
        assert!(message(h).contains("1 non-finite"), "{}", message(h));
        let o = out.assume_init();
        assert!(o.q_cmd.iter().all(|v| v.is_finite()) && o.dof == 7);
        assert_eq!(
            tagan_step(h, &input(f64::INFINITY, &q), out.as_mut_ptr()),
            TaganStatus::InputsRejected
        );
        // An unknown camera index.
        let mut i = input(0.001, &q);
        let row = [TaganHand {
            camera: 1000,
            t_img: 0.0,
            uv: [1.0, 1.0],
        }];
        i.hand = row.as_ptr();
        i.n_hand = 1;
        assert_eq!(
            tagan_step(h, &i, out.as_mut_ptr()),
            TaganStatus::InputsRejected
        );
        assert!(message(h).contains("1 unknown camera"), "{}", message(h));
        assert_eq!(out.assume_init().rejected.unknown_camera, 1);
        // And a clean step is Ok with an empty message.
        assert_eq!(
            tagan_step(h, &input(0.002, &q), out.as_mut_ptr()),
            TaganStatus::Ok
        );
        assert_eq!(message(h), "");
        assert_eq!(tagan_reset(h), TaganStatus::Ok);
        assert_eq!(
            tagan_step(h, &input(0.0, &q), out.as_mut_ptr()),
            TaganStatus::Ok
        );
        tagan_free(h);
    }
}

#[test]
fn centroids_refuse_bad_buffers_naming_why() {
    let img = vec![0u8; 64 * 48];
    let image = |data: &[u8], len: usize| TaganImage {
        data: data.as_ptr(),
        len,
        width: 64,
        height: 48,
    };
    let roi = TaganRoi {
        x0: 0,
        y0: 0,
        w: 64,
        h: 48,
    };
    let mut out = TaganCentroid::default();
    // SAFETY: pointers valid or NULL as intended.
    unsafe {
        let no_data = TaganImage {
            data: null(),
            len: 0,
            width: 64,
            height: 48,
        };
        assert_eq!(
            tagan_centroid_gray(&no_data, &roi, 100, 1, &mut out),
            TaganStatus::NullPointer
        );
        assert_eq!(
            tagan_centroid_gray(null(), &roi, 100, 1, &mut out),
            TaganStatus::NullPointer
        );
        assert_eq!(
            tagan_centroid_gray(&image(&img, 100), &roi, 100, 1, &mut out),
            TaganStatus::InvalidArgument
        );
        assert!(last_error().contains("100 bytes"), "{}", last_error());
        assert_eq!(
            tagan_centroid_gray(&image(&img, img.len()), &roi, 100, 1, &mut out),
            TaganStatus::InvalidArgument
        );
        assert!(last_error().contains("no ball"), "{}", last_error());
        let mut lit = img.clone();
        for y in 20..24 {
            for x in 30..34 {
                lit[y * 64 + x] = 200;
            }
        }
        let lit_img = image(&lit, lit.len());
        assert_eq!(
            tagan_centroid_gray(&lit_img, &roi, 100, 4, &mut out),
            TaganStatus::Ok
        );
        assert!(
            (out.uv[0] - 31.5).abs() < 1e-9 && (out.uv[1] - 21.5).abs() < 1e-9,
            "{:?}",
            out.uv
        );
        assert_eq!(
            tagan_centroid_bayer(&lit_img, &roi, 400, 1, &mut out),
            TaganStatus::Ok
        );
        assert!(
            (out.uv[0] - 31.5).abs() < 0.6 && (out.uv[1] - 21.5).abs() < 0.6,
            "{:?}",
            out.uv
        );
    }
}

/// A number drawn from `r`, or one time in four NaN, an infinity or a
/// huge value.
fn wild(rng: &mut rand_chacha::ChaCha8Rng, r: std::ops::Range<f64>) -> f64 {
    match rng.random_range(0..20) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => 1e300,
        4 => -1e300,
        _ => rng.random_range(r),
    }
}

/// 100,000 steps: the recorded throw (stereo, hand rows, the arm
/// following the command) replayed over and over, a reset between throws,
/// with three steps in ten corrupted at random (times backwards, NaN,
/// infinite or huge; joints far out of range or non-finite; random
/// centroids; cameras out of range; random extra rows): every step returns
/// Ok or InputsRejected and its command is finite and inside the joint
/// limits, through the servo phase too.
#[test]
fn a_fuzz_of_random_inputs_keeps_the_command_finite_and_in_limits() {
    let (_, _, rig, bundle, truth) = common::rig_and_bundles();
    let ticks = common::record(&rig, &bundle, &truth);
    let (lo, hi) = (
        rig.arm.lower_limits().to_vec(),
        rig.arm.upper_limits().to_vec(),
    );
    let h = handle();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(26);
    let (mut rejected, mut catching, mut throw) = (0usize, 0usize, 0.0);
    let mut q = vec![0.0; 7];
    let mut out = std::mem::MaybeUninit::<TaganStepOutput>::zeroed();
    for k in 0..100_000 {
        let tick = &ticks[k % ticks.len()];
        if k % ticks.len() == 0 {
            // SAFETY: live handle.
            assert_eq!(unsafe { tagan_reset(h) }, TaganStatus::Ok);
            throw += 1.0;
            q.copy_from_slice(&tick.q);
        }
        let corrupt = rng.random_bool(0.3);
        let mut t = tick.t;
        let mut q_in = q.clone();
        let common::CInputs {
            mut stereo,
            mut hand,
        } = common::CInputs::of(tick);
        if corrupt {
            match rng.random_range(0..5) {
                0 => t = wild(&mut rng, t - 0.01..t + 0.01),
                1 => {
                    let i = rng.random_range(0..7);
                    q_in[i] = wild(&mut rng, lo[i] - 3.0..hi[i] + 3.0);
                }
                2 => {
                    stereo = Some(TaganStereo {
                        t_img: wild(&mut rng, t - 0.05..t + 0.01),
                        uv_left: [wild(&mut rng, -100.0..600.0), wild(&mut rng, -100.0..600.0)],
                        uv_right: [wild(&mut rng, -100.0..600.0), wild(&mut rng, -100.0..600.0)],
                    })
                }
                3 => {
                    for _ in 0..rng.random_range(1..6) {
                        hand.push(TaganHand {
                            camera: rng.random_range(0..12),
                            t_img: wild(&mut rng, t - 0.05..t + 0.01),
                            uv: [wild(&mut rng, -50.0..400.0), wild(&mut rng, -50.0..300.0)],
                        });
                    }
                }
                _ => {
                    for r in &mut hand {
                        r.uv[rng.random_range(0..2)] = wild(&mut rng, -50.0..400.0);
                    }
                }
            }
        }
        let c = common::CInputs { stereo, hand };
        let input = c.input(t, &q_in);
        // SAFETY: valid pointers with these counts.
        let s = unsafe { tagan_step(h, &input, out.as_mut_ptr()) };
        assert!(
            matches!(s, TaganStatus::Ok | TaganStatus::InputsRejected),
            "step {k}: {s:?} {}",
            message(h)
        );
        rejected += (s == TaganStatus::InputsRejected) as usize;
        // SAFETY: written by a successful step.
        let o = unsafe { out.assume_init() };
        catching += (o.phase == TaganPhase::Catching) as usize;
        for i in 0..7 {
            assert!(
                o.q_cmd[i].is_finite() && o.qd_cmd[i].is_finite(),
                "step {k}: {o:?}"
            );
            assert!(
                o.q_cmd[i] >= lo[i] - 1e-9 && o.q_cmd[i] <= hi[i] + 1e-9,
                "step {k}, joint {i}: {}",
                o.q_cmd[i]
            );
        }
        q.copy_from_slice(&o.q_cmd[..7]);
    }
    println!(
        "fuzz: 100000 steps over {throw} throws, {rejected} with inputs rejected, {catching} in the catch phase; every command finite and in limits"
    );
    assert!(
        catching > 10_000,
        "the fuzz must reach the servo phase: {catching}"
    );
    // SAFETY: live handle.
    unsafe { tagan_free(h) };
}
