//! Errors from reading a scenario.

use crate::trajectory::TrajectoryError;

/// A scenario that could not be read. Every variant names the source (file or built-in name)
/// and, where it applies, the dotted key and what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Not TOML, an unknown key, or a value of the wrong type.
    #[error("{source_name}: key `{key}`{line}: {message}")]
    Parse {
        /// File path or built-in name.
        source_name: String,
        /// Dotted key path, `.` when the error is at the top level.
        key: String,
        /// ` (line N)` when known, else empty.
        line: String,
        /// What the parser said, including the allowed keys or values.
        message: String,
    },
    /// A value of the right type but outside what is allowed.
    #[error("{source_name}: key `{key}`{line} = {value}: {allowed}")]
    Invalid {
        /// File path or built-in name.
        source_name: String,
        /// Dotted key path.
        key: String,
        /// ` (line N)` of the key in the text when it is there, else empty (a value from a
        /// default or a preset, an override).
        line: String,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
}

/// A value check that failed, before the source name is attached.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Invalid {
    pub key: String,
    pub value: String,
    pub allowed: String,
}

impl Invalid {
    pub fn new(key: impl Into<String>, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        Self { key: key.into(), value: value.to_string(), allowed: allowed.into() }
    }

    /// For a number, written as `number` writes it.
    pub fn number(key: impl Into<String>, x: f64, allowed: impl Into<String>) -> Self {
        Self::new(key, number(x), allowed)
    }

    /// The scenario error, naming `source_name` (a path or a built-in name).
    pub fn in_source(self, source_name: &str) -> ScenarioError {
        ScenarioError::Invalid {
            source_name: source_name.to_string(),
            key: self.key,
            line: String::new(),
            value: self.value,
            allowed: self.allowed,
        }
    }

    /// As [`in_source`](Self::in_source), with the line of the key in `text` when it is there.
    pub fn in_text(self, source_name: &str, text: &str) -> ScenarioError {
        let line = line_of_key(text, &self.key).map(|n| format!(" (line {n})")).unwrap_or_default();
        match self.in_source(source_name) {
            ScenarioError::Invalid { source_name, key, value, allowed, .. } => {
                ScenarioError::Invalid { source_name, key, line, value, allowed }
            }
            other => other,
        }
    }
}

/// The 1-based line where the dotted `key` (`trajectory.radius`, `plant.drag.dx`,
/// `env.horizons[2]`) is written in `text`, if it is.
pub(crate) fn line_of_key(text: &str, key: &str) -> Option<usize> {
    let root = toml::de::DeTable::parse(text).ok()?;
    let mut span = None;
    let mut table = root.get_ref();
    let path = key.split_once('[').map_or(key, |(head, _)| head);
    for (i, part) in path.split('.').enumerate() {
        let (k, v) = table.get_key_value(part)?;
        span = Some(k.span());
        if i + 1 < path.split('.').count() {
            table = v.get_ref().as_table()?;
        }
    }
    span.map(|s| 1 + text[..s.start.min(text.len())].matches('\n').count())
}

impl From<TrajectoryError> for Invalid {
    /// Keeps the key the trajectory or heading check named: the value's key, or for two keys
    /// that exclude each other the first, with the second in the value.
    fn from(e: TrajectoryError) -> Self {
        match e {
            TrajectoryError::InvalidValue { key, value, allowed } => Self::number(key, value, allowed),
            TrajectoryError::Conflict { first, second, hint } => {
                Self::new(first, format!("(given with `{second}`)"), hint)
            }
        }
    }
}

/// `x` as written in messages: plain decimals (`-0.5`, `20000`), but exponent form where
/// that would be long, so that `1e-300` does not print as 300 zeros.
pub(crate) fn number(x: f64) -> String {
    let plain = x.to_string();
    if plain.len() > 16 { format!("{x:e}") } else { plain }
}

/// A derived quantity (a period, a count) to six significant digits, for messages: `628.319`,
/// `1e303`. Values given by the user go through `number`, which never rounds.
pub(crate) fn rounded(x: f64) -> String {
    fn trim(s: &str) -> &str {
        if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { s }
    }
    if !x.is_finite() || x == 0.0 {
        return x.to_string();
    }
    let magnitude = x.abs().log10().floor();
    if (-4.0..15.0).contains(&magnitude) {
        let decimals = (5.0 - magnitude).max(0.0) as usize;
        trim(&format!("{x:.decimals$}")).to_string()
    } else {
        let s = format!("{x:.5e}");
        match s.split_once('e') {
            Some((mantissa, exponent)) => format!("{}e{exponent}", trim(mantissa)),
            None => s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectory_errors_keep_their_key() {
        let value = TrajectoryError::InvalidValue { key: "trajectory.radius", value: -1.0, allowed: "> 0".into() };
        assert_eq!(Invalid::from(value), Invalid::new("trajectory.radius", "-1", "> 0"));
        let conflict =
            TrajectoryError::Conflict { first: "trajectory.speed", second: "trajectory.ramp", hint: "one of them" };
        assert_eq!(
            Invalid::from(conflict),
            Invalid::new("trajectory.speed", "(given with `trajectory.ramp`)", "one of them")
        );
    }

    #[test]
    fn numbers_are_exact_and_derived_quantities_short() {
        assert_eq!(number(-0.5), "-0.5");
        assert_eq!(number(20_000.0), "20000");
        assert_eq!(number(1e-300), "1e-300");
        assert_eq!(number(1e300), "1e300");
        assert_eq!(rounded(std::f64::consts::TAU * 100.0), "628.319");
        assert_eq!(rounded(9.999999999999998e302), "1e303");
        assert_eq!(rounded(12_000_000.0), "12000000");
        assert_eq!(rounded(0.05), "0.05");
        assert_eq!(rounded(1.0), "1");
    }
}
