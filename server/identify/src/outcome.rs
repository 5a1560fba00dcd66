//! What a search reports: one record per iteration, and the outcome at the end.

use std::fmt;

use quadzen_sim::control::DragCoefficients;
use serde::{Deserialize, Serialize};

/// The search after one Nelder–Mead iteration (iteration 0: the first simplex evaluated).
/// `P` is what a point of the search is: drag coefficients for `identify`, gains for `tune`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord<P = DragCoefficients> {
    /// Iterations done, counted over resumed runs.
    pub iteration: u64,
    /// What the iteration did: Reflection, Expansion, ContractionOutside, ContractionInside,
    /// Shrink (argmin's names), or `initial simplex`.
    pub action: String,
    /// The best vertex so far.
    pub best: P,
    /// Its cost, E_a in m (see [`flight_cost`](crate::flight_cost)).
    pub best_cost: f64,
    /// Largest change of any searched coordinate of the best vertex in this iteration;
    /// `None` at iteration 0 (identify's coordinates are the coefficients; tune's are scaled
    /// gains, `TuneConfig`).
    pub best_change: Option<f64>,
    /// Largest distance, in any searched coordinate, of a vertex from the best one.
    pub spread: f64,
    /// Flights flown so far, counted over resumed runs (speculative ones included).
    pub flights: u64,
}

impl<P> IterationRecord<P> {
    /// Whether this iteration meets the stopping rule at tolerance `tol`.
    pub fn converged(&self, tol: f64) -> bool {
        self.best_change.is_some_and(|c| c < tol) && self.spread < tol
    }
}

/// Why a search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// Every coefficient changed by less than the tolerance in one iteration.
    Converged,
    /// The iteration limit came first.
    MaxIterations,
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Converged => "converged",
            Self::MaxIterations => "iteration limit reached",
        })
    }
}

/// The result of [`identify`](crate::identify).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IdentifyOutcome {
    /// The best coefficients found (the fixed ones included).
    pub coefficients: DragCoefficients,
    /// Their E_a on the identification flights, m.
    pub cost: f64,
    /// The starting coefficients.
    pub start: DragCoefficients,
    /// E_a of the starting coefficients on the same flights, m. Never below `cost`.
    pub start_cost: f64,
    /// Nelder–Mead iterations done in all.
    pub iterations: u64,
    /// Why it stopped.
    pub stop: StopReason,
    /// Flights flown in all, speculative ones included.
    pub flights: u64,
    /// The iteration the run resumed from, when it continued a checkpoint.
    pub resumed_from: Option<u64>,
    /// One record per iteration, from iteration 0.
    pub history: Vec<IterationRecord>,
}
