//! Tracking-error statistics of P (39) and Table I: E_a (RMS), max and std of |E_p|.

use serde::Serialize;

/// Running statistics of |E_p| over control cycles.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackingStats {
    n: u64,
    sum: f64,
    sum_sq: f64,
    max: f64,
}

/// The finished statistics, in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackingSummary {
    /// Number of control cycles N.
    pub samples: u64,
    /// max |E_p|, m.
    pub max: f64,
    /// Standard deviation of |E_p|, m.
    pub std: f64,
    /// E_a = sqrt(1/N sum |E_p|^2), P (39), m.
    pub rmse: f64,
}

impl TrackingStats {
    /// Adds one control cycle's |E_p|.
    pub fn push(&mut self, e_p_norm: f64) {
        self.n += 1;
        self.sum += e_p_norm;
        self.sum_sq += e_p_norm * e_p_norm;
        self.max = self.max.max(e_p_norm);
    }

    /// The statistics so far (zeros before any sample).
    pub fn summary(&self) -> TrackingSummary {
        if self.n == 0 {
            return TrackingSummary { samples: 0, max: 0.0, std: 0.0, rmse: 0.0 };
        }
        let n = self.n as f64;
        let mean = self.sum / n;
        let var = (self.sum_sq / n - mean * mean).max(0.0);
        TrackingSummary { samples: self.n, max: self.max, std: var.sqrt(), rmse: (self.sum_sq / n).sqrt() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmse_max_and_std_of_known_samples() {
        let mut s = TrackingStats::default();
        for e in [3.0, 4.0] {
            s.push(e);
        }
        let r = s.summary();
        assert_eq!(r.max, 4.0);
        assert!((r.rmse - (12.5f64).sqrt()).abs() < 1e-12);
        assert!((r.std - 0.5).abs() < 1e-12);
    }
}
