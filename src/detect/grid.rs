//! Grid growing: from X-corner candidates to a labelled lattice.
//!
//! A seed candidate and its four neighbours along its two edge directions
//! (plus the four diagonals) form a 3x3 lattice; the lattice then grows one
//! whole line at a time on each side. Each new corner is predicted from the
//! line behind it (quadratic extrapolation, which follows perspective and
//! lens curvature), taken from the nearest candidate within 30 % of the
//! local spacing whose edges run along the grid line, or, failing that,
//! probed directly with the saddle fit (so a corner the candidate stage
//! missed is not lost). On plain chessboards a new line must be complete and
//! its squares must continue the black/white alternation: a row of false
//! corners on the background or margin cannot join.

use std::collections::HashMap;

use nalgebra::Vector2;

use super::imgops::FImage;
use super::saddle::{quick_saddle, ring_test};

/// An X-corner candidate.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cand {
    /// Position (full-resolution pixels), saddle-refined.
    pub p: Vector2<f64>,
    /// Edge directions, radians mod pi.
    pub dirs: [f64; 2],
    /// Saddle response (ranking only).
    pub response: f32,
}

/// A bucket index over candidate positions.
pub(crate) struct Index {
    cell: f64,
    nx: usize,
    ny: usize,
    buckets: Vec<Vec<usize>>,
}

impl Index {
    pub fn new(cands: &[Cand], w: usize, h: usize, cell: f64) -> Index {
        let nx = (w as f64 / cell).ceil().max(1.0) as usize;
        let ny = (h as f64 / cell).ceil().max(1.0) as usize;
        let mut buckets = vec![Vec::new(); nx * ny];
        for (k, c) in cands.iter().enumerate() {
            let bx = ((c.p.x / cell).floor().max(0.0) as usize).min(nx - 1);
            let by = ((c.p.y / cell).floor().max(0.0) as usize).min(ny - 1);
            buckets[by * nx + bx].push(k);
        }
        Index {
            cell,
            nx,
            ny,
            buckets,
        }
    }

    /// Candidates within distance `r` of `p` (unsorted).
    pub fn within(&self, cands: &[Cand], p: Vector2<f64>, r: f64) -> Vec<usize> {
        let mut out = Vec::new();
        if !(p.x.is_finite() && p.y.is_finite() && r.is_finite()) {
            return out;
        }
        let x0 = ((p.x - r) / self.cell).floor().max(0.0) as usize;
        let y0 = ((p.y - r) / self.cell).floor().max(0.0) as usize;
        let x1 = (((p.x + r) / self.cell).floor().max(0.0) as usize).min(self.nx - 1);
        let y1 = (((p.y + r) / self.cell).floor().max(0.0) as usize).min(self.ny - 1);
        for by in y0..=y1 {
            for bx in x0..=x1 {
                for &k in &self.buckets[by * self.nx + bx] {
                    if (cands[k].p - p).norm() <= r {
                        out.push(k);
                    }
                }
            }
        }
        out
    }
}

/// A lattice cell.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cell {
    pub p: Vector2<f64>,
    /// The candidate it came from (`None`: found by a direct probe).
    pub cand: Option<usize>,
    pub response: f32,
}

/// A labelled lattice `(i, j)`; `j` runs along the seed's first edge, `i`
/// along the second, with `cross(dj, di) > 0` in image coordinates (the
/// handedness of a board seen from its front).
#[derive(Debug, Clone, Default)]
pub(crate) struct Lattice {
    pub cells: HashMap<(i32, i32), Cell>,
    pub imin: i32,
    pub imax: i32,
    pub jmin: i32,
    pub jmax: i32,
    /// Parity `(i + j) mod 2` of the dark squares (square `(i, j)` has its
    /// top-left corner at cell `(i, j)`), when known.
    pub dark_parity: Option<i32>,
    /// Grey levels of the dark and the bright squares.
    pub levels: (f32, f32),
}

