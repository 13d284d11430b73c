//! What the calibration is fitted to: the corners found in each view, per
//! camera, and the corners of a whole capture set.

use std::collections::BTreeMap;

use nalgebra::Vector2;

/// Corners seen in one view (one image).
#[derive(Debug, Clone, PartialEq)]
pub struct ViewCorners {
    /// Frame id shared by the cameras that saw the board at the same time
    /// (stereo pairs are matched on it).
    pub frame: usize,
    /// What to call the view in messages (the image path).
    pub label: String,
    /// Image size `(width, height)` the corners were found in.
    pub image_size: (u32, u32),
    /// `(corner id, pixel, weight)`.
    pub corners: Vec<(usize, Vector2<f64>, f64)>,
}

/// One camera's views.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraViews {
    /// Camera name.
    pub name: String,
    /// Its views.
    pub views: Vec<ViewCorners>,
}

/// Corners found in a capture set, keyed by `(frame, capture-set camera
/// index)`.
pub type Detections = BTreeMap<(usize, usize), ViewCorners>;
