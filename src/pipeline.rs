//! The steps the CLI, the demo and the workbench share: corners of a
//! capture set (detected, or the synthetic truth), ready for the solvers.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::bundle::Bundle;
use crate::calibrate::{Detections, ViewCorners};
use crate::capture::CaptureSet;
use crate::detect::{Corner, DetectOptions, detect_files};
use crate::rig::Rig;

/// What the corner search found in a capture set.
#[derive(Debug, Clone, Default)]
pub struct CornerSet {
    /// Views with a board, keyed by `(frame, capture camera)`.
    pub detections: Detections,
    /// Images without a board, or unreadable: `(path, why)`.
    pub failures: Vec<(PathBuf, String)>,
}

/// Detects the board of every image of `set` (in parallel); an image that
/// cannot be read or shows no board is listed in `failures` and the rest go
/// on.
pub fn detect_capture_set(set: &CaptureSet, opts: &DetectOptions) -> CornerSet {
    detect_capture_set_with_progress(set, opts, &mut |_, _| {})
}

/// Images detected per batch between progress reports (each batch runs in
/// parallel).
const PROGRESS_BATCH: usize = 8;

/// [`detect_capture_set`], reporting `(images done, total)` after every
/// batch of [`PROGRESS_BATCH`] images (for a progress bar).
pub fn detect_capture_set_with_progress(
    set: &CaptureSet,
    opts: &DetectOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> CornerSet {
    let mut detections = BTreeMap::new();
    let mut failures = Vec::new();
    let total: usize = set.frames.iter().map(|f| f.images.len()).sum();
    let mut done = 0;
    progress(0, total);
    for (k, cam) in set.cameras.iter().enumerate() {
        let items: Vec<(usize, PathBuf)> = set
            .frames
            .iter()
            .enumerate()
            .filter_map(|(f, fr)| fr.images.get(&k).map(|p| (f, p.clone())))
            .collect();
        let board = &set.board_of(k).spec;
        for chunk in items.chunks(PROGRESS_BATCH) {
            let paths: Vec<PathBuf> = chunk.iter().map(|(_, p)| p.clone()).collect();
            let results = detect_files(&paths, board, cam.bayer, opts);
            for ((f, path), r) in chunk.iter().zip(results) {
                let det = match r.result {
                    Ok(det) => det,
                    Err(e) => {
                        failures.push((path.clone(), e.to_string()));
                        continue;
                    }
                };
                match image::image_dimensions(path) {
                    Ok((w, h)) => {
                        detections.insert(
                            (*f, k),
                            ViewCorners {
                                frame: *f,
                                label: path.display().to_string(),
                                image_size: (w, h),
                                corners: det.corners.iter().map(Corner::observation).collect(),
                            },
                        );
                    }
                    Err(e) => failures.push((path.clone(), format!("reading its size: {e}"))),
                }
            }
            done += chunk.len();
            progress(done, total);
        }
    }
    CornerSet {
        detections,
        failures,
    }
}

/// The true corners of a synthetic set made from `truth`, with Gaussian
/// noise of `noise_px`, instead of detection (tells detector error from
/// solver error).
pub fn true_corner_set(
    rig: &Rig,
    set: &CaptureSet,
    truth: &Bundle,
    noise_px: f64,
) -> Result<CornerSet, crate::synth::SynthError> {
    Ok(CornerSet {
        detections: crate::synth::true_corners(rig, truth, set, noise_px, 1)?,
        failures: Vec::new(),
    })
}
