//! How closely the servos follow the plans: every servo cycle while the core follows a plan,
//! the largest joint's distance between the plan's setpoint at the core's plan time and the
//! virtual servos' true position, in a bounded histogram (a scene has ~40 000 such cycles; the
//! run merges its scenes').
//!
//! The setpoint is the plan sampled at `ArmStateV1::plan_time_ns`, where the core says the plan
//! is: not the goal it writes to the servos (`ArmStateV1::goal_rad`), which by design runs one
//! lookahead (`[motion] lookahead_ms`, 60 ms: a quarter of a radian at full speed) ahead of it.

use serde::{Deserialize, Serialize};

/// Width of a bin, rad (0.0057 deg: a few hundredths of a millimetre at the cup).
pub const BIN_RAD: f64 = 1e-4;
/// Bins; errors beyond the last (0.5 rad) count in it (the maximum is kept exactly).
pub const BINS: usize = 5_000;

/// The quantiles of a histogram, rad (`null` without samples).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrackingSummary {
    /// Median (the upper edge of its bin, at most the maximum).
    pub p50: Option<f64>,
    /// 99th percentile (likewise).
    pub p99: Option<f64>,
    /// Largest error seen (exact).
    pub max: Option<f64>,
}

/// A histogram of tracking errors with its exact maximum. In JSON (a shard's file, for `eval
/// merge`) it is sparse: `{"samples", "max_rad", "bins": [[bin, count], ...]}`, the bins with a
/// count only, in order; reading it back gives the same histogram, bit for bit.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(into = "SparseHistogram", try_from = "SparseHistogram")]
pub struct TrackingHistogram {
    counts: Vec<u32>,
    samples: u64,
    max_rad: f64,
}

impl TrackingHistogram {
    /// Adds one error, rad (a non-finite or negative one counts as the last bin's).
    pub fn add(&mut self, error_rad: f64) {
        if self.counts.is_empty() {
            self.counts = vec![0; BINS];
        }
        let bin = if error_rad.is_finite() && error_rad >= 0.0 {
            ((error_rad / BIN_RAD) as usize).min(BINS - 1)
        } else {
            BINS - 1
        };
        self.counts[bin] = self.counts[bin].saturating_add(1);
        self.samples += 1;
        if error_rad.is_finite() {
            self.max_rad = self.max_rad.max(error_rad);
        }
    }

    /// Adds every sample of `other`.
    pub fn merge(&mut self, other: &TrackingHistogram) {
        if other.samples == 0 {
            return;
        }
        if self.counts.is_empty() {
            self.counts = vec![0; BINS];
        }
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a = a.saturating_add(*b);
        }
        self.samples += other.samples;
        self.max_rad = self.max_rad.max(other.max_rad);
    }

    /// Samples added.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The `q`-quantile (nearest rank), as the upper edge of its bin but at most the maximum
    /// (the maximum itself when it falls in the last bin); `None` without samples.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.samples == 0 {
            return None;
        }
        let rank = ((q * self.samples as f64).ceil() as u64).clamp(1, self.samples);
        let mut seen = 0u64;
        for (bin, &n) in self.counts.iter().enumerate() {
            seen += u64::from(n);
            if seen >= rank {
                // The last bin holds everything beyond it: its edge says nothing.
                let edge = if bin + 1 == BINS {
                    f64::INFINITY
                } else {
                    ((bin + 1) as f64) * BIN_RAD
                };
                return Some(edge.min(self.max_rad));
            }
        }
        Some(self.max_rad)
    }

    /// p50, p99 and the maximum.
    pub fn summary(&self) -> TrackingSummary {
        TrackingSummary {
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            max: (self.samples > 0).then_some(self.max_rad),
        }
    }
}

