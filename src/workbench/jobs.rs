//! Background jobs: detection + calibration, and the simulated catch, each
//! on its own thread, talking to the window through a channel so the
//! window never waits on them.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;

use eframe::egui;

use super::ViewKey;
use crate::bundle::Bundle;
use crate::calibrate::model_select::{ModelSelection, SelectOptions, calibrate_rig_selecting};
use crate::calibrate::rig_solve::{
    KinematicModel, RigCalibration, RigData, RigOptions, RigProgress,
};
use crate::capture::CaptureSet;
use crate::detect::DetectOptions;
use crate::pipeline::CornerSet;
use crate::rig::Rig;
use crate::sim::study::{StudyReport, StudyRow, run_rows};
use crate::sim::{CatchReport, SimOptions, TraceSample, run_trials, trace_trial};

/// What a job sends to the window.
pub enum JobMsg {
    /// Stage text and overall progress in [0, 1].
    Stage {
        /// E.g. `detecting 40/120 images`.
        text: String,
        /// Progress.
        fraction: f32,
    },
    /// The joint problem's cost after one solver step (pass 1 robust, 2
    /// plain).
    Cost {
        /// The kinematic model being fitted.
        model: KinematicModel,
        /// Pass.
        pass: u8,
        /// Step.
        iteration: u64,
        /// Cost, px^2.
        cost: f64,
    },
    /// Detection finished.
    Detected(CornerSet),
    /// Calibration finished.
    Solved(Box<SolveOutput>),
    /// Detection or calibration failed (the message to show).
    SolveFailed(String),
    /// The catch simulation finished.
    Catch(Box<CatchOutput>),
    /// The catch simulation or the study failed.
    CatchFailed(String),
    /// The study finished.
    Study(Box<StudyOutput>),
    /// The job is done (sent last).
    Finished,
}

/// A running job.
pub struct Job {
    /// Its messages.
    pub rx: Receiver<JobMsg>,
    /// Its thread (joined when it finishes, to surface a panic).
    pub handle: Option<JoinHandle<()>>,
}

/// What a solve produced.
pub struct SolveOutput {
    /// The whole-rig calibration.
    pub calibration: RigCalibration,
    /// The kinematic models fitted, their held-out prediction, the one used.
    pub selection: ModelSelection,
    /// Its bundle.
    pub bundle: Bundle,
    /// Views used / excluded by the user.
    pub used_views: usize,
    /// Excluded views.
    pub excluded_views: usize,
    /// Seconds for detection (0 when the corners were reused).
    pub detect_s: f64,
    /// Seconds for the calibration.
    pub solve_s: f64,
}

/// What the catch simulation produced.
pub struct CatchOutput {
    /// Monte Carlo with servoing.
    pub report: CatchReport,
    /// Monte Carlo without servoing (the plan alone).
    pub report_no_servo: CatchReport,
    /// Trial 0 traced with servoing.
    pub with_servo: Vec<TraceSample>,
    /// Trial 0 traced without servoing.
    pub without_servo: Vec<TraceSample>,
    /// Seconds.
    pub seconds: f64,
}

/// What the study produced.
pub struct StudyOutput {
    /// Its rows.
    pub report: StudyReport,
    /// Seconds.
    pub seconds: f64,
}

fn send(tx: &Sender<JobMsg>, ctx: &Option<egui::Context>, m: JobMsg) {
    // A closed window is not an error for the job: it just stops being heard.
    let _ = tx.send(m);
    if let Some(c) = ctx {
        c.request_repaint();
    }
}

/// The failed views of `corners` keyed by `(frame, camera)`.
pub fn failure_map(set: Option<&CaptureSet>, corners: &CornerSet) -> BTreeMap<ViewKey, String> {
    let mut out = BTreeMap::new();
    let Some(set) = set else { return out };
    let mut by_path: BTreeMap<&std::path::Path, ViewKey> = BTreeMap::new();
    for (f, fr) in set.frames.iter().enumerate() {
        for (k, p) in &fr.images {
            by_path.insert(p.as_path(), (f, *k));
        }
    }
    for (p, why) in &corners.failures {
        if let Some(key) = by_path.get(p.as_path()) {
            out.insert(*key, why.clone());
        }
    }
    out
}

