//! Tracking-error statistics of P (39) and Table I: E_a (RMS), max and std of |E_p|; and the
//! same error binned by reference speed, as the ramps of P Fig. 6-7 show it.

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

/// RMS |E_p| per bin of reference speed, [`SPEED_BIN_WIDTH`] wide.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct SpeedBins {
    sum_sq: Vec<f64>,
    n: Vec<u64>,
}

/// Width of a [`SpeedBins`] bin, m/s.
pub const SPEED_BIN_WIDTH: f64 = 0.5;

impl SpeedBins {
    /// Adds one control cycle's |E_p| (m) at reference speed `v_ref` (m/s).
    pub fn push(&mut self, v_ref: f64, e_p: f64) {
        let i = (v_ref / SPEED_BIN_WIDTH).floor() as usize;
        if self.n.len() <= i {
            self.n.resize(i + 1, 0);
            self.sum_sq.resize(i + 1, 0.0);
        }
        self.n[i] += 1;
        self.sum_sq[i] += e_p * e_p;
    }

    /// Number of bins up to the fastest speed seen.
    pub fn len(&self) -> usize {
        self.n.len()
    }

    /// Whether no sample was added.
    pub fn is_empty(&self) -> bool {
        self.n.is_empty()
    }

    /// Number of samples in bin `i`.
    pub fn samples(&self, i: usize) -> u64 {
        self.n.get(i).copied().unwrap_or(0)
    }

    /// RMS |E_p| in bin `i` (speeds in [i, i + 1) x [`SPEED_BIN_WIDTH`]), m, or None when empty.
    pub fn rms(&self, i: usize) -> Option<f64> {
        (self.n.get(i).copied().unwrap_or(0) > 0).then(|| (self.sum_sq[i] / self.n[i] as f64).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_bins_are_half_open_and_hold_the_rms() {
        let mut b = SpeedBins::default();
        b.push(0.0, 3.0);
        b.push(0.49, 4.0);
        b.push(0.5, 1.0);
        assert_eq!(b.len(), 2);
        assert!((b.rms(0).expect("bin 0") - (12.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(b.rms(1), Some(1.0));
        assert_eq!(b.rms(2), None);
    }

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
