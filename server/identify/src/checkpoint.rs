//! Stopping and resuming (P §VI: "our implementation allows stopping and restarting the
//! optimization at any time, which allows changing the battery").
//!
//! A checkpoint is a JSON file holding argmin's Nelder–Mead solver as it stands after an
//! iteration (every vertex and its cost), the records so far, and a description of the problem
//! (scenario, parameters, start, steps, loops) so that it is never resumed on another one.
//! It is written to a temporary file beside the target and renamed over it, so a process
//! stopped mid-write leaves the previous checkpoint intact.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use argmin::solver::neldermead::NelderMead;
use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::ControllerVariant;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::coefficient::{Coefficient, list_names};
use crate::config::IdentifyConfig;
use crate::error::IdentifyError;
use crate::outcome::IterationRecord;
use crate::simplex::Simplex;

const FORMAT: &str = "quadzen-identify-checkpoint";
const VERSION: u32 = 1;

/// What a checkpoint is for: the description of one search, so that it is never resumed on
/// another. Identification's is [`ProblemKey`]; tuning has its own.
pub(crate) trait CheckpointKey: Serialize + DeserializeOwned + PartialEq {
    /// The `format` field of its files.
    const FORMAT: &'static str;
    /// The first difference from `saved` (the checkpoint's), in words.
    fn difference(&self, saved: &Self) -> Option<String>;
    /// The number of coordinates of the search.
    fn dimensions(&self) -> usize;
}

/// What makes two runs the same search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ProblemKey {
    scenario_name: String,
    /// The scenario file with the fields the search overrides (run length, controller
    /// coefficients and variant) normalised.
    scenario: serde_json::Value,
    params: Vec<Coefficient>,
    start: DragCoefficients,
    steps: Vec<f64>,
    loops: f64,
    warmup_loops: f64,
}

impl ProblemKey {
    pub(crate) fn new(config: &IdentifyConfig) -> Result<Self, IdentifyError> {
        let mut file = config.scenario.file().clone();
        file.episode = Default::default();
        file.controller.variant = ControllerVariant::DragAware;
        file.controller.drag = DragCoefficients::NONE;
        let scenario = serde_json::to_value(&file)
            .map_err(|e| IdentifyError::Internal(format!("describing the scenario for the checkpoint: {e}")))?;
        Ok(Self {
            scenario_name: config.scenario.name().to_string(),
            scenario,
            params: config.params.clone(),
            start: config.start,
            steps: config.steps.clone(),
            loops: config.loops,
            warmup_loops: config.warmup_loops,
        })
    }
}

impl CheckpointKey for ProblemKey {
    const FORMAT: &'static str = FORMAT;

    fn dimensions(&self) -> usize {
        self.params.len()
    }

    fn difference(&self, saved: &Self) -> Option<String> {
        let d = |d: &DragCoefficients| format!("dx {}, dy {}, dz {}, kh {}", d.dx, d.dy, d.dz, d.kh);
        let l = |v: &[f64]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",");
        if self.scenario_name != saved.scenario_name {
            Some(format!("it is for scenario `{}`, this run flies `{}`", saved.scenario_name, self.scenario_name))
        } else if self.scenario != saved.scenario {
            Some(format!(
                "scenario `{}` differs from the one it was written for (plant, vehicle, gains, trajectory, heading or \
                 seed)",
                self.scenario_name
            ))
        } else if self.params != saved.params {
            Some(format!("it identifies {}, this run asks for {}", list_names(&saved.params), list_names(&self.params)))
        } else if self.start != saved.start {
            Some(format!("it started from {}, this run from {}", d(&saved.start), d(&self.start)))
        } else if self.steps != saved.steps {
            Some(format!("its first simplex steps were {}, this run's are {}", l(&saved.steps), l(&self.steps)))
        } else if self.loops != saved.loops || self.warmup_loops != saved.warmup_loops {
            Some(format!(
                "it flew {} loop(s) after {} warm-up loop(s), this run {} after {}",
                saved.loops, saved.warmup_loops, self.loops, self.warmup_loops
            ))
        } else {
            None
        }
    }
}

