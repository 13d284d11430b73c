//! Images to frames: images of different cameras grouped by stamp, each
//! checked against the joint recording (inside it, no gap, the arm still),
//! then thinned.

use std::collections::BTreeMap;

use super::{Dropped, ImportOptions};
use crate::capture::trajectory::JointTrajectory;

/// One image written to the staging folder.
#[derive(Debug, Clone, PartialEq)]
pub struct StagedImage {
    /// Rig camera index.
    pub camera: usize,
    /// Its stamp, s.
    pub time_s: f64,
    /// Path relative to the output folder.
    pub file: String,
}

/// A frame kept: its stamp and its images by rig camera index.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The frame's stamp: its earliest image's.
    pub time_s: f64,
    /// Images by rig camera index.
    pub images: BTreeMap<usize, StagedImage>,
}

/// Half-width of the window the arm's speed at an image is measured over
/// (a central difference of the joint recording across it), s.
pub const SPEED_HALF_WINDOW_S: f64 = 0.05;

/// Frames are grouped from images no further apart than this, s: the
/// option, else half the shortest image period of any camera with images,
/// a camera's period being the shorter of its rig frame rate's and its
/// median recorded one (a sparse recording does not widen the tolerance
/// past what the cameras can do).
pub fn sync_tolerance_s(images: &[StagedImage], rate_hz: &[f64], opts: &ImportOptions) -> f64 {
    if let Some(ms) = opts.sync_ms {
        return ms * 1e-3;
    }
    let mut shortest = f64::INFINITY;
    for (c, rate) in rate_hz.iter().enumerate() {
        let mut t: Vec<f64> = images
            .iter()
            .filter(|i| i.camera == c)
            .map(|i| i.time_s)
            .collect();
        if t.is_empty() {
            continue;
        }
        t.sort_by(f64::total_cmp);
        let mut d: Vec<f64> = t
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .collect();
        d.sort_by(f64::total_cmp);
        let nominal = if *rate > 0.0 {
            1.0 / rate
        } else {
            f64::INFINITY
        };
        let recorded = d.get(d.len() / 2).copied().unwrap_or(f64::INFINITY);
        shortest = shortest.min(nominal.min(recorded));
    }
    if shortest.is_finite() {
        0.5 * shortest
    } else {
        0.0
    }
}

/// Groups images (any order) into frames: an image joins the open frame
/// when it is within `tol_s` of the frame's first image and its camera is
/// not in it yet.
pub fn group(mut images: Vec<StagedImage>, tol_s: f64) -> Vec<Frame> {
    images.sort_by(|a, b| a.time_s.total_cmp(&b.time_s).then(a.camera.cmp(&b.camera)));
    let mut frames: Vec<Frame> = Vec::new();
    for img in images {
        match frames.last_mut() {
            Some(f) if img.time_s - f.time_s <= tol_s && !f.images.contains_key(&img.camera) => {
                f.images.insert(img.camera, img);
            }
            _ => frames.push(Frame {
                time_s: img.time_s,
                images: BTreeMap::from([(img.camera, img)]),
            }),
        }
    }
    frames
}

