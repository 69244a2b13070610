//! Summary statistics of tracking errors (the paper reports means and maxima, Fig. 17(c, d)).

/// Mean, standard deviation, maximum and 95th percentile of a set of errors, m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    /// Values counted.
    pub n: usize,
    /// Mean, m.
    pub mean: f64,
    /// Population standard deviation, m.
    pub std: f64,
    /// Largest, m.
    pub max: f64,
    /// 95th percentile (linear interpolation between order statistics), m.
    pub p95: f64,
}

impl ErrorStats {
    /// The statistics of `values` (sorted in place); all zero when empty.
    pub fn of(values: &mut [f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let var = values.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        Self {
            n,
            mean,
            std: var.sqrt(),
            max: values[n - 1],
            p95: crate::swarm::run::quantile(values, 0.95).unwrap_or(0.0),
        }
    }

    /// As JSON, in micrometres.
    pub fn json_um(&self) -> serde_json::Value {
        serde_json::json!({
            "n": self.n,
            "mean_um": self.mean * 1e6,
            "std_um": self.std * 1e6,
            "max_um": self.max * 1e6,
            "p95_um": self.p95 * 1e6,
        })
    }
}

/// Mean, standard deviation and maximum of a stream of errors, without keeping it: an
/// ensemble of 10^4 worlds on the GPU runs every world at once, and 10^5 steps of per-step
/// path errors each would be gigabytes. Welford's update (numerically stable for the
/// variance).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunningStats {
    n: usize,
    mean: f64,
    m2: f64,
    max: f64,
}

impl RunningStats {
    /// Counts `x`.
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
        self.max = if self.n == 1 { x } else { self.max.max(x) };
    }

    /// The statistics so far, with `p95` given (a stream has none; all zero when empty).
    pub fn stats(&self, p95: f64) -> ErrorStats {
        if self.n == 0 {
            return ErrorStats::default();
        }
        ErrorStats {
            n: self.n,
            mean: self.mean,
            std: (self.m2 / self.n as f64).max(0.0).sqrt(),
            max: self.max,
            p95,
        }
    }
}

/// A stream's 95th percentile without keeping it: counts in bins of 1/40 decade from 1 nm to
/// 10 cm (values below go in the first bin, above in the last), the percentile the geometric
/// centre of the bin where the count passes 95 %: within 3 % of the exact one. Kept only by
/// the worlds of an ensemble that are not recorded (the recorded ones keep every value).
#[derive(Debug, Clone, PartialEq)]
pub struct LogHistogram {
    counts: Vec<u32>,
    n: u64,
}

/// Bins per decade of [`LogHistogram`].
const BINS_PER_DECADE: f64 = 40.0;
/// The lowest bin's lower edge, m.
const HIST_LOW: f64 = 1e-9;
/// Decades of [`LogHistogram`].
const HIST_DECADES: f64 = 8.0;

impl Default for LogHistogram {
    fn default() -> Self {
        Self {
            counts: vec![0; (BINS_PER_DECADE * HIST_DECADES) as usize],
            n: 0,
        }
    }
}

impl LogHistogram {
    /// Counts `x`, m.
    pub fn push(&mut self, x: f64) {
        let last = self.counts.len() - 1;
        let k = if x > HIST_LOW {
            (((x / HIST_LOW).log10() * BINS_PER_DECADE) as usize).min(last)
        } else {
            0
        };
        self.counts[k] = self.counts[k].saturating_add(1);
        self.n += 1;
    }

    /// The `q` quantile (0-1), m; NaN when empty.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        let want = (q * self.n as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (k, c) in self.counts.iter().enumerate() {
            seen += *c as u64;
            if seen >= want {
                return HIST_LOW * 10f64.powf((k as f64 + 0.5) / BINS_PER_DECADE);
            }
        }
        f64::NAN
    }
}

/// The statistics of a run over all its worlds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunSummary {
    /// Distance to each goal when it was left, every world (goal 0, the release, left out).
    pub goal: ErrorStats,
    /// Per world: the mean distance to the planned path.
    pub path_mean: ErrorStats,
    /// Per world: the largest distance to the planned path.
    pub path_max: ErrorStats,
    /// Per world: the run's length, s.
    pub time: ErrorStats,
    /// The shortest run, s.
    pub time_min: f64,
    /// Goals whose rule was met, all worlds.
    pub reached: usize,
}

impl RunSummary {
    /// The summary of `records`.
    pub fn of(records: &[super::world::WorldRecord]) -> Self {
        let mut goal: Vec<f64> = records
            .iter()
            .flat_map(|r| r.goals.iter().filter(|e| e.goal > 0).map(|e| e.error))
            .collect();
        let mut path_mean: Vec<f64> = records.iter().map(|r| r.path_error.mean).collect();
        let mut path_max: Vec<f64> = records.iter().map(|r| r.path_error.max).collect();
        let mut time: Vec<f64> = records.iter().map(|r| r.end).collect();
        let time = ErrorStats::of(&mut time);
        Self {
            goal: ErrorStats::of(&mut goal),
            path_mean: ErrorStats::of(&mut path_mean),
            path_max: ErrorStats::of(&mut path_max),
            time_min: records.iter().map(|r| r.end).fold(f64::INFINITY, f64::min),
            time,
            reached: records
                .iter()
                .map(|r| r.goals.iter().filter(|e| e.reached).count())
                .sum(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_a_known_set() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        let s = ErrorStats::of(&mut v);
        assert_eq!((s.n, s.mean, s.max), (100, 50.5, 100.0));
        assert!((s.std - (9999.0f64 / 12.0).sqrt()).abs() < 1e-12);
        assert!((s.p95 - 95.05).abs() < 1e-12);
        assert_eq!(ErrorStats::of(&mut []), ErrorStats::default());
    }

    /// The histogram's percentile is within 3 % of the sorted one on a spread of values over
    /// four decades.
    #[test]
    fn the_histogram_percentile_is_within_its_bin() {
        let mut v: Vec<f64> = (0..5000)
            .map(|i| 1e-7 * 10f64.powf(4.0 * (((i * 7919) % 5000) as f64 / 5000.0)))
            .collect();
        let mut h = LogHistogram::default();
        v.iter().for_each(|x| h.push(*x));
        let exact = ErrorStats::of(&mut v).p95;
        let got = h.quantile(0.95);
        assert!((got / exact - 1.0).abs() < 0.03, "{got} vs {exact}");
        assert!(LogHistogram::default().quantile(0.95).is_nan());
    }

    #[test]
    fn running_statistics_agree_with_the_sorted_ones() {
        let mut v: Vec<f64> = (0..1000)
            .map(|i| ((i * 7919) % 1000) as f64 * 1e-6)
            .collect();
        let mut r = RunningStats::default();
        v.iter().for_each(|x| r.push(*x));
        let (a, b) = (r.stats(0.0), ErrorStats::of(&mut v));
        assert_eq!((a.n, a.max), (b.n, b.max));
        assert!((a.mean - b.mean).abs() < 1e-15 && (a.std - b.std).abs() < 1e-15);
        assert_eq!(RunningStats::default().stats(1.0), ErrorStats::default());
    }
}
