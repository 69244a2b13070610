//! Where the designs of a sweep lie in the parameter space: a full grid, a scrambled Sobol
//! sequence (Owen-scrambled, Burley 2020, from the `sobol_burley` crate: low discrepancy in
//! every projection, so a few hundred designs cover a many-parameter space evenly), or
//! uniform random draws. Design `i`'s values depend only on (space, method, samples, seed, i),
//! so every shard of a sweep computes the same designs as one process would.

use super::design::{DesignSpace, Domain};
use super::SweepError;
use crate::rng::SplitMix64;

/// How designs are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Every combination of each parameter's levels.
    Grid,
    /// A scrambled Sobol sequence (the default).
    #[default]
    Sobol,
    /// Independent uniform draws.
    Random,
}

impl Method {
    /// The name used on the command line and in the sweep's records.
    pub fn name(self) -> &'static str {
        match self {
            Method::Grid => "grid",
            Method::Sobol => "sobol",
            Method::Random => "random",
        }
    }
}

/// The most designs one sweep may hold.
pub const MAX_DESIGNS: usize = 10_000_000;

/// The placement of a sweep's designs.
#[derive(Debug, Clone)]
pub struct Sampling {
    method: Method,
    seed: u64,
    count: usize,
    /// Grid levels per parameter (grid only).
    levels: Vec<usize>,
}

impl Sampling {
    /// The designs of `space` by `method`: `samples` of them for Sobol and random; for a grid,
    /// each parameter takes its `steps` (a range without `steps` takes
    /// `max(2, floor(samples^(1/k)))` levels, k the number of such ranges; a list takes
    /// every value), and the design count is the product.
    pub fn new(
        space: &DesignSpace,
        method: Method,
        samples: usize,
        seed: u64,
    ) -> Result<Self, SweepError> {
        if samples == 0 {
            return Err(SweepError::flag(
                "--samples",
                "is 0; expected at least 1 design",
            ));
        }
        let d = space.parameters.len();
        if method == Method::Sobol && d > sobol_burley::NUM_DIMENSIONS as usize {
            return Err(SweepError::flag(
                "--method",
                format!(
                    "sobol takes at most {} parameters; the design has {d} (use random)",
                    sobol_burley::NUM_DIMENSIONS
                ),
            ));
        }
        let (count, levels) = match method {
            Method::Grid => {
                let free = space
                    .parameters
                    .iter()
                    .filter(|p| matches!(p.domain, Domain::Range { .. }) && p.steps.is_none())
                    .count();
                let per = if free == 0 {
                    1
                } else {
                    let mut k = (samples as f64).powf(1.0 / free as f64).floor() as usize;
                    // Guard against powf landing just below an integer root.
                    while (k + 1)
                        .checked_pow(free as u32)
                        .is_some_and(|n| n <= samples)
                    {
                        k += 1;
                    }
                    k.max(2)
                };
                let levels: Vec<usize> = space
                    .parameters
                    .iter()
                    .map(|p| match (&p.domain, p.steps) {
                        (Domain::Values(v), _) => v.len(),
                        (Domain::Range { .. }, Some(s)) => s,
                        (Domain::Range { .. }, None) => per,
                    })
                    .collect();
                let count = levels
                    .iter()
                    .try_fold(1usize, |acc, &l| acc.checked_mul(l))
                    .unwrap_or(usize::MAX);
                (count, levels)
            }
            _ => (samples, Vec::new()),
        };
        if count > MAX_DESIGNS {
            return Err(SweepError::flag(
                "--samples",
                format!(
                    "the {} sweep would hold {count} designs; at most {MAX_DESIGNS}",
                    method.name()
                ),
            ));
        }
        Ok(Self {
            method,
            seed,
            count,
            levels,
        })
    }

    /// How many designs the sweep holds.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Grid levels per parameter (empty unless a grid).
    pub fn levels(&self) -> &[usize] {
        &self.levels
    }

