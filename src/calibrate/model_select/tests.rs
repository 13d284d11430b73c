//! The model table's rules, each on the smallest case that breaks it.

use std::sync::OnceLock;

use super::*;
use crate::bundle::Bundle;
use crate::capture::CaptureSet;
use crate::synth::{SynthOptions, synthesize, true_corners};

fn score(model: KinematicModel, median: Option<f64>) -> ModelScore {
    ModelScore {
        model,
        train_rms_px: median,
        held_out_median_px: median,
        held_out_max_px: median,
        folds: 3,
        failed_folds: Vec::new(),
        skipped_cameras: 0,
        skipped_targets: 0,
        per_camera: Vec::new(),
        error: None,
    }
}

#[test]
fn the_simpler_model_wins_within_the_margin_only() {
    use KinematicModel::*;
    let pick = |a, b| choose(&[score(Rigid, a), score(JointOffsets, b)], 2).0;
    assert_eq!(pick(Some(1.04), Some(1.0)), Rigid);
    assert_eq!(pick(Some(1.06), Some(1.0)), JointOffsets);
    assert_eq!(pick(Some(5.6), Some(1.06)), JointOffsets);
    assert_eq!(pick(None, Some(2.0)), JointOffsets);
    assert_eq!(pick(Some(0.5), Some(2.0)), Rigid);
    assert_eq!(choose(&[score(JointOffsets, None)], 1).0, JointOffsets);
}

#[test]
fn median_of_even_and_odd_counts() {
    assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
    assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), Some(2.5));
    assert_eq!(median(&mut []), None);
}

/// A model whose folds failed never wins over one whose folds all
/// solved, however well its solved folds predict.
#[test]
fn a_model_with_failed_folds_loses_to_one_without() {
    use KinematicModel::*;
    let mut jo = score(JointOffsets, Some(0.5));
    jo.failed_folds = vec!["fold: singular".into()];
    let chosen = choose(&[score(Rigid, Some(2.0)), jo.clone()], 2).0;
    assert_eq!(chosen, Rigid, "a failed fold must count against its model");
    // Both with failures: the fewer failures win.
    let mut rigid = score(Rigid, Some(2.0));
    rigid.failed_folds = vec!["a".into(), "b".into()];
    assert_eq!(choose(&[rigid, jo], 2).0, JointOffsets);
}

/// The default rig on 12 true-corner frames (0.1 px noise), made once.
fn world() -> &'static (Rig, RigData) {
    static WORLD: OnceLock<(Rig, RigData)> = OnceLock::new();
    WORLD.get_or_init(|| {
        let rig = crate::testdata::rig("chiba-mvhand");
        let dir = std::env::temp_dir().join(format!("tagan-model-select-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let opts = SynthOptions {
            seed: 5,
            frames: 12,
            supersampling: 1,
            ..SynthOptions::default()
        };
        let s = synthesize(&rig, None, &dir, &opts).unwrap();
        let truth = Bundle::load(&s.truth_path, &rig).unwrap();
        let set = CaptureSet::load(&s.manifest_path).unwrap();
        let det = true_corners(&rig, &truth, &set, 0.1, 5).unwrap();
        let data = RigData::from_capture(&rig, &set, &det).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        (rig, data)
    })
}

fn solved(rig: &Rig, data: &RigData, opts: &RigOptions) -> SolvedRig {
    let progress: std::sync::Arc<dyn Fn(RigProgress) + Send + Sync> = std::sync::Arc::new(|_| {});
    solve_rig(rig, data, opts, &progress).unwrap()
}

/// Folds are contiguous blocks in capture order: neighbouring frames of a
/// recording (nearly the same view) fall in the same fold, so a model
/// cannot predict a held-out frame from its twin.
#[test]
fn folds_are_contiguous_blocks_of_frames() {
    let (rig, data) = world();
    let s = solved(rig, data, &RigOptions::default());
    let frames: Vec<usize> = s
        .fit
        .problem
        .observations
        .iter()
        .map(|o| o.frame)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let folds = fold_frames(&s.fit.problem, 5);
    assert_eq!(folds.len(), 5);
    let joined: Vec<usize> = folds.iter().flatten().copied().collect();
    assert_eq!(joined, frames, "folds {folds:?}");
    let sizes: Vec<usize> = folds.iter().map(BTreeSet::len).collect();
    assert!(
        sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1,
        "{sizes:?}"
    );
}

