//! PNG plots of one simulated throw, like the paper's Fig. 7 (estimated vs
//! true ball trajectory) and Fig. 8 (hand trajectory with and without the
//! correction), drawn with [`crate::plot`].

use std::path::{Path, PathBuf};

use plotters::style::RGBColor;

use super::{SimError, TraceSample};
use crate::plot::{Lines, Series, write_figure};

const BLACK: RGBColor = RGBColor(0, 0, 0);
const RED: RGBColor = RGBColor(210, 30, 30);
const BLUE: RGBColor = RGBColor(30, 70, 220);
const GREY: RGBColor = RGBColor(140, 140, 140);
const GREEN: RGBColor = RGBColor(20, 150, 60);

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

/// Writes the four figures into `dir` and returns their paths, from the
/// same throw simulated with and without servoing:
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
    let plot_err = |e: crate::plot::PlotError| SimError::Plot(e.to_string());
    let xz = |s: &[TraceSample], f: fn(&TraceSample) -> Option<(f64, f64)>| -> Vec<(f64, f64)> {
        s.iter().filter_map(f).collect()
    };
    let ball = xz(with_servo, |t| Some((t.ball.x, t.ball.z)));
    let est = xz(with_servo, |t| t.estimate.map(|e| (e.x, e.z)));
    let hand_on = xz(with_servo, |t| Some((t.hand.x, t.hand.z)));
    let hand_off = xz(without_servo, |t| Some((t.hand.x, t.hand.z)));
    let mut out = Vec::new();

    let path = dir.join("fig7_ball_xz.png");
    write_figure(
        &path,
        &Lines {
            title: "Ball: true vs estimate (side view)",
            x_label: "x (m)",
            y_label: "z (m)",
            series: &[
                series("true", &ball, BLACK, false),
                series("estimate", &est, RED, true),
            ],
        },
    )
    .map_err(plot_err)?;
    out.push(path);

    let err = |f: fn(&nalgebra::Vector3<f64>) -> f64| -> Vec<(f64, f64)> {
        with_servo
            .iter()
            .filter_map(|t| t.estimate.map(|e| (t.t, f(&(e - t.ball)) * 1e3)))
            .collect()
    };
    let (ex, ey, ez) = (err(|v| v.x), err(|v| v.y), err(|v| v.z));
    let path = dir.join("fig7_estimate_error.png");
    write_figure(
        &path,
        &Lines {
            title: "Estimate - true ball position",
            x_label: "t (s)",
            y_label: "mm",
            series: &[
                series("x", &ex, RED, false),
                series("y", &ey, GREEN, false),
                series("z", &ez, BLUE, false),
            ],
        },
    )
    .map_err(plot_err)?;
    out.push(path);

    let last_t = with_servo.last().map(|s| s.t).unwrap_or(f64::INFINITY);
    let ball_near: Vec<(f64, f64)> = with_servo
        .iter()
        .filter(|t| t.t > last_t - 0.15)
        .map(|t| (t.ball.x, t.ball.z))
        .collect();
    let path = dir.join("fig8_hand_xz.png");
    write_figure(
        &path,
        &Lines {
            title: "Palm centre with and without correction",
            x_label: "x (m)",
            y_label: "z (m)",
            series: &[
                series("without servo", &hand_off, GREY, false),
                series("with servo", &hand_on, BLUE, false),
                series("ball (last 0.15 s)", &ball_near, BLACK, true),
            ],
        },
    )
    .map_err(plot_err)?;
    out.push(path);

    let cor = |f: fn(&nalgebra::Vector3<f64>) -> f64| -> Vec<(f64, f64)> {
        with_servo
            .iter()
            .map(|t| (t.t, f(&(t.hand - t.hand_plan)) * 1e3))
            .collect()
    };
    let (cx, cy, cz) = (cor(|v| v.x), cor(|v| v.y), cor(|v| v.z));
    let path = dir.join("fig8_correction.png");
    write_figure(
        &path,
        &Lines {
            title: "Hand minus uncorrected plan (with servo)",
            x_label: "t (s)",
            y_label: "mm",
            series: &[
                series("x", &cx, RED, false),
                series("y", &cy, GREEN, false),
                series("z", &cz, BLUE, false),
            ],
        },
    )
    .map_err(plot_err)?;
    out.push(path);
    Ok(out)
}