    /// The parameter values of design `index` (< [`Sampling::count`]).
    pub fn values(&self, space: &DesignSpace, index: usize) -> Vec<f64> {
        let d = space.parameters.len();
        let unit: Vec<f64> = match self.method {
            Method::Grid => {
                // Mixed radix, the last parameter fastest (nested loops in column order).
                let mut rest = index;
                let mut u = vec![0.0; d];
                for k in (0..d).rev() {
                    let l = self.levels[k];
                    let level = rest % l;
                    rest /= l;
                    u[k] = if l == 1 {
                        0.5
                    } else {
                        level as f64 / (l - 1) as f64
                    };
                }
                u
            }
            // The 32-bit scrambling seed folds the seed's high half in (seeds below 2^32 are
            // used as they are); indices stay below MAX_DESIGNS < 2^32.
            Method::Sobol => (0..d)
                .map(|k| {
                    sobol_burley::sample(
                        index as u32,
                        k as u32,
                        (self.seed ^ (self.seed >> 32)) as u32,
                    ) as f64
                })
                .collect(),
            Method::Random => {
                // One stream per design, so a shard draws design i without drawing 0..i.
                let mut rng =
                    SplitMix64::new(self.seed ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
                rng.next_u64();
                (0..d).map(|_| rng.unit()).collect()
            }
        };
        space
            .parameters
            .iter()
            .zip(unit)
            .enumerate()
            .map(|(k, (p, u))| match &p.domain {
                Domain::Range { min, max } => min + (max - min) * u,
                Domain::Values(v) => {
                    if self.method == Method::Grid {
                        let l = self.levels[k];
                        let level = ((u * (l - 1) as f64).round() as usize).min(v.len() - 1);
                        if l == 1 {
                            v[0]
                        } else {
                            v[level]
                        }
                    } else {
                        v[((u * v.len() as f64) as usize).min(v.len() - 1)]
                    }
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space(text: &str) -> DesignSpace {
        DesignSpace::from_toml_str(text, "test").unwrap()
    }

    const TWO: &str = r#"
[[parameter]]
name = "a"
range = [1.0, 2.0]
bind = [{ key = "x" }]
[[parameter]]
name = "b"
values = [10.0, 20.0, 30.0]
bind = [{ key = "y" }]
"#;

    #[test]
    fn a_grid_takes_every_combination_once() {
        let s = space(TWO);
        let g = Sampling::new(&s, Method::Grid, 16, 0).unwrap();
        // 16 samples, one free range: 16 levels; the list keeps its 3 values.
        assert_eq!(g.levels(), &[16, 3]);
        assert_eq!(g.count(), 48);
        let mut seen: Vec<(u64, u64)> = (0..g.count())
            .map(|i| {
                let v = g.values(&s, i);
                (v[0].to_bits(), v[1].to_bits())
            })
            .collect();
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 48);
        assert_eq!(g.values(&s, 0), vec![1.0, 10.0]);
        assert_eq!(g.values(&s, 47), vec![2.0, 30.0]);
        // Exact integer roots are not lost to rounding: 3 free ranges, 27 samples -> 3 levels.
        let three = space(&TWO.replace("values = [10.0, 20.0, 30.0]", "range = [0.0, 1.0]").replace(
            "bind = [{ key = \"y\" }]",
            "bind = [{ key = \"y\" }]\n[[parameter]]\nname = \"c\"\nrange = [0.0, 1.0]\nbind = [{ key = \"z\" }]",
        ));
        assert_eq!(
            Sampling::new(&three, Method::Grid, 27, 0).unwrap().levels(),
            &[3, 3, 3]
        );
    }

    #[test]
    fn sobol_and_random_stay_in_range_and_depend_only_on_seed_and_index() {
        let s = space(TWO);
        for m in [Method::Sobol, Method::Random] {
            let a = Sampling::new(&s, m, 256, 7).unwrap();
            let b = Sampling::new(&s, m, 256, 7).unwrap();
            let c = Sampling::new(&s, m, 256, 8).unwrap();
            let mut mean = 0.0;
            for i in 0..256 {
                let v = a.values(&s, i);
                assert!((1.0..=2.0).contains(&v[0]), "{m:?} {v:?}");
                assert!([10.0, 20.0, 30.0].contains(&v[1]));
                assert_eq!(v, b.values(&s, i));
                mean += v[0] / 256.0;
            }
            assert!((mean - 1.5).abs() < 0.05, "{m:?} mean {mean}");
            assert_ne!(a.values(&s, 3), c.values(&s, 3), "{m:?}: the seed matters");
        }
        // Sobol: each of 8 equal bins of a 256-point sequence holds 32 +- 4 points (low
        // discrepancy; random draws would scatter by about +- 5.3, one sigma).
        let a = Sampling::new(&s, Method::Sobol, 256, 3).unwrap();
        let mut bins = [0; 8];
        for i in 0..256 {
            bins[(((a.values(&s, i)[0] - 1.0) * 8.0) as usize).min(7)] += 1;
        }
        assert!(bins.iter().all(|b| (28..=36).contains(b)), "{bins:?}");
    }

    #[test]
    fn zero_samples_and_huge_grids_are_refused() {
        let s = space(TWO);
        assert!(Sampling::new(&s, Method::Sobol, 0, 0).is_err());
        let e = Sampling::new(&s, Method::Grid, 100_000_000, 0).unwrap_err();
        assert!(e.to_string().contains("--samples"), "{e}");
    }
}
