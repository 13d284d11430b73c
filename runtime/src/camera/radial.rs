//! The radial mapping shared by the polynomial and rational lens models and
//! its numerics: `f(t) = t N(t^2) / D(t^2)` with `N(s) = 1 + n1 s + n2 s^2 +
//! ...` and `D(s) = 1 + d1 s + d2 s^2 + d3 s^3`, where `t = r` (the
//! normalised plane: Brown-Conrady, `D = 1`; OpenCV's rational model) or
//! `t = theta` (Kannala-Brandt, the angle from the axis, `D = 1`).
//!
//! `f'(t) = P(s) / D(s)^2` with `P = (N + 2 s N') D - 2 s N D'`, so `f` is
//! strictly increasing on `[0, t]` exactly when `P > 0` and `D > 0` on
//! `[0, t^2]` (a root of `D` is a pole: the mapping jumps). Holds the
//! evaluation, that exact test (roots isolated, no sampling), the first fold
//! and the safeguarded inversion `f(t) = target` inside the increasing
//! region, and the one-to-one check and widest angle of a model built on
//! them.

use super::{CameraError, CameraModel};

/// Largest polynomial degree handled (`P` has degree <= 7).
const DEG: usize = 8;

/// A polynomial in `s`, ascending coefficients.
type Poly = [f64; DEG + 1];

/// The radial mapping `f(t) = t N(t^2) / D(t^2)` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Radial {
    /// `n1..n4` (`N = 1 + n1 s + ...`).
    num: [f64; 4],
    /// `d1..d3` (`D = 1 + d1 s + ...`).
    den: [f64; 3],
}

/// Horner evaluation of `p[0] + p[1] x + ... + p[deg] x^deg`.
fn poly_eval(p: &Poly, deg: usize, x: f64) -> f64 {
    let mut acc = 0.0;
    for k in (0..=deg).rev() {
        acc = acc * x + p[k];
    }
    acc
}

/// `a * b` (degrees summing to at most [`DEG`]).
fn poly_mul(a: &Poly, b: &Poly) -> Poly {
    let mut out = [0.0; DEG + 1];
    for (i, &ai) in a.iter().enumerate() {
        for (j, &bj) in b.iter().enumerate() {
            if ai != 0.0 && bj != 0.0 && i + j <= DEG {
                out[i + j] += ai * bj;
            }
        }
    }
    out
}

/// The derivative of `p`.
fn poly_deriv(p: &Poly) -> Poly {
    let mut out = [0.0; DEG + 1];
    for k in 1..=DEG {
        out[k - 1] = k as f64 * p[k];
    }
    out
}

impl Radial {
    /// The polynomial mapping `t (1 + c1 t^2 + c2 t^4 + ...)` (up to 4
    /// coefficients).
    pub fn polynomial(c: &[f64]) -> Self {
        let mut num = [0.0; 4];
        num[..c.len()].copy_from_slice(c);
        Self { num, den: [0.0; 3] }
    }

    /// OpenCV's rational mapping `t (1 + k1 s + k2 s^2 + k3 s^3) / (1 + k4 s
    /// + k5 s^2 + k6 s^3)`.
    pub fn rational(num: [f64; 3], den: [f64; 3]) -> Self {
        Self {
            num: [num[0], num[1], num[2], 0.0],
            den,
        }
    }

    /// The coefficients for messages: `n1..` then (if any is non-zero)
    /// `d1..d3`, trailing zeros of the numerator dropped for polynomials.
    pub fn coefficients(&self) -> Vec<f64> {
        if self.den.iter().all(|d| *d == 0.0) {
            let n = if self.num[3] == 0.0 { 3 } else { 4 };
            self.num[..n].to_vec()
        } else {
            self.num[..3].iter().chain(&self.den).copied().collect()
        }
    }

    fn n_poly(&self) -> Poly {
        let mut p = [0.0; DEG + 1];
        p[0] = 1.0;
        p[1..5].copy_from_slice(&self.num);
        p
    }

    fn d_poly(&self) -> Poly {
        let mut p = [0.0; DEG + 1];
        p[0] = 1.0;
        p[1..4].copy_from_slice(&self.den);
        p
    }

