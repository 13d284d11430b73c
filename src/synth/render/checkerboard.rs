//! The chessboard the renderer draws: inner corners, square size and white
//! margin, in the board frame of [`crate::geometry`].

use serde::{Deserialize, Serialize};

use crate::geometry::Vec3;

/// A chessboard calibration target.
///
/// `cols x rows` INNER corners, so `(cols + 1) x (rows + 1)` squares of side
/// `square_m`, surrounded by a white margin `margin_squares` squares wide.
/// Board frame as in [`crate::geometry`]: inner corner `(r, c)` at
/// `(c * square_m, r * square_m, 0)`, z into the board. The square at
/// `x in [-square, 0], y in [-square, 0]` is black; square parity alternates
/// from there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Checkerboard {
    /// Inner corners along the board's x axis (per row).
    pub cols: usize,
    /// Inner corners along the board's y axis (per column).
    pub rows: usize,
    /// Side of one square, metres.
    pub square_m: f64,
    /// Width of the white margin around the squares, in squares.
    pub margin_squares: f64,
}

impl Checkerboard {
    /// Board-frame position (metres) of inner corner `(r, c)`.
    pub fn corner_point(&self, r: usize, c: usize) -> Vec3 {
        Vec3::new(c as f64 * self.square_m, r as f64 * self.square_m, 0.0)
    }

    /// Number of inner corners, `rows * cols`.
    pub fn corner_count(&self) -> usize {
        self.rows.saturating_mul(self.cols)
    }

    /// The board's outer edge in board coordinates:
    /// `([x_min, y_min], [x_max, y_max])`, metres (margin included).
    pub fn outer_bounds(&self) -> ([f64; 2], [f64; 2]) {
        let s = self.square_m;
        let m = self.margin_squares.max(0.0) * s;
        (
            [-s - m, -s - m],
            [self.cols as f64 * s + m, self.rows as f64 * s + m],
        )
    }

    /// The height above the board plane (m, along its `z`) of the bowed
    /// surface at board point `(x, y)`: `w_x 4 s (1 - s) + w_y 4 t (1 - t)`
    /// with `s`, `t` running 0 to 1 over the inner corners (the world's bow;
    /// the solver models it apart, in `calibrate::problem`).
    pub fn bow_height(&self, bow: [f64; 2], x: f64, y: f64) -> f64 {
        let span = |n: usize| (n.max(2) - 1) as f64 * self.square_m;
        let (s, t) = (x / span(self.cols), y / span(self.rows));
        bow[0] * 4.0 * s * (1.0 - s) + bow[1] * 4.0 * t * (1.0 - t)
    }

    /// Whether the board's parameters describe a drawable board (a finite,
    /// positive square and a finite margin).
    pub fn is_valid(&self) -> bool {
        self.square_m.is_finite() && self.square_m > 0.0 && self.margin_squares.is_finite()
    }
}
