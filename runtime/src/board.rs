//! Calibration targets: their geometry in the board frame.
//!
//! The board frame (see [`crate::geometry`]): origin at the first inner
//! corner, x along the columns, y along the rows, z into the board. Inner
//! corner `(r, c)` is at `(c * square, r * square, 0)` and has index
//! `r * cols + c` ("row by row along the board's columns").

use serde::{Deserialize, Serialize};

use crate::geometry::Vec3;

/// Where a target is fixed during a capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Mount {
    /// Fixed in the world (the hand cameras look at it).
    #[default]
    World,
    /// Carried by the tool (the external cameras look at it).
    Tool,
}

/// A calibration target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum BoardSpec {
    /// A plain chessboard; `cols` x `rows` INNER corners.
    Checkerboard {
        /// Inner corners along a row (the board's x axis).
        cols: usize,
        /// Inner corners along a column (the board's y axis).
        rows: usize,
        /// Side of one square, metres.
        square_m: f64,
    },
    /// A ChArUco board (chessboard with ArUco markers in the white squares);
    /// `squares_x` x `squares_y` SQUARES, so `(squares_x-1) x (squares_y-1)`
    /// inner corners, identified by id.
    Charuco {
        /// Squares along x.
        squares_x: usize,
        /// Squares along y.
        squares_y: usize,
        /// Side of one square, metres.
        square_m: f64,
        /// Side of one marker, metres.
        marker_m: f64,
        /// ArUco dictionary, e.g. `DICT_6X6_250`.
        dictionary: String,
    },
}

/// Why a board description is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoardError {
    /// Too few corners in one direction.
    #[error("board needs at least 2 inner corners each way, got {cols}x{rows}")]
    TooSmall {
        /// Inner corner columns.
        cols: usize,
        /// Inner corner rows.
        rows: usize,
    },
    /// A non-positive or non-finite size.
    #[error("board field `{field}` must be a positive finite length in metres, got {value}")]
    BadLength {
        /// The field at fault.
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

impl BoardSpec {
    /// Checks the description.
    pub fn validate(&self) -> Result<(), BoardError> {
        let (cols, rows) = self.inner_corners();
        if cols < 2 || rows < 2 {
            return Err(BoardError::TooSmall { cols, rows });
        }
        let square = self.square_m();
        if !(square.is_finite() && square > 0.0) {
            return Err(BoardError::BadLength {
                field: "square_m",
                value: square,
            });
        }
        if let BoardSpec::Charuco { marker_m, .. } = self
            && !(marker_m.is_finite() && *marker_m > 0.0 && *marker_m < square)
        {
            return Err(BoardError::BadLength {
                field: "marker_m",
                value: *marker_m,
            });
        }
        Ok(())
    }

    /// Inner corners `(cols, rows)`.
    pub fn inner_corners(&self) -> (usize, usize) {
        match self {
            BoardSpec::Checkerboard { cols, rows, .. } => (*cols, *rows),
            BoardSpec::Charuco {
                squares_x,
                squares_y,
                ..
            } => (squares_x.saturating_sub(1), squares_y.saturating_sub(1)),
        }
    }

    /// Number of inner corners.
    pub fn num_corners(&self) -> usize {
        let (c, r) = self.inner_corners();
        c * r
    }

    /// Square side, metres.
    pub fn square_m(&self) -> f64 {
        match self {
            BoardSpec::Checkerboard { square_m, .. } | BoardSpec::Charuco { square_m, .. } => {
                *square_m
            }
        }
    }

    /// Position of inner corner `index` in the board frame.
    pub fn corner(&self, index: usize) -> Vec3 {
        let (cols, _) = self.inner_corners();
        let s = self.square_m();
        let cols = cols.max(1);
        Vec3::new((index % cols) as f64 * s, (index / cols) as f64 * s, 0.0)
    }

    /// All inner corners, row by row.
    pub fn corners(&self) -> Vec<Vec3> {
        (0..self.num_corners()).map(|i| self.corner(i)).collect()
    }

    /// Centre of the inner-corner grid in the board frame.
    pub fn centre(&self) -> Vec3 {
        let (c, r) = self.inner_corners();
        let s = self.square_m();
        Vec3::new(
            (c.saturating_sub(1)) as f64 * s / 2.0,
            (r.saturating_sub(1)) as f64 * s / 2.0,
            0.0,
        )
    }

    /// A short description such as `checkerboard 7x5, 20.0 mm`.
    pub fn describe(&self) -> String {
        let (c, r) = self.inner_corners();
        let kind = match self {
            BoardSpec::Checkerboard { .. } => "checkerboard",
            BoardSpec::Charuco { .. } => "charuco",
        };
        format!(
            "{kind} {c}x{r} inner corners, {:.1} mm squares",
            self.square_m() * 1e3
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_layout_is_row_by_row() {
        let b = BoardSpec::Checkerboard {
            cols: 9,
            rows: 6,
            square_m: 0.025,
        };
        assert_eq!(b.num_corners(), 54);
        assert_eq!(b.corner(0), Vec3::zeros());
        assert!((b.corner(1) - Vec3::new(0.025, 0.0, 0.0)).norm() < 1e-15);
        assert!((b.corner(9) - Vec3::new(0.0, 0.025, 0.0)).norm() < 1e-15);
        assert!((b.centre() - Vec3::new(0.1, 0.0625, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn validation_names_the_problem() {
        let bad = BoardSpec::Checkerboard {
            cols: 1,
            rows: 6,
            square_m: 0.025,
        };
        assert!(bad.validate().unwrap_err().to_string().contains("1x6"));
        let bad = BoardSpec::Checkerboard {
            cols: 9,
            rows: 6,
            square_m: -1.0,
        };
        assert!(bad.validate().unwrap_err().to_string().contains("square_m"));
        let charuco = BoardSpec::Charuco {
            squares_x: 5,
            squares_y: 7,
            square_m: 0.034,
            marker_m: 0.028,
            dictionary: "DICT_6X6_250".into(),
        };
        assert!(charuco.validate().is_ok());
        assert_eq!(charuco.inner_corners(), (4, 6));
    }
}
