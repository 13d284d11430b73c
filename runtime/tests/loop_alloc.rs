//! The loop of `tagan run` allocates nothing once started: a counting
//! global allocator that counts on the loop's thread only, around
//! `Server::run` over loopback (a robot sending its state at 1 kHz and
//! following the commands, the stereo pair's centroids every 2 ms, the hand
//! cameras' every 17 ms: tracking, planning and the servo all run), and
//! the same with garbage datagrams and the arm homed by another program.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use tagan_runtime::bundle::Bundle;
use tagan_runtime::controller::wire::{self, CameraId, JointState, Joints, Message};
use tagan_runtime::controller::{CatchController, ControllerConfig, MAX_DOF};
use tagan_runtime::realtime::clock;
use tagan_runtime::realtime::serve::{ServeOptions, Server};
use tagan_runtime::rig::Rig;
use tagan_runtime::testdata::{Throw, rig_dir};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static COUNT_HERE: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if COUNT_HERE.with(Cell::get) {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: forwarded.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_loop_never_allocates_once_started() {
    let rig = Rig::load(&rig_dir("chiba-mvhand")).unwrap();
    let bundle = Bundle::nominal(&rig);
    let dof = rig.arm.dof();
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    robot.set_nonblocking(true).unwrap();
    let mut opts = ServeOptions::new("127.0.0.1:0".parse().unwrap());
    opts.robot = Some(robot.local_addr().unwrap());
    opts.duration_s = Some(1.0);
    let ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();
    let server = Server::new(ctl, dof, opts).unwrap();
    let addr = server.local_addr().unwrap();
    let (done, t0) = (Arc::new(AtomicBool::new(false)), clock::now_s());
    let arm = Arc::new(Mutex::new(Throw::ready(&rig)));
    let senders = {
        let (done, arm, rig) = (done.clone(), arm.clone(), rig.clone());
        let throw = Throw::new(&rig, &bundle);
        std::thread::spawn(move || {
            let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
            let (mut buf, mut seq, mut k, mut hand) = ([0u8; 512], 0u64, 0u64, Vec::new());
            let mut next = clock::now_s();
            while !done.load(Ordering::Relaxed) {
                while let Ok(n) = robot.recv(&mut buf) {
                    if let Ok(Message::Command(c)) = wire::parse(&buf[..n]) {
                        let mut a = arm.lock().unwrap();
                        for i in 0..dof {
                            a[i] = c.q_cmd[i].get();
                        }
                    }
                }
                clock::sleep_until(next);
                next += 1e-3;
                let now = clock::now_s();
                let q = *arm.lock().unwrap();
                seq += 1;
                let j = Joints::from_slices(&q.as_slice()[..dof], &[0.0; MAX_DOF][..dof]).unwrap();
                let tau = now - t0 - 0.05;
                // After the throw, the arm homed by "another program".
                let flags = if (0.75..0.85).contains(&tau) {
                    JointState::HOMING
                } else {
                    0
                };
                let js = JointState::new(7, seq, now, &j).with_flags(flags);
                let _ = robot.send_to(js.as_bytes(), addr);
                k += 1;
                if (0.0..0.6).contains(&tau) && k.is_multiple_of(2) {
                    if let Some(s) = throw.stereo(tau) {
                        for (side, uv) in [
                            (CameraId::StereoLeft, s.uv_left),
                            (CameraId::StereoRight, s.uv_right),
                        ] {
                            seq += 1;
                            let c = wire::Centroid::new(
                                3,
                                seq,
                                side,
                                now,
                                uv,
                                20.0,
                                wire::Centroid::FOUND,
                            );
                            let _ = sock.send_to(c.as_bytes(), addr);
                        }
                    }
                    if k.is_multiple_of(17) {
                        hand.clear();
                        throw.hand(tau, &rig.arm.forward(&q.as_slice()[..dof]), &mut hand);
                        for h in &hand {
                            seq += 1;
                            let c = wire::Centroid::new(
                                3,
                                seq,
                                CameraId::Hand(h.camera as u32),
                                now,
                                h.uv,
                                9.0,
                                wire::Centroid::FOUND,
                            );
                            let _ = sock.send_to(c.as_bytes(), addr);
                        }
                    }
                }
                // A garbage datagram every tick.
                let _ = sock.send_to(&[0x54, 0x47, 0x57, 0x52, 9, 9, 9], addr);
            }
        })
    };
    let stop = AtomicBool::new(false);
    let report = std::thread::spawn(move || {
        COUNT_HERE.with(|c| c.set(true));
        let r = server.run(&stop);
        COUNT_HERE.with(|c| c.set(false));
        r
    })
    .join()
    .unwrap();
    done.store(true, Ordering::Relaxed);
    senders.join().unwrap();
    let allocs = ALLOCS.load(Ordering::Relaxed);
    println!(
        "{} ticks, {} accepted, {} malformed dropped, phases {:?}: {allocs} allocations in the loop",
        report.ticks, report.accepted, report.dropped.malformed, report.phase_ticks
    );
    // Tracked (and, measured alone, caught: 659 ticks catching; under load
    // the catch may not be reached: the step's own allocation-freedom in
    // every phase is `tests/controller_alloc.rs` and the C ABI's alloc test).
    assert!(
        report.phase_ticks[1] + report.phase_ticks[2] > 100 && report.dropped.malformed > 500,
        "{report:?}"
    );
    // The homing path (the controller restarted every homing tick) ran too.
    assert!(report.homing_ticks > 50, "{report:?}");
    assert_eq!(allocs, 0);
}
