//! The radial polynomial shared by the lens models and its numerics:
//! `f(t) = t (1 + c1 t^2 + c2 t^4 + ...)` with derivative
//! `g(t) = f'(t) = 1 + 3 c1 t^2 + 5 c2 t^4 + ...`, where `t = r` (Brown-Conrady,
//! normalised plane) or `t = theta` (Kannala-Brandt, angle from the axis).
//!
//! Holds the evaluation, the exact test that `f` is increasing on `[0, t]`,
//! the first fold (`f' = 0`) and the safeguarded inversion `f(t) = target`
//! inside the increasing region.

/// `(f(t), f'(t))` for the radial polynomial with coefficients `c`.
pub(super) fn radial_eval(c: &[f64], t: f64) -> (f64, f64) {
    let s = t * t;
    let mut poly = 0.0;
    let mut dpoly = 0.0;
    for (i, &ci) in c.iter().enumerate().rev() {
        let n = (2 * i + 3) as f64;
        poly = poly * s + ci;
        dpoly = dpoly * s + n * ci;
    }
    (t * (1.0 + s * poly), 1.0 + s * dpoly)
}

/// Coefficients (ascending powers of `s = t^2`) of `g(s) = f'(t)`:
/// `1 + 3 c1 s + 5 c2 s^2 + 7 c3 s^3 + 9 c4 s^4`.
fn deriv_poly(c: &[f64]) -> [f64; 5] {
    let mut a = [0.0; 5];
    a[0] = 1.0;
    for (i, &ci) in c.iter().enumerate().take(4) {
        a[i + 1] = (2 * i + 3) as f64 * ci;
    }
    a
}

/// Horner evaluation of `p[0] + p[1] x + ... + p[deg] x^deg`.
fn poly_eval(p: &[f64; 5], deg: usize, x: f64) -> f64 {
    let mut acc = 0.0;
    for k in (0..=deg).rev() {
        acc = acc * x + p[k];
    }
    acc
}

/// The real roots of the polynomial `p` (degree <= 4) in `[lo, hi]`, in
/// increasing order, written to `out`; returns how many. Exact isolation:
/// between consecutive roots of the derivative the polynomial is monotonic,
/// so each sign change is bisected. No allocation (recursion depth <= 4).
fn poly_roots_in(p: &[f64; 5], deg: usize, lo: f64, hi: f64, out: &mut [f64; 4]) -> usize {
    let mut d = deg.min(4);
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
    let mut dp = [0.0; 5];
    for k in 1..=d {
        dp[k - 1] = k as f64 * p[k];
    }
    let mut crit = [0.0; 4];
    let nc = poly_roots_in(&dp, d - 1, lo, hi, &mut crit);
    let mut knots = [0.0; 6];
    knots[0] = lo;
    knots[1..=nc].copy_from_slice(&crit[..nc]);
    knots[nc + 1] = hi;
    let mut n = 0;
    for w in 0..=nc {
        let (mut a, mut b) = (knots[w], knots[w + 1]);
        let (fa, fb) = (poly_eval(p, d, a), poly_eval(p, d, b));
        let root = if fa == 0.0 {
            Some(a)
        } else if fa * fb < 0.0 {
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
            Some(0.5 * (a + b))
        } else if w == nc && fb == 0.0 {
            Some(b)
        } else {
            None
        };
        if let Some(r) = root
            && (n == 0 || r > out[n - 1])
            && n < 4
        {
            out[n] = r;
            n += 1;
        }
    }
    n
}

/// Whether `f' > 0` on the whole of `[0, t]` (the radial mapping is strictly
/// increasing there): a quick sufficient bound, else the exact minimum of
/// `g(s)` over `[0, t^2]` (endpoints and the roots of `g'`).
pub(super) fn radial_increasing_up_to(c: &[f64], t: f64) -> bool {
    if !t.is_finite() {
        return false;
    }
    let s_max = t * t;
    let a = deriv_poly(c);
    // Quick sufficient test: the negative terms alone cannot reach -1.
    let mut neg = 0.0;
    let mut sp = 1.0;
    for &ai in &a[1..] {
        sp *= s_max;
        if ai < 0.0 {
            neg += ai * sp;
        }
    }
    if 1.0 + neg > 0.0 {
        return true;
    }
    if poly_eval(&a, 4, s_max) <= 0.0 {
        return false;
    }
    let mut da = [0.0; 5];
    for k in 1..5 {
        da[k - 1] = k as f64 * a[k];
    }
    let mut crit = [0.0; 4];
    let nc = poly_roots_in(&da, 3, 0.0, s_max, &mut crit);
    crit[..nc].iter().all(|&s| poly_eval(&a, 4, s) > 0.0)
}

/// The first `t > 0` where `f'(t) = 0` (the fold), if any below `cap`.
pub(super) fn radial_fold(c: &[f64], cap: f64) -> Option<f64> {
    let a = deriv_poly(c);
    let s_hi = if cap.is_finite() {
        cap * cap
    } else {
        // Cauchy's bound on the roots of g.
        let mut d = 4;
        while d > 0 && a[d] == 0.0 {
            d -= 1;
        }
        if d == 0 {
            return None;
        }
        1.0 + a[..d].iter().fold(0.0f64, |m, &x| m.max((x / a[d]).abs()))
    };
    let mut roots = [0.0; 4];
    let n = poly_roots_in(&a, 4, 0.0, s_hi, &mut roots);
    roots[..n]
        .iter()
        .find(|&&s| s > 0.0)
        .map(|&s| s.sqrt())
        .filter(|&t| t < cap)
}

/// Outcome of inverting the radial mapping.
pub(super) enum RadialWalk {
    /// `f(t) = target` at this `t`, with `f' > 0` on `[0, t)`.
    Reached(f64),
    /// `f'` drops to zero at `fold` first; `f(fold) = max_distorted`.
    Folds { fold: f64, max_distorted: f64 },
    /// `t` would have to pass `cap`.
    Capped,
}

/// Solves `f(t) = target` for `t` in the increasing region `[0, fold)`
/// (safeguarded Newton in a bracket), or says where the mapping folds.
pub(super) fn radial_walk(c: &[f64], target: f64, cap: f64) -> RadialWalk {
    if target.is_nan() || target <= 0.0 {
        return RadialWalk::Reached(0.0);
    }
    let fold = radial_fold(c, cap);
    let hi = match fold {
        Some(tf) => {
            let max_distorted = radial_eval(c, tf).0;
            if max_distorted < target {
                return RadialWalk::Folds {
                    fold: tf,
                    max_distorted,
                };
            }
            tf
        }
        None if cap.is_finite() => {
            if radial_eval(c, cap).0 < target {
                return RadialWalk::Capped;
            }
            cap
        }
        None => {
            // Increasing without bound: grow the bracket.
            let mut hi = target.max(1e-300);
            let mut k = 0;
            while radial_eval(c, hi).0 < target {
                hi *= 2.0;
                k += 1;
                if k > 2000 || !hi.is_finite() {
                    return RadialWalk::Capped;
                }
            }
            hi
        }
    };
    RadialWalk::Reached(bisect_radial(c, target, 0.0, hi))
}

/// Solves `f(t) = target` on `[lo, hi]` where `f` is increasing,
/// `f(lo) <= target <= f(hi)`: safeguarded Newton.
fn bisect_radial(c: &[f64], target: f64, mut lo: f64, mut hi: f64) -> f64 {
    let mut t = 0.5 * (lo + hi);
    for _ in 0..200 {
        let (f, g) = radial_eval(c, t);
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
