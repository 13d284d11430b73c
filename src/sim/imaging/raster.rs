//! Exact area coverage of polygons on a pixel grid (signed-area
//! accumulation, as in font rasterisers: each edge deposits its signed
//! area into the cells it crosses, a running sum along each row gives the
//! covered fraction of every pixel), and the separable Gaussian blur of the
//! coverage.

/// A coverage grid of `w x h` pixels: pixel `(i, j)` covers
/// `[i, i + 1) x [j, j + 1)` in grid coordinates. Rows have two spare
/// cells on the right, where edges right of the grid deposit their area.
#[derive(Debug, Default, Clone)]
pub(super) struct Coverage {
    pub w: usize,
    pub h: usize,
    /// `h` rows of `w + 2` cells.
    pub cells: Vec<f32>,
}

impl Coverage {
    /// Clears the grid to `w x h` zeros (reusing the buffer).
    pub fn reset(&mut self, w: usize, h: usize) {
        self.w = w;
        self.h = h;
        self.cells.clear();
        self.cells.resize(h * (w + 2), 0.0);
    }

    /// Adds the closed polygon `pts` (grid coordinates) with weight
    /// `weight` (the sign of its area is taken care of: either orientation
    /// adds `weight` times the covered fraction).
    pub fn add_polygon(&mut self, pts: &[[f64; 2]], weight: f64) {
        let area2: f64 = pts
            .iter()
            .zip(pts.iter().cycle().skip(1))
            .map(|(a, b)| a[0] * b[1] - b[0] * a[1])
            .sum();
        // A downward edge adds to its right: positive inside for a
        // negative `area2` (clockwise with y down).
        let weight = (if area2 >= 0.0 { -weight } else { weight }) as f32;
        for (a, b) in pts.iter().zip(pts.iter().cycle().skip(1)) {
            self.clipped_line(a, b, weight);
        }
    }

    /// One edge with its x clamped to `[0, w]` point by point (split where
    /// it crosses `x = 0` and `x = w`): parts outside the grid run along
    /// its side, which keeps the winding of every point inside the grid.
    fn clipped_line(&mut self, a: &[f64; 2], b: &[f64; 2], weight: f32) {
        let wmax = self.w as f64;
        let inside = |p: &[f64; 2]| p[0] >= 0.0 && p[0] <= wmax;
        if inside(a) && inside(b) {
            let f = |p: &[f64; 2]| [p[0] as f32, p[1] as f32];
            return self.line(f(a), f(b), weight);
        }
        let mut cuts = [0.0, 1.0, 1.0, 1.0];
        let mut n = 1;
        let dx = b[0] - a[0];
        for edge in [0.0, wmax] {
            let t = (edge - a[0]) / dx;
            if dx != 0.0 && t > 0.0 && t < 1.0 {
                cuts[n] = t;
                n += 1;
            }
        }
        cuts[..=n].sort_by(f64::total_cmp);
        let at = |t: f64| {
            let x = (a[0] + t * dx).clamp(0.0, wmax);
            [x as f32, (a[1] + t * (b[1] - a[1])) as f32]
        };
        for k in 0..n {
            self.line(at(cuts[k]), at(cuts[k + 1]), weight);
        }
    }

    /// Deposits the signed area of one edge lying inside `0 <= x <= w`.
    fn line(&mut self, p0: [f32; 2], p1: [f32; 2], weight: f32) {
        if (p0[1] - p1[1]).abs() <= f32::EPSILON {
            return;
        }
        let (dir, p0, p1) = if p0[1] < p1[1] {
            (weight, p0, p1)
        } else {
            (-weight, p1, p0)
        };
        let dxdy = (p1[0] - p0[0]) / (p1[1] - p0[1]);
        let y_start = p0[1].max(0.0);
        let y_end = p1[1].min(self.h as f32);
        if y_end <= y_start {
            return;
        }
        let mut x = p0[0] + (y_start - p0[1]) * dxdy;
        let stride = self.w + 2;
        for y in (y_start as usize)..ceil_index(y_end).min(self.h) {
            let dy = ((y + 1) as f32).min(y_end) - (y as f32).max(y_start);
            let x_next = (x + dxdy * dy).clamp(0.0, self.w as f32);
            let row = &mut self.cells[y * stride..(y + 1) * stride];
            deposit(row, x, x_next, dy * dir);
            x = x_next;
        }
    }

