//! Observation and action spaces: flat float32 boxes with one name per element
//! (`observation::ObsLayout` and `action::action_space` make them).

use serde::{Deserialize, Serialize};

/// A flat float32 Box space: one name and one pair of bounds per element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxSpace {
    /// Lower bound per element (may be -inf).
    pub low: Vec<f32>,
    /// Upper bound per element (may be +inf).
    pub high: Vec<f32>,
    /// Name per element, e.g. `pos_err_x`.
    pub names: Vec<String>,
}

impl BoxSpace {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether the space has no elements.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
}