/// Why the joints at `t` are not usable, if they are not.
fn joint_problem(traj: &JointTrajectory, t: f64, opts: &ImportOptions) -> Option<String> {
    let max_gap_s = opts.max_gap_ms * 1e-3;
    if let Err(e) = traj.sample(t, max_gap_s) {
        return Some(e.to_string());
    }
    if opts.max_speed_rad_s.is_finite() {
        let (first, last) = traj.span_s();
        let (a, b) = (
            (t - SPEED_HALF_WINDOW_S).max(first),
            (t + SPEED_HALF_WINDOW_S).min(last),
        );
        let (qa, qb) = (traj.sample(a, f64::INFINITY), traj.sample(b, f64::INFINITY));
        if let (Ok(qa), Ok(qb)) = (qa, qb)
            && b > a
        {
            let v =
                qa.q.iter()
                    .zip(&qb.q)
                    .map(|(x, y)| (y - x).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / (b - a);
            if v > opts.max_speed_rad_s {
                return Some(format!(
                    "the arm moves at {v:.3} rad/s (joint speed norm), above --max-speed {} rad/s",
                    opts.max_speed_rad_s
                ));
            }
        }
    }
    None
}

/// Checks every image of every frame against the joints; an image whose
/// joints are unusable leaves its frame (one [`Dropped`] per frame names
/// them and the first reason), and a frame with no image left is dropped.
/// Returns the frames kept and the images removed (relative paths).
pub fn check(
    frames: Vec<Frame>,
    traj: &JointTrajectory,
    names: &[String],
    opts: &ImportOptions,
    dropped: &mut Vec<Dropped>,
) -> (Vec<Frame>, Vec<String>) {
    let (mut kept, mut removed) = (Vec::new(), Vec::new());
    for mut f in frames {
        let mut reason = None;
        let mut cams = Vec::new();
        f.images
            .retain(|c, img| match joint_problem(traj, img.time_s, opts) {
                None => true,
                Some(r) => {
                    reason.get_or_insert(r);
                    cams.push(names[*c].clone());
                    removed.push(img.file.clone());
                    false
                }
            });
        if let Some(reason) = reason {
            dropped.push(Dropped {
                time_s: f.time_s,
                cameras: cams,
                reason: if f.images.is_empty() {
                    reason
                } else {
                    format!("{reason} (the frame keeps its other cameras)")
                },
            });
        }
        if let Some(t) = f.images.values().map(|i| i.time_s).min_by(f64::total_cmp) {
            f.time_s = t;
            kept.push(f);
        }
    }
    (kept, removed)
}

/// Keeps every `every`-th frame and, of those, none closer than
/// `min_interval_s` to the previous one kept; returns the thinned-out
/// frames' images.
pub fn thin(frames: &mut Vec<Frame>, opts: &ImportOptions) -> (usize, Vec<String>) {
    let every = opts.every.max(1);
    let mut last: Option<f64> = None;
    let mut removed = Vec::new();
    let before = frames.len();
    let mut k = 0;
    frames.retain(|f| {
        let keep = k % every == 0 && last.is_none_or(|l| f.time_s - l >= opts.min_interval_s);
        k += 1;
        if keep {
            last = Some(f.time_s);
        } else {
            removed.extend(f.images.values().map(|i| i.file.clone()));
        }
        keep
    });
    (before - frames.len(), removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(camera: usize, t: f64) -> StagedImage {
        StagedImage {
            camera,
            time_s: t,
            file: format!("{camera}_{t}"),
        }
    }

    #[test]
    fn groups_by_stamp_drops_moving_frames_and_thins() {
        let images = vec![
            img(1, 1.0002),
            img(0, 0.9999),
            img(0, 2.0),
            img(0, 2.0003),
            img(1, 3.0),
        ];
        let frames = group(images.clone(), 0.5e-3);
        assert_eq!(frames.len(), 4);
        assert_eq!(frames[0].images.len(), 2);
        assert_eq!(frames[0].time_s, 0.9999);
        let opts = ImportOptions::default();
        assert!((sync_tolerance_s(&images, &[120.0, 120.0], &opts) - 0.5 / 120.0).abs() < 1e-9);
        assert!((sync_tolerance_s(&images, &[0.1, 0.1], &opts) - 0.5).abs() < 1e-3);
        // Still until 2.5 s, then moving at 1 rad/s.
        let times: Vec<f64> = (0..=40).map(|k| k as f64 * 0.1).collect();
        let rows = times.iter().map(|t| vec![(t - 2.5f64).max(0.0)]).collect();
        let traj = JointTrajectory::new(vec!["a".into()], times, rows).unwrap();
        let mut dropped = Vec::new();
        let mut opts = ImportOptions {
            max_gap_ms: 200.0,
            ..ImportOptions::default()
        };
        let names = vec!["c0".to_string(), "c1".to_string()];
        let (kept, removed) = check(frames.clone(), &traj, &names, &opts, &mut dropped);
        assert_eq!(kept.len(), 3);
        assert_eq!(removed, vec!["1_3".to_string()]);
        assert!(dropped[0].reason.contains("rad/s"), "{dropped:?}");
        opts.max_speed_rad_s = f64::INFINITY;
        let (mut kept, _) = check(frames, &traj, &names, &opts, &mut Vec::new());
        assert_eq!(kept.len(), 4);
        opts.every = 2;
        let (n, removed) = thin(&mut kept, &opts);
        assert_eq!((n, kept.len(), removed.len()), (2, 2, 2));
    }
}
