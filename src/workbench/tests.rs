//! Headless tests of the real window (egui_kittest: the UI is queried
//! through its accessibility tree and driven by input events).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;

use super::{BundleOrigin, Tab, Workbench};
use crate::bundle::Bundle;
use crate::rig::Rig;
use crate::synth::{SynthOptions, synthesize};

fn rig_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/chiba-mvhand"))
}

/// A small synthetic capture set of the bundled rig (made once).
fn fixture() -> &'static (PathBuf, PathBuf) {
    static F: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    F.get_or_init(|| {
        let rig = Rig::load(&rig_dir()).expect("the bundled rig rigs/chiba-mvhand must load");
        let dir = std::env::temp_dir().join(format!("tagan-workbench-{}", std::process::id()));
        let s = synthesize(
            &rig,
            None,
            &dir,
            &SynthOptions {
                seed: 7,
                frames: 12,
                supersampling: 1,
                ..SynthOptions::default()
            },
        )
        .expect("synthesising the test capture set");
        (s.manifest_path, dir)
    })
}

fn harness(wb: Workbench) -> Harness<'static, Workbench> {
    Harness::builder()
        .with_size(egui::vec2(1500.0, 1000.0))
        .build_ui_state(|ui, wb: &mut Workbench| wb.ui(ui), wb)
}

