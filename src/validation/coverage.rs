//! Where in the image a camera saw corners: a grid over the image
//! counting the views with at least one corner in each cell (the lens is
//! only known where corners were seen; the distortion is extrapolated
//! elsewhere), and the share of its border ring covered. The report's
//! verdict judges from it, and `plot` draws it (`plot::CoverageMap`).

/// Views with corners per image cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverageGrid {
    /// Image size.
    pub resolution: [u32; 2],
    /// Cells across.
    pub cols: usize,
    /// Cells down.
    pub rows: usize,
    /// Per cell (row-major): views with a corner in it.
    pub views: Vec<usize>,
}

/// Cells across the image; the rows follow its aspect.
pub const COVERAGE_COLS: usize = 16;

impl CoverageGrid {
    /// The grid of `views` (each the corner pixels of one view) over an
    /// image of `resolution`; corners outside the image are not counted.
    pub fn of<'a>(resolution: [u32; 2], views: impl IntoIterator<Item = &'a [[f64; 2]]>) -> Self {
        let (w, h) = (
            f64::from(resolution[0].max(1)),
            f64::from(resolution[1].max(1)),
        );
        let cols = COVERAGE_COLS;
        let rows = ((cols as f64 * h / w).round() as usize).clamp(4, 2 * COVERAGE_COLS);
        let mut grid = CoverageGrid {
            resolution,
            cols,
            rows,
            views: vec![0; cols * rows],
        };
        for view in views {
            let mut seen = vec![false; cols * rows];
            for k in view.iter().filter_map(|p| grid.cell_of(*p)) {
                seen[k] = true;
            }
            for (g, s) in grid.views.iter_mut().zip(seen) {
                *g += usize::from(s);
            }
        }
        grid
    }

    /// The row-major cell holding pixel `p` (`None`: outside the image).
    pub fn cell_of(&self, p: [f64; 2]) -> Option<usize> {
        let (w, h) = (
            f64::from(self.resolution[0].max(1)),
            f64::from(self.resolution[1].max(1)),
        );
        let (gx, gy) = (
            (p[0] + 0.5) / w * self.cols as f64,
            (p[1] + 0.5) / h * self.rows as f64,
        );
        ((0.0..self.cols as f64).contains(&gx) && (0.0..self.rows as f64).contains(&gy))
            .then(|| gy as usize * self.cols + gx as usize)
    }

    /// The share of cells with a corner in at least one view.
    pub fn covered_fraction(&self) -> f64 {
        self.views.iter().filter(|v| **v > 0).count() as f64 / self.views.len().max(1) as f64
    }

    /// The share of cells in the outer ring (where distortion is largest)
    /// with a corner.
    pub fn border_fraction(&self) -> f64 {
        let ring: Vec<usize> = (0..self.rows)
            .flat_map(|r| (0..self.cols).map(move |c| (c, r)))
            .filter(|&(c, r)| c == 0 || r == 0 || c + 1 == self.cols || r + 1 == self.rows)
            .map(|(c, r)| self.views[r * self.cols + c])
            .collect();
        ring.iter().filter(|v| **v > 0).count() as f64 / ring.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_counts_views_not_corners_and_skips_pixels_outside() {
        // 320 x 200: 16 columns, 10 rows of 20 x 20 px.
        let one: Vec<[f64; 2]> = vec![[5.0, 5.0], [6.0, 7.0], [-3.0, 5.0], [320.0, 10.0]];
        let two: Vec<[f64; 2]> = vec![[5.0, 5.0], [319.0, 199.0]];
        let g = CoverageGrid::of([320, 200], [one.as_slice(), two.as_slice()]);
        assert_eq!((g.cols, g.rows), (16, 10));
        assert_eq!(g.views[0], 2, "two views, three corners in cell 0");
        assert_eq!(g.views[159], 1);
        assert_eq!(g.views.iter().sum::<usize>(), 3);
        assert_eq!(g.cell_of([-3.0, 5.0]), None);
        assert_eq!(g.cell_of([25.0, 45.0]), Some(2 * 16 + 1));
    }

    #[test]
    fn the_border_share_counts_only_the_outer_ring() {
        let mut g = CoverageGrid {
            resolution: [320, 200],
            cols: 16,
            rows: 10,
            views: vec![0; 160],
        };
        // Every inner cell covered: no border share at all.
        for r in 1..9 {
            for c in 1..15 {
                g.views[r * 16 + c] = 1;
            }
        }
        assert_eq!(g.border_fraction(), 0.0);
        assert!((g.covered_fraction() - 112.0 / 160.0).abs() < 1e-12);
        // The top row: 16 of the ring's 2 * 16 + 2 * 8 = 48 cells.
        for c in 0..16 {
            g.views[c] = 1;
        }
        assert!((g.border_fraction() - 16.0 / 48.0).abs() < 1e-12);
    }
}
