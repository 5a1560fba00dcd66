//! Flying a scenario with the baseline controller from start to end, measuring P (39).

use serde::Serialize;

use crate::crash::Crash;
use crate::flight::StepRecord;
use crate::metrics::{TrackingStats, TrackingSummary};
use crate::scenario::Scenario;

/// What one flight of a scenario measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlightReport {
    /// |E_p| statistics over the measured window (after the warm-up).
    pub tracking: TrackingSummary,
    /// Why the flight ended early, if it did.
    pub crash: Option<Crash>,
    /// Control steps flown, warm-up included.
    pub steps: usize,
    /// Whether the flight flew the `[env.randomize]` draw for the scenario's seed (see
    /// [`fly`]) rather than the scenario as written.
    pub randomized: bool,
}

impl FlightReport {
    /// E_a of P (39) over the measured window, or `None` for a flight that crashed or
    /// measured nothing: an E_a over the cycles before a crash would rank the crash among the
    /// best flights (one during the warm-up would score 0).
    pub fn e_a(&self) -> Option<f64> {
        (self.crash.is_none() && self.tracking.samples > 0).then_some(self.tracking.rmse)
    }
}

/// Flies `scenario` with its baseline controller. `on_step` sees every control step's record
/// and whether it counts towards the metrics.
///
/// A scenario with `[env.randomize]` flies the episode an env of it draws for the scenario's
/// `seed` (`env::episode_flight`): its randomised plant and reference, the same flight as an
/// env reset with that seed under `action_mode = "none"`. Without it the scenario flies as
/// written, reset with its seed.
pub fn fly(scenario: &Scenario, mut on_step: impl FnMut(&StepRecord, bool)) -> FlightReport {
    let randomized = !scenario.env().randomize.is_off();
    let mut flight = if randomized { crate::env::episode_flight(scenario, scenario.seed()) } else { scenario.flight() };
    let warmup = scenario.warmup_steps();
    let total = scenario.total_steps();
    let mut stats = TrackingStats::default();
    let mut steps = 0;
    for k in 0..total {
        let rec = flight.step();
        steps += 1;
        let measured = k >= warmup;
        if measured {
            stats.push(rec.e_p);
        }
        on_step(&rec, measured);
        if flight.crashed().is_some() {
            break;
        }
    }
    FlightReport { tracking: stats.summary(), crash: flight.crashed(), steps, randomized }
}
