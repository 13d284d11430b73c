//! The paper's throw needs the hand cameras, and their calibration: the
//! study's story rows on the shipped bundle (made by `tagan synth --seed 1`
//! then `tagan calibrate`), the world imaged with its truth and drawn apart
//! from the controller's model (`tagan::sim::world`).

use std::path::Path;

use tagan::bundle::Bundle;
use tagan::rig::Rig;
use tagan::sim::study::{CameraSet, Source, StudyRow, run_rows};
use tagan::sim::{Scenario, SimOptions};

fn shipped() -> (Rig, Bundle, Bundle) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rig = Rig::load(&root.join("rigs/chiba-mvhand")).unwrap();
    let truth = Bundle::load(&root.join("calibrations/chiba-mvhand.truth.yaml"), &rig).unwrap();
    let cal = Bundle::load(&root.join("calibrations/chiba-mvhand.yaml"), &rig).unwrap();
    (rig, truth, cal)
}

#[test]
fn the_papers_throw_needs_the_calibrated_hand_cameras() {
    let (rig, truth, cal) = shipped();
    let base = SimOptions {
        trials: 200,
        seed: 11,
        ..SimOptions::scenario(Scenario::Paper)
    };
    let rows = [
        StudyRow::new(Source::Calibrated, Source::Calibrated, true),
        StudyRow::new(Source::Calibrated, Source::Calibrated, false),
        StudyRow::new(Source::Calibrated, Source::Cad, true),
        StudyRow::new(Source::Cad, Source::Cad, true),
    ];
    let rep = run_rows(&rig, &truth, &cal, &base, &rows, &mut |_, _| {}).unwrap();
    for r in &rep.rows {
        println!(
            "{:<22} success {:5.1} %, catch error median {:.1} mm, estimate error median {:.0} mm, correction median {:.0} mm",
            r.row.label(),
            r.success_rate * 100.0,
            r.catch_error_mm.median.unwrap_or(f64::NAN),
            r.estimate_error_mm.median.unwrap_or(f64::NAN),
            r.correction_mm.median.unwrap_or(f64::NAN),
        );
    }
    let [cal_servo, no_servo, hand_cad, all_cad] = [0, 1, 2, 3].map(|i| &rep.rows[i]);
    assert!(cal_servo.success_rate >= 0.97, "{cal_servo:?}");
    assert!(no_servo.success_rate <= 0.05, "{no_servo:?}");
    // Hand cameras at their CAD mounting (0.6-3.8 deg, 1.6-5.4 mm off):
    // more misses and a longer tail.
    assert!(
        hand_cad.success_rate <= cal_servo.success_rate - 0.04,
        "hand cameras at CAD: {hand_cad:?}"
    );
    let p95 = |r: &tagan::sim::study::StudyResult| r.catch_error_mm.p95.unwrap();
    assert!(p95(hand_cad) > 1.3 * p95(cal_servo), "{hand_cad:?}");
    assert!(all_cad.success_rate < cal_servo.success_rate);
    // The estimate at the catch is off by the paper's order (60 mm in x and
    // 130 mm in z there), from the modelled causes only, and the servo
    // makes up for it.
    let est = no_servo.estimate_error_mm.median.unwrap();
    let cor = cal_servo.correction_mm.median.unwrap();
    assert!(est >= 50.0, "estimate error median {est} mm");
    assert!(cor >= 0.6 * est, "correction median {cor} mm for {est} mm");
}

#[test]
fn lost_frames_or_fingertip_cameras_only_still_catch() {
    let (rig, truth, cal) = shipped();
    let base = SimOptions {
        trials: 60,
        seed: 12,
        ..SimOptions::scenario(Scenario::Paper)
    };
    let all = StudyRow::new(Source::Calibrated, Source::Calibrated, true);
    let mut tips = all;
    tips.cameras = CameraSet::Fingertips;
    let mut lossy = all;
    lossy.frame_loss = 0.3;
    let rep = run_rows(
        &rig,
        &truth,
        &cal,
        &base,
        &[all, tips, lossy],
        &mut |_, _| {},
    )
    .unwrap();
    for r in &rep.rows {
        println!(
            "{:<28} loss {:.2}: success {:5.1} %, median {:.1} mm, arrival {:.1} ms",
            r.row.label(),
            r.row.frame_loss,
            r.success_rate * 100.0,
            r.catch_error_mm.median.unwrap_or(f64::NAN),
            r.arrival_error_ms.median.unwrap_or(f64::NAN),
        );
    }
    let [all, tips, lossy] = [0, 1, 2].map(|i| &rep.rows[i]);
    assert!(lossy.success_rate >= 0.9, "{lossy:?}");
    // The paper's three fingertip cameras alone still catch, less closely
    // than all eight.
    assert!(tips.success_rate >= 0.9, "{tips:?}");
    let median = |r: &tagan::sim::study::StudyResult| r.catch_error_mm.median.unwrap();
    assert!(median(tips) > median(all), "{tips:?}");
}

/// Catch-error medians (mm) over 60 throws of the simulator (seed 7), the
/// world imaged with the controller's own bundle, servo on and off.
fn sim_medians(
    freeze: bool,
    tweak: impl Fn(&mut tagan::controller::ControllerConfig),
) -> (f64, f64) {
    let rig = tagan_runtime::testdata::rig("chiba-mvhand");
    let truth = tagan::synth::perturbed_truth(&rig, 1);
    let mut o = tagan::sim::SimOptions {
        trials: 60,
        seed: 7,
        ..tagan::sim::SimOptions::scenario(tagan::sim::Scenario::Easy)
    };
    o.controller.freeze_filter_after_convergence = freeze;
    tweak(&mut o.controller);
    let mut med = [0.0; 2];
    for (slot, servo) in med.iter_mut().zip([true, false]) {
        o.controller.servo = servo;
        let r = tagan::sim::run_trials(&rig, &truth, &truth, &o).unwrap();
        *slot = r.catch_error_mm.median.unwrap();
    }
    (med[0], med[1])
}

/// Eq. (10) with `m_d` from the running plan's flight: with a live,
/// replanning filter the servo now corrects (projecting the current
/// estimate, it did not: 1.45 mm with, 1.44 mm without). The latency
/// compensation (on by default) helps with both filters.
#[test]
fn servo_corrects_a_live_estimate_and_latency_compensation_helps() {
    let plain = |c: &mut tagan::controller::ControllerConfig| {
        c.latency_dx = false;
        c.offset.extrapolate_s = 0.0;
    };
    for freeze in [false, true] {
        let (on_plain, off) = sim_medians(freeze, plain);
        let (on_dx, _) = sim_medians(freeze, |c| c.offset.extrapolate_s = 0.0);
        let (on_ex, _) = sim_medians(freeze, |c| c.latency_dx = false);
        let (on, _) = sim_medians(freeze, |_| {});
        println!(
            "freeze {freeze}: catch error median without servo {off:.2} mm; with servo {on_plain:.2} mm plain, \
             {on_dx:.2} mm with J_b dx, {on_ex:.2} mm with the offset extrapolated, {on:.2} mm with both (default)"
        );
        assert!(on_plain < 0.6 * off, "{on_plain} vs {off}");
        assert!(on < 0.95 * on_plain, "{on} vs {on_plain}");
    }
}