/// Steps the window until the background job is done (the window keeps
/// running frames meanwhile: it never waits on the job).
fn wait_for_job(h: &mut Harness<'_, Workbench>, limit: Duration) -> usize {
    let t0 = Instant::now();
    let mut frames = 0;
    while h.state().busy() {
        h.step();
        frames += 1;
        assert!(
            t0.elapsed() < limit,
            "the background job did not finish within {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    h.step();
    h.step();
    frames
}

/// Clicks Run catch and waits for the throws; they must end without error.
fn run_catch(h: &mut Harness<'_, Workbench>) {
    h.get_by_label("Run catch").click();
    h.step();
    wait_for_job(h, Duration::from_secs(120));
    assert!(
        h.state().catch.error.is_none(),
        "{:?}",
        h.state().catch.error
    );
}

fn click_at(h: &mut Harness<'_, Workbench>, pos: egui::Pos2) {
    h.input_mut().events.push(egui::Event::PointerMoved(pos));
    h.step();
    for pressed in [true, false] {
        h.input_mut().events.push(egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: egui::Modifiers::default(),
        });
        h.step();
    }
    h.step();
}

fn drag(h: &mut Harness<'_, Workbench>, from: egui::Pos2, to: egui::Pos2) {
    h.input_mut().events.push(egui::Event::PointerMoved(from));
    h.step();
    h.input_mut().events.push(egui::Event::PointerButton {
        pos: from,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: egui::Modifiers::default(),
    });
    h.step();
    for k in 1..=6 {
        let p = from + (to - from) * (k as f32 / 6.0);
        h.input_mut().events.push(egui::Event::PointerMoved(p));
        h.step();
    }
    h.input_mut().events.push(egui::Event::PointerButton {
        pos: to,
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: egui::Modifiers::default(),
    });
    h.step();
    h.step();
}

#[test]
fn solve_select_click_bar_exclude_export() {
    let (manifest, dir) = fixture();
    let rig = Rig::load(&rig_dir()).unwrap();
    let wb = Workbench::new(Some(rig_dir()), Some(manifest.clone()), None);
    assert!(wb.errors.is_empty(), "load errors: {:?}", wb.errors);
    let mut h = harness(wb);
    h.run_steps(2);
    h.get_by_label_contains("rig chiba-mvhand: 10 cameras");
    h.get_by_label_contains("frames, 10 cameras");
    h.get_by_label("bundle: nominal (CAD)");

    // Export the nominal bundle first: the later export is diffed against it.
    let out = dir.join("exported.yaml");
    h.state_mut().export.path_field = out.display().to_string();
    h.get_by_label("Export").click();
    h.run_steps(2);
    h.get_by_label("Export bundle").click();
    h.run_steps(2);
    h.get_by_label_contains("wrote ");
    let nominal = Bundle::load(&out, &rig).expect("the nominal export loads");
    // Equal but for the creation time (stamped to the second by each call).
    let mut want = Bundle::nominal(&rig);
    want.provenance.created_utc = nominal.provenance.created_utc.clone();
    assert_eq!(nominal, want);

    // Select a camera on the Rig tab; the selection must survive the solve.
    h.get_by_label("Rig").click();
    h.run_steps(2);
    h.get_by_label("thumb_pad").click();
    h.run_steps(2);
    assert_eq!(h.state().selected_camera_name(), Some("thumb_pad"));

    // Clicking a camera in the 3-D view selects it.
    let (i, pos) = *h
        .state()
        .rig_hits
        .iter()
        .find(|(i, _)| rig.cameras[*i].name == "stereo_left")
        .expect("stereo_left is drawn in the rig view");
    click_at(&mut h, pos);
    assert_eq!(h.state().selected_camera, Some(i));
    h.get_by_label("thumb_pad").click();
    h.run_steps(2);
    assert_eq!(h.state().selected_camera_name(), Some("thumb_pad"));

    // Solve in the background.
    h.get_by_label("Solve").click();
    h.run_steps(2);
    h.get_by_label("Run detection + calibration").click();
    h.step();
    assert!(h.state().busy(), "the solve must run in the background");
    let t0 = Instant::now();
    let frames = wait_for_job(&mut h, Duration::from_secs(120));
    eprintln!(
        "solve: {:.1} s, {frames} window frames drawn meanwhile",
        t0.elapsed().as_secs_f64()
    );
    // The click returned with the job still running (asserted above) and
    // frames kept being drawn until it ended: the window never waited.
    assert!(frames >= 1);
    assert!(
        h.state().solve.error.is_none(),
        "{:?}",
        h.state().solve.error
    );
    h.get_by_label_contains("Solved: ");
    assert_eq!(
        h.state().tab(),
        Tab::Solve,
        "the open tab survives the solve"
    );
    assert_eq!(h.state().selected_camera_name(), Some("thumb_pad"));
    assert_eq!(h.state().bundle_origin, BundleOrigin::Solved);
    let cal = h.state().calibration.clone().unwrap();
    let unsolved = cal
        .cameras
        .iter()
        .filter(|c| c.status == crate::bundle::CameraStatus::Unsolved)
        .count();
    for c in &cal.cameras {
        if c.status == crate::bundle::CameraStatus::Unsolved {
            eprintln!("unsolved: {} ({:?})", c.name, c.notes.first());
        }
    }
    // Each unsolved camera is marked in the camera list and the solve table.
    assert_eq!(h.query_all_by_label("unsolved").count(), 2 * unsolved);
    // The lens model and the board's bow are chosen in the tab, and the
    // table says each camera's lens (the three fingertips' fisheyes).
    h.get_by_label_contains("lens model");
    h.get_by_label_contains("board bow");
    assert!(
        h.query_all_by_label("kannala-brandt").count() >= 3,
        "the solve table names each camera's lens model"
    );

    // The residuals the window shows are the bundle's alone: the same
    // numbers as `validation::validate` on the same corners.
    {
        let st = h.state();
        let (set, corners) = (st.set.clone().unwrap(), st.corners.clone().unwrap());
        let v = crate::validation::validate(&rig, st.bundle().unwrap(), &set, &corners.detections)
            .unwrap();
        let res = st.residuals.as_ref().unwrap();
        for cv in &v.cameras {
            let c = rig.cameras.iter().position(|c| c.name == cv.name).unwrap();
            let mine = res.cameras[c];
            assert_eq!(mine.points, cv.stats.points, "{}", cv.name);
            assert!(
                (mine.rms_px - cv.stats.rms_px).abs() < 1e-9
                    && (mine.max_px - cv.stats.max_px).abs() < 1e-9,
                "{}: window {mine:?}, validate {:?}",
                cv.name,
                cv.stats
            );
        }
    }
    eprintln!(
        "solve summary: {}",
        h.state().solve.summary.clone().unwrap()
    );
    // The solver's cost per step reached the window while it ran: both
    // passes, ending at the final cost of the calibration shown.
    {
        let st = h.state();
        let chosen = st.solve.selection.as_ref().unwrap().chosen;
        let live: Vec<_> = st
            .solve
            .live_costs
            .iter()
            .filter(|c| c.0 == chosen)
            .collect();
        assert!(live.iter().any(|c| c.1 == 1) && live.iter().any(|c| c.1 == 2));
        let last = live.last().unwrap().3;
        let cal = st.calibration.as_ref().unwrap();
        assert!(
            (last - cal.final_cost).abs() <= 1e-9 * cal.final_cost.max(1.0),
            "{last} vs {}",
            cal.final_cost
        );
    }

    // Residuals: the heading names the selected camera; click the worst bar.
    h.get_by_label("Residuals").click();
    h.run_steps(3);
    h.get_by_label_contains("Residuals of thumb_pad");
    let res = h.state().residuals.clone().unwrap();
    let c = rig
        .cameras
        .iter()
        .position(|c| c.name == "thumb_pad")
        .unwrap();
    let views: Vec<_> = res.of_camera(c).cloned().collect();
    assert!(views.len() >= 3, "thumb_pad has {} views", views.len());
    let worst = views
        .iter()
        .max_by(|a, b| a.rms_px.total_cmp(&b.rms_px))
        .unwrap()
        .clone();
    eprintln!(
        "thumb_pad: {} views, worst view frame {} RMS {:.3} px, camera RMS {:.3} px (solve, inliers: {:.3} px)",
        views.len(),
        worst.key.0,
        worst.rms_px,
        res.cameras[c].rms_px,
        cal.cameras[c].stats.rms_px
    );
    let pos = h
        .state()
        .bars
        .as_ref()
        .unwrap()
        .screen_pos(worst.key)
        .unwrap();
    click_at(&mut h, pos);
    assert_eq!(
        h.state().tab(),
        Tab::Captures,
        "clicking a bar opens the view"
    );
    assert_eq!(h.state().open_view, Some(worst.key));
    h.get_by_label(&format!("frame {}, camera thumb_pad", worst.key.0));
    h.get_by_label_contains(&format!("RMS {:.3} px", worst.rms_px));

    // Drag the threshold to just under the worst view: it alone (and any
    // tie) gets excluded, and the chart says so.
    h.get_by_label("Residuals").click();
    h.run_steps(3);
    let mut sorted: Vec<f64> = views.iter().map(|v| v.rms_px).collect();
    sorted.sort_by(f64::total_cmp);
    let second = sorted[sorted.len() - 2];
    let target = 0.5 * (second + worst.rms_px);
    let (from, to) = {
        let bars = h.state().bars.as_ref().unwrap();
        let t = &bars.transform;
        let x = bars.bars.last().unwrap().0 + 0.5;
        (
            t.position_from_point(&egui_plot::PlotPoint::new(x, worst.rms_px * 1.04)),
            t.position_from_point(&egui_plot::PlotPoint::new(x, target)),
        )
    };
    drag(&mut h, from, to);
    let thr = h.state().thresholds.get(&c).copied().unwrap();
    let expected: Vec<_> = views
        .iter()
        .filter(|v| v.rms_px > thr)
        .map(|v| v.key)
        .collect();
    eprintln!("threshold dragged to {thr:.3} px (aimed at {target:.3}); excluded {expected:?}");
    assert!(
        thr > second && thr < worst.rms_px,
        "threshold {thr} not between {second} and {}",
        worst.rms_px
    );
    assert_eq!(expected, vec![worst.key]);
    let excluded: Vec<_> = h.state().excluded.keys().copied().collect();
    assert_eq!(excluded, expected);
    h.get_by_label_contains(&format!("1 of {} views excluded", views.len()));

    // Export the solved bundle: the diff against the nominal export shows.
    h.get_by_label("Export").click();
    h.run_steps(2);
    h.get_by_label("Export bundle").click();
    h.run_steps(2);
    h.get_by_label_contains("wrote ");
    let back = Bundle::load(&out, &rig).expect("the exported bundle loads with Bundle::load");
    assert_eq!(&back, h.state().bundle().unwrap());
    let d = crate::diff::diff(&nominal, &back).unwrap();
    h.get_by_label("Last export against the export before it");
    let moved = d.cameras["thumb_pad"].translation_mm;
    eprintln!(
        "thumb_pad moved {moved:.3} mm from nominal; diff: {:?}",
        d.cameras["thumb_pad"]
    );
    assert!(
        !h.query_all_by_label(&format!("{moved:.3}"))
            .collect::<Vec<_>>()
            .is_empty()
    );

    // The catch with the solved bundle; the rate shown is the simulator's.
    let truth_path = dir.join("truth.yaml");
    h.state_mut().catch.truth_field = truth_path.display().to_string();
    h.state_mut().catch.trials = 20;
    h.get_by_label("Catch").click();
    h.run_steps(2);
    run_catch(&mut h);
    let truth = Bundle::load(&truth_path, &rig).unwrap();
    let opts = crate::sim::SimOptions {
        trials: 20,
        seed: 1,
        ..crate::sim::SimOptions::default()
    };
    let direct = crate::sim::run_trials(&rig, &truth, h.state().bundle().unwrap(), &opts).unwrap();
    let shown = h
        .get_by_label_contains("Success rate: ")
        .value()
        .unwrap_or_default();
    eprintln!("catch: {shown}");
    assert!(
        shown.starts_with(&format!(
            "Success rate: {:.1} % with servoing",
            direct.success_rate * 100.0
        )),
        "{shown} vs {direct:?}"
    );
    let out = h.state().catch.result.clone().unwrap();
    assert!(!out.with_servo.is_empty() && !out.without_servo.is_empty());

    // Re-solve with the exclusion: the summary reports it, state survives.
    h.get_by_label("Solve").click();
    h.run_steps(2);
    h.get_by_label("Run detection + calibration").click();
    h.step();
    wait_for_job(&mut h, Duration::from_secs(120));
    h.get_by_label_contains("1 excluded");
    assert_eq!(h.state().selected_camera_name(), Some("thumb_pad"));
    assert_eq!(h.state().solve.solves, 2);

    // A broken capture set and a broken bundle: error shown, nothing lost.
    let broken = dir.join("broken.yaml");
    std::fs::write(&broken, "cameras: [thumb_tip\nframes: {").unwrap();
    let bundle_before = h.state().bundle().cloned();
    let set_before = h.state().set.as_ref().map(|s| s.path.clone());
    let res_before = h.state().residuals.clone();
    h.state_mut().captures_field = broken.display().to_string();
    h.get_by_label("Load captures").click();
    h.run_steps(2);
    h.get_by_label_contains(&format!("Error: capture set {}", broken.display()));
    h.state_mut().bundle_field = broken.display().to_string();
    h.get_by_label("Load bundle").click();
    h.run_steps(2);
    h.get_by_label_contains(&format!("Error: bundle {}", broken.display()));
    assert_eq!(h.state().tab(), Tab::Solve);
    assert_eq!(h.state().selected_camera_name(), Some("thumb_pad"));
    assert_eq!(h.state().bundle().cloned(), bundle_before);
    assert_eq!(h.state().set.as_ref().map(|s| s.path.clone()), set_before);
    assert_eq!(h.state().residuals, res_before);
    assert_eq!(
        h.state().excluded.keys().copied().collect::<Vec<_>>(),
        expected
    );
}

#[test]
fn broken_files_at_start_show_errors_and_keep_state() {
    let (manifest, dir) = fixture();
    let bad = dir.join("not-a-bundle.yaml");
    std::fs::write(
        &bad,
        "schema_version: 1\nrig: {name: other, hash_sha256: x}\n",
    )
    .unwrap();
    let wb = Workbench::new(Some(rig_dir()), Some(manifest.clone()), Some(bad.clone()));
    let mut h = harness(wb);
    h.run_steps(2);
    h.get_by_label_contains(&format!("Error: bundle {}", bad.display()));
    assert_eq!(h.state().bundle_origin, BundleOrigin::Nominal);
    assert!(h.state().set.is_some());

    // A rig directory that does not exist: the loaded rig stays.
    h.get_by_label("Dismiss").click();
    h.run_steps(2);
    assert!(h.query_by_label_contains("Error:").is_none());
    h.state_mut().rig_field = "/nonexistent/rig".into();
    h.get_by_label("Load rig").click();
    h.run_steps(2);
    h.get_by_label_contains("Error: rig");
    assert_eq!(
        h.state().rig.as_ref().map(|r| r.name.clone()),
        Some("chiba-mvhand".into())
    );
    h.get_by_label_contains("rig chiba-mvhand: 10 cameras");

    // A manifest whose images are missing fails on detection, in place.
    let missing = dir.join("missing.yaml");
    let text = std::fs::read_to_string(manifest).unwrap();
    std::fs::write(&missing, text.replace("images/", "no-such-dir/")).unwrap();
    h.state_mut().captures_field = missing.display().to_string();
    h.get_by_label("Load captures").click();
    h.run_steps(2);
    h.get_by_label_contains(&format!(
        "Error: capture set {}: frames[0].images",
        missing.display()
    ));
    h.get_by_label_contains("does not exist");
    assert_eq!(
        h.state().set.as_ref().map(|s| s.path.clone()),
        Some(manifest.clone()),
        "the previous capture set stays loaded"
    );

    // A valid set too small to calibrate: the solve fails, in place, and
    // the window goes on.
    let rig = Rig::load(&rig_dir()).unwrap();
    let tiny = synthesize(
        &rig,
        None,
        &dir.join("tiny"),
        &SynthOptions {
            seed: 9,
            frames: 2,
            supersampling: 1,
            ..SynthOptions::default()
        },
    )
    .unwrap();
    h.get_by_label("Dismiss").click();
    h.run_steps(2);
    h.state_mut().captures_field = tiny.manifest_path.display().to_string();
    h.get_by_label("Load captures").click();
    h.run_steps(2);
    assert!(h.query_by_label_contains("Error:").is_none());
    h.get_by_label_contains("tiny/captures.yaml: 2 frames, 10 cameras");
    h.get_by_label("Solve").click();
    h.run_steps(2);
    h.get_by_label("Run detection + calibration").click();
    h.step();
    wait_for_job(&mut h, Duration::from_secs(60));
    let shown = h.get_by_label_contains("Solve failed: calibration: ");
    eprintln!("shown in place: {:?}", shown.value());
    assert!(h.state().calibration.is_none());
    assert_eq!(h.state().bundle_origin, BundleOrigin::Nominal);
    h.get_by_label("Run detection + calibration");
}

#[test]
fn catch_tab_finds_the_truth_beside_the_shipped_bundle_and_a_typed_one_overrides_it() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let bundle_path = root.join("calibrations/chiba-mvhand.yaml");
    let truth_path = root.join("calibrations/chiba-mvhand.truth.yaml");
    let wb = Workbench::new(Some(rig_dir()), None, Some(bundle_path.clone()));
    let mut h = harness(wb);
    h.run_steps(2);
    assert!(h.state().errors.is_empty(), "{:?}", h.state().errors);
    // Filled in without typing, and said where it came from.
    assert_eq!(
        h.state().catch.truth_field,
        truth_path.display().to_string()
    );
    h.get_by_label("Catch").click();
    h.run_steps(2);
    let said = format!("truth: {} (found beside the bundle)", truth_path.display());
    h.get_by_label(&said);
    // It runs on it.
    h.state_mut().catch.trials = 2;
    h.state_mut().catch.scenario = crate::sim::Scenario::Easy;
    run_catch(&mut h);
    assert!(h.state().catch.result.is_some());
    // A typed path overrides it, and a bundle loaded later keeps it.
    let typed = root.join("nowhere/typed.truth.yaml");
    type_into(
        &mut h,
        "Truth bundle (the world)",
        &typed.display().to_string(),
    );
    h.get_by_label(&format!("truth: {} (given)", typed.display()));
    h.state_mut().load_bundle(&bundle_path).unwrap();
    h.run_steps(2);
    assert_eq!(h.state().catch.truth_field, typed.display().to_string());
    h.get_by_label("Run catch").click();
    h.step();
    let e = h.state().catch.error.clone().unwrap_or_default();
    assert!(
        e.starts_with(&format!("truth: {} (given): ", typed.display())),
        "{e}"
    );
}