/// Why a histogram read from a file is not one [`TrackingHistogram`] could have made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HistogramError {
    /// A bin past the last.
    #[error("bin {bin} is past the last ({})", BINS - 1)]
    BinOutOfRange {
        /// The bin.
        bin: usize,
    },
    /// Bins out of order, repeated, or with a zero count.
    #[error("bin {bin} is out of order, repeated or empty")]
    BadBin {
        /// The bin.
        bin: usize,
    },
    /// The bins' counts do not add up to the samples (and none saturated).
    #[error("the bins hold {in_bins} samples, not {samples}")]
    Samples {
        /// What the bins hold.
        in_bins: u64,
        /// What the histogram says it holds.
        samples: u64,
    },
    /// A maximum that is negative or not finite (or not 0 without samples).
    #[error("max_rad {max_rad} does not fit the samples")]
    Maximum {
        /// The maximum, rad.
        max_rad: f64,
    },
}

/// The sparse form of a [`TrackingHistogram`] in JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SparseHistogram {
    /// Samples added.
    samples: u64,
    /// The exact maximum, rad (0 without samples).
    max_rad: f64,
    /// `[bin, count]` of every bin with a count, in order.
    bins: Vec<(usize, u32)>,
}

impl From<TrackingHistogram> for SparseHistogram {
    fn from(h: TrackingHistogram) -> Self {
        Self {
            samples: h.samples,
            max_rad: h.max_rad,
            bins: h
                .counts
                .iter()
                .enumerate()
                .filter(|(_, n)| **n > 0)
                .map(|(bin, n)| (bin, *n))
                .collect(),
        }
    }
}

impl TryFrom<SparseHistogram> for TrackingHistogram {
    type Error = HistogramError;

