//! Tuning the flatness controller's gains on training flights: the same Nelder–Mead search,
//! flight-ahead cache and checkpoint as identification (`search::nelder_mead`), over a
//! distribution of episodes instead of one periodic flight (docs/tuning.md).
//!
//! - The cost of a gain set is the mean, over every training scenario and seed, of one
//!   episode's cost: E_a, P (39), measured as `quadzen.compare` measures it (|E_p| after every
//!   control step past the warm-up), or, for a crash, a penalty above any flown error
//!   ([`flight_cost`](crate::flight_cost)); plus `effort_weight` times the episode's RMS
//!   body-rate command.
//! - An episode of scenario S and seed s is exactly the env's `reset(seed = s)` episode of S
//!   flown with zero residual, so the cost is that of the flights `quadzen.compare` scores.
//! - Held-out inputs (seeds from [`FIRST_HELD_OUT_SEED`], the scenarios of
//!   [`held_out_scenario`]) are refused: they are the test set.
//! - The searched coordinates are the gains divided by their first steps, so that one unit is
//!   one first step in every gain and the tolerance means the same for all.

use std::path::PathBuf;
use std::sync::Arc;

use quadzen_sim::control::Gains;
use quadzen_sim::env::TrackEnv;
use quadzen_sim::scenario::{EpisodeSpec, Scenario, ScenarioError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::checkpoint::CheckpointKey;
use crate::cost::{FlightCost, Objective, crash_cost};
use crate::error::IdentifyError;
use crate::gain::{Gain, list_names};
use crate::outcome::{IterationRecord, StopReason};
use crate::search::{Settings, nelder_mead, thread_pool};

/// Seeds from here on are the evaluation seeds of docs/results.md.
pub const FIRST_HELD_OUT_SEED: u64 = 1000;

/// Why a scenario name is held out of tuning, if it is: `circle_gusts` and `lemniscate_gusts`
/// (docs/results.md's test paths) and every `paper_*` scenario (the paper's own flights).
pub fn held_out_scenario(name: &str) -> Option<&'static str> {
    match name {
        "circle_gusts" | "lemniscate_gusts" => Some("a held-out test path of docs/results.md"),
        n if n.starts_with("paper_") => Some("the paper's own flight, a held-out test set"),
        _ => None,
    }
}

/// Everything [`tune`] needs. Build it with [`TuneConfig::new`] and change the fields.
#[derive(Debug, Clone)]
pub struct TuneConfig {
    /// The training scenarios, each flown over every seed.
    pub scenarios: Vec<Scenario>,
    /// Training seeds (the env's reset seeds), all below [`FIRST_HELD_OUT_SEED`].
    pub seeds: Vec<u64>,
    /// The gains the search varies, in this order.
    pub params: Vec<Gain>,
    /// The starting gains; those not in `params` stay at these values.
    pub start: Gains,
    /// First simplex steps, one per parameter, in the gain's unit. Default
    /// [`Gain::default_step`] of the start.
    pub steps: Vec<f64>,
    /// Weight of the RMS body-rate command |w_des| (rad/s) in the cost (m per rad/s). 0 (the
    /// default) scores tracking alone.
    pub effort_weight: f64,
    /// Replaces every scenario's measured time, s (its warm-up stays); `None` keeps them.
    pub duration: Option<f64>,
    /// Converged when the best vertex moves by less than this, in units of the first steps,
    /// in one iteration and every vertex lies within it of the best. 0 runs to `max_iter`.
    pub tol: f64,
    /// Nelder–Mead iterations in all (resumed ones included).
    pub max_iter: u64,
    /// Save the search here after every iteration, and continue from it if it exists.
    pub checkpoint: Option<PathBuf>,
    /// Flights at once; 0 uses every core. The result does not depend on it.
    pub parallelism: usize,
}

impl TuneConfig {
    /// Tunes [`Gain::DEFAULT`] on `scenarios` over `seeds`, from the first scenario's gains.
    pub fn new(scenarios: Vec<Scenario>, seeds: Vec<u64>) -> Self {
        let start = scenarios.first().map_or_else(Gains::default, |s| s.file().controller.gains);
        let params = Gain::DEFAULT.to_vec();
        Self {
            steps: params.iter().map(|g| g.default_step(g.get(&start))).collect(),
            params,
            start,
            scenarios,
            seeds,
            effort_weight: 0.0,
            duration: None,
            tol: 0.01,
            max_iter: 100,
            checkpoint: None,
            parallelism: 0,
        }
    }