    /// Turns the deposits into coverage in place: the running sum of each
    /// row, clamped to `[0, 1]`, over `active` (`[x0, y0, x1, y1)`, where
    /// the polygons lie; elsewhere the grid stays 0). Read it with
    /// [`Coverage::at`] afterwards.
    pub fn accumulate(&mut self, active: [usize; 4]) {
        let stride = self.w + 2;
        let [x0, y0, x1, y1] = active;
        let (x0, x1) = (x0.min(stride), (x1 + 2).min(stride));
        for row in self.cells.chunks_exact_mut(stride).take(y1).skip(y0) {
            let mut acc = 0.0f32;
            for c in row[x0..x1.max(x0)].iter_mut() {
                acc += *c;
                *c = acc.clamp(0.0, 1.0);
            }
        }
    }

    /// Coverage of pixel `(x, y)` (after [`Coverage::accumulate`]).
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.cells[y * (self.w + 2) + x]
    }

    /// Mutable coverage of pixel `(x, y)`.
    #[inline]
    pub fn at_mut(&mut self, x: usize, y: usize) -> &mut f32 {
        let w = self.w;
        &mut self.cells[y * (w + 2) + x]
    }
}

/// `ceil(x)` of a non-negative `x` as an index (no library call).
#[inline]
fn ceil_index(x: f32) -> usize {
    let i = x as usize;
    if (i as f32) < x { i + 1 } else { i }
}

/// The area of one edge's crossing of one pixel row (height `d`, signed,
/// from `x0` to `x1`) split over the cells it passes (the trapezoid to the
/// right of the edge, the rest carried by the row's running sum).
#[inline]
fn deposit(row: &mut [f32], x0: f32, x1: f32, d: f32) {
    let (xa, xb) = if x0 < x1 { (x0, x1) } else { (x1, x0) };
    // Non-negative: `as` is the floor (without a library call).
    let ia = xa as usize;
    let fa = ia as f32;
    let ib = ceil_index(xb);
    if ib <= ia + 1 {
        // Within one cell: the edge's mean position splits the deposit.
        let xm = 0.5 * (x0 + x1) - fa;
        row[ia] += d * (1.0 - xm);
        row[ia + 1] += d * xm;
        return;
    }
    let s = 1.0 / (xb - xa);
    let fa_frac = xa - fa;
    let a0 = 0.5 * s * (1.0 - fa_frac) * (1.0 - fa_frac);
    let fb_frac = xb - ib as f32 + 1.0;
    let am = 0.5 * s * fb_frac * fb_frac;
    row[ia] += d * a0;
    if ib == ia + 2 {
        row[ia + 1] += d * (1.0 - a0 - am);
    } else {
        let a1 = s * (1.5 - fa_frac);
        row[ia + 1] += d * (a1 - a0);
        for c in &mut row[ia + 2..ib - 1] {
            *c += d * s;
        }
        let a2 = a1 + (ib - ia - 3) as f32 * s;
        row[ib - 1] += d * (1.0 - a2 - am);
    }
    row[ib] += d * am;
}

/// Separable Gaussian blur of `src` (`w x h`) into `out` (`(w - 2r) x
/// (h - 2r)`, the "valid" part, `r = kernel.len() / 2`), with `tmp` as
/// scratch. Only `active` (`[x0, y0, x1, y1)` of `src`) may be non-zero;
/// the rest is not read.
pub(super) fn blur_valid(
    src: &Coverage,
    kernel: &[f32],
    active: [usize; 4],
    tmp: &mut Vec<f32>,
    out: &mut Vec<f32>,
) {
    let r = kernel.len() / 2;
    let (w, h) = (src.w, src.h);
    let (ow, oh) = (w.saturating_sub(2 * r), h.saturating_sub(2 * r));
    tmp.clear();
    tmp.resize(ow * h, 0.0);
    out.clear();
    out.resize(ow * oh, 0.0);
    let [ax0, ay0, ax1, ay1] = active;
    // Outputs that the active part reaches.
    let (ox0, ox1) = (ax0.saturating_sub(2 * r), ax1.min(ow));
    let (oy0, oy1) = (ay0.saturating_sub(2 * r), ay1.min(oh));
    if ox1 <= ox0 || oy1 <= oy0 {
        return;
    }
    let stride = w + 2;
    for y in ay0..ay1.min(h) {
        let row = &src.cells[y * stride..y * stride + w];
        let t = &mut tmp[y * ow + ox0..y * ow + ox1];
        for (j, k) in kernel.iter().enumerate() {
            for (t, &v) in t.iter_mut().zip(&row[ox0 + j..]) {
                *t += k * v;
            }
        }
    }
    for oy in oy0..oy1 {
        let o = &mut out[oy * ow + ox0..oy * ow + ox1];
        for (j, k) in kernel.iter().enumerate() {
            let t = &tmp[(oy + j) * ow + ox0..(oy + j) * ow + ox1];
            for (o, &v) in o.iter_mut().zip(t) {
                *o += k * v;
            }
        }
    }
}

