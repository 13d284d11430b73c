//! The 1 kHz step allocates nothing: a counting global allocator around
//! every `CatchController::step` of a full throw (tracking, planning,
//! replanning, servoing with all hand cameras, dropouts, hostile input).
//! One test per binary, so no other thread allocates meanwhile.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Point3;
use tagan::bundle::Bundle;
use tagan::controller::kalman::FlightModel;
use tagan::controller::{
    CatchController, ControllerConfig, HandMeasurement, StepInput, StereoMeasurement,
};
use tagan::geometry::Vec3;
use tagan::rig::{CameraKind, Rig};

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
    let rig = Rig::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/chiba-mvhand"
    )))
    .expect("the default rig rigs/chiba-mvhand");
    let bundle = Bundle::nominal(&rig);
    let ext: Vec<_> = rig
        .cameras_of(CameraKind::External)
        .map(|c| (c.model, c.parent_from_cam))
        .collect();
    let hand: Vec<_> = rig
        .cameras_of(CameraKind::Hand)
        .map(|c| (c.model, c.parent_from_cam))
        .collect();
    let model = FlightModel {
        gravity: Vec3::new(0.0, 0.0, -9.81),
        drag_per_m: 0.0,
    };
    let (p0, aim, tf) = (Vec3::new(1.55, 0.0, 0.75), Vec3::new(0.47, 0.0, 0.5), 0.5);
    let v0 = (aim - p0 - model.gravity * (0.5 * tf * tf)) / tf;
    for freeze in [false, true] {
        let cfg = ControllerConfig {
            freeze_filter_after_convergence: freeze,
            ..ControllerConfig::default()
        };
        let mut ctl = CatchController::new(&rig, &bundle, cfg).unwrap();
        // Start at a ready pose facing the throw, so the hand cameras see it.
        let mut ik = tagan::controller::catch_planner::NormalIk::new(&rig.arm);
        let home = tagan::controller::JointVec::from_fn(|i, _| {
            rig.home_joints.get(i).copied().unwrap_or(0.0)
        });
        let ready = ik
            .solve(
                &rig.arm,
                &aim,
                &Vec3::new(0.6, 0.0, 0.8).normalize(),
                &home,
                200,
            )
            .q;
        let mut q: Vec<f64> = ready.as_slice()[..rig.arm.dof()].to_vec();
        let mut frames: Vec<HandMeasurement> = Vec::with_capacity(64);
        let (mut steps, mut allocs, mut used, mut planned) = (0, 0, 0, false);
        for k in 0..800 {
            let t = k as f64 * 1e-3;
            let ball = model.propagate(&p0, &v0, t).0;
            let stereo = (k % 2 == 0)
                .then(|| {
                    let pr = |(m, p): &(tagan::camera::CameraModel, tagan::geometry::Iso3)| {
                        m.project(&(p.inverse() * Point3::from(ball)).coords)
                    };
                    let (l, r) = (pr(&ext[0])?, pr(&ext[1])?);
                    Some(StereoMeasurement {
                        t_img: t,
                        uv_left: [l.x, l.y],
                        uv_right: [r.x, r.y],
                    })
                })
                .flatten();
            frames.clear();
            if k % 17 == 0 {
                let wt = rig.arm.forward(&q);
                let b = (wt.inverse() * Point3::from(ball)).coords;
                for (i, (m, tc)) in hand.iter().enumerate() {
                    let xc = (tc.inverse() * Point3::from(b)).coords;
                    if let Some(uv) = m
                        .project(&xc)
                        .filter(|uv| xc.z > 0.0 && m.in_image(uv, 0.0))
                    {
                        frames.push(HandMeasurement {
                            camera: i,
                            t_img: t,
                            uv: [uv.x + 3.0, uv.y],
                        });
                    }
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
            for (qi, c) in q.iter_mut().zip(out.q_cmd.iter()) {
                *qi = *c;
            }
        }
        println!(
            "freeze {freeze}: {steps} steps, {used} camera rows, planned {planned}, {allocs} allocations"
        );
        assert!(planned && used > 20, "{used}");
        assert_eq!(allocs, 0, "the step allocated {allocs} times");
    }
}