/// What a solve needs.
pub struct SolveInput {
    /// The rig.
    pub rig: Arc<Rig>,
    /// The capture set.
    pub set: Arc<CaptureSet>,
    /// Corners from an earlier detection of the same set (skips detection).
    pub corners: Option<Arc<CornerSet>>,
    /// Views to leave out.
    pub excluded: Vec<ViewKey>,
    /// Solver options.
    pub options: RigOptions,
    /// The kinematic models to fit and how the one used is chosen.
    pub select: SelectOptions,
}

/// Starts detection (unless corners are given) and calibration.
pub fn spawn_solve(input: SolveInput, ctx: Option<egui::Context>) -> std::io::Result<Job> {
    let (tx, rx) = channel();
    let handle = std::thread::Builder::new()
        .name("tagan-solve".into())
        .spawn(move || {
            run_solve(&input, &tx, &ctx);
            send(&tx, &ctx, JobMsg::Finished);
        })?;
    Ok(Job {
        rx,
        handle: Some(handle),
    })
}

fn run_solve(input: &SolveInput, tx: &Sender<JobMsg>, ctx: &Option<egui::Context>) {
    let t0 = std::time::Instant::now();
    let corners: Arc<CornerSet> = match &input.corners {
        Some(c) => c.clone(),
        None => {
            let c = crate::pipeline::detect_capture_set_with_progress(
                &input.set,
                &DetectOptions::default(),
                &mut |d, n| {
                    send(
                        tx,
                        ctx,
                        JobMsg::Stage {
                            text: format!("detecting {d}/{n} images"),
                            fraction: 0.6 * d as f32 / n.max(1) as f32,
                        },
                    );
                },
            );
            send(tx, ctx, JobMsg::Detected(c.clone()));
            Arc::new(c)
        }
    };
    let detect_s = if input.corners.is_some() {
        0.0
    } else {
        t0.elapsed().as_secs_f64()
    };
    let mut dets = corners.detections.clone();
    let before = dets.len();
    for k in &input.excluded {
        dets.remove(k);
    }
    let excluded_views = before - dets.len();
    send(
        tx,
        ctx,
        JobMsg::Stage {
            text: format!(
                "solving: every camera alone, then the kinematic bundle adjustment ({} views{})",
                dets.len(),
                if excluded_views > 0 {
                    format!(", {excluded_views} excluded")
                } else {
                    String::new()
                }
            ),
            fraction: 0.65,
        },
    );
    let t1 = std::time::Instant::now();
    let (ptx, pctx) = (tx.clone(), ctx.clone());
    let progress = std::sync::Arc::new(move |p: RigProgress| {
        let m = match p {
            RigProgress::Camera { name, index, count } => JobMsg::Stage {
                text: format!("solving: camera {}/{count} ({name}) alone", index + 1),
                fraction: 0.65 + 0.2 * index as f32 / count.max(1) as f32,
            },
            RigProgress::Iteration {
                model,
                pass,
                iteration,
                cost,
            } => JobMsg::Cost {
                model,
                pass,
                iteration,
                cost,
            },
        };
        send(&ptx, &pctx, m);
    });
    let result = RigData::from_capture(&input.rig, &input.set, &dets).and_then(|data| {
        calibrate_rig_selecting(&input.rig, &data, &input.options, &input.select, progress)
    });
    match result {
        Ok((cal, selection)) => {
            let bundle = cal.to_bundle(
                &input.rig,
                &input.set.path.display().to_string(),
                "tagan workbench (kinematic bundle adjustment)",
            );
            send(
                tx,
                ctx,
                JobMsg::Solved(Box::new(SolveOutput {
                    calibration: cal,
                    selection,
                    bundle,
                    used_views: dets.len(),
                    excluded_views,
                    detect_s,
                    solve_s: t1.elapsed().as_secs_f64(),
                })),
            );
        }
        Err(e) => send(tx, ctx, JobMsg::SolveFailed(format!("calibration: {e}"))),
    }
}

