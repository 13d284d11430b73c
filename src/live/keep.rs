//! Which live views to keep: a board held still for a while that adds
//! coverage. Stillness is the board's corners moving less than a
//! threshold (px) from where they were when it stopped, for a set time;
//! coverage is ROS `camera_calibration`'s four parameters of a view (the
//! board's X and Y in the image, its size, its skew) plus the cells of an
//! image grid its corners fall in. A view adds coverage when it lands in a
//! cell no kept view reached or when its parameters are at least a set L1
//! distance from every kept view's (ROS's `is_good_sample`, 0.2 there).
//! Pure logic: no camera, no window.

/// The keep rule's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeepOptions {
    /// The board must be still this long before a view is kept (s).
    pub still_s: f64,
    /// Still: every corner within this of where it was when the board
    /// stopped (px).
    pub still_px: f64,
    /// A view differs enough from the kept ones at this L1 distance of
    /// the four parameters.
    pub min_distance: f64,
    /// The coverage grid (columns, rows).
    pub grid: (usize, usize),
}

impl Default for KeepOptions {
    /// 0.3 s still within 0.5 px; ROS's 0.2 distance; an 8x5 grid.
    fn default() -> Self {
        KeepOptions {
            still_s: 0.3,
            still_px: 0.5,
            min_distance: 0.2,
            grid: (8, 5),
        }
    }
}

/// ROS `camera_calibration`'s parameters of a view, each in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ViewParams {
    /// Board centre across the image (border-corrected).
    pub x: f64,
    /// Board centre down the image.
    pub y: f64,
    /// sqrt(board area / image area).
    pub size: f64,
    /// How far the board's corner angle is from square: 2 |pi/2 - angle|.
    pub skew: f64,
}

/// The range of each parameter a session should span to be complete
/// (ROS's targets: X 0.7, Y 0.7, size 0.4, skew 0.5).
const WANTED_SPAN: [f64; 4] = [0.7, 0.7, 0.4, 0.5];

impl ViewParams {
    /// The parameters of a full board's corners (`cols x rows`, row by
    /// row) in a `width x height` image; `None` if the corners do not
    /// make a full board.
    pub fn of(
        corners: &[[f64; 2]],
        cols: usize,
        rows: usize,
        width: u32,
        height: u32,
    ) -> Option<Self> {
        if cols < 2 || rows < 2 || corners.len() != cols * rows {
            return None;
        }
        let (w, h) = (width as f64, height as f64);
        let at = |r: usize, c: usize| corners[r * cols + c];
        let quad = [
            at(0, 0),
            at(0, cols - 1),
            at(rows - 1, cols - 1),
            at(rows - 1, 0),
        ];
        let area = quad_area(&quad);
        let border = area.sqrt();
        let n = corners.len() as f64;
        let mx = corners.iter().map(|p| p[0]).sum::<f64>() / n;
        let my = corners.iter().map(|p| p[1]).sum::<f64>() / n;
        let span =
            |m: f64, full: f64| ((m - border / 2.0) / (full - border).max(1.0)).clamp(0.0, 1.0);
        let (a, b, c) = (quad[3], quad[0], quad[1]);
        let (u, v) = ([a[0] - b[0], a[1] - b[1]], [c[0] - b[0], c[1] - b[1]]);
        let cos = (u[0] * v[0] + u[1] * v[1]) / (u[0].hypot(u[1]) * v[0].hypot(v[1])).max(1e-12);
        let angle = cos.clamp(-1.0, 1.0).acos();
        Some(ViewParams {
            x: span(mx, w),
            y: span(my, h),
            size: (area / (w * h)).sqrt().min(1.0),
            skew: (2.0 * (std::f64::consts::FRAC_PI_2 - angle).abs()).min(1.0),
        })
    }

    fn as_array(&self) -> [f64; 4] {
        [self.x, self.y, self.size, self.skew]
    }

    fn distance(&self, o: &ViewParams) -> f64 {
        self.as_array()
            .iter()
            .zip(o.as_array())
            .map(|(a, b)| (a - b).abs())
            .sum()
    }
}

/// The area of a quadrilateral (shoelace).
fn quad_area(q: &[[f64; 2]; 4]) -> f64 {
    let mut s = 0.0;
    for i in 0..4 {
        let (a, b) = (q[i], q[(i + 1) % 4]);
        s += a[0] * b[1] - b[0] * a[1];
    }
    0.5 * s.abs()
}

