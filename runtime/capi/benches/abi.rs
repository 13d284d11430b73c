//! `cargo bench -p tagan-capi`: the controller step through the C ABI
//! against the same step through the Rust API, on the recorded throw (601
//! ticks, stereo every 2 ms, hand cameras every 17 ms, the servo running).
//! Both are timed tick by tick, interleaved (Rust, ABI, Rust, ...) over 40
//! replays each, one fresh controller per replay; medians and p99 per
//! step, and the median of the per-tick differences (the ABI's overhead:
//! converting the structs and the panic guard).

#[path = "../tests/common/mod.rs"]
mod common;

use std::ffi::CString;
use std::ptr::null;
use std::time::Instant;

use tagan_capi::*;
use tagan_runtime::controller::{CatchController, ControllerConfig, StepInput};

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let (rig_dir, bundle_path, rig, bundle, truth) = common::rig_and_bundles();
    let ticks = common::record(&rig, &bundle, &truth);
    let (r, b) = (
        CString::new(rig_dir.to_str().unwrap()).unwrap(),
        CString::new(bundle_path.to_str().unwrap()).unwrap(),
    );
    let (mut rust, mut abi, mut diff) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..40 {
        let mut ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();
        let mut h = std::ptr::null_mut();
        // SAFETY: valid strings and out pointer.
        assert_eq!(
            unsafe { tagan_create(r.as_ptr(), b.as_ptr(), null(), &mut h) },
            TaganStatus::Ok
        );
        let mut out = std::mem::MaybeUninit::<TaganStepOutput>::zeroed();
        for tick in &ticks {
            let input = StepInput {
                t: tick.t,
                q: &tick.q,
                stereo: tick.stereo,
                hand: &tick.hand,
            };
            let t0 = Instant::now();
            let o = std::hint::black_box(ctl.step(std::hint::black_box(&input)));
            let dt_rust = t0.elapsed().as_secs_f64();
            let c = common::CInputs::of(tick);
            let c_in = c.input(tick.t, &tick.q);
            let t1 = Instant::now();
            // SAFETY: valid pointers with these counts.
            let s = unsafe { tagan_step(std::hint::black_box(h), &c_in, out.as_mut_ptr()) };
            let dt_abi = t1.elapsed().as_secs_f64();
            std::hint::black_box((s, o));
            rust.push(dt_rust * 1e6);
            abi.push(dt_abi * 1e6);
            diff.push((dt_abi - dt_rust) * 1e6);
        }
        // SAFETY: live handle.
        unsafe { tagan_free(h) };
    }
    let n = rust.len();
    let (rm, r99) = (percentile(&mut rust, 0.5), percentile(&mut rust, 0.99));
    let (am, a99) = (percentile(&mut abi, 0.5), percentile(&mut abi, 0.99));
    let dm = percentile(&mut diff, 0.5);
    println!(
        "controller step, Rust API      median {rm:>7.3} us   p99 {r99:>7.3} us   ({n} steps)"
    );
    println!(
        "controller step, C ABI         median {am:>7.3} us   p99 {a99:>7.3} us   ({n} steps)"
    );
    println!("C ABI overhead per step        median {dm:>7.3} us   (of the per-tick differences)");
}
