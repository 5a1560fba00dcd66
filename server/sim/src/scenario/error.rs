//! Errors from reading a scenario.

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
    #[error("{source_name}: key `{key}` = {value}: {allowed}")]
    Invalid {
        /// File path or built-in name.
        source_name: String,
        /// Dotted key path.
        key: String,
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
}

/// Checks that `x` is finite and satisfies `ok`, else an `Invalid` naming `key`.
pub(crate) fn check(key: &str, x: f64, ok: impl Fn(f64) -> bool, allowed: &str) -> Result<(), Invalid> {
    if x.is_finite() && ok(x) { Ok(()) } else { Err(Invalid::new(key, x, allowed)) }
}

/// `check` for each component of an array.
pub(crate) fn check_all(key: &str, xs: &[f64], ok: impl Fn(f64) -> bool, allowed: &str) -> Result<(), Invalid> {
    for (i, x) in xs.iter().enumerate() {
        check(&format!("{key}[{i}]"), *x, &ok, allowed)?;
    }
    Ok(())
}
