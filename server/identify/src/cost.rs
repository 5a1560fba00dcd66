//! The cost of one set of coefficients: E_a, P (39), of one closed-loop flight (P §VI).
//!
//! Flights are deterministic (the scenario's seed is reused), so a cost can be computed ahead
//! of the solver's request, in parallel, and looked up when the request comes.

use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use argmin::core::CostFunction;
use quadzen_sim::scenario::ControllerVariant;
use quadzen_sim::{FlightReport, control::DragCoefficients, scenario::Scenario};
use rayon::prelude::*;

use crate::coefficient::Coefficient;

/// The cost of a flight: its E_a in m, or, when it crashed, a finite penalty above any flight
/// that did not. A flight that completes has every |E_p| below the crash limit
/// L = `crash.max_position_error`, hence E_a < L; a crashed flight costs L (2 - f), with f the
/// fraction of its control steps it flew, so earlier crashes cost more, up to 2 L.
pub fn flight_cost(scenario: &Scenario, report: &FlightReport) -> f64 {
    let e_a = report.tracking.rmse;
    if report.crash.is_none() && report.tracking.samples > 0 && e_a.is_finite() {
        return e_a;
    }
    crash_cost(scenario, report.steps)
}

/// What a flight of `scenario` that crashed (or measured nothing) after `steps` control steps
/// costs: L (2 - f), f the fraction of the steps it flew (see [`flight_cost`]).
pub(crate) fn crash_cost(scenario: &Scenario, steps: usize) -> f64 {
    let limit = scenario.crash().max_position_error;
    let total = scenario.total_steps().max(1);
    let flown = (steps.min(total) as f64) / total as f64;
    limit * (2.0 - flown)
}

/// What a search minimises: a deterministic cost of a point of R^n, and what that point
/// means (drag coefficients for identification, gains for tuning).
pub(crate) trait Objective: Sync {
    /// What a point is, as records and results show it.
    type Point;
    /// The point of a parameter vector.
    fn point(&self, x: &[f64]) -> Self::Point;
    /// The cost of a parameter vector: flights, so deterministic and slow.
    fn cost(&self, x: &[f64]) -> f64;
    /// Flights one cost flies.
    fn flights_per_cost(&self) -> u64 {
        1
    }
}

/// Identification's objective: E_a of the scenario flown with trial coefficients.
pub(crate) struct DragObjective {
    /// The scenario with the identification's run length.
    pub(crate) scenario: Scenario,
    /// Which coefficient each entry of the parameter vector is.
    pub(crate) params: Vec<Coefficient>,
    /// The coefficients not varied.
    pub(crate) base: DragCoefficients,
}

impl DragObjective {
    /// The parameter vector of a coefficient set.
    pub(crate) fn vector(&self, d: &DragCoefficients) -> Vec<f64> {
        self.params.iter().map(|c| c.get(d)).collect()
    }
}

impl Objective for DragObjective {
    type Point = DragCoefficients;

    fn point(&self, x: &[f64]) -> DragCoefficients {
        let mut d = self.base;
        for (c, v) in self.params.iter().zip(x) {
            c.set(&mut d, *v);
        }
        d
    }

    fn cost(&self, x: &[f64]) -> f64 {
        evaluate_on(&self.scenario, self.point(x))
    }
}

/// The search's cost function over the parameter vector, with a cache of costs computed
/// ahead.
pub(crate) struct FlightCost<O> {
    objective: O,
    /// Costs flown ahead, by the bits of the parameter vector.
    cache: Mutex<HashMap<Vec<u64>, f64>>,
    /// Flights flown in all.
    flights: AtomicU64,
    /// Costs the solver asked for that were not flown ahead.
    misses: AtomicU64,
    /// Where parallel flights run; `None` for rayon's global pool.
    pool: Option<rayon::ThreadPool>,
}

impl<O: Objective> FlightCost<O> {
    pub(crate) fn new(objective: O, pool: Option<rayon::ThreadPool>) -> Self {
        Self { objective, cache: Mutex::default(), flights: AtomicU64::new(0), misses: AtomicU64::new(0), pool }
    }

    /// The objective.
    pub(crate) fn objective(&self) -> &O {
        &self.objective
    }

    /// Runs `f` on this search's thread pool.
    pub(crate) fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(pool) => pool.install(f),
            None => f(),
        }
    }

    /// How many flights run at once.
    pub(crate) fn width(&self) -> usize {
        self.pool.as_ref().map_or_else(rayon::current_num_threads, rayon::ThreadPool::current_num_threads)
    }

    /// The point of a parameter vector.
    pub(crate) fn point(&self, x: &[f64]) -> O::Point {
        self.objective.point(x)
    }

    /// Flies once, without the cache.
    pub(crate) fn fly(&self, x: &[f64]) -> f64 {
        self.flights.fetch_add(self.objective.flights_per_cost(), Ordering::Relaxed);
        self.objective.cost(x)
    }

    /// Flies every point not yet known, in parallel on the current rayon pool.
    pub(crate) fn prefetch(&self, points: &[Vec<f64>]) {
        let missing: Vec<&Vec<f64>> = {
            let cache = self.lock();
            let mut seen = Vec::new();
            for p in points {
                if !cache.contains_key(&key(p)) && !seen.contains(&p) {
                    seen.push(p);
                }
            }
            seen
        };
        let costs = self.install(|| -> Vec<f64> { missing.par_iter().map(|x| self.fly(x)).collect() });
        let mut cache = self.lock();
        for (x, c) in missing.into_iter().zip(costs) {
            cache.insert(key(x), c);
        }
    }

    /// A cost flown ahead, if there is one.
    pub(crate) fn known(&self, x: &[f64]) -> Option<f64> {
        self.lock().get(&key(x)).copied()
    }

    /// Forgets the costs flown ahead.
    pub(crate) fn clear(&self) {
        self.lock().clear();
    }

    pub(crate) fn flights(&self) -> u64 {
        self.flights.load(Ordering::Relaxed)
    }

    pub(crate) fn misses(&self) -> u64 {
        self.misses.load(Ordering::Relaxed)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<Vec<u64>, f64>> {
        // A poisoned lock only means a flight panicked elsewhere; the map itself is intact.
        self.cache.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The cost of `drag` on `scenario` as it stands (run length included).
pub(crate) fn evaluate_on(scenario: &Scenario, drag: DragCoefficients) -> f64 {
    let mut s = scenario.clone();
    s.set_controller(ControllerVariant::DragAware, Some(drag));
    let report = quadzen_sim::fly(&s, |_, _| {});
    flight_cost(&s, &report)
}

fn key(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// What argmin's solver calls: the cached cost, or a flight.
pub(crate) struct CostFn<'a, O>(pub(crate) &'a FlightCost<O>);

impl<O: Objective> CostFunction for CostFn<'_, O> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        if let Some(c) = self.0.known(x) {
            return Ok(c);
        }
        self.0.misses.fetch_add(1, Ordering::Relaxed);
        let c = self.0.fly(x);
        self.0.lock().insert(key(x), c);
        Ok(c)
    }
}
