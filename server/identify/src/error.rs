//! What can go wrong before or during an identification.

use std::io;
use std::path::PathBuf;

/// An identification that could not start or could not go on.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// A parameter name other than dx, dy, dz, kh.
    #[error("unknown parameter `{name}`: expected a comma-separated list of dx, dy, dz, kh (e.g. `dx,dy`)")]
    UnknownParameter {
        /// The name as given.
        name: String,
    },
    /// A gain name that `tune` does not know.
    #[error("unknown gain `{name}`: expected a comma-separated list of {allowed}")]
    UnknownGain {
        /// The name as given.
        name: String,
        /// The names allowed.
        allowed: String,
    },
    /// A held-out scenario or seed asked for as part of a tuning objective.
    #[error(
        "{what} is held out: the comparisons of docs/results.md evaluate on it, so tuning on it would tune on the \
         test set; tune on training scenarios (e.g. train_random) and seeds below 1000"
    )]
    HeldOut {
        /// Which input, e.g. "scenario `circle_gusts`" or "seed 1003".
        what: String,
    },
    /// A parameter named twice.
    #[error("parameter `{name}` is given twice")]
    DuplicateParameter {
        /// The repeated name.
        name: &'static str,
    },
    /// A negative or non-finite convergence tolerance.
    #[error(
        "tolerance {0}: must be a finite number >= 0 (the largest change of any coefficient in one \
         iteration that counts as converged, in 1/s for d and 1/m for k_h)"
    )]
    BadTolerance(f64),
    /// Any other setting out of range.
    #[error("{what} = {value}: {allowed}")]
    BadSetting {
        /// Which setting.
        what: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The scenario's trajectory does not repeat, so it has no loops to fly.
    #[error(
        "scenario `{scenario}` has no periodic trajectory: identification flies whole loops, so it needs a \
         constant-speed circle or lemniscate"
    )]
    NotPeriodic {
        /// The scenario's name.
        scenario: String,
    },
    /// The checkpoint file exists but cannot be read.
    #[error("cannot read checkpoint {}", path.display())]
    CheckpointRead {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// The checkpoint file is not one this program wrote, or is damaged.
    #[error("checkpoint {} is not a valid identification checkpoint: {reason}", path.display())]
    CheckpointCorrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The checkpoint is from another identification (scenario, parameters, start, loops).
    #[error(
        "checkpoint {} belongs to another identification: {what}; give another --checkpoint file (or remove \
         this one) to start afresh",
        path.display()
    )]
    CheckpointMismatch {
        /// The file.
        path: PathBuf,
        /// What differs.
        what: String,
    },
    /// The checkpoint could not be saved.
    #[error("cannot write checkpoint {}", path.display())]
    CheckpointWrite {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// An error reported by argmin's Nelder–Mead.
    #[error("Nelder-Mead: {0}")]
    Solver(String),
    /// A bug: a state this crate should never reach.
    #[error("internal error (a bug in quadzen-identify): {0}")]
    Internal(String),
}

impl IdentifyError {
    pub(crate) fn setting(what: &'static str, value: impl ToString, allowed: impl Into<String>) -> Self {
        Self::BadSetting { what, value: value.to_string(), allowed: allowed.into() }
    }
}

impl From<argmin::core::Error> for IdentifyError {
    fn from(e: argmin::core::Error) -> Self {
        Self::Solver(format!("{e:#}"))
    }
}
