//! Corners of a capture set for the commands (see [`tagan::pipeline`]).

use anyhow::Result;

use tagan::bundle::Bundle;
use tagan::capture::CaptureSet;
use tagan::detect::DetectOptions;
use tagan::pipeline::{CornerSet, detect_capture_set, true_corner_set};
use tagan::rig::Rig;

/// What the corner search found.
pub type Found = CornerSet;

/// Detects the board of every image of `set`.
pub fn detect_set(set: &CaptureSet) -> Result<Found> {
    Ok(detect_capture_set(set, &DetectOptions::default()))
}

/// The true corners of a synthetic set (diagnostic).
pub fn true_set(rig: &Rig, set: &CaptureSet, truth: &Bundle, noise_px: f64) -> Result<Found> {
    Ok(true_corner_set(rig, set, truth, noise_px)?)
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