impl Lattice {
    pub fn get(&self, i: i32, j: i32) -> Option<Vector2<f64>> {
        self.cells.get(&(i, j)).map(|c| c.p)
    }

    pub fn extent(&self) -> (usize, usize) {
        (
            (self.imax - self.imin + 1) as usize,
            (self.jmax - self.jmin + 1) as usize,
        )
    }

    fn insert(&mut self, i: i32, j: i32, cell: Cell) {
        if self.cells.is_empty() {
            (self.imin, self.imax, self.jmin, self.jmax) = (i, i, j, j);
        }
        self.imin = self.imin.min(i);
        self.imax = self.imax.max(i);
        self.jmin = self.jmin.min(j);
        self.jmax = self.jmax.max(j);
        self.cells.insert((i, j), cell);
    }

    /// Removes line `along` of `axis` (0: an `i` row, 1: a `j` column).
    pub fn remove_line(&mut self, axis: usize, along: i32) {
        self.cells
            .retain(|&(i, j), _| if axis == 0 { i != along } else { j != along });
        if axis == 0 {
            if along == self.imin {
                self.imin += 1;
            } else if along == self.imax {
                self.imax -= 1;
            }
        } else if along == self.jmin {
            self.jmin += 1;
        } else if along == self.jmax {
            self.jmax -= 1;
        }
    }

    /// Mean saddle response of a line.
    pub fn line_response(&self, axis: usize, along: i32) -> f32 {
        let (mut s, mut n) = (0.0, 0);
        for (&(i, j), c) in &self.cells {
            if (axis == 0 && i == along) || (axis == 1 && j == along) {
                s += c.response;
                n += 1;
            }
        }
        if n == 0 { 0.0 } else { s / n as f32 }
    }
}

/// How the lattice may grow.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GrowRules {
    /// Largest extent along either axis.
    pub max_extent: usize,
    /// Plain chessboard: lines must be complete and keep the colour
    /// alternation. Otherwise (ChArUco) lines may have holes.
    pub chessboard: bool,
    /// Search radius as a fraction of the local spacing.
    pub tol_frac: f64,
    /// Minimum dark/bright contrast, grey levels.
    pub min_contrast: f32,
}

/// The image and candidates a lattice grows on.
pub(crate) struct Field<'a> {
    /// Smoothed full-resolution image.
    pub img: &'a FImage,
    pub cands: &'a [Cand],
    pub index: &'a Index,
    pub rules: GrowRules,
}

fn angle_diff_mod_pi(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::PI);
    d.min(std::f64::consts::PI - d)
}

fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