/// Counters and records carried across runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Progress<P> {
    /// E_a of the starting point.
    pub(crate) start_cost: f64,
    /// One record per iteration, from 0.
    pub(crate) history: Vec<IterationRecord<P>>,
}

impl<P> Progress<P> {
    pub(crate) fn iteration(&self) -> u64 {
        self.history.last().map_or(0, |r| r.iteration)
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File<K, P> {
    format: String,
    version: u32,
    problem: K,
    progress: Progress<P>,
    solver: NelderMead<Vec<f64>, f64>,
}

#[derive(Serialize)]
struct FileRef<'a, K, P> {
    format: &'static str,
    version: u32,
    problem: &'a K,
    progress: &'a Progress<P>,
    solver: &'a NelderMead<Vec<f64>, f64>,
}

/// Writes the checkpoint atomically: a temporary file in the same folder, renamed over
/// `path`.
pub(crate) fn save<K: CheckpointKey, P: Serialize>(
    path: &Path,
    problem: &K,
    progress: &Progress<P>,
    solver: &NelderMead<Vec<f64>, f64>,
) -> Result<(), IdentifyError> {
    let werr = |source| IdentifyError::CheckpointWrite { path: path.to_path_buf(), source };
    let text = serde_json::to_string(&FileRef { format: K::FORMAT, version: VERSION, problem, progress, solver })
        .map_err(|e| werr(std::io::Error::other(e)))?;
    let tmp = temp_path(path);
    let write = || -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.write_all(b"\n")?;
        // No fsync: the rename alone keeps the file whole when the process is stopped at any
        // point (the interruption this is for). Syncing would add ~10 ms per iteration here.
        drop(f);
        fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = fs::remove_file(&tmp);
        werr(e)
    })
}

/// What a checkpoint restores: the records so far and the solver.
pub(crate) type Saved<P> = (Progress<P>, NelderMead<Vec<f64>, f64>);

/// Reads a checkpoint and checks that it belongs to `problem`. `Ok(None)` when there is no
/// file yet.
pub(crate) fn load<K: CheckpointKey, P: DeserializeOwned>(
    path: &Path,
    problem: &K,
) -> Result<Option<Saved<P>>, IdentifyError> {
    let text = match fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(IdentifyError::CheckpointRead { path: path.to_path_buf(), source }),
    };
    let corrupt = |reason: String| IdentifyError::CheckpointCorrupt { path: path.to_path_buf(), reason };
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| corrupt(format!("not JSON ({e})")))?;
    match value.get("format").and_then(|f| f.as_str()) {
        Some(f) if f == K::FORMAT => {}
        _ => return Err(corrupt(format!("no `\"format\": \"{}\"` field", K::FORMAT))),
    }
    match value.get("version").and_then(|v| v.as_u64()) {
        Some(v) if v == u64::from(VERSION) => {}
        v => return Err(corrupt(format!("format version {v:?}, this program reads version {VERSION}"))),
    }
    let file: File<K, P> = serde_json::from_value(value).map_err(|e| corrupt(e.to_string()))?;
    if let Some(what) = problem.difference(&file.problem) {
        return Err(IdentifyError::CheckpointMismatch { path: path.to_path_buf(), what });
    }
    let simplex = Simplex::of(&file.solver).map_err(|e| corrupt(format!("solver: {e}")))?;
    let n = problem.dimensions();
    if simplex.vertices.len() != n + 1
        || simplex.vertices.iter().any(|(x, c)| x.len() != n || x.iter().any(|v| !v.is_finite()) || !c.is_finite())
    {
        return Err(corrupt(format!("the simplex is not {} finite vertices of {n} coefficients with costs", n + 1)));
    }
    let h = &file.progress.history;
    if h.is_empty()
        || h.iter().enumerate().any(|(i, r)| r.iteration != i as u64)
        || !file.progress.start_cost.is_finite()
    {
        return Err(corrupt("the iteration records are not numbered 0, 1, 2, ...".into()));
    }
    Ok(Some((file.progress, file.solver)))
}

fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "checkpoint".into());
    name.push(format!(".tmp{}", std::process::id()));
    path.with_file_name(name)
}