    /// Sets the parameters and resets `steps` to their defaults.
    pub fn with_params(mut self, params: Vec<Gain>) -> Self {
        self.steps = params.iter().map(|g| g.default_step(g.get(&self.start))).collect();
        self.params = params;
        self
    }

    /// Sets the start and resets `steps` to their defaults from it.
    pub fn with_start(mut self, start: Gains) -> Self {
        self.start = start;
        self.steps = self.params.iter().map(|g| g.default_step(g.get(&start))).collect();
        self
    }

    /// Checks every field, held-out inputs first; [`tune`] calls it.
    pub fn validate(&self) -> Result<(), IdentifyError> {
        for s in &self.scenarios {
            if let Some(why) = held_out_scenario(s.name()) {
                return Err(IdentifyError::HeldOut { what: format!("scenario `{}` ({why})", s.name()) });
            }
        }
        if let Some(s) = self.seeds.iter().find(|s| **s >= FIRST_HELD_OUT_SEED) {
            return Err(IdentifyError::HeldOut {
                what: format!("seed {s} (seeds from {FIRST_HELD_OUT_SEED} on are the evaluation seeds)"),
            });
        }
        if self.scenarios.is_empty() {
            return Err(IdentifyError::setting("scenario", "(none)", "at least one training scenario"));
        }
        if self.seeds.is_empty() {
            return Err(IdentifyError::setting("seeds", "(none)", "at least one seed, e.g. 0-15"));
        }
        if self.params.is_empty() {
            return Err(IdentifyError::setting(
                "params",
                "(none)",
                format!("at least one of {}", list_names(&Gain::ALL)),
            ));
        }
        for (i, g) in self.params.iter().enumerate() {
            if self.params[..i].contains(g) {
                return Err(IdentifyError::DuplicateParameter { name: g.name() });
            }
        }
        if self.steps.len() != self.params.len() || self.steps.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return Err(IdentifyError::setting(
                "step",
                self.steps.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(","),
                format!("one finite step > 0 per gain ({})", self.params.len()),
            ));
        }
        if !self.effort_weight.is_finite() || self.effort_weight < 0.0 {
            return Err(IdentifyError::setting(
                "effort_weight",
                self.effort_weight,
                "a finite number >= 0 (m per rad/s)",
            ));
        }
        if !self.tol.is_finite() || self.tol < 0.0 {
            return Err(IdentifyError::setting("tol", self.tol, "a finite number >= 0 (in units of the first steps)"));
        }
        self.episode_scenarios()?;
        Ok(())
    }

    /// The scenarios as the cost flies them (with `duration` applied).
    fn episode_scenarios(&self) -> Result<Vec<Scenario>, IdentifyError> {
        let Some(duration) = self.duration else { return Ok(self.scenarios.clone()) };
        self.scenarios
            .iter()
            .map(|s| {
                let mut s = s.clone();
                let warmup = Some(s.warmup());
                s.set_episode(EpisodeSpec { duration: Some(duration), warmup, ..EpisodeSpec::default() }).map_err(
                    |e| match e {
                        ScenarioError::Invalid { value, allowed, .. } => {
                            IdentifyError::BadSetting { what: "duration", value, allowed }
                        }
                        other => IdentifyError::Internal(other.to_string()),
                    },
                )?;
                Ok(s)
            })
            .collect()
    }
}

/// What a gain set did on the training episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The tuning cost: mean episode cost plus the effort term, m.
    pub cost: f64,
    /// Mean E_a over the episodes that did not crash, m (NaN if all crashed).
    pub e_a: f64,
    /// Episodes that crashed.
    pub crashes: usize,
    /// Episodes flown.
    pub episodes: usize,
    /// Mean over the episodes of the RMS body-rate command |w_des|, rad/s.
    pub effort_rates: f64,
}

/// One episode's numbers.
struct Episode {
    cost: f64,
    e_a: Option<f64>,
    effort_rates: f64,
}

