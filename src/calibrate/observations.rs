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
    /// `(corner id, pixel, weight)`: the weight is the corner's information,
    /// `1 / sigma^2` (px^-2; the detector's `Corner::sigma_px`),
    /// taken relative to the other corners (see [`CornerWeights`]).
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

/// How the solvers weigh the corners of [`ViewCorners::corners`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CornerWeights {
    /// Every corner alike (OpenCV's objective).
    Equal,
    /// By the weight each corner carries (the detector's `1 / sigma_px^2`),
    /// relative to the median of the corners fitted together, so that a
    /// typical corner weighs 1 and robust loss scales stay in pixels.
    #[default]
    FromDetector,
}

impl CornerWeights {
    /// The weigher of the corners of `views` (fitted together).
    pub fn weigher<'a>(self, views: impl IntoIterator<Item = &'a ViewCorners>) -> Weigher {
        let median = match self {
            CornerWeights::Equal => None,
            CornerWeights::FromDetector => {
                let mut w: Vec<f64> = views
                    .into_iter()
                    .flat_map(|v| v.corners.iter().map(|c| c.2))
                    .filter(|w| w.is_finite() && *w > 0.0)
                    .collect();
                w.sort_by(f64::total_cmp);
                w.get(w.len() / 2).copied()
            }
        };
        Weigher { median }
    }
}

/// Maps a corner's weight to its solver weight ([`CornerWeights::weigher`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weigher {
    median: Option<f64>,
}

impl Weigher {
    /// The solver weight of a corner of weight `w`: 1 for equal weights;
    /// otherwise `w / median`, and 1 for a weight that is not a positive
    /// number (such a corner is treated as typical, not dropped).
    pub fn weight(&self, w: f64) -> f64 {
        match self.median {
            Some(m) if w.is_finite() && w > 0.0 => w / m,
            _ => 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_relative_to_the_median() {
        let v = ViewCorners {
            frame: 0,
            label: "v".into(),
            image_size: (10, 10),
            corners: [100.0, 400.0, 25.0, f64::NAN]
                .iter()
                .enumerate()
                .map(|(i, w)| (i, Vector2::zeros(), *w))
                .collect(),
        };
        let d = CornerWeights::FromDetector.weigher([&v]);
        assert_eq!(d.weight(100.0), 1.0);
        assert_eq!(d.weight(400.0), 4.0);
        assert_eq!(d.weight(f64::NAN), 1.0);
        let e = CornerWeights::Equal.weigher([&v]);
        assert_eq!(e.weight(400.0), 1.0);
    }
}