/// What [`Keeper::offer`] decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// No full board in the frame.
    NoBoard,
    /// The board moves.
    Moving,
    /// Still for this long, not yet long enough (s).
    Settling(f64),
    /// Keep this view: it adds `new_cells` cells, and is this far from the
    /// nearest kept view's parameters.
    Keep {
        /// Grid cells no kept view had reached.
        new_cells: usize,
        /// L1 distance to the nearest kept view (infinite for the first).
        distance: f64,
    },
    /// Still, but nothing new (or already kept in this still spell).
    Redundant,
}

/// One camera's keep rule and coverage.
#[derive(Debug, Clone)]
pub struct Keeper {
    opts: KeepOptions,
    cols: usize,
    rows: usize,
    width: u32,
    height: u32,
    /// When the board stopped, and its corners then.
    still: Option<(f64, Vec<[f64; 2]>)>,
    kept_this_spell: bool,
    cells: Vec<bool>,
    kept: Vec<ViewParams>,
}

impl Keeper {
    /// A keeper for a `cols x rows` board in a `width x height` camera.
    pub fn new(opts: KeepOptions, cols: usize, rows: usize, width: u32, height: u32) -> Keeper {
        let (gx, gy) = (opts.grid.0.max(1), opts.grid.1.max(1));
        Keeper {
            opts,
            cols,
            rows,
            width,
            height,
            still: None,
            kept_this_spell: false,
            cells: vec![false; gx * gy],
            kept: Vec::new(),
        }
    }