#[test]
fn catch_tab_study_shows_the_table_of_the_tabs_options() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let bundle_path = root.join("calibrations/chiba-mvhand.yaml");
    let truth_path = root.join("calibrations/chiba-mvhand.truth.yaml");
    let wb = Workbench::new(Some(rig_dir()), None, Some(bundle_path));
    let mut h = harness(wb);
    h.run_steps(2);
    assert!(h.state().errors.is_empty(), "{:?}", h.state().errors);
    h.state_mut().catch.truth_field = truth_path.display().to_string();
    h.state_mut().catch.trials = 3;
    h.state_mut().catch.seed = 5;
    h.state_mut().catch.scenario = crate::sim::Scenario::Easy;
    h.get_by_label("Catch").click();
    h.run_steps(2);
    assert!(h.query_by_label("catch error p95 (mm)").is_none());
    h.get_by_label("Study").click();
    h.step();
    wait_for_job(&mut h, Duration::from_secs(120));
    assert!(
        h.state().catch.error.is_none(),
        "{:?}",
        h.state().catch.error
    );
    for col in super::catch::STUDY_COLUMNS {
        h.get_by_label(col);
    }
    assert_eq!(h.query_all_by_label("fingertips").count(), 1);
    assert_eq!(h.query_all_by_label("palm").count(), 1);
    assert_eq!(h.query_all_by_label("30 %").count(), 1);
    // The study of the tab's throws, seed and scenario, every cell shown.
    let rig = Rig::load(&rig_dir()).unwrap();
    let truth = Bundle::load(&truth_path, &rig).unwrap();
    let opts = crate::sim::SimOptions {
        trials: 3,
        seed: 5,
        ..crate::sim::SimOptions::scenario(crate::sim::Scenario::Easy)
    };
    let direct =
        crate::sim::study::run_study(&rig, &truth, h.state().bundle().unwrap(), &opts).unwrap();
    let shown = h.state().catch.study.clone().unwrap();
    assert_eq!(shown.report, direct);
    let mut cells: std::collections::BTreeMap<String, usize> = Default::default();
    for r in &direct.rows {
        for c in super::catch::study_cells(r).into_iter().skip(5) {
            *cells.entry(c).or_default() += 1;
        }
    }
    for (text, n) in cells {
        assert!(
            h.query_all_by_label(&text).count() >= n,
            "`{text}` shown fewer than {n} times"
        );
    }
}

