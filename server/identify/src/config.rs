//! What an identification flies and when it stops.

use std::path::PathBuf;

use quadzen_sim::scenario::EpisodeSpec;
use quadzen_sim::{control::DragCoefficients, scenario::Scenario, scenario::ScenarioError};

use crate::coefficient::Coefficient;
use crate::error::IdentifyError;

/// Everything [`identify`](crate::identify) needs. Build it with [`IdentifyConfig::new`] and
/// change the fields; [`identify`](crate::identify) validates them.
#[derive(Debug, Clone)]
pub struct IdentifyConfig {
    /// The scenario flown for every cost evaluation: its plant, controller gains and rate,
    /// trajectory, heading and seed. Its `[episode]` length and its controller's drag coefficients
    /// are replaced (by `loops`, `warmup_loops` and the search's coefficients).
    pub scenario: Scenario,
    /// The coefficients the search varies, in this order. The paper: d_x and d_y.
    pub params: Vec<Coefficient>,
    /// The starting point. Coefficients not in `params` stay at these values throughout
    /// (the paper holds d_z = k_h = 0). Default all zero.
    pub start: DragCoefficients,
    /// First simplex: the start, and the start moved by `steps[i]` along `params[i]`, one
    /// entry per parameter. Default [`Coefficient::default_step`].
    pub steps: Vec<f64>,
    /// Measured loops of the trajectory per flight. The paper: 2.
    pub loops: f64,
    /// Loops flown before the measurement starts, so that the start-up transient does not
    /// count. Default 1.
    pub warmup_loops: f64,
    /// Converged when, in one iteration, the best vertex moves by less than this in every
    /// coefficient and every vertex lies within it of the best (1/s for d, 1/m for k_h).
    /// Default 1e-3; 0 runs to `max_iter`.
    pub tol: f64,
    /// Stop after this many Nelder–Mead iterations in all (a resumed run counts the ones
    /// before). Default 200; the paper converged in about 70.
    pub max_iter: u64,
    /// Save the search here after every iteration, and continue from it if it exists.
    pub checkpoint: Option<PathBuf>,
    /// Flights at once; 0 uses every core. The result does not depend on it.
    pub parallelism: usize,
}

impl IdentifyConfig {
    /// The paper's set-up on `scenario`: (d_x, d_y) from zero, two loops per flight after one
    /// warm-up loop.
    pub fn new(scenario: Scenario) -> Self {
        let params = vec![Coefficient::Dx, Coefficient::Dy];
        Self {
            scenario,
            steps: params.iter().map(|c| c.default_step()).collect(),
            params,
            start: DragCoefficients::NONE,
            loops: 2.0,
            warmup_loops: 1.0,
            tol: 1e-3,
            max_iter: 200,
            checkpoint: None,
            parallelism: 0,
        }
    }

    /// Sets the parameters and resets `steps` to their defaults.
    pub fn with_params(mut self, params: Vec<Coefficient>) -> Self {
        self.steps = params.iter().map(|c| c.default_step()).collect();
        self.params = params;
        self
    }

    /// Sets the starting point from a list: one value per parameter (in `params` order, the
    /// others unchanged), or all four as dx,dy,dz,kh.
    pub fn set_start(&mut self, values: &[f64]) -> Result<(), IdentifyError> {
        check_finite("start", values)?;
        if values.len() == 4 {
            for (c, x) in Coefficient::ALL.into_iter().zip(values) {
                c.set(&mut self.start, *x);
            }
        } else if values.len() == self.params.len() {
            for (c, x) in self.params.iter().zip(values) {
                c.set(&mut self.start, *x);
            }
        } else {
            return Err(IdentifyError::setting(
                "start",
                list(values),
                format!(
                    "{} value(s), one per parameter ({}), or four (dx,dy,dz,kh)",
                    self.params.len(),
                    crate::coefficient::list_names(&self.params)
                ),
            ));
        }
        Ok(())
    }

    /// Sets the first simplex steps: one value per parameter, or a single value for all.
    pub fn set_steps(&mut self, values: &[f64]) -> Result<(), IdentifyError> {
        check_finite("step", values)?;
        self.steps = match values.len() {
            1 => vec![values[0]; self.params.len()],
            n if n == self.params.len() => values.to_vec(),
            _ => {
                return Err(IdentifyError::setting(
                    "step",
                    list(values),
                    format!("one value, or one per parameter ({})", crate::coefficient::list_names(&self.params)),
                ));
            }
        };
        Ok(())
    }

    /// Checks every field; [`identify`](crate::identify) calls it first.
    pub fn validate(&self) -> Result<(), IdentifyError> {
        if self.params.is_empty() {
            return Err(IdentifyError::setting("params", "(none)", "at least one of dx, dy, dz, kh"));
        }
        for (i, c) in self.params.iter().enumerate() {
            if self.params[..i].contains(c) {
                return Err(IdentifyError::DuplicateParameter { name: c.name() });
            }
        }
        if !self.start.is_finite() {
            return Err(IdentifyError::setting("start", format!("{:?}", self.start), "finite numbers"));
        }
        if self.steps.len() != self.params.len() || self.steps.iter().any(|s| !s.is_finite() || *s == 0.0) {
            return Err(IdentifyError::setting(
                "step",
                list(&self.steps),
                format!("one finite, non-zero step per parameter ({})", self.params.len()),
            ));
        }
        if !self.tol.is_finite() || self.tol < 0.0 {
            return Err(IdentifyError::BadTolerance(self.tol));
        }
        if !self.loops.is_finite() || self.loops <= 0.0 {
            return Err(IdentifyError::setting("loops", self.loops, "a number of loops > 0"));
        }
        if !self.warmup_loops.is_finite() || self.warmup_loops < 0.0 {
            return Err(IdentifyError::setting("warmup_loops", self.warmup_loops, "a number of loops >= 0"));
        }
        if self.scenario.reference().period().is_none() {
            return Err(IdentifyError::NotPeriodic { scenario: self.scenario.name().to_string() });
        }
        Ok(())
    }

    /// The scenario as every cost evaluation flies it: `warmup_loops` unmeasured loops, then
    /// `loops` measured ones, within the ranges of a scenario's `episode.warmup_loops` and
    /// `episode.loops`.
    pub fn flight_scenario(&self) -> Result<Scenario, IdentifyError> {
        if self.scenario.reference().period().is_none() {
            return Err(IdentifyError::NotPeriodic { scenario: self.scenario.name().to_string() });
        }
        let mut s = self.scenario.clone();
        let run =
            EpisodeSpec { loops: Some(self.loops), warmup_loops: Some(self.warmup_loops), ..EpisodeSpec::default() };
        s.set_episode(run).map_err(|e| match e {
            ScenarioError::Invalid { key, value, allowed, .. } => {
                let what = if key == "episode.warmup_loops" { "warmup_loops" } else { "loops" };
                IdentifyError::BadSetting { what, value, allowed }
            }
            other => IdentifyError::Internal(other.to_string()),
        })?;
        Ok(s)
    }
}

fn check_finite(what: &'static str, values: &[f64]) -> Result<(), IdentifyError> {
    if values.is_empty() || values.iter().any(|x| !x.is_finite()) {
        return Err(IdentifyError::setting(what, list(values), "comma-separated finite numbers"));
    }
    Ok(())
}

fn list(values: &[f64]) -> String {
    values.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",")
}
