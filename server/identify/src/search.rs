//! The identification loop of P §VI: argmin's Nelder–Mead over the drag coefficients, one
//! closed-loop flight per cost, a checkpoint after every iteration.
//!
//! The loop drives argmin's `Solver` (`init`, `next_iter`) itself rather than through
//! argmin's `Executor`, so that it owns the stopping rule (coefficient changes, the paper's
//! criterion, instead of argmin's cost spread), the checkpoint file and its errors, and can
//! fly the points an iteration may need in parallel before the solver asks for them.

use argmin::core::{IterState, Problem, Solver, State};
use argmin::solver::neldermead::NelderMead;
use quadzen_sim::control::DragCoefficients;

use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::checkpoint::{self, CheckpointKey, ProblemKey, Progress};
use crate::config::IdentifyConfig;
use crate::cost::{CostFn, DragObjective, FlightCost, Objective};
use crate::error::IdentifyError;
use crate::outcome::{IdentifyOutcome, IterationRecord, StopReason};
use crate::simplex::{Simplex, Step};

type Nm = NelderMead<Vec<f64>, f64>;
type NmState = IterState<Vec<f64>, (), (), (), (), f64>;

/// The second points flown alongside the reflected one when there are spare cores, most
/// often needed first (measured on the circle and lemniscate: docs/identification.md).
const SPECULATION_ORDER: [Step; 3] = [Step::ContractInside, Step::Expand, Step::ContractOutside];

/// Identifies the coefficients `config.params` by Nelder–Mead on repeated flights of
/// `config.scenario` (P §VI). `on_iteration` sees the record of every iteration, iteration 0
/// being the evaluated first simplex (or, when resuming, the checkpoint's last record).
///
/// The result is deterministic: it depends neither on `config.parallelism` nor on whether the
/// run was stopped and resumed from its checkpoint.
pub fn identify(
    config: &IdentifyConfig,
    on_iteration: impl FnMut(&IterationRecord),
) -> Result<IdentifyOutcome, IdentifyError> {
    search(config, on_iteration).map(|(outcome, _)| outcome)
}

/// [`identify`], also returning how many costs the solver asked for that had not been flown
/// ahead (0 when the predictions of [`fly_ahead`] hold).
fn search(
    config: &IdentifyConfig,
    on_iteration: impl FnMut(&IterationRecord),
) -> Result<(IdentifyOutcome, u64), IdentifyError> {
    config.validate()?;
    let objective =
        DragObjective { scenario: config.flight_scenario()?, params: config.params.clone(), base: config.start };
    let cost = FlightCost::new(objective, thread_pool(config.parallelism)?);
    let key = ProblemKey::new(config)?;
    let start = cost.objective().vector(&config.start);
    let settings = Settings {
        start: &start,
        steps: &config.steps,
        tol: config.tol,
        max_iter: config.max_iter,
        checkpoint: config.checkpoint.as_deref(),
    };
    let found = nelder_mead(&cost, &key, &settings, on_iteration)?;
    let outcome = IdentifyOutcome {
        coefficients: cost.point(&found.best),
        cost: found.cost,
        start: config.start,
        start_cost: found.start_cost,
        iterations: found.iterations,
        stop: found.stop,
        flights: found.flights,
        resumed_from: found.resumed_from,
        history: found.history,
    };
    Ok((outcome, cost.misses()))
}

/// A rayon pool of `n` threads; `None` (rayon's global pool, one thread per core) for 0.
pub(crate) fn thread_pool(n: usize) -> Result<Option<rayon::ThreadPool>, IdentifyError> {
    match n {
        0 => Ok(None),
        n => rayon::ThreadPoolBuilder::new().num_threads(n).build().map(Some).map_err(|e| {
            IdentifyError::setting("parallelism", n, format!("a number of threads this machine can start ({e})"))
        }),
    }
}

/// How a search starts and stops.
pub(crate) struct Settings<'a> {
    /// The starting point.
    pub(crate) start: &'a [f64],
    /// First simplex: the start, and the start moved by `steps[i]` along coordinate i.
    pub(crate) steps: &'a [f64],
    /// Converged when the best vertex moves by less than this in every coordinate and every
    /// vertex lies within it of the best.
    pub(crate) tol: f64,
    /// Iterations in all, resumed ones included.
    pub(crate) max_iter: u64,
    /// Where the search is saved after every iteration and resumed from.
    pub(crate) checkpoint: Option<&'a Path>,
}

/// What a search found.
pub(crate) struct Found<P> {
    /// The best vertex.
    pub(crate) best: Vec<f64>,
    /// Its cost.
    pub(crate) cost: f64,
    /// The cost of the start.
    pub(crate) start_cost: f64,
    pub(crate) iterations: u64,
    pub(crate) stop: StopReason,
    pub(crate) flights: u64,
    pub(crate) resumed_from: Option<u64>,
    pub(crate) history: Vec<IterationRecord<P>>,
}

