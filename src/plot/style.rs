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
}
