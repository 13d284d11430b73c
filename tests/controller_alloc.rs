//! The 1 kHz step allocates nothing: a counting global allocator around
//! every `CatchController::step` of a full throw (tracking, planning,
//! replanning, servoing with all hand cameras, dropouts, hostile input,
//! the return to waiting after the catch).
//! One test per binary, so no other thread allocates meanwhile.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use tagan::bundle::Bundle;
use tagan::controller::{CatchController, ControllerConfig, HandMeasurement, Phase, StepInput};
use tagan::rig::Rig;
use tagan_runtime::testdata::{Throw, rig_dir};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_step_never_allocates() {
    let rig = Rig::load(&rig_dir("chiba-mvhand")).expect("the default rig rigs/chiba-mvhand");
    let bundle = Bundle::nominal(&rig);
    let throw = Throw::new(&rig, &bundle);
    for freeze in [false, true] {
        let cfg = ControllerConfig {
            freeze_filter_after_convergence: freeze,
            ..ControllerConfig::default()
        };
        let mut ctl = CatchController::new(&rig, &bundle, cfg).unwrap();
        // Start at a ready pose facing the throw, so the hand cameras see it.
        let ready = Throw::ready(&rig);
        let mut q: Vec<f64> = ready.as_slice()[..rig.arm.dof()].to_vec();
        let mut frames: Vec<HandMeasurement> = Vec::with_capacity(64);
        let (mut steps, mut allocs, mut used, mut planned) = (0, 0, 0, false);
        let mut settled = false;
        for k in 0..1000 {
            let t = k as f64 * 1e-3;
            let stereo = if k % 2 == 0 { throw.stereo(t) } else { None };
            frames.clear();
            if k % 17 == 0 {
                // A constant 3 px error, so the servo has work to do.
                throw.hand(t, &rig.arm.forward(&q), &mut frames);
                for f in &mut frames {
                    f.uv[0] += 3.0;
                }
                if k % 5 == 0 {
                    frames.push(HandMeasurement {
                        camera: 0,
                        t_img: t,
                        uv: [f64::NAN, 1.0],
                    });
                    frames.push(HandMeasurement {
                        camera: 77,
                        t_img: t,
                        uv: [1.0, 1.0],
                    });
                }
            }
            let before = ALLOCS.load(Ordering::SeqCst);
            let out = ctl.step(&StepInput {
                t,
                q: &q,
                stereo,
                hand: &frames,
            });
            allocs += ALLOCS.load(Ordering::SeqCst) - before;
            steps += 1;
            used += out.cameras_used;
            planned |= ctl.catch_point().is_some();
            settled |= planned && out.phase != Phase::Catching;
            for (qi, c) in q.iter_mut().zip(out.q_cmd.iter()) {
                *qi = *c;
            }
        }
        println!(
            "freeze {freeze}: {steps} steps, {used} camera rows, planned {planned}, back from catching {settled}, {allocs} allocations"
        );
        assert!(planned && settled && used > 20, "{used}");
        assert_eq!(allocs, 0, "the step allocated {allocs} times");
    }
}