/// The env's episode `seed` of `scenario`, flown with zero residual (the baseline), scored as
/// `quadzen.compare` scores it.
fn fly_episode(scenario: &Arc<Scenario>, seed: u64) -> Episode {
    let mut env = TrackEnv::new(Arc::clone(scenario), seed);
    let mut obs = vec![0.0f32; env.observation_len()];
    env.reset(Some(seed), &mut obs);
    let warmup = scenario.warmup_steps();
    let (mut e2, mut measured, mut w2, mut steps, mut crashed) = (0.0, 0usize, 0.0, 0usize, false);
    for k in 0..scenario.total_steps() {
        let r = env.step(&[0.0; 4], &mut obs);
        steps += 1;
        let [_, wx, wy, wz] = r.info.command.map(f64::from);
        w2 += wx * wx + wy * wy + wz * wz;
        if k >= warmup {
            e2 += f64::from(r.info.e_p).powi(2);
            measured += 1;
        }
        if r.terminated {
            crashed = true;
            break;
        }
    }
    let effort_rates = (w2 / steps.max(1) as f64).sqrt();
    let e_a = (!crashed && measured > 0).then(|| (e2 / measured as f64).sqrt()).filter(|e| e.is_finite());
    let cost = e_a.unwrap_or_else(|| crash_cost(scenario, steps));
    Episode { cost, e_a, effort_rates }
}

/// Flies every (scenario, seed) episode with `gains`, in parallel on the current rayon pool.
fn evaluate_on(scenarios: &[Scenario], seeds: &[u64], gains: &Gains, effort_weight: f64) -> Evaluation {
    let with_gains: Vec<Option<Arc<Scenario>>> = scenarios
        .iter()
        .map(|s| {
            let mut file = s.file().clone();
            file.controller.gains = *gains;
            Scenario::from_file(file, s.name()).ok().map(Arc::new)
        })
        .collect();
    let jobs: Vec<(usize, u64)> = (0..scenarios.len()).flat_map(|i| seeds.iter().map(move |s| (i, *s))).collect();
    let episodes: Vec<Episode> = jobs
        .par_iter()
        .map(|(i, seed)| match &with_gains[*i] {
            Some(s) => fly_episode(s, *seed),
            // Gains the scenario refuses (beyond their bounds) fly nothing: the worst cost.
            None => Episode { cost: crash_cost(&scenarios[*i], 0), e_a: None, effort_rates: 0.0 },
        })
        .collect();
    let n = episodes.len().max(1) as f64;
    let flown: Vec<f64> = episodes.iter().filter_map(|e| e.e_a).collect();
    let effort_rates = episodes.iter().map(|e| e.effort_rates).sum::<f64>() / n;
    Evaluation {
        cost: episodes.iter().map(|e| e.cost).sum::<f64>() / n + effort_weight * effort_rates,
        e_a: if flown.is_empty() { f64::NAN } else { flown.iter().sum::<f64>() / flown.len() as f64 },
        crashes: episodes.len() - flown.len(),
        episodes: episodes.len(),
        effort_rates,
    }
}

/// [`TuneConfig`]'s gains on its training episodes (held-out inputs refused).
pub fn evaluate_gains(config: &TuneConfig, gains: &Gains) -> Result<Evaluation, IdentifyError> {
    config.validate()?;
    let scenarios = config.episode_scenarios()?;
    let pool = thread_pool(config.parallelism)?;
    let run = || evaluate_on(&scenarios, &config.seeds, gains, config.effort_weight);
    Ok(match pool {
        Some(p) => p.install(run),
        None => run(),
    })
}

/// The tuning's objective over scaled coordinates x_i = gain_i / step_i.
struct TuneObjective {
    scenarios: Vec<Scenario>,
    seeds: Vec<u64>,
    params: Vec<Gain>,
    scales: Vec<f64>,
    base: Gains,
    effort_weight: f64,
}

impl Objective for TuneObjective {
    type Point = Gains;

    fn point(&self, x: &[f64]) -> Gains {
        let mut g = self.base;
        for ((gain, scale), v) in self.params.iter().zip(&self.scales).zip(x) {
            // Gains are >= 0; the search may step below, where the gain is 0.
            gain.set(&mut g, (v * scale).max(0.0));
        }
        g
    }

    fn cost(&self, x: &[f64]) -> f64 {
        evaluate_on(&self.scenarios, &self.seeds, &self.point(x), self.effort_weight).cost
    }

    fn flights_per_cost(&self) -> u64 {
        (self.scenarios.len() * self.seeds.len()) as u64
    }
}

/// What makes two tunings the same search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TuneKey {
    /// Each scenario's name and file (with the gains normalised: the search sets them).
    scenarios: Vec<(String, serde_json::Value)>,
    seeds: Vec<u64>,
    params: Vec<Gain>,
    start: Gains,
    steps: Vec<f64>,
    effort_weight: f64,
    duration: Option<f64>,
}

