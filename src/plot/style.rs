//! Sizes, colours and number formats shared by every figure, so that
//! panels of one report read alike.

use plotters::style::RGBColor;

/// Title text, px.
pub const TITLE: u32 = 20;
/// Axis descriptions and legend text, px.
pub const LABEL: u32 = 16;
/// Tick labels and small annotations, px (the smallest text drawn).
pub const TICK: u32 = 14;

/// Light grid lines.
pub const GRID: RGBColor = RGBColor(235, 235, 235);
/// Bars and neutral data.
pub const BLUE: RGBColor = RGBColor(60, 120, 200);
/// Above a threshold, warnings.
pub const WARN: RGBColor = RGBColor(220, 60, 40);
/// A second series.
pub const ORANGE: RGBColor = RGBColor(220, 130, 40);
/// A third series.
pub const GREEN: RGBColor = RGBColor(60, 160, 90);
/// Missing data.
pub const MISSING: RGBColor = RGBColor(210, 210, 210);

/// DejaVu Sans Mono advances 0.6 em per character: the width of `chars`
/// characters at `size` px.
pub fn text_width(chars: usize, size: u32) -> u32 {
    (0.61 * chars as f64 * f64::from(size)).ceil() as u32
}

/// A colour for `t` in `[0, 1]` on a viridis-like ramp (dark blue, teal,
/// green, yellow): perceptually ordered, readable in grey.
pub fn ramp(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * (STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The smallest 1-2-5 number (`.., 0.1, 0.2, 0.5, 1, 2, ..`) at or above
/// `x` (`x > 0`; 1 otherwise).
pub fn nice_ceil(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let d = 10f64.powf(x.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * d)
        .find(|v| *v >= x * (1.0 - 1e-12))
        .unwrap_or(10.0 * d)
}

/// The largest 1-2-5 number at or below `x` (`x > 0`; 1 otherwise).
pub fn nice_floor(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let d = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * d)
        .find(|v| *v <= x * (1.0 + 1e-12))
        .unwrap_or(d)
}

/// A 1-2-5 value with just the decimals it needs (`0.05`, `0.2`, `5`, `20`).
/// Beyond 1e-3 .. 1e5 in magnitude: `2e-9`, `5e6`.
pub fn tick_label(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e5).contains(&v.abs()) {
        return format!("{v:e}");
    }
    let decimals = (-v.log10() - 1e-9).ceil().max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// An axis tick value in at most about 8 characters: `0`, `0.125`, `1250`,
/// `1.5e-6`, `2.0e7`.
pub fn axis_label(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&v.abs()) {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The fewest ticks [`nice_ticks`] gives over a span.
pub const MIN_TICKS: usize = 4;
/// The most ticks [`nice_ticks`] gives over a span.
pub const MAX_TICKS: usize = 8;

/// Evenly spaced ticks over a span: the multiples of `step` in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    /// The distance between two ticks.
    pub step: f64,
    /// The ticks, increasing.
    pub values: Vec<f64>,
}

/// The ticks of an axis over `lo..=hi`, the one tick rule of every
/// figure: the multiples of the largest 1-2-5 step (`.., 0.1, 0.2, 0.5,
/// 1, 2, ..`) that puts [`MIN_TICKS`] to [`MAX_TICKS`] of them in the
/// span, or of `2.5 x 10^k` on the spans where no 1-2-5 step does. An
/// empty or non-finite span gives its one finite end, or nothing.
pub fn nice_ticks(lo: f64, hi: f64) -> Ticks {
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        let values = [lo].into_iter().filter(|v| v.is_finite()).collect();
        return Ticks { step: 0.0, values };
    }
    let fits = |s: &f64| (MIN_TICKS..=MAX_TICKS).contains(&tick_count(lo, hi, *s));
    let d = 10f64.powf(span.log10().floor());
    let steps = |ms: &'static [f64]| {
        [10.0, 1.0, 0.1]
            .into_iter()
            .flat_map(move |k| ms.iter().map(move |m| m * k * d))
    };
    let step = steps(&[5.0, 2.0, 1.0])
        .find(fits)
        .or_else(|| steps(&[2.5]).find(fits))
        .unwrap_or(span / (MIN_TICKS - 1) as f64);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    // `+ 0.0`: no `-0` tick.
    let values = (first..=last).map(|k| k as f64 * step + 0.0).collect();
    Ticks { step, values }
}

/// How many multiples of `step` lie in `lo..=hi`.
fn tick_count(lo: f64, hi: f64, step: f64) -> usize {
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    if last >= first {
        (last - first) as usize + 1
    } else {
        0
    }
}

/// The decimals that write every multiple of `step` exactly (`0.25`: 2,
/// `2.5`: 1, `20`: 0; at most 12).
pub fn step_decimals(step: f64) -> usize {
    (0..12)
        .find(|&d| {
            let scaled = step.abs() * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(12)
}

/// A tick `v` of an axis whose ticks are `step` apart, with the decimals
/// the step needs (`1.5`, `2.0` as `2` only when the step is whole); as
/// [`axis_label`] beyond 1e-3 .. 1e5 in magnitude.
pub fn step_label(v: f64, step: f64) -> String {
    let v = if v.abs() < 1e-9 * step.abs() { 0.0 } else { v };
    let big = |x: f64| x != 0.0 && !(1e-3..1e5).contains(&x.abs());
    if big(v) || big(step) {
        return axis_label(v);
    }
    let decimals = step_decimals(step);
    format!("{v:.decimals$}")
}

/// The unit a time axis is labelled in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeUnit {
    /// Milliseconds (`250 ms`): axes within a second of zero.
    Ms,
    /// Seconds (`1.5 s`).
    S,
}

impl TimeUnit {
    /// The unit of an axis over `lo..=hi` seconds.
    pub fn of_span(lo: f64, hi: f64) -> TimeUnit {
        if lo.abs().max(hi.abs()) < 1.0 {
            TimeUnit::Ms
        } else {
            TimeUnit::S
        }
    }

    /// Its symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            TimeUnit::Ms => "ms",
            TimeUnit::S => "s",
        }
    }

    /// Seconds in this unit.
    fn per_second(self) -> f64 {
        match self {
            TimeUnit::Ms => 1e3,
            TimeUnit::S => 1.0,
        }
    }
}