/// argmin's Nelder–Mead on `cost` from `settings.start`, with the points of every iteration
/// flown ahead in parallel and a checkpoint (described by `key`) after every iteration. Both
/// `identify` and `tune` run it; the result does not depend on the pool's width nor on
/// resuming.
pub(crate) fn nelder_mead<O, K>(
    cost: &FlightCost<O>,
    key: &K,
    settings: &Settings<'_>,
    mut on_iteration: impl FnMut(&IterationRecord<O::Point>),
) -> Result<Found<O::Point>, IdentifyError>
where
    O: Objective,
    O::Point: Serialize + DeserializeOwned,
    K: CheckpointKey,
{
    let mut problem = Problem::new(CostFn(cost));
    let resumed = match settings.checkpoint {
        Some(path) => checkpoint::load::<K, O::Point>(path, key)?,
        None => None,
    };
    let resumed_from = resumed.as_ref().map(|(p, _)| p.iteration());
    let flights_before = resumed.as_ref().and_then(|(p, _)| p.history.last()).map_or(0, |r| r.flights);
    let flights = || flights_before + cost.flights();

    let (mut nm, mut progress) = match resumed {
        Some((progress, nm)) => {
            if let Some(last) = progress.history.last() {
                on_iteration(last);
            }
            (nm, progress)
        }
        None => {
            let start = settings.start.to_vec();
            let mut vertices = vec![start.clone()];
            for (i, step) in settings.steps.iter().enumerate() {
                let mut v = start.clone();
                v[i] += step;
                vertices.push(v);
            }
            cost.prefetch(&vertices);
            let start_cost = cost.known(&start).unwrap_or_else(|| cost.fly(&start));
            let mut nm: Nm = NelderMead::new(vertices).with_sd_tolerance(0.0)?;
            nm.init(&mut problem, NmState::new())?;
            let simplex = view(&nm)?;
            let record = record(cost, &simplex, 0, "initial simplex", None, flights());
            on_iteration(&record);
            let progress = Progress { start_cost, history: vec![record] };
            if let Some(path) = settings.checkpoint {
                checkpoint::save(path, key, &progress, &nm)?;
            }
            (nm, progress)
        }
    };

    let stop = loop {
        let last = progress.history.last().ok_or_else(|| IdentifyError::Internal("no iteration record".into()))?;
        if last.converged(settings.tol) {
            break StopReason::Converged;
        }
        if last.iteration >= settings.max_iter {
            break StopReason::MaxIterations;
        }
        let before = view(&nm)?;
        fly_ahead(cost, &before);
        let (_, kv) = nm.next_iter(&mut problem, NmState::new())?;
        cost.clear();
        let after = view(&nm)?;
        let change = before.best().0.iter().zip(&after.best().0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let action = kv.and_then(|kv| kv.get("action").and_then(|a| a.get_string())).unwrap_or_default();
        let record = record(cost, &after, last.iteration + 1, &action, Some(change), flights());
        on_iteration(&record);
        progress.history.push(record);
        if let Some(path) = settings.checkpoint {
            checkpoint::save(path, key, &progress, &nm)?;
        }
    };

    let simplex = view(&nm)?;
    let (best, best_cost) = simplex.best();
    Ok(Found {
        best: best.clone(),
        cost: *best_cost,
        start_cost: progress.start_cost,
        iterations: progress.iteration(),
        stop,
        flights: flights(),
        resumed_from,
        history: progress.history,
    })
}

/// The cost `config` assigns to `drag`: one flight of the identification's length.
pub fn evaluate(config: &IdentifyConfig, drag: DragCoefficients) -> Result<f64, IdentifyError> {
    config.validate()?;
    Ok(crate::cost::evaluate_on(&config.flight_scenario()?, drag))
}

/// Flies, as far as spare cores allow, every point the next iteration will ask for: the
/// reflected point with speculative second points beside it, then the second point the
/// reflected cost calls for, then the shrunk vertices if the contraction fails.
fn fly_ahead<O: Objective>(cost: &FlightCost<O>, simplex: &Simplex) {
    let width = cost.width();
    let c = simplex.candidates();
    let mut first = vec![c.reflected.clone()];
    first.extend(SPECULATION_ORDER.iter().take(width.saturating_sub(1)).map(|s| c.get(*s).clone()));
    cost.prefetch(&first);
    let Some(fr) = cost.known(&c.reflected) else { return };
    let Some(step) = simplex.second_step(fr) else { return };
    let second = c.get(step);
    cost.prefetch(std::slice::from_ref(second));
    let Some(fc) = cost.known(second) else { return };
    if simplex.shrinks(step, fr, fc) {
        cost.prefetch(&simplex.shrunk());
    }
}

fn view(nm: &Nm) -> Result<Simplex, IdentifyError> {
    Simplex::of(nm).map_err(|e| IdentifyError::Internal(format!("reading the simplex: {e}")))
}

fn record<O: Objective>(
    cost: &FlightCost<O>,
    simplex: &Simplex,
    iteration: u64,
    action: &str,
    best_change: Option<f64>,
    flights: u64,
) -> IterationRecord<O::Point> {
    let (best, best_cost) = simplex.best();
    IterationRecord {
        iteration,
        action: action.to_string(),
        best: cost.point(best),
        best_cost: *best_cost,
        best_change,
        spread: simplex.spread(),
        flights,
    }
}

#[cfg(test)]
mod tests {
    use quadzen_sim::scenario::Scenario;

    use super::*;

    const CIRCLE: &str = include_str!("../../../scenarios/circle.toml");

    #[test]
    fn with_spare_cores_every_cost_the_solver_asks_for_was_flown_ahead() {
        let scenario = Scenario::from_toml(CIRCLE, "circle.toml").expect("scenario");
        let mut config = IdentifyConfig::new(scenario);
        config.loops = 1.0;
        config.max_iter = 30;
        config.parallelism = 2;
        let (outcome, misses) = search(&config, |_| {}).expect("identification");
        assert!(outcome.iterations > 10);
        assert_eq!(misses, 0);
    }
}
