//! `tagan_step` allocates nothing: a counting global allocator around
//! every step of the recorded throw through the C ABI (tracking,
//! planning, servoing, a NaN joint reading and an unknown camera, each
//! refused with a message written into the handle's buffer). One test in
//! this binary, so no other thread allocates meanwhile.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::ffi::CString;
use std::ptr::null;
use std::sync::atomic::{AtomicUsize, Ordering};

use tagan_capi::*;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_step_through_the_abi_never_allocates() {
    let (rig_dir, bundle_path, rig, bundle, truth) = common::rig_and_bundles();
    let ticks = common::record(&rig, &bundle, &truth);
    // The C host's own input structs, built before the loop.
    let inputs: Vec<common::CInputs> = ticks.iter().map(common::CInputs::of).collect();
    let (r, b) = (
        CString::new(rig_dir.to_str().unwrap()).unwrap(),
        CString::new(bundle_path.to_str().unwrap()).unwrap(),
    );
    let mut h = std::ptr::null_mut();
    // SAFETY: valid strings and out pointer.
    assert_eq!(
        unsafe { tagan_create(r.as_ptr(), b.as_ptr(), null(), &mut h) },
        TaganStatus::Ok
    );
    let mut out = std::mem::MaybeUninit::<TaganStepOutput>::zeroed();
    let (mut allocs, mut used, mut refused) = (0, 0, 0);
    for (tick, c) in ticks.iter().zip(&inputs) {
        let input = c.input(tick.t, &tick.q);
        let before = ALLOCS.load(Ordering::Relaxed);
        // SAFETY: valid pointers with these counts.
        let s = unsafe { tagan_step(h, &input, out.as_mut_ptr()) };
        allocs += ALLOCS.load(Ordering::Relaxed) - before;
        refused += (s == TaganStatus::InputsRejected) as usize;
        // SAFETY: written by the step.
        used += unsafe { out.assume_init() }.cameras_used;
    }
    println!(
        "{} steps through the ABI, {used} camera rows used, {refused} refused: {allocs} allocations",
        ticks.len()
    );
    assert!(
        used > 10 && refused >= 2,
        "the throw must servo and refuse: {used} {refused}"
    );
    assert_eq!(allocs, 0);
    // SAFETY: live handle.
    unsafe { tagan_free(h) };
}