/// A time tick of `t_s` seconds on an axis whose ticks are `step_s`
/// seconds apart, in `unit` with its symbol (`200 ms`, `1.5 s`).
pub fn time_label(t_s: f64, step_s: f64, unit: TimeUnit) -> String {
    let k = unit.per_second();
    format!("{} {}", step_label(t_s * k, step_s * k), unit.symbol())
}

/// The ticks of a time axis over `lo..=hi` seconds ([`nice_ticks`]) with
/// their labels in the span's [`TimeUnit`].
pub fn time_ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    let unit = TimeUnit::of_span(lo, hi);
    let t = nice_ticks(lo, hi);
    t.values
        .iter()
        .map(|&v| (v, time_label(v, t.step, unit)))
        .collect()
}

/// `v` to two significant digits (`0.029`, `0.26`, `12`).
pub fn two_digits(v: f64) -> String {
    let decimals = (1.0 - v.abs().max(1e-12).log10().floor()).max(0.0) as usize;
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_two_five() {
        assert_eq!(nice_ceil(0.031), 0.05);
        assert_eq!(nice_ceil(0.2), 0.2);
        assert_eq!(nice_ceil(7.0), 10.0);
        assert_eq!(nice_floor(0.031), 0.02);
        assert_eq!(nice_floor(0.5), 0.5);
        assert_eq!(nice_floor(9.9), 5.0);
        assert_eq!(tick_label(0.05), "0.05");
        assert_eq!(tick_label(20.0), "20");
        assert_eq!(tick_label(2e-9), "2e-9");
        assert_eq!(axis_label(0.125), "0.125");
        assert_eq!(axis_label(1250.0), "1250");
        assert_eq!(axis_label(-1.5e-6), "-1.5e-6");
        assert_eq!(tick_label(5e6), "5e6");
        assert_eq!(two_digits(0.0291), "0.029");
        assert_eq!(two_digits(12.3), "12");
    }

    #[test]
    fn nice_ticks_put_four_to_eight_ticks_on_any_span() {
        let mut seen_25 = false;
        for k in 0..2000 {
            let a = -3.0 + 0.0137 * k as f64;
            for (lo, hi) in [
                (a, a + 0.6 + 0.01 * k as f64),
                (0.5, 18.4),
                (0.0, 0.6),
                (-1e-6, 3e-6),
            ] {
                let t = nice_ticks(lo, hi);
                let n = t.values.len();
                assert!((MIN_TICKS..=MAX_TICKS).contains(&n), "{lo}..{hi}: {t:?}");
                assert!(t.values.windows(2).all(|w| w[1] > w[0]), "{t:?}");
                assert!(t.values.iter().all(|v| (lo - 1e-9..=hi + 1e-9).contains(v)));
                let m = t.step / 10f64.powf(t.step.log10().floor());
                let m = (m * 1e6).round() / 1e6;
                assert!([1.0, 2.0, 2.5, 5.0].contains(&m), "step {}", t.step);
                seen_25 |= m == 2.5;
            }
        }
        assert!(seen_25, "0.5..18.4 needs a step of 2.5");
        let t = nice_ticks(0.0, 0.6);
        assert_eq!(t.step, 0.2);
        assert_eq!(t.values.len(), 4);
        assert_eq!(nice_ticks(0.0, 0.0).values, [0.0]);
        assert_eq!(nice_ticks(f64::NAN, 1.0).values, [1.0]);
        assert_eq!(nice_ticks(0.0, f64::INFINITY).values, [0.0]);
        assert!(nice_ticks(f64::NAN, f64::NAN).values.is_empty());
    }

    #[test]
    fn time_ticks_carry_their_unit_and_the_steps_decimals() {
        let labels =
            |lo, hi| -> Vec<String> { time_ticks(lo, hi).into_iter().map(|t| t.1).collect() };
        assert_eq!(labels(0.0, 0.6), ["0 ms", "200 ms", "400 ms", "600 ms"]);
        assert_eq!(
            labels(0.004, 0.5),
            ["100 ms", "200 ms", "300 ms", "400 ms", "500 ms"]
        );
        assert_eq!(
            labels(0.0, 0.92),
            ["0 ms", "200 ms", "400 ms", "600 ms", "800 ms"]
        );
        assert_eq!(
            labels(0.0, 2.4),
            ["0.0 s", "0.5 s", "1.0 s", "1.5 s", "2.0 s"]
        );
        assert_eq!(step_label(7.5, 2.5), "7.5");
        assert_eq!(step_label(0.30000000000000004, 0.1), "0.3");
        assert_eq!(step_label(-1e-17, 0.1), "0.0");
        assert_eq!(step_label(2e7, 5e6), "2.0e7");
    }
}
