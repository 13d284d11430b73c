//! The board's lines through each corner: their image direction and
//! curvature, from the neighbouring corners along the row and the column.
//!
//! A straight board line stays straight under perspective but lens
//! distortion bends it; over the edge model's window (most of a square)
//! a straight-edge model misreads that bend as a shift of the corner
//! towards the centre of curvature ([`super::edge_model`]). One corner's
//! own pixels separate curvature from position badly (both act through the
//! odd part of the pattern); the board's corners give it cheaply: a
//! parabola through up to five saddle corners of the line, in the frame of
//! their chord, has curvature `kappa = y'' / (1 + y'^2)^(3/2)`. Fitted to
//! the points' positions, not to their index along the line, it does not
//! see the spacing (perspective's); at 0.05 px of corner noise and 10 px
//! squares it is good to about 3e-4 / px.

use nalgebra::Vector2;

/// Half the number of neighbours the quadratic is fitted to.
const HALF_SPAN: usize = 2;

/// A board line through a corner, in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BoardLine {
    /// Unit direction of the line at the corner.
    pub tangent: Vector2<f64>,
    /// Signed curvature, 1/px: positive when the line turns to the left of
    /// `tangent` (towards `(-t.y, t.x)`).
    pub curvature: f64,
}

/// The row and column lines through every corner of a full `cols x rows`
/// board whose corners are `pos` (id `r * cols + c`), or `None` for a
/// corner where a line has fewer than three corners or degenerates.
pub(crate) fn board_lines(pos: &[Vector2<f64>], cols: usize) -> Vec<Option<[BoardLine; 2]>> {
    let rows = pos.len().checked_div(cols).unwrap_or(0);
    (0..rows * cols)
        .map(|id| {
            let (r, c) = (id / cols, id % cols);
            let row: Vec<_> = (0..cols).map(|k| pos[r * cols + k]).collect();
            let col: Vec<_> = (0..rows).map(|k| pos[k * cols + c]).collect();
            Some([line_at(&row, c)?, line_at(&col, r)?])
        })
        .collect()
}

/// The line through `points` (in order along it) at `points[at]`: a
/// parabola `y = a + b x + c x^2` in the frame of the chord through up to
/// `2 HALF_SPAN + 1` points round `at` (shifted inwards at the ends), so
/// that the spacing along the line (perspective's) does not enter; `x`
/// along the chord, `y` to its left.
fn line_at(points: &[Vector2<f64>], at: usize) -> Option<BoardLine> {
    let n = points.len();
    if n < 3 {
        return None;
    }
    let span = (2 * HALF_SPAN + 1).min(n);
    let first = at.saturating_sub(HALF_SPAN).min(n - span);
    let window = &points[first..first + span];
    let chord = window[span - 1] - window[0];
    let len = chord.norm();
    if len.is_nan() || len <= 1e-9 {
        return None;
    }
    let ex = chord / len;
    let ey = Vector2::new(-ex.y, ex.x);
    let local = |p: &Vector2<f64>| ((p - window[0]).dot(&ex), (p - window[0]).dot(&ey));
    let [_, b, c] = parabola(window.iter().map(local))?;
    let x = local(&points[at]).0;
    let slope = b + 2.0 * c * x;
    Some(BoardLine {
        tangent: (ex + ey * slope).normalize(),
        curvature: 2.0 * c / (1.0 + slope * slope).powf(1.5),
    })
}

/// The least-squares parabola `y = a + b x + c x^2` through `(x, y)`.
fn parabola(xy: impl Iterator<Item = (f64, f64)>) -> Option<[f64; 3]> {
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for (x, y) in xy {
        let row = nalgebra::Vector3::new(1.0, x, x * x);
        ata += row * row.transpose();
        atb += row * y;
    }
    let k = ata.cholesky()?.solve(&atb);
    Some([k[0], k[1], k[2]])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points 10 px apart on a circle of radius 400 px (a strongly bent
    /// board line), turning left (counter-clockwise in these coordinates),
    /// with steps growing by a third along the line as under perspective:
    /// curvature +1/400 at every point to 2 %, the tangent the circle's;
    /// turning right gives -1/400.
    #[test]
    fn a_circle_has_its_curvature_with_its_sign() {
        let (r, centre) = (400.0, Vector2::new(100.0, 90.0));
        let angles: Vec<f64> = (0..7)
            .map(|i| 0.025 * i as f64 + 0.0014 * (i * i) as f64)
            .collect();
        let on = |a: f64| centre + Vector2::new(a.cos(), a.sin()) * r;
        let left: Vec<_> = angles.iter().map(|&a| on(a)).collect();
        let right: Vec<_> = angles.iter().rev().map(|&a| on(a)).collect();
        for (at, &a) in angles.iter().enumerate() {
            let l = line_at(&left, at).unwrap();
            assert!(
                (l.curvature * r - 1.0).abs() < 0.02,
                "{at}: {}",
                l.curvature
            );
            let t = Vector2::new(-a.sin(), a.cos());
            assert!(l.tangent.dot(&t) > 0.9999, "{at}: {:?}", l.tangent);
            let rt = line_at(&right, at).unwrap();
            assert!(
                (rt.curvature * r + 1.0).abs() < 0.02,
                "{at}: {}",
                rt.curvature
            );
        }
    }

    /// A straight line with the uneven spacing of perspective is straight.
    #[test]
    fn a_straight_line_under_perspective_is_straight() {
        let pts: Vec<_> = (0..6)
            .map(|i| {
                let s = i as f64 / (1.0 + 0.15 * i as f64);
                Vector2::new(10.0, 20.0) + Vector2::new(0.8, 0.6) * (40.0 * s)
            })
            .collect();
        for at in 0..6 {
            let l = line_at(&pts, at).unwrap();
            assert!(l.curvature.abs() < 1e-12, "{}", l.curvature);
            assert!((l.tangent - Vector2::new(0.8, 0.6)).norm() < 1e-9);
        }
    }

    /// Rows and columns of a grid are told apart, and a board with a line
    /// of two corners gives none.
    #[test]
    fn board_lines_follow_rows_and_columns() {
        let (cols, rows) = (4, 3);
        let pos: Vec<_> = (0..rows * cols)
            .map(|id| Vector2::new((id % cols) as f64 * 10.0, (id / cols) as f64 * 7.0))
            .collect();
        for lines in board_lines(&pos, cols) {
            let [row, col] = lines.unwrap();
            assert!((row.tangent - Vector2::new(1.0, 0.0)).norm() < 1e-9);
            assert!((col.tangent - Vector2::new(0.0, 1.0)).norm() < 1e-9);
        }
        let two_rows = &pos[..2 * cols];
        assert!(board_lines(two_rows, cols).iter().all(Option::is_none));
    }
}