    /// `P(s) = (N + 2 s N') D - 2 s N D'`, the numerator of `f'`.
    fn p_poly(&self) -> Poly {
        let (n, d) = (self.n_poly(), self.d_poly());
        let (dn, dd) = (poly_deriv(&n), poly_deriv(&d));
        let two_s: Poly = {
            let mut p = [0.0; DEG + 1];
            p[1] = 2.0;
            p
        };
        let a = poly_mul(&n, &d);
        let b = poly_mul(&poly_mul(&two_s, &dn), &d);
        let c = poly_mul(&poly_mul(&two_s, &n), &dd);
        let mut out = [0.0; DEG + 1];
        for k in 0..=DEG {
            out[k] = a[k] + b[k] - c[k];
        }
        out
    }

    /// `(f(t), f'(t))`.
    pub fn eval(&self, t: f64) -> (f64, f64) {
        let s = t * t;
        let (mut n, mut dn) = (0.0, 0.0);
        for &c in self.num.iter().rev() {
            dn = dn * s + n;
            n = n * s + c;
        }
        // N = 1 + s n(s), N' = n + s n'(s)
        let (big_n, big_dn) = (1.0 + s * n, n + s * dn);
        let (mut d, mut dd) = (0.0, 0.0);
        for &c in self.den.iter().rev() {
            dd = dd * s + d;
            d = d * s + c;
        }
        let (big_d, big_dd) = (1.0 + s * d, d + s * dd);
        let q = big_n / big_d;
        // d/dt [t q(s)] = q + 2 s q'(s)
        let dq = (big_dn * big_d - big_n * big_dd) / (big_d * big_d);
        (t * q, q + 2.0 * s * dq)
    }

    /// Whether `f' > 0` on the whole of `[0, t]` (the mapping is strictly
    /// increasing there): `P > 0` and `D > 0` on `[0, t^2]`, each by a quick
    /// sufficient bound, else its exact minimum (endpoints and the roots of
    /// its derivative).
    pub fn increasing_up_to(&self, t: f64) -> bool {
        if !t.is_finite() {
            return false;
        }
        let s_max = t * t;
        positive_on(&self.p_poly(), s_max) && positive_on(&self.d_poly(), s_max)
    }

    /// The first `t > 0` where the mapping folds (`P = 0`) or jumps (`D =
    /// 0`), if any below `cap`.
    pub fn fold(&self, cap: f64) -> Option<f64> {
        self.first_stop(cap).map(|(t, _)| t)
    }

    /// [`Radial::fold`], and whether it is a pole (`D = 0`) rather than a
    /// fold.
    fn first_stop(&self, cap: f64) -> Option<(f64, bool)> {
        let first = |p: &Poly| -> Option<f64> {
            let s_hi = if cap.is_finite() {
                cap * cap
            } else {
                cauchy_bound(p)?
            };
            let mut roots = [0.0; DEG];
            let n = poly_roots_in(p, DEG, 0.0, s_hi, &mut roots);
            roots[..n].iter().copied().find(|&s| s > 0.0)
        };
        let stop = match (first(&self.p_poly()), first(&self.d_poly())) {
            (Some(a), Some(b)) if b < a => Some((b, true)),
            (Some(a), _) => Some((a, false)),
            (None, b) => b.map(|b| (b, true)),
        };
        stop.map(|(s, pole)| (s.sqrt(), pole))
            .filter(|&(t, _)| t < cap)
    }

    /// Solves `f(t) = target` for `t` in the increasing region `[0, fold)`
    /// (safeguarded Newton in a bracket), or says where the mapping folds.
    pub fn walk(&self, target: f64, cap: f64) -> RadialWalk {
        if target.is_nan() || target <= 0.0 {
            return RadialWalk::Reached(0.0);
        }
        let hi = match self.first_stop(cap) {
            // Increasing up to a pole, `f` grows without bound (the root of
            // `D` itself evaluates to +-1e16 in rounding): any target is
            // reached just below it.
            Some((tp, true)) => tp * (1.0 - 1e-12),
            Some((tf, false)) => {
                let max_distorted = self.eval(tf).0;
                if max_distorted.is_nan() || max_distorted < target {
                    return RadialWalk::Folds {
                        fold: tf,
                        max_distorted,
                    };
                }
                tf
            }
            None if cap.is_finite() => {
                if self.eval(cap).0 < target {
                    return RadialWalk::Capped;
                }
                cap
            }
            None => {
                // Increasing without bound: grow the bracket.
                let mut hi = target.max(1e-300);
                let mut k = 0;
                while self.eval(hi).0 < target {
                    hi *= 2.0;
                    k += 1;
                    if k > 2000 || !hi.is_finite() {
                        return RadialWalk::Capped;
                    }
                }
                hi
            }
        };
        RadialWalk::Reached(self.bisect(target, 0.0, hi))
    }

