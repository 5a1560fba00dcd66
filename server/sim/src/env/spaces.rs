//! Observation and action spaces: flat float32 boxes with named parts.

use serde::{Deserialize, Serialize};

use crate::env::{ActionMode, AttitudeRepr, EnvSpec};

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

    fn push_unbounded(&mut self, name: String) {
        self.low.push(f32::NEG_INFINITY);
        self.high.push(f32::INFINITY);
        self.names.push(name);
    }
}

/// The observation space; the layout is documented in `docs/protocol.md`.
pub fn observation_space(spec: &EnvSpec) -> BoxSpace {
    let mut s = BoxSpace { low: Vec::new(), high: Vec::new(), names: Vec::new() };
    for part in ["pos_err", "vel_err"] {
        for ax in ["x", "y", "z"] {
            s.push_unbounded(format!("{part}_{ax}"));
        }
    }
    let (rows, cols): (&[usize], &[usize]) = match spec.attitude {
        AttitudeRepr::RotationMatrix => (&[0, 1, 2], &[0, 1, 2]),
        AttitudeRepr::SixD => (&[0, 1, 2], &[0, 1]),
    };
    for r in rows {
        for c in cols {
            let name = format!("rot_{r}{c}");
            s.low.push(-1.0);
            s.high.push(1.0);
            s.names.push(name);
        }
    }
    for ax in ["x", "y", "z"] {
        s.push_unbounded(format!("w_{ax}"));
    }
    for h in &spec.horizons {
        for ax in ["x", "y", "z"] {
            s.push_unbounded(format!("ref_{h:.3}s_{ax}"));
        }
    }
    for i in 0..4 {
        s.low.push(-1.0);
        s.high.push(1.0);
        s.names.push(format!("last_action_{i}"));
    }
    if spec.action_mode == ActionMode::Residual {
        for n in ["nominal_c_cmd", "nominal_w_x", "nominal_w_y", "nominal_w_z"] {
            s.push_unbounded(n.to_string());
        }
    }
    s
}