#[test]
fn rig_scene_puts_cameras_on_their_links() {
    // The frusta are drawn at FK(q) * tool_from_cam; the arm from the URDF
    // links. Both must agree: the tool link at FK(q), and each hand
    // camera's nominal pose at its URDF camera link (finger pre-shape).
    let rig = Rig::load(&rig_dir()).unwrap();
    let b = Bundle::nominal(&rig);
    let q: Vec<f64> = rig
        .home_joints
        .iter()
        .enumerate()
        .map(|(k, v)| v + 0.1 * k as f64)
        .collect();
    let sc = crate::rig_scene::scene(&rig, &b, &q);
    assert!(sc.notes.is_empty(), "{:?}", sc.notes);
    let tool = rig.arm.forward(&q);
    assert!((sc.tool.unwrap().translation.vector - tool.translation.vector).norm() < 1e-12);
    let tool_link = rig.arm.tip_link();
    let values = rig.joint_values(&q);
    let tl = rig
        .robot
        .relative_pose(rig.arm.base_link(), tool_link, &values)
        .unwrap();
    assert!(
        sc.links
            .iter()
            .any(|(_, e)| (e - tl.translation.vector).norm() < 1e-12),
        "a drawn link ends at the tool link"
    );
    let mut worst: f64 = 0.0;
    for (rc, cam) in rig.cameras.iter().zip(&sc.cameras) {
        let (pose, far) = cam.as_ref().unwrap();
        if let Some(link) = &rc.link {
            let l = rig
                .robot
                .relative_pose(rig.arm.base_link(), link, &values)
                .unwrap();
            let d = (pose.translation.vector - l.translation.vector).norm();
            worst = worst.max(d);
            assert!(
                d < 1e-6,
                "{}: frustum apex {d} m from its link {link}",
                rc.name
            );
        }
        // The frustum looks along the camera's +z.
        let axis = pose.rotation * crate::geometry::Vec3::z();
        let mid = far.iter().sum::<crate::geometry::Vec3>() / 4.0 - pose.translation.vector;
        assert!(mid.normalize().dot(&axis) > 0.9, "{}", rc.name);
    }
    eprintln!("hand camera frusta vs URDF camera links: worst {worst:.2e} m");
}