    /// Solves `f(t) = target` on `[lo, hi]` where `f` is increasing,
    /// `f(lo) <= target <= f(hi)`: safeguarded Newton.
    fn bisect(&self, target: f64, mut lo: f64, mut hi: f64) -> f64 {
        let mut t = 0.5 * (lo + hi);
        for _ in 0..200 {
            let (f, g) = self.eval(t);
            let r = f - target;
            if r == 0.0 {
                return t;
            }
            if r < 0.0 {
                lo = t;
            } else {
                hi = t;
            }
            let newton = t - r / g;
            let next = if g > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if (next - t).abs() <= 1e-17 * t.abs().max(1e-300) || hi - lo <= f64::EPSILON * hi {
                return next;
            }
            t = next;
        }
        t
    }

    /// Checks that the mapping of `cam` (whose radial variable is
    /// `variable`, capped at `cap`) is strictly increasing from 0 out to the
    /// `t` whose image is the distorted radius `needed`; the error names
    /// where it folds.
    pub fn one_to_one_to(
        &self,
        cam: &CameraModel,
        needed: f64,
        variable: &'static str,
        cap: f64,
    ) -> Result<(), CameraError> {
        let folds = |fold: f64, max_distorted: f64| CameraError::DistortionFolds {
            lens: cam.lens,
            variable,
            fold,
            max_distorted,
            needed,
            coefficients: self.coefficients(),
        };
        match self.walk(needed, cap) {
            RadialWalk::Reached(t) if self.increasing_up_to(t) => Ok(()),
            RadialWalk::Reached(t) => Err(folds(t, self.eval(t).0)),
            RadialWalk::Folds {
                fold,
                max_distorted,
            } => Err(folds(fold, max_distorted)),
            RadialWalk::Capped => {
                let cap = if cap.is_finite() { cap } else { 64.0 * needed };
                Err(folds(cap, self.eval(cap).0))
            }
        }
    }
}

/// Whether `p > 0` on `[0, s_max]` (`p(0) = 1`).
fn positive_on(p: &Poly, s_max: f64) -> bool {
    // Quick sufficient test: the negative terms alone cannot reach -1.
    let mut neg = 0.0;
    let mut sp = 1.0;
    for &ai in &p[1..] {
        sp *= s_max;
        if ai < 0.0 {
            neg += ai * sp;
        }
    }
    if 1.0 + neg > 0.0 {
        return true;
    }
    if poly_eval(p, DEG, s_max) <= 0.0 {
        return false;
    }
    let dp = poly_deriv(p);
    let mut crit = [0.0; DEG];
    let nc = poly_roots_in(&dp, DEG - 1, 0.0, s_max, &mut crit);
    crit[..nc].iter().all(|&s| poly_eval(p, DEG, s) > 0.0)
}

/// Cauchy's bound on the positive roots of `p` (`None`: constant).
fn cauchy_bound(p: &Poly) -> Option<f64> {
    let mut d = DEG;
    while d > 0 && p[d] == 0.0 {
        d -= 1;
    }
    if d == 0 {
        return None;
    }
    Some(1.0 + p[..d].iter().fold(0.0f64, |m, &x| m.max((x / p[d]).abs())))
}

/// The real roots of the polynomial `p` (degree <= `deg`) in `[lo, hi]`, in
/// increasing order, written to `out`; returns how many. Exact isolation:
/// between consecutive roots of the derivative the polynomial is monotonic,
/// so each sign change is bisected. No allocation (recursion depth <= 8).
fn poly_roots_in(p: &Poly, deg: usize, lo: f64, hi: f64, out: &mut [f64; DEG]) -> usize {
    let mut d = deg.min(DEG);
    while d > 0 && p[d] == 0.0 {
        d -= 1;
    }
    if d == 0 || lo.is_nan() || hi.is_nan() || lo > hi {
        return 0;
    }
    if d == 1 {
        let r = -p[0] / p[1];
        if r >= lo && r <= hi {
            out[0] = r;
            return 1;
        }
        return 0;
    }
    let dp = poly_deriv(p);
    let mut crit = [0.0; DEG];
    let nc = poly_roots_in(&dp, d - 1, lo, hi, &mut crit);
    let mut knots = [0.0; DEG + 2];
    knots[0] = lo;
    knots[1..=nc].copy_from_slice(&crit[..nc]);
    knots[nc + 1] = hi;
    let mut n = 0;
    for w in 0..=nc {
        let root = root_between(p, d, knots[w], knots[w + 1], w == nc);
        if let Some(r) = root
            && (n == 0 || r > out[n - 1])
            && n < DEG
        {
            out[n] = r;
            n += 1;
        }
    }
    n
}

