//! Built-in scenarios (the files of `scenarios/`, compiled in) and lookup by path or name.

use std::path::Path;

use anyhow::{Context, Result, bail};
use quadzen_sim::scenario::Scenario;

include!(concat!(env!("OUT_DIR"), "/builtin_scenarios.rs"));

/// Loads a scenario from a file path, or else by built-in name.
pub fn load(path_or_name: &str) -> Result<Scenario> {
    let path = Path::new(path_or_name);
    if path.is_file() {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading scenario file {}", path.display()))?;
        return Ok(Scenario::from_toml(&text, &path.display().to_string())?);
    }
    let name = path_or_name.strip_suffix(".toml").unwrap_or(path_or_name);
    match BUILTIN.iter().find(|(n, _)| *n == name) {
        Some((n, text)) => Ok(Scenario::from_toml(text, &format!("built-in scenario `{n}`"))?),
        None => {
            let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
            bail!(
                "no scenario file `{path_or_name}` and no built-in scenario of that name; built-in: {}",
                names.join(", ")
            )
        }
    }
}
