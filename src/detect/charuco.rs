//! ChArUco boards: a chessboard lattice with holes, markers decoded in the
//! white squares through each square's own four corners, and corner ids
//! from a vote over the markers (so partial views work).
//!
//! Board layout (OpenCV's `CharucoBoard`, non-legacy): square `(X, Y)`
//! (X along `squares_x`) is black when `X + Y` is even, so the top-left
//! square is black; markers sit centred in the white squares with ids
//! `0, 1, ...` in row-major order; inner corner `(r, c)`, between squares
//! `(c, r)` and `(c + 1, r + 1)`, has id `r * (squares_x - 1) + c`.

use std::collections::HashMap;

use image::GrayImage;
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};

use super::dict6x6::DICT_6X6_250;
use super::grid::{GrowRules, Lattice};
use super::imgops::FImage;
use super::{
    DetectError, DetectOptions, Detection, OriginRule, Prepared, best_lattice, local_spacing,
    prepare, refine_corner,
};

/// Largest Hamming distance accepted between a read marker and its code
/// (the dictionary's minimum distance is 12, it corrects up to 5).
const MAX_HAMMING: u32 = 2;

/// Lattice `(i, j)` to board `(r, c)` up to an offset, for `k` quarter turns
/// (the same rotations as the chessboard ordering).
fn raw_rc(k: usize, i: i32, j: i32) -> (i32, i32) {
    match k % 4 {
        0 => (i, j),
        1 => (j, -i),
        2 => (-i, -j),
        _ => (-j, i),
    }
}

/// Homography taking the unit square `(0,0), (1,0), (1,1), (0,1)` to `q`.
fn homography(q: [Vector2<f64>; 4]) -> Option<Matrix3<f64>> {
    let src = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for (k, ((u, v), p)) in src.iter().zip(q.iter()).enumerate() {
        let (x, y) = (p.x, p.y);
        let r = 2 * k;
        a.row_mut(r)
            .copy_from_slice(&[*u, *v, 1.0, 0.0, 0.0, 0.0, -u * x, -v * x]);
        a.row_mut(r + 1)
            .copy_from_slice(&[0.0, 0.0, 0.0, *u, *v, 1.0, -u * y, -v * y]);
        b[r] = x;
        b[r + 1] = y;
    }
    let h = a.lu().solve(&b)?;
    Some(Matrix3::new(
        h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0,
    ))
}

fn apply(h: &Matrix3<f64>, u: f64, v: f64) -> Vector2<f64> {
    let p = h * Vector3::new(u, v, 1.0);
    Vector2::new(p.x / p.z, p.y / p.z)
}

/// Reads the 6x6 marker in the board square whose corners (board order
/// TL, TR, BR, BL) are `q`; returns the 36 bits (1 = black, bit `y*6+x`).
fn read_marker(
    img: &FImage,
    q: [Vector2<f64>; 4],
    marker_frac: f64,
    min_contrast: f32,
) -> Option<u64> {
    let h = homography(q)?;
    let m0 = 0.5 * (1.0 - marker_frac);
    let cell = marker_frac / 8.0;
    let mut vals = [0.0f32; 64];
    for cy in 0..8 {
        for cx in 0..8 {
            let mut s = 0.0;
            for sy in [-0.2, 0.0, 0.2] {
                for sx in [-0.2, 0.0, 0.2] {
                    let u = m0 + (cx as f64 + 0.5 + sx) * cell;
                    let v = m0 + (cy as f64 + 0.5 + sy) * cell;
                    let p = apply(&h, u, v);
                    if !img.inside(p.x, p.y, 0.0) {
                        return None;
                    }
                    s += img.bilinear(p.x, p.y);
                }
            }
            vals[cy * 8 + cx] = s / 9.0;
        }
    }
    // Two-class split (Otsu) of the 64 cell means.
    let mut sorted = vals;
    sorted.sort_by(f32::total_cmp);
    let total: f32 = sorted.iter().sum();
    let (mut best, mut thr, mut lo_sum) = (f32::NEG_INFINITY, 0.0, 0.0);
    let mut sep = 0.0;
    for k in 1..64 {
        lo_sum += sorted[k - 1];
        let (n0, n1) = (k as f32, (64 - k) as f32);
        let (m_lo, m_hi) = (lo_sum / n0, (total - lo_sum) / n1);
        let between = n0 * n1 * (m_hi - m_lo) * (m_hi - m_lo);
        if between > best {
            best = between;
            thr = 0.5 * (sorted[k - 1] + sorted[k]);
            sep = m_hi - m_lo;
        }
    }
    if sep < min_contrast {
        return None;
    }
    let mut border_black = 0;
    let mut code = 0u64;
    for cy in 0..8 {
        for cx in 0..8 {
            let black = vals[cy * 8 + cx] < thr;
            if cx == 0 || cy == 0 || cx == 7 || cy == 7 {
                border_black += black as u32;
            } else if black {
                code |= 1u64 << ((cy - 1) * 6 + (cx - 1));
            }
        }
    }
    (border_black >= 26).then_some(code)
}

/// Best dictionary match `(id, hamming)`.
fn match_code(code: u64) -> (usize, u32) {
    DICT_6X6_250
        .iter()
        .enumerate()
        .map(|(id, &c)| (id, (c ^ code).count_ones()))
        .min_by_key(|&(_, d)| d)
        .unwrap_or((0, u32::MAX))
}

/// Board square `(X, Y)` of marker `id`.
fn marker_square(id: usize, squares_x: usize, squares_y: usize) -> Option<(i32, i32)> {
    let mut n = 0;
    for y in 0..squares_y {
        for x in 0..squares_x {
            if (x + y) % 2 == 1 {
                if n == id {
                    return Some((x as i32, y as i32));
                }
                n += 1;
            }
        }
    }
    None
}