/// A copy of the bundled rig in a fresh folder (the Configure tab saves
/// into it).
fn rig_copy(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tagan-configure-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    Rig::load(&rig_dir()).unwrap().write_to(&dir).unwrap();
    dir
}

/// Runs the Catch tab's Monte Carlo and returns its median catch error.
fn catch_median_mm(h: &mut Harness<'_, Workbench>) -> f64 {
    assert!(
        h.state_mut().start_catch(None),
        "{:?}",
        h.state().catch.error
    );
    wait_for_job(h, Duration::from_secs(120));
    assert!(
        h.state().catch.error.is_none(),
        "{:?}",
        h.state().catch.error
    );
    let r = &h.state().catch.result.as_ref().unwrap().report;
    r.catch_error_mm
        .median
        .expect("every throw has a catch error")
}

/// The window on a copy of the bundled rig with the shipped bundle and
/// truth, the Configure tab open.
fn configure_harness(dir: &Path) -> Harness<'static, Workbench> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let wb = Workbench::new(
        Some(dir.to_path_buf()),
        None,
        Some(root.join("calibrations/chiba-mvhand.yaml")),
    );
    let mut h = harness(wb);
    h.run_steps(2);
    assert!(h.state().errors.is_empty(), "{:?}", h.state().errors);
    h.state_mut().catch.truth_field = root
        .join("calibrations/chiba-mvhand.truth.yaml")
        .display()
        .to_string();
    h.state_mut().catch.trials = 3;
    h.get_by_label("Configure").click();
    h.run_steps(3);
    h
}

