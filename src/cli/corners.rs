//! Corners of a capture set: from the detector, or (a diagnostic) the true
//! corners of a synthetic set.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result};

use tagan::bundle::Bundle;
use tagan::calibrate::ViewCorners;
use tagan::calibrate::rig_solve::Detections;
use tagan::capture::CaptureSet;
use tagan::detect::{DetectOptions, detect_files};
use tagan::rig::Rig;

/// What the corner search found.
pub struct Found {
    /// Views with a board, keyed by `(frame, capture camera)`.
    pub detections: Detections,
    /// Images without a board, or unreadable: `(path, why)`.
    pub failures: Vec<(PathBuf, String)>,
}

/// Detects the board of every image of `set` (in parallel).
pub fn detect_set(set: &CaptureSet) -> Result<Found> {
    let opts = DetectOptions::default();
    let mut detections = BTreeMap::new();
    let mut failures = Vec::new();
    for (k, cam) in set.cameras.iter().enumerate() {
        let items: Vec<(usize, PathBuf)> = set
            .frames
            .iter()
            .enumerate()
            .filter_map(|(f, fr)| fr.images.get(&k).map(|p| (f, p.clone())))
            .collect();
        let paths: Vec<PathBuf> = items.iter().map(|(_, p)| p.clone()).collect();
        let board = &set.board_of(k).spec;
        let results = detect_files(&paths, board, cam.bayer, &opts);
        for ((f, path), r) in items.iter().zip(results) {
            match r.result {
                Ok(det) => {
                    let (w, h) = image::image_dimensions(path)
                        .with_context(|| format!("reading the size of {}", path.display()))?;
                    detections.insert(
                        (*f, k),
                        ViewCorners {
                            frame: *f,
                            label: path.display().to_string(),
                            image_size: (w, h),
                            corners: det.corners.iter().map(|c| (c.id, c.px, 1.0)).collect(),
                        },
                    );
                }
                Err(e) => failures.push((path.clone(), e.to_string())),
            }
        }
    }
    Ok(Found {
        detections,
        failures,
    })
}

/// The true corners of a synthetic set made from `truth` (with Gaussian
/// noise), instead of detection: isolates the solver from the detector.
pub fn true_set(rig: &Rig, set: &CaptureSet, truth: &Bundle, noise_px: f64) -> Result<Found> {
    let detections = tagan::synth::true_corners(rig, truth, set, noise_px, 1)?;
    Ok(Found {
        detections,
        failures: Vec::new(),
    })
}

/// Prints what could not be used.
pub fn report_failures(found: &Found) {
    if found.failures.is_empty() {
        return;
    }
    eprintln!("{} images without a usable board:", found.failures.len());
    for (p, why) in found.failures.iter().take(20) {
        eprintln!("  {}: {why}", p.display());
    }
    if found.failures.len() > 20 {
        eprintln!("  ... and {} more", found.failures.len() - 20);
    }
}