/// What the catch simulation needs.
pub struct CatchInput {
    /// The rig.
    pub rig: Arc<Rig>,
    /// The world's true calibration.
    pub truth: Bundle,
    /// The bundle the controller runs on.
    pub bundle: Bundle,
    /// Options (trials, seed).
    pub options: SimOptions,
}

/// Starts the catch simulation.
pub fn spawn_catch(input: CatchInput, ctx: Option<egui::Context>) -> std::io::Result<Job> {
    let (tx, rx) = channel();
    let handle = std::thread::Builder::new()
        .name("tagan-catch".into())
        .spawn(move || {
            let t0 = std::time::Instant::now();
            let mut on = input.options.clone();
            on.controller.servo = true;
            let mut off = input.options.clone();
            off.controller.servo = false;
            let stage = |text: &str, fraction| {
                send(
                    &tx,
                    &ctx,
                    JobMsg::Stage {
                        text: text.into(),
                        fraction,
                    },
                )
            };
            stage("catch: tracing throw 0", 0.05);
            let r = (|| {
                let (_, with_servo) = trace_trial(&input.rig, &input.truth, &input.bundle, &on, 0)?;
                let (_, without_servo) =
                    trace_trial(&input.rig, &input.truth, &input.bundle, &off, 0)?;
                stage(
                    &format!("catch: {} Monte Carlo throws with servoing", on.trials),
                    0.2,
                );
                let report = run_trials(&input.rig, &input.truth, &input.bundle, &on)?;
                stage(
                    &format!("catch: {} Monte Carlo throws without servoing", off.trials),
                    0.6,
                );
                let report_no_servo = run_trials(&input.rig, &input.truth, &input.bundle, &off)?;
                Ok::<_, crate::sim::SimError>(CatchOutput {
                    report,
                    report_no_servo,
                    with_servo,
                    without_servo,
                    seconds: t0.elapsed().as_secs_f64(),
                })
            })();
            match r {
                Ok(out) => send(&tx, &ctx, JobMsg::Catch(Box::new(out))),
                Err(e) => send(&tx, &ctx, JobMsg::CatchFailed(format!("catch: {e}"))),
            }
            send(&tx, &ctx, JobMsg::Finished);
        })?;
    Ok(Job {
        rx,
        handle: Some(handle),
    })
}

/// Starts the study ([`crate::sim::study`]): `input.bundle` is the
/// calibrated one, every row with `input.options`.
pub fn spawn_study(input: CatchInput, ctx: Option<egui::Context>) -> std::io::Result<Job> {
    let (tx, rx) = channel();
    let handle = std::thread::Builder::new()
        .name("tagan-study".into())
        .spawn(move || {
            let t0 = std::time::Instant::now();
            let o = &input.options;
            let rows = StudyRow::table_with_loss(o.world.hand.drop);
            let mut progress = |k: usize, n: usize| {
                let text = format!("study: row {}/{n} ({} throws each)", k + 1, o.trials);
                let fraction = k as f32 / n.max(1) as f32;
                send(&tx, &ctx, JobMsg::Stage { text, fraction });
            };
            let r = run_rows(
                &input.rig,
                &input.truth,
                &input.bundle,
                o,
                &rows,
                &mut progress,
            );
            let m = match r {
                Ok(report) => JobMsg::Study(Box::new(StudyOutput {
                    report,
                    seconds: t0.elapsed().as_secs_f64(),
                })),
                Err(e) => JobMsg::CatchFailed(format!("study: {e}")),
            };
            send(&tx, &ctx, m);
            send(&tx, &ctx, JobMsg::Finished);
        })?;
    Ok(Job {
        rx,
        handle: Some(handle),
    })
}
