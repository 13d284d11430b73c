//! PNG plots of one simulated throw, like the paper's Fig. 7 (estimated vs
//! true ball trajectory) and Fig. 8 (hand trajectory with and without the
//! correction), drawn by a small rasteriser over the `image` crate (lines,
//! axes with ticks and a built-in 5x7 font) to keep the dependency tree
//! lean.

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};

use super::{SimError, TraceSample};

const W: u32 = 900;
const H: u32 = 600;
const LEFT: f64 = 90.0;
const RIGHT: f64 = 30.0;
const TOP: f64 = 50.0;
const BOTTOM: f64 = 70.0;

/// Colours of the series.
pub const BLACK: Rgb<u8> = Rgb([0, 0, 0]);
/// Estimate / corrected.
pub const RED: Rgb<u8> = Rgb([210, 30, 30]);
/// With servo.
pub const BLUE: Rgb<u8> = Rgb([30, 70, 220]);
/// Without servo.
pub const GREY: Rgb<u8> = Rgb([140, 140, 140]);
/// A third series.
pub const GREEN: Rgb<u8> = Rgb([20, 150, 60]);

/// 5x7 glyphs (rows top to bottom, 5 low bits, MSB left).
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
        '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '/' => [0, 0x01, 0x02, 0x04, 0x08, 0x10, 0],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        _ => [0; 7],
    }
}

/// A plot: data ranges mapped into the frame inside the margins.
pub struct Plot {
    img: RgbImage,
    x: (f64, f64),
    y: (f64, f64),
}

impl Plot {
    /// A white canvas for data in `x` and `y` (each `(min, max)`; padded 5 %
    /// and widened if degenerate), with a frame, ticks, labels and a title.
    pub fn new(title: &str, x_label: &str, y_label: &str, x: (f64, f64), y: (f64, f64)) -> Plot {
        let pad = |(a, b): (f64, f64)| {
            let (a, b) = if a.is_finite() && b.is_finite() {
                (a, b)
            } else {
                (0.0, 1.0)
            };
            let span = (b - a).abs().max(1e-9);
            let span = if span < 1e-6 { 1.0 } else { span };
            (a - 0.05 * span, b + 0.05 * span)
        };
        let mut p = Plot {
            img: RgbImage::from_pixel(W, H, Rgb([255, 255, 255])),
            x: pad(x),
            y: pad(y),
        };
        p.frame();
        p.text(LEFT as i64, 15, title, BLACK, 2);
        let xl = (W as f64 / 2.0 - 6.0 * x_label.len() as f64) as i64;
        p.text(xl, H as i64 - 25, x_label, BLACK, 2);
        p.text(8, TOP as i64 - 22, y_label, BLACK, 2);
        p
    }

    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let fx = (x - self.x.0) / (self.x.1 - self.x.0);
        let fy = (y - self.y.0) / (self.y.1 - self.y.0);
        (
            LEFT + fx * (W as f64 - LEFT - RIGHT),
            H as f64 - BOTTOM - fy * (H as f64 - TOP - BOTTOM),
        )
    }

    fn put(&mut self, x: i64, y: i64, c: Rgb<u8>) {
        if x >= 0 && y >= 0 && (x as u32) < W && (y as u32) < H {
            self.img.put_pixel(x as u32, y as u32, c);
        }
    }

    /// Draws `text` with the 5x7 font at pixel `(x, y)`, `scale` x.
    pub fn text(&mut self, x: i64, y: i64, text: &str, c: Rgb<u8>, scale: i64) {
        for (i, ch) in text.chars().enumerate() {
            let g = glyph(ch);
            for (r, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                let px = x + (i as i64 * 6 + col) * scale + sx;
                                let py = y + r as i64 * scale + sy;
                                self.put(px, py, c);
                            }
                        }
                    }
                }
            }
        }
    }

    fn seg_px(&mut self, a: (f64, f64), b: (f64, f64), c: Rgb<u8>, width: i64) {
        let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i64).clamp(1, 10_000);
        for k in 0..=n {
            let f = k as f64 / n as f64;
            let (x, y) = (a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f);
            for dy in -(width / 2)..=(width / 2) {
                for dx in -(width / 2)..=(width / 2) {
                    self.put(x.round() as i64 + dx, y.round() as i64 + dy, c);
                }
            }
        }
    }

    fn frame(&mut self) {
        let (x0, y0) = (LEFT, TOP);
        let (x1, y1) = (W as f64 - RIGHT, H as f64 - BOTTOM);
        for (a, b) in [
            ((x0, y0), (x1, y0)),
            ((x1, y0), (x1, y1)),
            ((x1, y1), (x0, y1)),
            ((x0, y1), (x0, y0)),
        ] {
            self.seg_px(a, b, BLACK, 1);
        }
        for (axis, (lo, hi)) in [(0, self.x), (1, self.y)] {
            let step = nice_step((hi - lo) / 6.0);
            let mut v = (lo / step).ceil() * step;
            let mut guard = 0;
            while v <= hi && guard < 50 {
                guard += 1;
                let label = fmt_tick(v, step);
                if axis == 0 {
                    let (px, _) = self.px(v, 0.0);
                    self.seg_px((px, y1), (px, y1 - 6.0), BLACK, 1);
                    self.text(
                        px as i64 - 3 * label.len() as i64,
                        y1 as i64 + 8,
                        &label,
                        BLACK,
                        1,
                    );
                } else {
                    let (_, py) = self.px(0.0, v);
                    self.seg_px((x0, py), (x0 + 6.0, py), BLACK, 1);
                    self.text(
                        x0 as i64 - 8 - 6 * label.len() as i64,
                        py as i64 - 3,
                        &label,
                        BLACK,
                        1,
                    );
                }
                v += step;
            }
        }
    }

    /// Draws a polyline through data points (non-finite points break it);
    /// `dash` > 0 draws every other run of `dash` points.
    pub fn line(&mut self, pts: &[(f64, f64)], c: Rgb<u8>, width: i64, dash: usize) {
        for (k, w) in pts.windows(2).enumerate() {
            if dash > 0 && (k / dash) % 2 == 1 {
                continue;
            }
            let (a, b) = (w[0], w[1]);
            if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
                continue;
            }
            let (pa, pb) = (self.px(a.0, a.1), self.px(b.0, b.1));
            self.seg_px(pa, pb, c, width);
        }
    }

    /// A filled square marker at a data point.
    pub fn marker(&mut self, p: (f64, f64), c: Rgb<u8>) {
        let (x, y) = self.px(p.0, p.1);
        for dy in -4..=4 {
            for dx in -4..=4 {
                self.put(x.round() as i64 + dx, y.round() as i64 + dy, c);
            }
        }
    }

    /// A legend entry (row `row` at the top right).
    pub fn legend(&mut self, row: i64, label: &str, c: Rgb<u8>) {
        let x = W as i64 - RIGHT as i64 - 260;
        let y = TOP as i64 + 12 + row * 20;
        self.seg_px(
            (x as f64, y as f64 + 7.0),
            (x as f64 + 30.0, y as f64 + 7.0),
            c,
            3,
        );
        self.text(x + 40, y, label, c, 2);
    }

    /// The image.
    pub fn image(&self) -> &RgbImage {
        &self.img
    }

    /// Encodes and writes the PNG atomically.
    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        let mut bytes = Vec::new();
        self.img
            .write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .map_err(|e| SimError::Plot(format!("{}: {e}", path.display())))?;
        crate::fsutil::write_atomic(path, &bytes)
            .map_err(|e| SimError::Plot(format!("{}: {e}", path.display())))
    }
}

fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let n = if f < 1.5 {
        1.0
    } else if f < 3.0 {
        2.0
    } else if f < 7.0 {
        5.0
    } else {
        10.0
    };
    n * mag
}

fn fmt_tick(v: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    format!("{v:.decimals$}")
}

fn range(it: impl Iterator<Item = f64>) -> (f64, f64) {
    it.filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        })
}

/// Writes the plots of one throw into `dir` (created if missing), from
/// the same throw simulated with and without servoing:
/// * `fig7_ball_xz.png`: the true ball path and the controller's estimate
///   (side view, x-z);
/// * `fig7_estimate_error.png`: estimate minus truth (mm) over time;
/// * `fig8_hand_xz.png`: the palm centre's path with and without the
///   correction, and the ball;
/// * `fig8_correction.png`: the hand's displacement from the uncorrected
///   plan (mm) over time, with servoing.
pub fn write_plots(
    dir: &Path,
    with_servo: &[TraceSample],
    without_servo: &[TraceSample],
) -> Result<Vec<PathBuf>, SimError> {
    std::fs::create_dir_all(dir).map_err(|e| SimError::Plot(format!("{}: {e}", dir.display())))?;
    let mut out = Vec::new();
    let xz = |s: &[TraceSample], f: fn(&TraceSample) -> Option<(f64, f64)>| -> Vec<(f64, f64)> {
        s.iter()
            .map(|t| f(t).unwrap_or((f64::NAN, f64::NAN)))
            .collect()
    };
    let ball = xz(with_servo, |t| Some((t.ball.x, t.ball.z)));
    let est = xz(with_servo, |t| t.estimate.map(|e| (e.x, e.z)));
    let hand_on = xz(with_servo, |t| Some((t.hand.x, t.hand.z)));
    let hand_off = xz(without_servo, |t| Some((t.hand.x, t.hand.z)));

    // Fig. 7: ball.
    let all = ball.iter().chain(&est);
    let (xr, zr) = (range(all.clone().map(|p| p.0)), range(all.map(|p| p.1)));
    let mut p = Plot::new(
        "BALL: TRUE VS ESTIMATE (SIDE VIEW)",
        "X (M)",
        "Z (M)",
        xr,
        zr,
    );
    p.line(&ball, BLACK, 2, 0);
    p.line(&est, RED, 2, 6);
    p.legend(0, "TRUE", BLACK);
    p.legend(1, "ESTIMATE", RED);
    let path = dir.join("fig7_ball_xz.png");
    p.save(&path)?;
    out.push(path);

    let err = |f: fn(&nalgebra::Vector3<f64>) -> f64| -> Vec<(f64, f64)> {
        with_servo
            .iter()
            .map(|t| {
                (
                    t.t,
                    t.estimate
                        .map(|e| f(&(e - t.ball)) * 1e3)
                        .unwrap_or(f64::NAN),
                )
            })
            .collect()
    };
    let (ex, ey, ez) = (err(|v| v.x), err(|v| v.y), err(|v| v.z));
    let tr = range(with_servo.iter().map(|t| t.t));
    let yr = range(ex.iter().chain(&ey).chain(&ez).map(|p| p.1));
    let mut p = Plot::new("ESTIMATE - TRUE BALL POSITION", "T (S)", "MM", tr, yr);
    p.line(&ex, RED, 2, 0);
    p.line(&ey, GREEN, 2, 0);
    p.line(&ez, BLUE, 2, 0);
    p.legend(0, "X", RED);
    p.legend(1, "Y", GREEN);
    p.legend(2, "Z", BLUE);
    let path = dir.join("fig7_estimate_error.png");
    p.save(&path)?;
    out.push(path);

    // Fig. 8: hand.
    let last_t = with_servo.last().map(|s| s.t).unwrap_or(f64::INFINITY);
    let ball_near: Vec<(f64, f64)> = with_servo
        .iter()
        .filter(|t| t.t > last_t - 0.15)
        .map(|t| (t.ball.x, t.ball.z))
        .collect();
    let all = hand_on.iter().chain(&hand_off).chain(&ball_near);
    let (xr, zr) = (range(all.clone().map(|p| p.0)), range(all.map(|p| p.1)));
    let mut p = Plot::new(
        "PALM CENTRE WITH AND WITHOUT CORRECTION",
        "X (M)",
        "Z (M)",
        xr,
        zr,
    );
    p.line(&hand_off, GREY, 3, 0);
    p.line(&hand_on, BLUE, 2, 0);
    p.line(&ball_near, BLACK, 1, 3);
    if let Some(s) = with_servo.last() {
        p.marker((s.ball.x, s.ball.z), BLACK);
    }
    p.legend(0, "WITH SERVO", BLUE);
    p.legend(1, "WITHOUT", GREY);
    p.legend(2, "BALL (LAST 0.15 S)", BLACK);
    let path = dir.join("fig8_hand_xz.png");
    p.save(&path)?;
    out.push(path);

    let cor = |f: fn(&nalgebra::Vector3<f64>) -> f64| -> Vec<(f64, f64)> {
        with_servo
            .iter()
            .map(|t| (t.t, f(&(t.hand - t.hand_plan)) * 1e3))
            .collect()
    };
    let (cx, cy, cz) = (cor(|v| v.x), cor(|v| v.y), cor(|v| v.z));
    let yr = range(cx.iter().chain(&cy).chain(&cz).map(|p| p.1));
    let mut p = Plot::new(
        "HAND MINUS UNCORRECTED PLAN (WITH SERVO)",
        "T (S)",
        "MM",
        tr,
        yr,
    );
    p.line(&cx, RED, 2, 0);
    p.line(&cy, GREEN, 2, 0);
    p.line(&cz, BLUE, 2, 0);
    p.legend(0, "X", RED);
    p.legend(1, "Y", GREEN);
    p.legend(2, "Z", BLUE);
    let path = dir.join("fig8_correction.png");
    p.save(&path)?;
    out.push(path);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_draw_series_ticks_and_text() {
        let mut p = Plot::new("TEST 1.5", "X (M)", "Z", (0.0, 1.0), (-2.0, 2.0));
        let pts: Vec<(f64, f64)> = (0..=100)
            .map(|i| (i as f64 / 100.0, (i as f64 / 16.0).sin()))
            .collect();
        p.line(&pts, RED, 2, 0);
        p.line(&[(0.0, f64::NAN), (1.0, 1.0)], BLUE, 2, 0);
        let img = p.image();
        let count = |c: Rgb<u8>| img.pixels().filter(|&&px| px == c).count();
        // The sine (about 750 px long, 3 px wide) is drawn; the NaN segment
        // is not; the frame, ticks and text are black.
        assert!(count(RED) > 1500, "{}", count(RED));
        assert_eq!(count(BLUE), 0);
        assert!(count(BLACK) > 2500, "{}", count(BLACK));
        // Unknown characters are blank; the glyph of '8' has 17 pixels.
        assert_eq!(glyph('~'), [0; 7]);
        assert_eq!(glyph('8').iter().map(|b| b.count_ones()).sum::<u32>(), 17);
        assert_eq!(nice_step(0.13), 0.1);
        assert_eq!(nice_step(0.35), 0.5);
        assert_eq!(nice_step(25.0), 20.0);
        assert_eq!(fmt_tick(0.25, 0.05), "0.25");
    }
}
