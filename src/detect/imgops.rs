//! Float images for the detector: Gaussian smoothing, 2x decimation,
//! bilinear sampling. Pixel `(x, y)` has its centre at integer `(x, y)`.

use image::GrayImage;

/// A row-major `f32` image.
#[derive(Debug, Clone)]
pub(crate) struct FImage {
    pub w: usize,
    pub h: usize,
    pub data: Vec<f32>,
}

impl FImage {
    /// The grey image as floats.
    pub fn from_gray(img: &GrayImage) -> FImage {
        FImage {
            w: img.width() as usize,
            h: img.height() as usize,
            data: img.as_raw().iter().map(|&v| v as f32).collect(),
        }
    }

    /// Standard deviation of the pixel noise (grey levels), robustly: the
    /// median absolute response to the second-difference mask
    /// `[1 -2 1; -2 4 -2; 1 -2 1]` (blind to planes and ramps, norm 6),
    /// which edges and corners, being sparse, do not move (Immerkaer's
    /// estimator with a median).
    pub fn noise_sd(&self) -> f64 {
        let (w, h) = (self.w, self.h);
        if w < 3 || h < 3 {
            return 0.0;
        }
        let mut hist = vec![0u32; 4097];
        // Three rows at a time, no index arithmetic (bounds checks) in the
        // inner loop, and the rounding as `floor(|v| + 0.5)` in f64 (exact,
        // the same bins as `f32::round`, which is a libm call on x86-64):
        // 115 -> 34 M instructions over 24 320x200 images (callgrind).
        let rows = self.data.chunks_exact(w).collect::<Vec<_>>();
        for r in rows.windows(3) {
            let cols = r[0].windows(3).zip(r[1].windows(3)).zip(r[2].windows(3));
            for ((up, mid), dn) in cols {
                let v = 4.0 * mid[1] - 2.0 * (mid[0] + mid[2] + up[1] + dn[1])
                    + up[0]
                    + up[2]
                    + dn[0]
                    + dn[2];
                hist[((v.abs() as f64 + 0.5) as usize).min(4096)] += 1;
            }
        }
        let half = ((w - 2) * (h - 2)) as u64 / 2;
        let (mut acc, mut med) = (0u64, 0usize);
        for (k, &c) in hist.iter().enumerate() {
            acc += c as u64;
            if acc > half {
                med = k;
                break;
            }
        }
        med as f64 / (0.6745 * 6.0)
    }

    /// Value at an integer pixel, clamped to the image (never panics on an
    /// empty image: 0).
    #[inline]
    pub fn at(&self, x: isize, y: isize) -> f32 {
        if self.w == 0 || self.h == 0 {
            return 0.0;
        }
        let x = x.clamp(0, self.w as isize - 1) as usize;
        let y = y.clamp(0, self.h as isize - 1) as usize;
        self.data[y * self.w + x]
    }

