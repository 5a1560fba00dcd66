//! The four coefficients the controller's drag model has (P (2), (5)) and which of them a search
//! varies.

use std::fmt;
use std::str::FromStr;

use quadzen_sim::control::DragCoefficients;
use serde::{Deserialize, Serialize};

use crate::error::IdentifyError;

/// One coefficient of [`DragCoefficients`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Coefficient {
    /// d_x, 1/s: drag along the body x axis.
    Dx,
    /// d_y, 1/s: drag along the body y axis.
    Dy,
    /// d_z, 1/s: drag along the thrust axis.
    Dz,
    /// k_h, 1/m: the thrust model's c = c_cmd + k_h v_h^2 (P (5)).
    Kh,
}

impl Coefficient {
    /// All four, in the order of `--drag dx,dy,dz,kh`.
    pub const ALL: [Self; 4] = [Self::Dx, Self::Dy, Self::Dz, Self::Kh];

    /// The name used on the command line and in TOML.
    pub fn name(self) -> &'static str {
        match self {
            Self::Dx => "dx",
            Self::Dy => "dy",
            Self::Dz => "dz",
            Self::Kh => "kh",
        }
    }

    /// The first simplex step from the starting point: 0.1 1/s for the drag coefficients (a
    /// fifth of the paper's identified d_x) and 0.01 1/m for k_h (the paper's 0.009).
    pub fn default_step(self) -> f64 {
        match self {
            Self::Dx | Self::Dy | Self::Dz => 0.1,
            Self::Kh => 0.01,
        }
    }

    /// This coefficient's value in `d`.
    pub fn get(self, d: &DragCoefficients) -> f64 {
        match self {
            Self::Dx => d.dx,
            Self::Dy => d.dy,
            Self::Dz => d.dz,
            Self::Kh => d.kh,
        }
    }

    /// Sets this coefficient in `d`.
    pub fn set(self, d: &mut DragCoefficients, value: f64) {
        match self {
            Self::Dx => d.dx = value,
            Self::Dy => d.dy = value,
            Self::Dz => d.dz = value,
            Self::Kh => d.kh = value,
        }
    }

    /// Parses a comma-separated list such as `dx,dy` or `dx,dy,dz,kh`: at least one name, each
    /// at most once.
    pub fn parse_list(s: &str) -> Result<Vec<Self>, IdentifyError> {
        let mut list = Vec::new();
        for part in s.split(',').map(str::trim) {
            let c: Self = part.parse()?;
            if list.contains(&c) {
                return Err(IdentifyError::DuplicateParameter { name: c.name() });
            }
            list.push(c);
        }
        Ok(list)
    }
}

impl fmt::Display for Coefficient {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Coefficient {
    type Err = IdentifyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.into_iter().find(|c| c.name() == s).ok_or_else(|| IdentifyError::UnknownParameter { name: s.into() })
    }
}

/// Writes `dx,dy` for a list of coefficients.
pub(crate) fn list_names(list: &[Coefficient]) -> String {
    list.iter().map(|c| c.name()).collect::<Vec<_>>().join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_names_in_the_given_order() {
        assert_eq!(Coefficient::parse_list("dy, dx").ok(), Some(vec![Coefficient::Dy, Coefficient::Dx]));
        assert_eq!(Coefficient::parse_list("dx,dy,dz,kh").ok(), Some(Coefficient::ALL.to_vec()));
    }

    #[test]
    fn rejects_unknown_empty_and_repeated_names() {
        assert!(
            matches!(Coefficient::parse_list("dx,dq"), Err(IdentifyError::UnknownParameter { name }) if name == "dq")
        );
        assert!(matches!(Coefficient::parse_list(""), Err(IdentifyError::UnknownParameter { .. })));
        assert!(matches!(Coefficient::parse_list("dx,dx"), Err(IdentifyError::DuplicateParameter { name: "dx" })));
    }

    #[test]
    fn get_and_set_address_the_same_field() {
        let mut d = DragCoefficients::NONE;
        for (i, c) in Coefficient::ALL.into_iter().enumerate() {
            c.set(&mut d, i as f64 + 1.0);
        }
        assert_eq!(d, DragCoefficients { dx: 1.0, dy: 2.0, dz: 3.0, kh: 4.0 });
        assert_eq!(Coefficient::ALL.map(|c| c.get(&d)), [1.0, 2.0, 3.0, 4.0]);
    }
}