    /// A frame at `t` with its full board's corners (row by row), or none.
    pub fn offer(&mut self, t: f64, corners: Option<&[[f64; 2]]>) -> Verdict {
        let Some(params) =
            corners.and_then(|c| ViewParams::of(c, self.cols, self.rows, self.width, self.height))
        else {
            self.still = None;
            return Verdict::NoBoard;
        };
        let corners = corners.unwrap_or(&[]);
        let moved = self.still.as_ref().is_none_or(|(_, c0)| {
            c0.iter()
                .zip(corners)
                .any(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]) > self.opts.still_px)
        });
        if moved {
            self.still = Some((t, corners.to_vec()));
            self.kept_this_spell = false;
            return Verdict::Moving;
        }
        let since = self.still.as_ref().map_or(t, |s| s.0);
        if t - since < self.opts.still_s {
            return Verdict::Settling(t - since);
        }
        if self.kept_this_spell {
            return Verdict::Redundant;
        }
        let new_cells = self.new_cells(corners);
        let distance = self
            .kept
            .iter()
            .map(|k| k.distance(&params))
            .fold(f64::INFINITY, f64::min);
        if new_cells == 0 && distance < self.opts.min_distance {
            return Verdict::Redundant;
        }
        self.mark_cells(corners);
        self.kept.push(params);
        self.kept_this_spell = true;
        Verdict::Keep {
            new_cells,
            distance,
        }
    }

    /// Keeps this frame's board on request (manual capture), whatever
    /// its stillness or coverage; `None` without a full board.
    pub fn keep_now(&mut self, corners: Option<&[[f64; 2]]>) -> Option<Verdict> {
        let c = corners?;
        let params = ViewParams::of(c, self.cols, self.rows, self.width, self.height)?;
        let new_cells = self.new_cells(c);
        let distance = self
            .kept
            .iter()
            .map(|k| k.distance(&params))
            .fold(f64::INFINITY, f64::min);
        self.mark_cells(c);
        self.kept.push(params);
        self.kept_this_spell = true;
        Some(Verdict::Keep {
            new_cells,
            distance,
        })
    }

    fn cell(&self, p: &[f64; 2]) -> Option<usize> {
        let (gx, gy) = (self.opts.grid.0.max(1), self.opts.grid.1.max(1));
        let (w, h) = (self.width as f64, self.height as f64);
        if !(p[0] >= 0.0 && p[0] < w && p[1] >= 0.0 && p[1] < h) {
            return None;
        }
        let (cx, cy) = (
            (p[0] / w * gx as f64) as usize,
            (p[1] / h * gy as f64) as usize,
        );
        Some(cy.min(gy - 1) * gx + cx.min(gx - 1))
    }

    fn new_cells(&self, corners: &[[f64; 2]]) -> usize {
        let mut seen = self.cells.clone();
        let mut n = 0;
        for p in corners {
            if let Some(k) = self.cell(p)
                && !seen[k]
            {
                seen[k] = true;
                n += 1;
            }
        }
        n
    }

    fn mark_cells(&mut self, corners: &[[f64; 2]]) {
        for p in corners {
            if let Some(k) = self.cell(p) {
                self.cells[k] = true;
            }
        }
    }

    /// The coverage grid: (columns, rows) and each cell's state, row by
    /// row.
    pub fn grid(&self) -> ((usize, usize), &[bool]) {
        (
            (self.opts.grid.0.max(1), self.opts.grid.1.max(1)),
            &self.cells,
        )
    }

    /// Views kept.
    pub fn kept(&self) -> &[ViewParams] {
        &self.kept
    }

    /// Fraction of the grid's cells reached by a kept view.
    pub fn cell_coverage(&self) -> f64 {
        self.cells.iter().filter(|c| **c).count() as f64 / self.cells.len() as f64
    }

    /// ROS's progress bars: each parameter's span over the kept views
    /// against the span wanted (X, Y, size, skew; each in [0, 1]).
    pub fn bars(&self) -> [f64; 4] {
        let mut out = [0.0; 4];
        for (k, want) in WANTED_SPAN.iter().enumerate() {
            let vals = self.kept.iter().map(|p| p.as_array()[k]);
            let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            out[k] = if hi >= lo {
                ((hi - lo) / want).min(1.0)
            } else {
                0.0
            };
        }
        out
    }

    /// What to do next, in words: the emptiest region of the grid, a tilt
    /// or a distance not yet seen.
    pub fn advice(&self) -> String {
        let [x, y, size, skew] = self.bars();
        if self.kept.is_empty() {
            return "hold the board still in view".into();
        }
        if skew < 0.5 {
            return "tilt the board".into();
        }
        if size < 0.5 {
            return "move the board nearer and farther".into();
        }
        if x < 1.0 || y < 1.0 || self.cell_coverage() < 0.9 {
            return format!("move it to the {}", self.emptiest_region());
        }
        "coverage complete".into()
    }

    /// The third of the image (upper/lower, left/right) with the fewest
    /// covered cells.
    fn emptiest_region(&self) -> &'static str {
        let (gx, gy) = (self.opts.grid.0.max(1), self.opts.grid.1.max(1));
        let mut counts = [[0usize; 3]; 3];
        let mut totals = [[0usize; 3]; 3];
        for cy in 0..gy {
            for cx in 0..gx {
                let (i, j) = (cy * 3 / gy, cx * 3 / gx);
                totals[i][j] += 1;
                counts[i][j] += self.cells[cy * gx + cx] as usize;
            }
        }
        const NAMES: [[&str; 3]; 3] = [
            ["upper left", "top", "upper right"],
            ["left", "centre", "right"],
            ["lower left", "bottom", "lower right"],
        ];
        let mut best = (f64::INFINITY, "centre");
        for i in 0..3 {
            for j in 0..3 {
                if totals[i][j] > 0 {
                    let f = counts[i][j] as f64 / totals[i][j] as f64;
                    if f < best.0 {
                        best = (f, NAMES[i][j]);
                    }
                }
            }
        }
        best.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 5x4 board of `sq` px squares at `(x0, y0)`, sheared by `shear`.
    fn board(x0: f64, y0: f64, sq: f64, shear: f64) -> Vec<[f64; 2]> {
        let mut v = Vec::new();
        for r in 0..4 {
            for c in 0..5 {
                v.push([x0 + c as f64 * sq + r as f64 * shear, y0 + r as f64 * sq]);
            }
        }
        v
    }

    /// A board moving, then still: kept once after the still time; still
    /// again at the same place: redundant; still elsewhere: kept again;
    /// jitter under the threshold is still, a jump above it is motion.
    #[test]
    fn a_view_is_kept_once_per_still_spell_and_only_when_new() {
        let mut k = Keeper::new(KeepOptions::default(), 5, 4, 320, 200);
        let dt = 1.0 / 120.0;
        let mut t = 0.0;
        let mut verdicts = Vec::new();
        // Moving: 1 px a frame.
        for i in 0..10 {
            verdicts.push(k.offer(t, Some(&board(20.0 + i as f64, 20.0, 15.0, 0.0))));
            t += dt;
        }
        assert!(
            verdicts.iter().skip(1).all(|v| *v == Verdict::Moving),
            "{verdicts:?}"
        );
        // Still with 0.1 px jitter for 0.5 s.
        let mut kept = 0;
        for i in 0..60 {
            let j = 0.1 * ((i % 3) as f64 - 1.0);
            match k.offer(t, Some(&board(30.0 + j, 20.0 - j, 15.0, 0.0))) {
                Verdict::Keep { .. } => {
                    kept += 1;
                    assert!(t - 10.0 * dt >= 0.3 - 1e-9, "kept after {t}");
                }
                Verdict::Moving if i > 0 => panic!("jitter read as motion at {i}"),
                _ => {}
            }
            t += dt;
        }
        assert_eq!(kept, 1);
        // Moved away and back to the same place: nothing new.
        k.offer(t, Some(&board(100.0, 20.0, 15.0, 0.0)));
        t += dt;
        let back: Vec<Verdict> = (0..60)
            .map(|_| {
                t += dt;
                k.offer(t, Some(&board(30.0, 20.0, 15.0, 0.0)))
            })
            .collect();
        assert!(
            back.contains(&Verdict::Redundant)
                && !back.iter().any(|v| matches!(v, Verdict::Keep { .. }))
        );
        // Still in the lower right, sheared: kept (new cells).
        let far: Vec<Verdict> = (0..60)
            .map(|_| {
                t += dt;
                k.offer(t, Some(&board(220.0, 130.0, 15.0, 6.0)))
            })
            .collect();
        assert!(
            far.iter()
                .any(|v| matches!(v, Verdict::Keep { new_cells, .. } if *new_cells > 0))
        );
        assert_eq!(k.kept().len(), 2);
        assert!(k.kept()[1].skew > k.kept()[0].skew + 0.1);
        assert!(k.bars()[0] > 0.5 && k.cell_coverage() > 0.1);
        // No board: the still spell ends.
        assert_eq!(k.offer(t, None), Verdict::NoBoard);
        // Manual: kept at once (moving, nothing new), not without a board.
        assert!(matches!(
            k.keep_now(Some(&board(30.0, 20.0, 15.0, 0.0))),
            Some(Verdict::Keep { new_cells: 0, .. })
        ));
        assert_eq!(k.keep_now(None), None);
        assert_eq!(k.kept().len(), 3);
    }

    /// The parameters: a centred square board has X = Y = 0.5 and no skew;
    /// a sheared one has skew; the advice names the empty region.
    #[test]
    fn view_parameters_and_advice() {
        let b = board(160.0 - 30.0, 100.0 - 22.5, 15.0, 0.0);
        let p = ViewParams::of(&b, 5, 4, 320, 200).unwrap();
        assert!(
            (p.x - 0.5).abs() < 0.02 && (p.y - 0.5).abs() < 0.02,
            "{p:?}"
        );
        assert!(p.skew < 1e-9);
        let s = ViewParams::of(&board(100.0, 50.0, 15.0, 8.0), 5, 4, 320, 200).unwrap();
        assert!(s.skew > 0.3, "{s:?}");
        assert!(ViewParams::of(&b[..19], 5, 4, 320, 200).is_none());
        let mut k = Keeper::new(
            KeepOptions {
                still_s: 0.0,
                ..KeepOptions::default()
            },
            5,
            4,
            320,
            200,
        );
        assert_eq!(k.advice(), "hold the board still in view");
        k.offer(0.0, Some(&board(10.0, 10.0, 15.0, 8.0)));
        k.offer(0.1, Some(&board(10.0, 10.0, 15.0, 8.0)));
        k.offer(0.2, Some(&board(10.0, 10.0, 15.0, 0.0)));
        k.offer(0.3, Some(&board(10.0, 10.0, 15.0, 0.0)));
        assert_eq!(k.kept().len(), 2);
        let a = k.advice();
        assert!(a.contains("lower right") || a.contains("nearer"), "{a}");
    }
}