/// Each fold's fit starts where the fit to every frame started, not from
/// that fit (which saw the held-out frames): moving the full fit's state
/// far off changes no held-out number.
#[test]
fn folds_do_not_start_from_the_full_fit() {
    let (rig, data) = world();
    let opts = RigOptions::default();
    let s = solved(rig, data, &opts);
    let intact = score_model(rig, &opts, Ok(&s), 4);
    let mut moved = solved(rig, data, &opts);
    let off = crate::geometry::Iso3::translation(0.3, -0.2, 0.5);
    for p in moved.fit.state.cam_from_parent.iter_mut() {
        *p = off * *p;
    }
    for b in moved.fit.state.mount_from_board.iter_mut() {
        *b = off * *b;
    }
    let after = score_model(rig, &opts, Ok(&moved), 4);
    assert_eq!(intact.failed_folds, after.failed_folds);
    assert_eq!(intact.held_out_median_px, after.held_out_median_px);
    assert_eq!(intact.per_camera, after.per_camera);
}

/// A camera with fewer than three training views in a fold is not scored
/// in it: one camera keeps only three views, and in leave-one-frame-out
/// each of its folds trains it on two.
#[test]
fn a_camera_without_enough_training_views_is_not_scored() {
    let (rig, data) = world();
    let x = rig
        .cameras
        .iter()
        .position(|c| c.name == "palm_left")
        .unwrap();
    let mut data = data.clone();
    data.views[x].views.sort_by_key(|v| v.frame);
    data.views[x].views.truncate(3);
    let opts = RigOptions::default();
    let s = solved(rig, &data, &opts);
    assert!(
        s.fit.problem.unknowns().pose[x],
        "palm_left solved in the full fit"
    );
    let sc = score_model(rig, &opts, Ok(&s), 12);
    let cam = &sc.per_camera[x];
    assert_eq!(
        cam.folds, 0,
        "palm_left scored on two training views: {cam:?}"
    );
    assert_eq!(cam.skipped, 3, "{cam:?}");
    let per: usize = sc.per_camera.iter().map(|c| c.skipped).sum();
    assert_eq!(sc.skipped_cameras, per, "{sc:?}");
    assert_eq!(sc.skipped_targets, 0, "{sc:?}");
}

/// A target with too few training frames is not scored, while a camera
/// that also sees a target with enough keeps its scored corners there:
/// camera 0 on target 0 in frames 0-7 and on target 1 in frames 0-3 only,
/// frames 0 and 1 held out (target 1 trains on two frames).
#[test]
fn a_target_without_enough_training_views_is_not_scored() {
    let (rig, data) = world();
    let s = solved(rig, data, &RigOptions::default());
    let mut p = s.fit.problem.clone();
    let o = p.observations[0];
    let view = |frame, board| KinObservation {
        camera: 0,
        frame,
        board,
        ..o
    };
    p.observations = (0..8).map(|f| view(f, 0)).collect();
    p.observations.extend((0..4).map(|f| view(f, 1)));
    let held: BTreeSet<usize> = [0, 1].into();
    let a = admitted(&p, &held);
    assert_eq!(a.targets[..2], [true, false], "{a:?}");
    assert!(a.cameras[0], "{a:?}");
    let r = predict_frames(&p, &s.start, &held, &a);
    assert_eq!(r.skipped_targets, 1);
    assert!(!r.skipped_cameras[0]);
    assert_eq!(
        r.per_camera[0].1, 2,
        "camera 0's two held-out views of target 0"
    );
    // With target 1 dropped the camera's own count decides: two training
    // frames of target 0 take it out too.
    p.observations = (0..4).map(|f| view(f, 0)).collect();
    let a = admitted(&p, &held);
    assert!(!a.cameras[0] && !a.targets[0], "{a:?}");
}