/// Copies `src` (`w x h`) into `out` without blur.
pub(super) fn copy_plain(src: &Coverage, out: &mut Vec<f32>) {
    out.clear();
    let stride = src.w + 2;
    for y in 0..src.h {
        out.extend_from_slice(&src.cells[y * stride..y * stride + src.w]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(c: &Coverage) -> f64 {
        (0..c.h)
            .flat_map(|y| (0..c.w).map(move |x| (x, y)))
            .map(|(x, y)| c.at(x, y) as f64)
            .sum()
    }

    #[test]
    fn coverage_is_the_exact_area_and_clips_at_the_grid() {
        // A triangle and a square, both orientations, inside the grid.
        let tri: [[f64; 2]; 3] = [[1.3, 1.1], [7.8, 2.4], [3.2, 6.9]];
        let area = 0.5
            * ((tri[1][0] - tri[0][0]) * (tri[2][1] - tri[0][1])
                - (tri[2][0] - tri[0][0]) * (tri[1][1] - tri[0][1]))
                .abs();
        let mut c = Coverage::default();
        for pts in [tri.to_vec(), tri.iter().rev().copied().collect()] {
            c.reset(10, 8);
            c.add_polygon(&pts, 1.0);
            c.accumulate([0, 0, c.w, c.h]);
            assert!((total(&c) - area).abs() < 1e-4, "{} vs {area}", total(&c));
        }
        // A unit square at (2.25, 3.5): pixel (2, 3) holds 0.75 * 0.5.
        c.reset(6, 6);
        c.add_polygon(&[[2.25, 3.5], [3.25, 3.5], [3.25, 4.5], [2.25, 4.5]], 1.0);
        c.accumulate([0, 0, c.w, c.h]);
        assert!((c.at(2, 3) - 0.375).abs() < 1e-6 && (c.at(3, 4) - 0.125).abs() < 1e-6);
        // A square hanging over every side keeps only its part in the grid.
        c.reset(4, 4);
        c.add_polygon(&[[-3.0, -2.0], [6.5, -2.0], [6.5, 2.5], [-3.0, 2.5]], 0.5);
        c.accumulate([0, 0, c.w, c.h]);
        assert!((total(&c) - 0.5 * 4.0 * 2.5).abs() < 1e-5, "{}", total(&c));
        assert!((c.at(3, 2) - 0.25).abs() < 1e-6 && c.at(0, 3) == 0.0);
    }

    #[test]
    fn blur_keeps_the_mass_of_an_interior_blob() {
        let mut c = Coverage::default();
        c.reset(20, 20);
        c.add_polygon(&[[8.0, 8.0], [12.5, 8.0], [12.5, 11.0], [8.0, 11.0]], 1.0);
        c.accumulate([0, 0, c.w, c.h]);
        let kernel = [0.1f32, 0.2, 0.4, 0.2, 0.1];
        let (mut tmp, mut out) = (Vec::new(), Vec::new());
        blur_valid(&c, &kernel, [0, 0, 20, 20], &mut tmp, &mut out);
        assert_eq!(out.len(), 16 * 16);
        let mass: f32 = out.iter().sum();
        assert!((mass - 4.5 * 3.0).abs() < 1e-4, "{mass}");
    }
}