/// Markers voting for one labelling: count, summed Hamming distance, ids.
type Votes = (u32, u32, Vec<usize>);

/// Decodes the markers of a lattice and labels its corners.
fn label(
    lat: &Lattice,
    prep: &Prepared,
    squares_x: usize,
    squares_y: usize,
    marker_frac: f64,
    opts: &DetectOptions,
) -> Option<Detection> {
    let (nx, ny) = (squares_x as i32 - 1, squares_y as i32 - 1);
    // (k, offset r, offset c) -> (votes, hamming sum, marker ids)
    let mut votes: HashMap<(usize, i32, i32), Votes> = HashMap::new();
    for &(i, j) in lat.cells.keys() {
        let sq = [(i, j), (i, j + 1), (i + 1, j + 1), (i + 1, j)];
        if sq.iter().any(|&(a, b)| lat.get(a, b).is_none()) {
            continue;
        }
        let mut best: Option<(u32, usize, usize, (i32, i32))> = None;
        for k in 0..4 {
            let rc: Vec<(i32, i32)> = sq.iter().map(|&(a, b)| raw_rc(k, a, b)).collect();
            let r0 = rc.iter().map(|p| p.0).min()?;
            let c0 = rc.iter().map(|p| p.1).min()?;
            let at = |dr: i32, dc: i32| -> Option<Vector2<f64>> {
                let t = rc.iter().position(|&p| p == (r0 + dr, c0 + dc))?;
                let (a, b) = sq[t];
                lat.get(a, b)
            };
            let q = [at(0, 0)?, at(0, 1)?, at(1, 1)?, at(1, 0)?];
            let Some(code) = read_marker(&prep.img, q, marker_frac, opts.min_contrast) else {
                continue;
            };
            let (id, d) = match_code(code);
            if d <= MAX_HAMMING && best.is_none_or(|b| d < b.0) {
                best = Some((d, id, k, (r0, c0)));
            }
        }
        let Some((d, id, k, (r0, c0))) = best else {
            continue;
        };
        let Some((x, y)) = marker_square(id, squares_x, squares_y) else {
            continue;
        };
        // Square (X, Y) has its top-left inner corner at (r, c) = (Y-1, X-1).
        let key = (k, y - 1 - r0, x - 1 - c0);
        let e = votes.entry(key).or_insert((0, 0, Vec::new()));
        e.0 += 1;
        e.1 += d;
        e.2.push(id);
    }
    let (&(k, or, oc), (_, _, ids)) = votes
        .iter()
        .max_by(|a, b| a.1.0.cmp(&b.1.0).then(b.1.1.cmp(&a.1.1)))?;
    let mut markers = ids.clone();
    markers.sort_unstable();
    markers.dedup();
    let m0 = 0.5 * (1.0 - marker_frac);
    let mut corners = Vec::new();
    for (&(i, j), cell) in &lat.cells {
        let (r, c) = raw_rc(k, i, j);
        let (r, c) = (r + or, c + oc);
        if r < 0 || c < 0 || r >= ny || c >= nx {
            continue;
        }
        let id = (r * nx + c) as usize;
        let spacing = local_spacing(lat, i, j);
        // Keep the window inside the marker-free margin round the corner.
        let mut o = *opts;
        o.max_window = opts
            .max_window
            .min((1.2 * m0 * spacing).max(opts.min_window));
        corners.push(refine_corner(prep, id, cell.p, spacing, &o));
    }
    corners.sort_by_key(|c| c.id);
    Some(Detection {
        cols: nx as usize,
        rows: ny as usize,
        corners,
        origin: OriginRule::Markers,
        markers,
    })
}

/// Detects a ChArUco board of `squares_x x squares_y` SQUARES whose markers
/// are `marker_frac` of a square wide, dictionary `dictionary` (only
/// `DICT_6X6_250`). Returns the corners seen (at least one marker must be
/// read), identified by ChArUco id, sorted by id.
pub fn detect_charuco(
    img: &GrayImage,
    squares_x: usize,
    squares_y: usize,
    marker_frac: f64,
    dictionary: &str,
    opts: &DetectOptions,
) -> Result<Detection, DetectError> {
    if !dictionary.eq_ignore_ascii_case("DICT_6X6_250") {
        return Err(DetectError::Dictionary(dictionary.to_string()));
    }
    if squares_x < 3 || squares_y < 3 || !(marker_frac > 0.0 && marker_frac < 1.0) {
        return Err(DetectError::Board(format!(
            "ChArUco board needs at least 3x3 squares and a marker smaller than a square, got {squares_x}x{squares_y}, marker/square {marker_frac}"
        )));
    }
    // Candidates at full resolution: at half resolution the ring test
    // round a corner reaches the markers' black borders.
    opts.validate()?;
    // Marker interiors hold many X-corners that make poor seeds.
    let mut more = *opts;
    more.max_seeds = more.max_seeds.max(400);
    let opts = &more;
    let prep = prepare(img, opts, false)?;
    let rules = GrowRules {
        max_extent: squares_x.max(squares_y) + 1,
        chessboard: false,
        tol_frac: 0.3,
        min_contrast: opts.min_contrast,
    };
    let mut examined = 0;
    let mut corners_seen = 0;
    let (det, _) = best_lattice(&prep, rules, opts, |lat| {
        examined += lat.cells.len();
        corners_seen = corners_seen.max(lat.cells.len());
        label(lat, &prep, squares_x, squares_y, marker_frac, opts).filter(|d| !d.corners.is_empty())
    });
    det.ok_or(DetectError::NoMarkers {
        squares: examined,
        corners: corners_seen,
    })
}