/// The edited damping (px/rad) the Catch tab would use.
fn damping(h: &Harness<'_, Workbench>) -> Option<f64> {
    h.state()
        .controller
        .as_ref()
        .map(|c| c.config.damping_px_per_rad)
}

/// Types `text` into the text field labelled `label` and lets it apply.
fn type_into(h: &mut Harness<'_, Workbench>, label: &str, text: &str) {
    h.get_by_label(label).set_text_value_accesskit(text);
    h.run_steps(2);
}

#[test]
fn configure_tab_preshape_moves_the_view_and_a_gain_changes_the_catch() {
    let dir = rig_copy("live");
    let mut h = configure_harness(&dir);
    let links_before = scene_links(h.state());
    // The pre-shape slider moves the finger in the rig the window uses.
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "thumb_prox")
        .set_value_accesskit(1.2);
    h.run_steps(3);
    let rig = h.state().rig.clone().unwrap();
    assert!((rig.hand_preshape["thumb_prox"] - 1.2).abs() < 1e-9);
    let moved = links_before
        .iter()
        .zip(&scene_links(h.state()))
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(moved > 5e-3, "the drawn hand moved {moved} m");
    // Undo puts it back, and the bundle fits the rig again.
    h.get_by_label("Undo").click_accesskit();
    h.run_steps(3);
    assert_eq!(
        h.state().rig.as_ref().unwrap().hand_preshape["thumb_prox"],
        0.30
    );
    assert!(
        scene_links(h.state()) == links_before,
        "undo restores the view"
    );
    // A gain changes the catch, without saving.
    let before = catch_median_mm(&mut h);
    type_into(&mut h, "damping_px_per_rad", "2000");
    assert_eq!(damping(&h), Some(2000.0));
    let after = catch_median_mm(&mut h);
    assert!(
        (after - before).abs() > 1e-6,
        "catch median {before} mm -> {after} mm"
    );
    eprintln!("catch median with damping 5 -> 2000 px/rad: {before:.2} -> {after:.2} mm");
    assert!(!dir.join("controller.yaml").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn configure_tab_refuses_invalid_values_then_saves_and_reloads_equal() {
    let dir = rig_copy("save");
    let mut h = configure_harness(&dir);
    let rate = h.state().rig.as_ref().unwrap().cameras[0].rate_hz;
    type_into(&mut h, "damping_px_per_rad", "40");
    // Invalid values: shown in place, the previous value kept.
    type_into(&mut h, "damping_px_per_rad", "-3");
    h.get_by_label("camera thumb_tip").click_accesskit();
    h.run_steps(3);
    type_into(&mut h, "thumb_tip rate (Hz)", "abc");
    h.get_by_label_contains("damping_px_per_rad: -3 is out of range (must be finite and > 0)");
    h.get_by_label_contains("rate_hz: `abc` is not a number");
    assert_eq!(damping(&h), Some(40.0));
    assert_eq!(
        h.state().configure.rig.as_ref().unwrap().cameras[0].rate_hz,
        rate
    );
    // Save refuses and writes nothing.
    let yaml_before = std::fs::read_to_string(dir.join("rig.yaml")).unwrap();
    h.get_by_label("Save").click_accesskit();
    h.run_steps(2);
    let msg = h.state().configure.message.clone();
    assert!(
        matches!(&msg, Some(Err(m)) if m.starts_with("not saved")),
        "{msg:?}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("rig.yaml")).unwrap(),
        yaml_before
    );
    assert!(!dir.join("controller.yaml").exists());
    // Fixed and saved: the old rig.yaml kept as .bak, both files load equal.
    type_into(&mut h, "damping_px_per_rad", "40");
    type_into(&mut h, "thumb_tip rate (Hz)", "90");
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "thumb_prox")
        .set_value_accesskit(0.9);
    h.run_steps(3);
    assert!(
        h.state().configure.invalid.is_empty(),
        "{:?}",
        h.state().configure.invalid
    );
    h.get_by_label("Save").click_accesskit();
    h.run_steps(2);
    let msg = h.state().configure.message.clone();
    assert!(matches!(&msg, Some(Ok(_))), "{msg:?}");
    assert_eq!(
        std::fs::read_to_string(dir.join("rig.yaml.bak")).unwrap(),
        yaml_before
    );
    let back = Rig::load(&dir).unwrap();
    assert_eq!(back.cameras[0].rate_hz, 90.0);
    assert_eq!(back.hand_preshape["thumb_prox"], 0.9);
    let draft = h.state().configure.rig.clone().unwrap();
    assert_eq!(
        serde_json::to_value(back.spec().unwrap()).unwrap(),
        serde_json::to_value(draft).unwrap()
    );
    let file = crate::controller::ControllerFile::load(&dir.join("controller.yaml")).unwrap();
    assert_eq!(&file.config, &h.state().controller.as_ref().unwrap().config);
    assert_eq!(file.config.damping_px_per_rad, 40.0);
    // The window reopened on the folder shows what was saved.
    let again = Workbench::new(Some(dir.clone()), None, None);
    assert!(again.errors.is_empty(), "{:?}", again.errors);
    assert_eq!(
        again.controller.as_ref().map(|c| &c.config),
        Some(&file.config)
    );
    assert_eq!(
        serde_json::to_value(again.configure.rig.clone().unwrap()).unwrap(),
        serde_json::to_value(h.state().configure.rig.clone().unwrap()).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The rig view's segments of the window's rig and bundle at home.
fn scene_links(wb: &Workbench) -> Vec<crate::geometry::Vec3> {
    let rig = wb.rig.as_ref().unwrap();
    let sc = crate::rig_scene::scene(rig, wb.bundle().unwrap(), &rig.home_joints);
    sc.links.iter().map(|(_, b)| *b).collect()
}
#[test]
fn a_controller_file_is_checked_against_the_rig_when_loaded() {
    let dir = std::env::temp_dir().join(format!("tagan-wb-controller-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut wb = Workbench::new(Some(rig_dir()), None, None);
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, "hand_cameras: [palm_middle]\n").unwrap();
    let e = wb.load_controller(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.yaml:1: hand_cameras: `palm_middle`"), "{e}");
    assert!(wb.controller.is_none(), "a refused file changes nothing");
    let good = dir.join("good.yaml");
    std::fs::write(&good, "preset: easy\nservo: false\n").unwrap();
    wb.load_controller(&good).unwrap();
    let c = &wb.controller.as_ref().unwrap().config;
    assert!(!c.servo && c.filter.model.drag_per_m > 0.0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The shipped bundle's projection uncertainty in the Residuals tab with
/// no capture set: the figures of the selected camera, its warning, and
/// `unsolved` for a camera the bundle left unsolved.
#[test]
fn residuals_tab_shows_the_selected_cameras_projection_uncertainty() {
    let bundle = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibrations/chiba-mvhand.yaml");
    let wb = Workbench::new(Some(rig_dir()), None, Some(bundle));
    let mut h = harness(wb);
    h.state_mut().tab = Tab::Residuals;
    h.state_mut().selected_camera = Some(8);
    h.run_steps(2);
    h.get_by_label_contains("stereo_left: projection uncertainty");
    h.get_by_label_contains("fixed in the parent frame at 1.66 m");
    h.get_by_label_contains("warning: above the residual RMS");
    let Some((_, Ok(crate::projection_uncertainty::CameraMap::Map(m)))) =
        h.state().uncertainty_map.clone()
    else {
        panic!("a map for stereo_left");
    };
    assert!(m.map.median_px > 0.0 && m.map.worst_px > m.map.median_px);
    // An unsolved camera has no map.
    if let Some(b) = h.state_mut().bundle.as_mut() {
        b.cameras[8].status = crate::bundle::CameraStatus::Unsolved;
    }
    h.run_steps(2);
    h.get_by_label_contains("unsolved: the bundle keeps nominal values");
}

/// Camera 8's views with seeded residuals of about 0.1 px, one corner the
/// bundle could not project.
fn stereo_left_residuals() -> super::residuals::ResidualSet {
    use super::residuals::{CameraFit, CornerFit, ResidualSet, ViewFit};
    let mut s = 11u64;
    let mut next = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let views: Vec<ViewFit> = (0..4)
        .map(|f| {
            let corners: Vec<CornerFit> = (0..30)
                .map(|k| {
                    let o = [
                        60.0 + 12.0 * k as f64 + 20.0 * f as f64,
                        100.0 + 70.0 * f as f64,
                    ];
                    let lost = f == 3 && k == 0;
                    CornerFit {
                        id: k,
                        observed: o,
                        predicted: (!lost).then(|| [o[0] + 0.2 * next(), o[1] + 0.2 * next()]),
                    }
                })
                .collect();
            ViewFit {
                key: (f, 8),
                camera: 8,
                corners,
                rms_px: 0.05 + 0.01 * f as f64,
                max_px: 0.14,
            }
        })
        .collect();
    let mut cameras = vec![CameraFit::default(); 10];
    cameras[8].views = views.len();
    ResidualSet { views, cameras }
}

/// Types `folder` into the Residuals tab, clicks "Save figures" and
/// returns what the window says.
fn save_figures_into(
    h: &mut Harness<'_, Workbench>,
    folder: &Path,
) -> Option<Result<String, String>> {
    h.state_mut().figures_field = folder.display().to_string();
    h.run_steps(2);
    h.get_by_label("Save figures (PNG + SVG)").click();
    h.run_steps(2);
    h.state().figures_message.clone()
}

#[test]
fn residuals_tab_saves_the_cameras_figures_as_the_report_draws_them() {
    let bundle = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibrations/chiba-mvhand.yaml");
    let wb = Workbench::new(Some(rig_dir()), None, Some(bundle));
    // Tall enough that the button at the tab's foot is on screen.
    let mut h = Harness::builder()
        .with_size(egui::vec2(1500.0, 3000.0))
        .build_ui_state(|ui, wb: &mut Workbench| wb.ui(ui), wb);
    let dir = std::env::temp_dir().join(format!("tagan-figures-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    h.state_mut().tab = Tab::Residuals;
    h.state_mut().selected_camera = Some(8);
    h.state_mut().residuals = Some(stereo_left_residuals());
    let msg = save_figures_into(&mut h, &dir.join("out"));
    assert!(
        matches!(&msg, Some(Ok(m)) if m.starts_with("wrote 10 files")),
        "{msg:?}"
    );
    for stem in ["residuals", "histogram", "views", "coverage", "uncertainty"] {
        for ext in ["png", "svg"] {
            let p = dir.join("out").join(format!("stereo_left_{stem}.{ext}"));
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(len > 1000, "{} missing or empty", p.display());
        }
    }
    let svg = std::fs::read_to_string(dir.join("out/stereo_left_residuals.svg")).unwrap();
    assert!(
        svg.contains("stereo_left: residuals, arrows x"),
        "title in the SVG"
    );
    // The report's marks and limits: outliers beyond 3.717 sigma of the
    // bundle's corner noise, the lost corner, the 3x per-view line.
    let noise = h
        .state()
        .bundle
        .as_ref()
        .unwrap()
        .camera("stereo_left")
        .unwrap()
        .residuals
        .as_ref()
        .unwrap()
        .rms_px
        / std::f64::consts::SQRT_2;
    let key = format!(
        "beyond {} px",
        crate::plot::style::two_digits(3.717 * noise)
    );
    assert!(svg.contains(&key), "outlier key {key}");
    assert!(svg.contains("1 not projected"), "lost corner in the key");
    let bars = std::fs::read_to_string(dir.join("out/stereo_left_views.svg")).unwrap();
    assert!(bars.contains("3 x the camera"), "the per-view limit");
    let hist = std::fs::read_to_string(dir.join("out/stereo_left_histogram.svg")).unwrap();
    assert!(
        hist.contains("expected from corner noise"),
        "the expected law"
    );
    // A folder under a file: the error names it, the window keeps going.
    std::fs::write(dir.join("a_file"), "x").unwrap();
    let msg = save_figures_into(&mut h, &dir.join("a_file/out"));
    assert!(
        matches!(&msg, Some(Err(e)) if e.contains("a_file")),
        "{msg:?}"
    );
    h.get_by_label_contains("a_file");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The Capture tab on live streams (feature `live`): a rendered board held
/// still before the thumb pad through `multifilesrc`, and a source that
/// cannot open for the left pad. The thumb pad's row shows its kept view,
/// its bars, grid and next step; the left pad's turns red and names the
/// failing element; Stop is not needed (the stream ends) and the tab
/// returns to Start.
#[cfg(feature = "live")]
#[test]
fn capture_tab_shows_live_cameras_and_a_failing_one() {
    use rand::SeedableRng;

    use crate::geometry::{Iso3, Vec3};
    use crate::synth::render::{Checkerboard, ImageFormation, RayMap, render_board};
    let rig = Rig::load(&rig_dir()).unwrap();
    let cam = rig
        .cameras
        .iter()
        .find(|c| c.name == "thumb_pad")
        .unwrap()
        .model;
    let dir = std::env::temp_dir().join(format!("tagan-workbench-capture-{}", std::process::id()));
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let board = Checkerboard {
        cols: 8,
        rows: 5,
        square_m: 0.02,
        margin_squares: 0.5,
    };
    let rays = RayMap::new(cam.width, cam.height, 2, |u, v| {
        cam.unproject(&nalgebra::Vector2::new(u, v))
            .ok()
            .map(|d| [d.x, d.y, d.z])
    });
    let pose = Iso3::from_parts(
        nalgebra::Translation3::from(Vec3::new(-0.07, -0.04, 0.17)),
        nalgebra::UnitQuaternion::from_euler_angles(0.2, -0.1, 0.05),
    );
    let formation = ImageFormation {
        blur_sigma_px: 0.7,
        noise_sigma: 1.5,
        ..ImageFormation::default()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    for k in 0..72 {
        render_board(&board, &pose, &rays, &formation, &mut rng)
            .save(frames.join(format!("f_{k:05}.png")))
            .unwrap();
    }
    let mut wb = Workbench::new(Some(rig_dir()), None, None);
    wb.start_capture(
        vec![
            (
                "thumb_pad".into(),
                format!(
                    "multifilesrc location={}/f_%05d.png index=0 caps=image/png,framerate=120/1 ! pngdec",
                    frames.display()
                ),
            ),
            ("left_pad".into(), "filesrc location=/nonexistent/x.png ! pngdec".into()),
        ],
        dir.join("views"),
    );
    let mut h = harness(wb);
    let t0 = Instant::now();
    loop {
        h.step();
        let st = h.state().capture_status();
        let done = st.len() == 2 && st.iter().all(|s| s.ended || s.error.is_some());
        if done {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "{st:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
    for _ in 0..4 {
        h.step();
    }
    h.get_by_label_contains("thumb_pad: 1 views kept");
    // The failed camera's line says so and names the element.
    h.get_by_label_contains(
        "left_pad: 0 views kept, 0 fps - failed: camera `left_pad`: element `filesrc",
    );
    // Bars and the next step on both rows; the thumb pad's next step is
    // a real one (a single view kept: tilt the board).
    assert_eq!(h.query_all_by_label_contains("Skew ").count(), 2);
    h.get_by_label_contains("next: tilt the board");
    h.get_by_label("Start capture");
    let _ = std::fs::remove_dir_all(&dir);
}