    /// Bilinear value at `(x, y)`, clamped at the borders.
    #[inline]
    pub fn bilinear(&self, x: f64, y: f64) -> f32 {
        // Fast path inside the image: truncation is the floor there and
        // the four samples need no clamping (same values as below).
        if x >= 0.0 && y >= 0.0 && x < self.w as f64 - 1.0 && y < self.h as f64 - 1.0 {
            let (xi, yi) = (x as usize, y as usize);
            let fx = (x - xi as f64) as f32;
            let fy = (y - yi as f64) as f32;
            let i = yi * self.w + xi;
            if let (Some(&a), Some(&b), Some(&c), Some(&d)) = (
                self.data.get(i),
                self.data.get(i + 1),
                self.data.get(i + self.w),
                self.data.get(i + self.w + 1),
            ) {
                return (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy;
            }
        }
        if !(x.is_finite() && y.is_finite()) {
            return 0.0;
        }
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = (x - x0) as f32;
        let fy = (y - y0) as f32;
        let (xi, yi) = (x0 as isize, y0 as isize);
        let a = self.at(xi, yi);
        let b = self.at(xi + 1, yi);
        let c = self.at(xi, yi + 1);
        let d = self.at(xi + 1, yi + 1);
        (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy
    }

    /// Bicubic (Keys, a = -1/2) value at `(x, y)`, clamped at the borders:
    /// far less pull towards pixel centres than bilinear interpolation.
    #[inline]
    pub fn bicubic(&self, x: f64, y: f64) -> f32 {
        if !(x.is_finite() && y.is_finite()) {
            return 0.0;
        }
        let x0 = x.floor();
        let y0 = y.floor();
        let wx = keys(x - x0);
        let wy = keys(y - y0);
        let (xi, yi) = (x0 as isize, y0 as isize);
        let mut acc = 0.0f64;
        for (m, wyv) in wy.iter().enumerate() {
            let yy = yi + m as isize - 1;
            let mut row = 0.0f64;
            for (k, wxv) in wx.iter().enumerate() {
                row += wxv * self.at(xi + k as isize - 1, yy) as f64;
            }
            acc += wyv * row;
        }
        acc as f32
    }

    /// The `pw x ph` patch whose top-left pixel is `(x0, y0)`, clamped at
    /// the borders (so blurring the patch matches blurring the image away
    /// from the patch's own edges).
    pub fn patch(&self, x0: isize, y0: isize, pw: usize, ph: usize) -> FImage {
        let mut data = Vec::with_capacity(pw * ph);
        for y in 0..ph as isize {
            for x in 0..pw as isize {
                data.push(self.at(x0 + x, y0 + y));
            }
        }
        FImage { w: pw, h: ph, data }
    }

    /// Whether `(x, y)` lies inside the image with `margin` pixels to spare.
    pub fn inside(&self, x: f64, y: f64, margin: f64) -> bool {
        x >= margin
            && y >= margin
            && x <= self.w as f64 - 1.0 - margin
            && y <= self.h as f64 - 1.0 - margin
    }

    /// Separable Gaussian blur with clamped borders (sigma 1: the binomial
    /// kernel `[1 4 6 4 1] / 16`, whose variance is exactly 1, on a fast path).
    pub fn blurred(&self, sigma: f64) -> FImage {
        if sigma <= 0.0 || self.w == 0 || self.h == 0 {
            return self.clone();
        }
        if (sigma - 1.0).abs() < 1e-12 && self.w >= 5 && self.h >= 5 {
            return self.binomial5();
        }
        let r = (3.0 * sigma).ceil() as isize;
        let k: Vec<f32> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
            .collect();
        let s: f32 = k.iter().sum();
        let k: Vec<f32> = k.iter().map(|v| v / s).collect();
        let (w, h) = (self.w, self.h);
        let mut tmp = vec![0.0f32; w * h];
        let ru = r as usize;
        for y in 0..h {
            let row = &self.data[y * w..(y + 1) * w];
            let out = &mut tmp[y * w..(y + 1) * w];
            if w > 2 * ru {
                // Interior: one pass per tap over contiguous slices (vectorises).
                let n = w - 2 * ru;
                for (t, kv) in k.iter().enumerate() {
                    for (o, v) in out[ru..ru + n].iter_mut().zip(&row[t..t + n]) {
                        *o += kv * v;
                    }
                }
            }
            for x in (0..w).filter(|&x| x < ru || x + ru >= w) {
                let mut acc = 0.0;
                for (t, kv) in k.iter().enumerate() {
                    let xx = (x as isize + t as isize - r).clamp(0, w as isize - 1) as usize;
                    acc += kv * row[xx];
                }
                out[x] = acc;
            }
        }
        let mut out = vec![0.0f32; w * h];
        for y in 0..h {
            for (t, kv) in k.iter().enumerate() {
                let yy = (y as isize + t as isize - r).clamp(0, h as isize - 1) as usize;
                let src = &tmp[yy * w..(yy + 1) * w];
                let dst = &mut out[y * w..(y + 1) * w];
                for (d, s) in dst.iter_mut().zip(src) {
                    *d += kv * s;
                }
            }
        }
        FImage { w, h, data: out }
    }

    /// `[1 4 6 4 1] / 16` in x then y, clamped borders; written as sums of
    /// shifted slices so that it vectorises.
    fn binomial5(&self) -> FImage {
        let (w, h) = (self.w, self.h);
        let (a, b, c) = (1.0f32 / 16.0, 4.0f32 / 16.0, 6.0f32 / 16.0);
        let mut tmp = vec![0.0f32; w * h];
        for (row, out) in self.data.chunks_exact(w).zip(tmp.chunks_exact_mut(w)) {
            let n = w - 4;
            let it = out[2..2 + n]
                .iter_mut()
                .zip(&row[0..n])
                .zip(&row[1..1 + n])
                .zip(&row[2..2 + n])
                .zip(&row[3..3 + n])
                .zip(&row[4..4 + n]);
            for (((((o, &m2), &m1), &z), &p1), &p2) in it {
                *o = a * (m2 + p2) + b * (m1 + p1) + c * z;
            }
            for x in [0, 1, w - 2, w - 1] {
                let at = |d: isize| row[(x as isize + d).clamp(0, w as isize - 1) as usize];
                out[x] = a * (at(-2) + at(2)) + b * (at(-1) + at(1)) + c * at(0);
            }
        }
        let mut out = vec![0.0f32; w * h];
        let row = |y: isize| {
            let y = y.clamp(0, h as isize - 1) as usize;
            &tmp[y * w..(y + 1) * w]
        };
        for (y, dst) in out.chunks_exact_mut(w).enumerate() {
            let y = y as isize;
            let (m2, m1, z, p1, p2) = (row(y - 2), row(y - 1), row(y), row(y + 1), row(y + 2));
            let it = dst.iter_mut().zip(m2).zip(m1).zip(z).zip(p1).zip(p2);
            for (((((o, &m2), &m1), &z), &p1), &p2) in it {
                *o = a * (m2 + p2) + b * (m1 + p1) + c * z;
            }
        }
        FImage { w, h, data: out }
    }

    /// 2x2 box decimation: output pixel `(x, y)` has its centre at
    /// `(2x + 0.5, 2y + 0.5)` of this image.
    pub fn half(&self) -> FImage {
        let (w, h) = (self.w / 2, self.h / 2);
        let mut data = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let i = 2 * y * self.w + 2 * x;
                data[y * w + x] = 0.25
                    * (self.data[i]
                        + self.data[i + 1]
                        + self.data[i + self.w]
                        + self.data[i + self.w + 1]);
            }
        }
        FImage { w, h, data }
    }
}

/// Keys cubic convolution weights (a = -1/2) for taps at offsets -1, 0, 1, 2
/// of a fractional position `t` in `[0, 1)`.
#[inline]
fn keys(t: f64) -> [f64; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    [
        -0.5 * t3 + t2 - 0.5 * t,
        1.5 * t3 - 2.5 * t2 + 1.0,
        -1.5 * t3 + 2.0 * t2 + 0.5 * t,
        0.5 * t3 - 0.5 * t2,
    ]
}