    fn try_from(s: SparseHistogram) -> Result<Self, HistogramError> {
        if !(s.max_rad.is_finite() && s.max_rad >= 0.0) {
            return Err(HistogramError::Maximum { max_rad: s.max_rad });
        }
        if s.samples == 0 && s.bins.is_empty() {
            return if s.max_rad == 0.0 {
                Ok(Self::default())
            } else {
                Err(HistogramError::Maximum { max_rad: s.max_rad })
            };
        }
        let mut counts = vec![0u32; BINS];
        let mut previous = None;
        for &(bin, n) in &s.bins {
            if bin >= BINS {
                return Err(HistogramError::BinOutOfRange { bin });
            }
            if n == 0 || previous.is_some_and(|p| bin <= p) {
                return Err(HistogramError::BadBin { bin });
            }
            counts[bin] = n;
            previous = Some(bin);
        }
        let in_bins: u64 = counts.iter().map(|&n| u64::from(n)).sum();
        let saturated = counts.contains(&u32::MAX);
        if in_bins != s.samples && !(saturated && in_bins < s.samples) {
            return Err(HistogramError::Samples {
                in_bins,
                samples: s.samples,
            });
        }
        Ok(Self {
            counts,
            samples: s.samples,
            max_rad: s.max_rad,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_bin_edges_capped_by_the_exact_maximum() {
        let mut h = TrackingHistogram::default();
        assert_eq!(h.summary(), TrackingSummary::default());
        // 100 samples: 0.00005, 0.00015, ... 0.00995 rad (one per bin), then one outlier.
        for i in 0..100 {
            h.add((f64::from(i) + 0.5) * BIN_RAD);
        }
        let p50 = h.quantile(0.5).unwrap();
        assert!((p50 - 50.0 * BIN_RAD).abs() < 1e-12, "{p50}");
        let p99 = h.quantile(0.99).unwrap();
        assert!((p99 - 99.0 * BIN_RAD).abs() < 1e-12, "{p99}");
        assert_eq!(
            h.quantile(1.0),
            Some(99.5 * BIN_RAD),
            "the last is capped by the max"
        );
        h.add(2.0);
        assert_eq!(h.summary().max, Some(2.0));
        assert_eq!(
            h.quantile(1.0),
            Some(2.0),
            "beyond the last bin: the maximum"
        );
        assert_eq!(h.samples(), 101);
    }

    #[test]
    fn merging_is_adding_the_samples() {
        let mut a = TrackingHistogram::default();
        let mut b = TrackingHistogram::default();
        let mut both = TrackingHistogram::default();
        for i in 0..50 {
            let e = f64::from(i) * 3e-4;
            a.add(e);
            both.add(e);
            let e = 0.02 + f64::from(i) * 1e-4;
            b.add(e);
            both.add(e);
        }
        let mut merged = a.clone();
        merged.merge(&b);
        merged.merge(&TrackingHistogram::default());
        assert_eq!(merged, both);
        let mut empty = TrackingHistogram::default();
        empty.merge(&a);
        assert_eq!(empty, a);
    }

    #[test]
    fn a_histogram_reads_back_from_json_bit_for_bit() {
        let mut h = TrackingHistogram::default();
        for i in 0..1000 {
            // Values with 17 significant digits, and one beyond the last bin.
            h.add(f64::from(i).mul_add(1.0 / 3.0e4, 0.1 + 0.2) * 1e-2);
        }
        h.add(0.7 + 1e-17);
        let text = serde_json::to_string(&h).unwrap();
        assert!(
            text.starts_with(r#"{"samples":1001,"max_rad":0.7"#),
            "{text}"
        );
        let back: TrackingHistogram = serde_json::from_str(&text).unwrap();
        assert_eq!(back, h);
        assert_eq!(back.summary(), h.summary());
        let empty: TrackingHistogram =
            serde_json::from_str(&serde_json::to_string(&TrackingHistogram::default()).unwrap())
                .unwrap();
        assert_eq!(empty, TrackingHistogram::default());
    }

    #[test]
    fn a_histogram_that_does_not_add_up_is_refused() {
        let read = |text: &str| {
            serde_json::from_str::<TrackingHistogram>(text)
                .unwrap_err()
                .to_string()
        };
        let e = read(r#"{"samples":3,"max_rad":0.01,"bins":[[5,1],[9,1]]}"#);
        assert!(e.contains("hold 2 samples, not 3"), "{e}");
        let e = read(r#"{"samples":2,"max_rad":0.01,"bins":[[9,1],[5,1]]}"#);
        assert!(e.contains("bin 5 is out of order"), "{e}");
        let e = read(r#"{"samples":1,"max_rad":0.01,"bins":[[5000,1]]}"#);
        assert!(e.contains("bin 5000 is past the last (4999)"), "{e}");
        let e = read(r#"{"samples":0,"max_rad":-1.0,"bins":[]}"#);
        assert!(e.contains("max_rad -1"), "{e}");
        let e = read(r#"{"samples":1,"bins":[[5,1]]}"#);
        assert!(e.contains("missing field `max_rad`"), "{e}");
    }

    #[test]
    fn the_shards_histograms_merged_in_any_order_give_the_runs_quantiles() {
        // Five scenes' histograms; shards of 1/2 (scenes 0, 2, 4) and 2/2 (1, 3) merged in
        // either order, through JSON, give the whole run's histogram and quantiles exactly.
        let scenes: Vec<TrackingHistogram> = (0..5)
            .map(|s| {
                let mut h = TrackingHistogram::default();
                for i in 0..(200 + 50 * s) {
                    h.add(f64::from(s) * 2e-3 + f64::from(i % 37) * 1.3e-4);
                }
                h
            })
            .collect();
        let mut whole = TrackingHistogram::default();
        scenes.iter().for_each(|h| whole.merge(h));
        let shard = |k: usize| {
            let mut h = TrackingHistogram::default();
            scenes.iter().skip(k).step_by(2).for_each(|s| h.merge(s));
            let text = serde_json::to_string(&h).unwrap();
            serde_json::from_str::<TrackingHistogram>(&text).unwrap()
        };
        for order in [[0, 1], [1, 0]] {
            let mut merged = TrackingHistogram::default();
            order.iter().for_each(|&k| merged.merge(&shard(k)));
            assert_eq!(merged, whole);
            assert_eq!(merged.summary(), whole.summary());
        }
        // Not an average of the shards' medians.
        let mean_p50 = f64::midpoint(
            shard(0).quantile(0.5).unwrap(),
            shard(1).quantile(0.5).unwrap(),
        );
        assert_ne!(Some(mean_p50), whole.quantile(0.5));
    }
}
