//! Plots of one simulated throw, like the paper's Fig. 7 (estimated vs
//! true ball trajectory) and Fig. 8 (hand trajectory with and without the
//! correction), drawn with [`crate::plot`] (PNG, and SVG beside it).

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use plotters::style::RGBColor;

use super::{SimError, TraceSample};
use crate::plot::style::{BLUE, GREEN, WARN as RED};
use crate::plot::{AxisKind, Lines, Series, write_figure};

const BLACK: RGBColor = RGBColor(0, 0, 0);
const GREY: RGBColor = RGBColor(140, 140, 140);

fn series<'a>(
    label: &'a str,
    points: &'a [(f64, f64)],
    colour: RGBColor,
    dashed: bool,
) -> Series<'a> {
    Series {
        label,
        points,
        colour,
        dashed,
    }
}

/// `(t, mm)` per axis of `v(sample)` (m), over the samples where it exists.
fn per_axis(
    samples: &[TraceSample],
    v: impl Fn(&TraceSample) -> Option<Vector3<f64>>,
) -> [Vec<(f64, f64)>; 3] {
    [0, 1, 2].map(|k| {
        samples
            .iter()
            .filter_map(|s| v(s).map(|d| (s.t, d[k] * 1e3)))
            .collect()
    })
}

/// `(x, z)` of `p(sample)`, the side view.
fn side<'a>(
    samples: impl IntoIterator<Item = &'a TraceSample>,
    p: impl Fn(&TraceSample) -> Option<Vector3<f64>>,
) -> Vec<(f64, f64)> {
    samples
        .into_iter()
        .filter_map(|s| p(s).map(|v| (v.x, v.z)))
        .collect()
}

/// A time series in mm per axis: x, y, z.
fn xyz_series(axes: &[Vec<(f64, f64)>; 3]) -> [Series<'_>; 3] {
    [
        series("x", &axes[0], RED, false),
        series("y", &axes[1], GREEN, false),
        series("z", &axes[2], BLUE, false),
    ]
}

/// Writes the four figures into `dir` and returns their PNG paths (each
/// with its SVG beside it), from the same throw simulated with and without
/// servoing:
/// * `fig7_ball_xz.png`: the true ball path and the controller's estimate
///   (side view, x-z);
/// * `fig7_estimate_error.png`: estimate minus truth (mm) over time;
/// * `fig8_hand_xz.png`: the palm centre's path with and without the
///   correction, and the ball's last 0.15 s;
/// * `fig8_correction.png`: the hand's displacement from the uncorrected
///   plan (mm) over time, with servoing.
pub fn write_plots(
    dir: &Path,
    with_servo: &[TraceSample],
    without_servo: &[TraceSample],
) -> Result<Vec<PathBuf>, SimError> {
    std::fs::create_dir_all(dir).map_err(|e| SimError::Plot(format!("{}: {e}", dir.display())))?;
    let mut out = Vec::new();
    let mut put = |name: &str, fig: &Lines<'_>| -> Result<(), SimError> {
        let files =
            write_figure(&dir.join(name), fig).map_err(|e| SimError::Plot(e.to_string()))?;
        out.push(files.png);
        Ok(())
    };
    let ball = side(with_servo, |t| Some(t.ball));
    let est = side(with_servo, |t| t.estimate);
    put(
        "fig7_ball_xz.png",
        &Lines {
            title: "Ball: true vs estimate (side view)",
            x_label: "x (m)",
            x_kind: AxisKind::Plain,
            y_label: "z (m)",
            series: &[
                series("true", &ball, BLACK, false),
                series("estimate", &est, RED, true),
            ],
        },
    )?;
    let error = per_axis(with_servo, |t| t.estimate.map(|e| e - t.ball));
    put(
        "fig7_estimate_error.png",
        &Lines {
            title: "Estimate - true ball position",
            x_label: "time",
            x_kind: AxisKind::Seconds,
            y_label: "mm",
            series: &xyz_series(&error),
        },
    )?;
    let last_t = with_servo.last().map_or(f64::INFINITY, |s| s.t);
    let recent = with_servo.iter().filter(|t| t.t > last_t - 0.15);
    let ball_near = side(recent, |t| Some(t.ball));
    let hand_on = side(with_servo, |t| Some(t.hand));
    let hand_off = side(without_servo, |t| Some(t.hand));
    put(
        "fig8_hand_xz.png",
        &Lines {
            title: "Palm centre with and without correction",
            x_label: "x (m)",
            x_kind: AxisKind::Plain,
            y_label: "z (m)",
            series: &[
                series("without servo", &hand_off, GREY, false),
                series("with servo", &hand_on, BLUE, false),
                series("ball (last 0.15 s)", &ball_near, BLACK, true),
            ],
        },
    )?;
    let correction = per_axis(with_servo, |t| Some(t.hand - t.hand_plan));
    put(
        "fig8_correction.png",
        &Lines {
            title: "Hand minus uncorrected plan (with servo)",
            x_label: "time",
            x_kind: AxisKind::Seconds,
            y_label: "mm",
            series: &xyz_series(&correction),
        },
    )?;
    Ok(out)
}
