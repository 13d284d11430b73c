//! A loop's measurements of itself without allocating in the loop: a
//! histogram of durations in fixed 1 us bins (allocated once), from which
//! p50 / p99 / p99.9 / max are read, and the deadline misses.

/// Durations in 1 us bins up to a ceiling; longer ones land in the last
/// bin (and the maximum is kept exactly).
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Vec<u32>,
    count: u64,
    max_s: f64,
}

/// The percentiles of a [`Histogram`], seconds (0 when empty).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Summary {
    /// Samples.
    pub count: u64,
    /// Median (the bin's upper edge: 1 us resolution).
    pub p50_s: f64,
    /// 99th percentile.
    pub p99_s: f64,
    /// 99.9th percentile.
    pub p999_s: f64,
    /// Largest sample, exact.
    pub max_s: f64,
}

const BIN_S: f64 = 1e-6;

impl Histogram {
    /// Bins up to `ceiling_s` (allocated here, not in [`Histogram::add`]).
    pub fn new(ceiling_s: f64) -> Histogram {
        let n = (ceiling_s.max(BIN_S) / BIN_S).ceil() as usize + 1;
        Histogram {
            bins: vec![0; n],
            count: 0,
            max_s: 0.0,
        }
    }

    /// Adds a duration (negative or non-finite ones count as 0 and the
    /// ceiling respectively). No allocation.
    pub fn add(&mut self, d_s: f64) {
        let last = self.bins.len() - 1;
        let k = match d_s {
            d if d.is_nan() => last,
            d if d <= 0.0 => 0,
            d => ((d / BIN_S) as usize).min(last),
        };
        self.bins[k] = self.bins[k].saturating_add(1);
        self.count += 1;
        if d_s > self.max_s || d_s.is_nan() {
            self.max_s = if d_s.is_nan() { f64::INFINITY } else { d_s };
        }
    }

    /// The percentiles so far.
    pub fn summary(&self) -> Summary {
        let at = |q: f64| {
            let want = ((self.count as f64) * q).ceil().max(1.0) as u64;
            let mut seen = 0u64;
            for (k, &c) in self.bins.iter().enumerate() {
                seen += c as u64;
                if seen >= want {
                    return ((k + 1) as f64 * BIN_S).min(self.max_s);
                }
            }
            self.max_s
        };
        if self.count == 0 {
            return Summary::default();
        }
        Summary {
            count: self.count,
            p50_s: at(0.5),
            p99_s: at(0.99),
            p999_s: at(0.999),
            max_s: self.max_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Percentiles of a known spread to the bin's resolution, the exact
    /// maximum, and samples beyond the ceiling kept as the maximum.
    #[test]
    fn percentiles_of_a_known_spread() {
        let mut h = Histogram::new(0.01);
        for k in 0..1000 {
            h.add(1e-3 + k as f64 * 1e-6); // 1.000 .. 1.999 ms
        }
        h.add(0.5);
        let s = h.summary();
        assert_eq!(s.count, 1001);
        assert!((s.p50_s - 1.5e-3).abs() <= 2e-6, "{s:?}");
        assert!((s.p99_s - 1.99e-3).abs() <= 2e-6, "{s:?}");
        assert!(s.p999_s >= 1.998e-3 && s.p999_s <= 0.5, "{s:?}");
        assert_eq!(s.max_s, 0.5);
        assert_eq!(Histogram::new(1.0).summary(), Summary::default());
        let mut odd = Histogram::new(1e-3);
        odd.add(-1.0);
        odd.add(f64::NAN);
        assert_eq!(odd.summary().max_s, f64::INFINITY);
    }
}