impl TuneKey {
    fn new(config: &TuneConfig) -> Result<Self, IdentifyError> {
        let scenarios = config
            .scenarios
            .iter()
            .map(|s| {
                let mut file = s.file().clone();
                file.controller.gains = Gains::default();
                serde_json::to_value(&file)
                    .map(|v| (s.name().to_string(), v))
                    .map_err(|e| IdentifyError::Internal(format!("describing the scenario for the checkpoint: {e}")))
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            scenarios,
            seeds: config.seeds.clone(),
            params: config.params.clone(),
            start: config.start,
            steps: config.steps.clone(),
            effort_weight: config.effort_weight,
            duration: config.duration,
        })
    }
}

impl CheckpointKey for TuneKey {
    const FORMAT: &'static str = "quadzen-tune-checkpoint";

    fn dimensions(&self) -> usize {
        self.params.len()
    }

    fn difference(&self, saved: &Self) -> Option<String> {
        let names = |k: &Self| k.scenarios.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(",");
        if names(self) != names(saved) {
            Some(format!("it tunes on scenarios {}, this run on {}", names(saved), names(self)))
        } else if self.scenarios != saved.scenarios {
            Some(format!("scenario(s) {} differ from the ones it was written for", names(self)))
        } else if self.seeds != saved.seeds {
            let r = |s: &[u64]| format!("{}-{}", s.first().unwrap_or(&0), s.last().unwrap_or(&0));
            Some(format!("it flies seeds {}, this run {}", r(&saved.seeds), r(&self.seeds)))
        } else if self.params != saved.params {
            Some(format!("it tunes {}, this run {}", list_names(&saved.params), list_names(&self.params)))
        } else if self.start != saved.start || self.steps != saved.steps {
            Some("its start gains or first steps differ from this run's".into())
        } else if self.effort_weight != saved.effort_weight || self.duration != saved.duration {
            Some(format!(
                "it was for effort weight {} and duration {:?}, this run {} and {:?}",
                saved.effort_weight, saved.duration, self.effort_weight, self.duration
            ))
        } else {
            None
        }
    }
}

/// The result of [`tune`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneOutcome {
    /// The best gains found (the fixed ones included).
    pub gains: Gains,
    /// Their training episodes' numbers.
    pub evaluation: Evaluation,
    /// The starting gains.
    pub start: Gains,
    /// The starting gains' numbers on the same episodes. Its cost is never below `evaluation`'s.
    pub start_evaluation: Evaluation,
    /// Nelder–Mead iterations done in all.
    pub iterations: u64,
    /// Why it stopped.
    pub stop: StopReason,
    /// Episodes flown in all, speculative ones included.
    pub flights: u64,
    /// The iteration the run resumed from, when it continued a checkpoint.
    pub resumed_from: Option<u64>,
    /// One record per iteration, from iteration 0 (`best_cost` is the tuning cost, m).
    pub history: Vec<IterationRecord<Gains>>,
}

/// Tunes `config.params` by Nelder–Mead on the training episodes of `config`. `on_iteration`
/// sees every iteration's record. Deterministic: independent of `config.parallelism` and of
/// resuming from the checkpoint.
pub fn tune(
    config: &TuneConfig,
    on_iteration: impl FnMut(&IterationRecord<Gains>),
) -> Result<TuneOutcome, IdentifyError> {
    config.validate()?;
    let objective = TuneObjective {
        scenarios: config.episode_scenarios()?,
        seeds: config.seeds.clone(),
        params: config.params.clone(),
        scales: config.steps.clone(),
        base: config.start,
        effort_weight: config.effort_weight,
    };
    let cost = FlightCost::new(objective, thread_pool(config.parallelism)?);
    let key = TuneKey::new(config)?;
    let start: Vec<f64> = config.params.iter().zip(&config.steps).map(|(g, s)| g.get(&config.start) / s).collect();
    let unit = vec![1.0; start.len()];
    let settings = Settings {
        start: &start,
        steps: &unit,
        tol: config.tol,
        max_iter: config.max_iter,
        checkpoint: config.checkpoint.as_deref(),
    };
    let found = nelder_mead(&cost, &key, &settings, on_iteration)?;
    let gains = cost.point(&found.best);
    let o = cost.objective();
    let (evaluation, start_evaluation) = cost.install(|| {
        (
            evaluate_on(&o.scenarios, &o.seeds, &gains, o.effort_weight),
            evaluate_on(&o.scenarios, &o.seeds, &config.start, o.effort_weight),
        )
    });
    Ok(TuneOutcome {
        gains,
        evaluation,
        start: config.start,
        start_evaluation,
        iterations: found.iterations,
        stop: found.stop,
        flights: found.flights,
        resumed_from: found.resumed_from,
        history: found.history,
    })
}