/// The root of `p` on `[a, b]` where it is monotonic, if it changes sign
/// there (bisection); `b` itself counts only for the last interval.
fn root_between(p: &Poly, d: usize, mut a: f64, mut b: f64, last: bool) -> Option<f64> {
    let (fa, fb) = (poly_eval(p, d, a), poly_eval(p, d, b));
    if fa == 0.0 {
        return Some(a);
    }
    if fa * fb < 0.0 {
        let neg_at_a = fa < 0.0;
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            if (poly_eval(p, d, m) < 0.0) == neg_at_a {
                a = m;
            } else {
                b = m;
            }
        }
        return Some(0.5 * (a + b));
    }
    (last && fb == 0.0).then_some(b)
}

/// Outcome of inverting the radial mapping.
pub(super) enum RadialWalk {
    /// `f(t) = target` at this `t`, with `f' > 0` on `[0, t)`.
    Reached(f64),
    /// `f'` drops to zero (or `D` to a pole) at `fold` first; `f(fold) =
    /// max_distorted`.
    Folds { fold: f64, max_distorted: f64 },
    /// `t` would have to pass `cap`.
    Capped,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_matches_finite_differences() {
        for r in [
            Radial::polynomial(&[-0.3, 0.1, -0.02]),
            Radial::polynomial(&[0.05, -0.01, 0.002, -0.0005]),
            Radial::rational([-0.2, 0.05, 0.01], [0.1, -0.02, 0.003]),
        ] {
            for t in [0.0, 0.1, 0.5, 0.9, 1.3] {
                let h = 1e-6;
                let fd = (r.eval(t + h).0 - r.eval(t - h).0) / (2.0 * h);
                let (_, g) = r.eval(t);
                assert!((fd - g).abs() < 1e-8, "{r:?} at {t}: fd {fd} an {g}");
                // P / D^2 is f'.
                let s = t * t;
                let d = poly_eval(&r.d_poly(), DEG, s);
                assert!((poly_eval(&r.p_poly(), DEG, s) / (d * d) - g).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn fold_of_a_cubic_and_of_a_pole() {
        // r - 0.3 r^3 folds at r = 1/sqrt(0.9).
        let r = Radial::polynomial(&[-0.3]);
        let f = r.fold(f64::INFINITY).unwrap();
        assert!((f - (1.0 / 0.9f64).sqrt()).abs() < 1e-12, "{f}");
        assert!(r.increasing_up_to(0.999 * f) && !r.increasing_up_to(1.001 * f));
        // r / (1 - r^2) never folds but has a pole at r = 1.
        let q = Radial::rational([0.0; 3], [-1.0, 0.0, 0.0]);
        let f = q.fold(f64::INFINITY).unwrap();
        assert!((f - 1.0).abs() < 1e-12, "{f}");
        assert!(q.increasing_up_to(0.999) && !q.increasing_up_to(1.001));
        match q.walk(5.0, f64::INFINITY) {
            RadialWalk::Reached(t) => assert!((q.eval(t).0 - 5.0).abs() < 1e-12),
            _ => panic!("r / (1 - r^2) reaches 5 before its pole"),
        }
        // A cubic denominator, whose root is found by bisection (not
        // exactly): `f` at the bisected root rounds to either sign, and
        // neither may read as a fold.
        for k in 0..200 {
            let d3 = -0.3 - 0.01 * k as f64;
            let c = Radial::rational([0.0; 3], [0.1, -0.05, d3]);
            let (tp, pole) = c.first_stop(f64::INFINITY).unwrap();
            assert!(pole, "{d3}");
            match c.walk(3.0 * tp, f64::INFINITY) {
                RadialWalk::Reached(t) => {
                    assert!(t < tp && (c.eval(t).0 - 3.0 * tp).abs() < 1e-9, "{d3}: {t}")
                }
                _ => panic!("{d3}: the pole at {tp} read as a fold"),
            }
        }
    }
}