impl Field<'_> {
    /// Whether candidate `k` has an edge along `dir` (radians).
    fn has_edge_along(&self, k: usize, dir: f64, tol: f64) -> bool {
        self.cands
            .get(k)
            .is_some_and(|c| c.dirs.iter().any(|&d| angle_diff_mod_pi(d, dir) < tol))
    }

    /// The nearest candidate from `from` along direction `theta` (within
    /// 0.2 rad) with an edge along that line, up to `max_dist`.
    fn nearest_along(&self, from: usize, theta: f64, max_dist: f64) -> Option<usize> {
        let p = self.cands.get(from)?.p;
        let d = Vector2::new(theta.cos(), theta.sin());
        let mut r = 8.0f64.min(max_dist);
        loop {
            let mut best: Option<(f64, usize)> = None;
            for k in self.index.within(self.cands, p, r) {
                if k == from {
                    continue;
                }
                let v = self.cands[k].p - p;
                let n = v.norm();
                if n < 2.0 {
                    continue;
                }
                // A grid neighbour lies on the seed's edge line and has an
                // edge along it (marker interiors hold X-corners that do not).
                if (v.dot(&d) / n) < (0.3f64).cos() || !self.has_edge_along(k, v.y.atan2(v.x), 0.3)
                {
                    continue;
                }
                if best.is_none_or(|(bn, _)| n < bn) {
                    best = Some((n, k));
                }
            }
            if let Some((_, k)) = best {
                return Some(k);
            }
            if r >= max_dist {
                return None;
            }
            r = (r * 2.0).min(max_dist);
        }
    }

    /// Finds the corner near `pred`: the nearest unused candidate within
    /// `tol` with an edge along `line_dir`, else a direct saddle probe.
    fn find_near(
        &self,
        pred: Vector2<f64>,
        spacing: f64,
        line_dir: f64,
        from: Option<Vector2<f64>>,
        used: &HashMap<usize, ()>,
    ) -> Option<Cell> {
        let tol = self.rules.tol_frac * spacing;
        let mut best: Option<(f64, usize)> = None;
        for k in self.index.within(self.cands, pred, tol) {
            if used.contains_key(&k) || !self.has_edge_along(k, line_dir, 0.4) {
                continue;
            }
            let n = (self.cands[k].p - pred).norm();
            if best.is_none_or(|(bn, _)| n < bn) {
                best = Some((n, k));
            }
        }
        if best.is_none()
            && let Some(from) = from
        {
            // Strong distortion can shrink the next step below the
            // extrapolation's tolerance: take the nearest candidate along
            // the line instead.
            let d = pred - from;
            let dn = d.norm();
            for k in self.index.within(self.cands, from, 1.3 * spacing) {
                let v = self.cands[k].p - from;
                let n = v.norm();
                if used.contains_key(&k)
                    || n < 0.35 * spacing
                    || dn <= 0.0
                    || v.dot(&d) / (n * dn) < (0.3f64).cos()
                    || !self.has_edge_along(k, line_dir, 0.4)
                {
                    continue;
                }
                if best.is_none_or(|(bn, _)| n < bn) {
                    best = Some((n, k));
                }
            }
        }
        if let Some((_, k)) = best {
            let c = self.cands[k];
            return Some(Cell {
                p: c.p,
                cand: Some(k),
                response: c.response,
            });
        }
        self.probe(pred, spacing, tol)
    }

    /// A direct saddle probe at `pred`, verified by the ring test.
    pub fn probe(&self, pred: Vector2<f64>, spacing: f64, tol: f64) -> Option<Cell> {
        if !self.img.inside(pred.x, pred.y, 1.0) {
            return None;
        }
        let w = (0.3 * spacing).clamp(1.5, 4.0);
        let s = quick_saddle(self.img, pred, w, tol)?;
        // A small ring: the squares may be much narrower than `spacing`
        // across the line (foreshortening, fisheye edge).
        let r = (0.25 * spacing).clamp(1.5, 3.0);
        // Half the candidates' contrast: a probe sits where the lattice
        // predicts a corner (and the line must still be complete and keep
        // the colour alternation), so a row in dim light may be weak.
        ring_test(self.img, s, r, 0.5 * self.rules.min_contrast)?;
        Some(Cell {
            p: s,
            cand: None,
            // Probed corners rank below candidates when trimming lines.
            response: 0.0,
        })
    }

    /// Mean grey level at the centre of the square with corners `a..d`.
    fn square_level(&self, q: [Vector2<f64>; 4]) -> f32 {
        let c = (q[0] + q[1] + q[2] + q[3]) / 4.0;
        let e = 0.12 * ((q[0] - q[3]).norm() + (q[1] - q[2]).norm()) / 2.0;
        let mut s = 0.0;
        for (dx, dy) in [(0.0, 0.0), (e, 0.0), (-e, 0.0), (0.0, e), (0.0, -e)] {
            s += self.img.bilinear(c.x + dx, c.y + dy);
        }
        s / 5.0
    }

    /// Grows a lattice from seed candidate `seed`.
    pub fn grow(&self, seed: usize) -> Option<Lattice> {
        let c0 = *self.cands.get(seed)?;
        let max_d = (self.img.w.max(self.img.h) as f64) / 2.0;
        let pi = std::f64::consts::PI;
        let mut nb = [0usize; 4];
        for (t, theta) in [c0.dirs[0], c0.dirs[0] + pi, c0.dirs[1], c0.dirs[1] + pi]
            .into_iter()
            .enumerate()
        {
            nb[t] = self.nearest_along(seed, theta, max_d)?;
        }
        let p = |k: usize| self.cands[k].p;
        let (ap, am, bp, bm) = (
            p(nb[0]) - c0.p,
            p(nb[1]) - c0.p,
            p(nb[2]) - c0.p,
            p(nb[3]) - c0.p,
        );
        let ratio_ok = |x: f64, y: f64| x > 0.0 && y > 0.0 && x / y < 1.8 && y / x < 1.8;
        if !ratio_ok(ap.norm(), am.norm())
            || !ratio_ok(bp.norm(), bm.norm())
            || ap.norm() / bp.norm() > 4.0
            || bp.norm() / ap.norm() > 4.0
        {
            return None;
        }
        // Neighbours must have an edge along the line joining them to the seed.
        for (t, v) in [ap, am, bp, bm].into_iter().enumerate() {
            if !self.has_edge_along(nb[t], v.y.atan2(v.x), 0.4) {
                return None;
            }
        }
        // j along a, i along b, with the handedness of the image axes.
        let (jp, jm, ip, im) = if cross(ap, bp) > 0.0 {
            (nb[0], nb[1], nb[2], nb[3])
        } else {
            (nb[0], nb[1], nb[3], nb[2])
        };
        let mut lat = Lattice::default();
        let mut used: HashMap<usize, ()> = HashMap::new();
        for (i, j, k) in [
            (0, 0, seed),
            (0, 1, jp),
            (0, -1, jm),
            (1, 0, ip),
            (-1, 0, im),
        ] {
            if used.insert(k, ()).is_some() {
                return None;
            }
            lat.insert(
                i,
                j,
                Cell {
                    p: self.cands[k].p,
                    cand: Some(k),
                    response: self.cands[k].response,
                },
            );
        }
        for (di, dj) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
            let a = lat.get(0, dj)?;
            let b = lat.get(di, 0)?;
            let pred = a + b - c0.p;
            let spacing = (a - c0.p).norm().min((b - c0.p).norm());
            let dir = (pred - a).y.atan2((pred - a).x);
            let cell = self.find_near(pred, spacing, dir, None, &used)?;
            if let Some(k) = cell.cand {
                used.insert(k, ());
            }
            lat.insert(di, dj, cell);
        }
        if self.rules.chessboard {
            // The four squares round the seed: diagonal pairs share a colour.
            let sq = |i: i32, j: i32| -> Option<f32> {
                Some(self.square_level([
                    lat.get(i, j)?,
                    lat.get(i, j + 1)?,
                    lat.get(i + 1, j + 1)?,
                    lat.get(i + 1, j)?,
                ]))
            };
            let even = (sq(-1, -1)? + sq(0, 0)?) / 2.0;
            let odd = (sq(-1, 0)? + sq(0, -1)?) / 2.0;
            if (even - odd).abs() < self.rules.min_contrast {
                return None;
            }
            lat.dark_parity = Some(if even < odd { 0 } else { 1 });
            lat.levels = (even.min(odd), even.max(odd));
        }
        loop {
            let mut grew = false;
            for (axis, sign) in [(1usize, 1i32), (1, -1), (0, 1), (0, -1)] {
                let (ni, nj) = lat.extent();
                let ext = if axis == 0 { ni } else { nj };
                if ext >= self.rules.max_extent {
                    continue;
                }
                if self.extend(&mut lat, &mut used, axis, sign) {
                    grew = true;
                }
            }
            if !grew {
                break;
            }
        }
        Some(lat)
    }

    /// Tries to add one line on side (`axis`, `sign`).
    fn extend(
        &self,
        lat: &mut Lattice,
        used: &mut HashMap<usize, ()>,
        axis: usize,
        sign: i32,
    ) -> bool {
        // key(along, across) -> (i, j)
        let key = |along: i32, across: i32| {
            if axis == 0 {
                (along, across)
            } else {
                (across, along)
            }
        };
        let (amin, amax, cmin, cmax) = if axis == 0 {
            (lat.imin, lat.imax, lat.jmin, lat.jmax)
        } else {
            (lat.jmin, lat.jmax, lat.imin, lat.imax)
        };
        let new = if sign > 0 { amax + 1 } else { amin - 1 };
        let get = |l: &Lattice, along: i32, across: i32| {
            let (i, j) = key(along, across);
            l.get(i, j)
        };
        let mut added: Vec<(i32, Cell)> = Vec::new();
        for across in cmin..=cmax {
            let q1 = get(lat, new - sign, across);
            let q2 = get(lat, new - 2 * sign, across);
            let q3 = get(lat, new - 3 * sign, across);
            let pred = match (q1, q2, q3) {
                (Some(a), Some(b), Some(c)) => Some((3.0 * a - 3.0 * b + c, (a - b).norm(), a)),
                (Some(a), Some(b), None) => Some((2.0 * a - b, (a - b).norm(), a)),
                (Some(a), None, _) => {
                    // Parallelogram from a neighbour already placed on the new line.
                    added
                        .iter()
                        .find(|(c, _)| (c - across).abs() == 1)
                        .and_then(|(c, cell)| {
                            get(lat, new - sign, *c)
                                .map(|b| (cell.p - b + a, (cell.p - b).norm(), a))
                        })
                }
                _ => None,
            };
            let Some((pred, spacing, from)) = pred else {
                continue;
            };
            if spacing < 2.0 {
                continue;
            }
            let d = pred - from;
            let Some(cell) = self.find_near(pred, spacing, d.y.atan2(d.x), Some(from), used) else {
                continue;
            };
            // The step must stay a plausible lattice step.
            let step = (cell.p - from).norm();
            if step < 0.35 * spacing || step > 1.8 * spacing {
                continue;
            }
            added.push((across, cell));
        }
        let full = (cmax - cmin + 1) as usize;
        if self.rules.chessboard {
            if added.len() != full {
                return false;
            }
            // The new squares must continue the colour alternation.
            let Some(dark_parity) = lat.dark_parity else {
                return false;
            };
            let mid = 0.5 * (lat.levels.0 + lat.levels.1);
            let row = |c: i32| added.iter().find(|(a, _)| *a == c).map(|(_, cell)| cell.p);
            let mut bad = 0;
            let mut total = 0;
            for across in cmin..cmax {
                let (Some(n0), Some(n1), Some(o0), Some(o1)) = (
                    row(across),
                    row(across + 1),
                    get(lat, new - sign, across),
                    get(lat, new - sign, across + 1),
                ) else {
                    return false;
                };
                let level = self.square_level([o0, o1, n1, n0]);
                let (i, j) = key(new.min(new - sign), across);
                let dark = (i + j).rem_euclid(2) == dark_parity;
                // Against the square it continues (the other colour), so
                // that light falling off across the board does not turn
                // every square of a dim (or bright) line to one colour;
                // the seed's mid level only where there is none.
                let reference = match (
                    get(lat, new - 2 * sign, across),
                    get(lat, new - 2 * sign, across + 1),
                ) {
                    (Some(p0), Some(p1)) => self.square_level([p0, p1, o1, o0]),
                    _ => mid,
                };
                total += 1;
                if (level < reference) != dark {
                    bad += 1;
                }
            }
            if bad * 10 > total {
                return false;
            }
        } else if added.len() < 2.min(full) {
            return false;
        }
        for (across, cell) in added {
            if let Some(k) = cell.cand {
                used.insert(k, ());
            }
            let (i, j) = key(new, across);
            lat.insert(i, j, cell);
        }
        true
    }
}
