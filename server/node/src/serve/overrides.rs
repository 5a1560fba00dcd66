//! Make-time overrides: a JSON object merged over the scenario's TOML tables, then parsed
//! strictly like any scenario (so an unknown key names itself).

use anyhow::{Context, Result, bail};

/// Merges `overrides_json` (an object, or empty) over `scenario_toml` and returns TOML text.
pub fn apply(scenario_toml: &str, overrides_json: &str) -> Result<String> {
    if overrides_json.trim().is_empty() {
        return Ok(scenario_toml.to_string());
    }
    let json: serde_json::Value = serde_json::from_str(overrides_json).context("overrides are not valid JSON")?;
    if !json.is_object() {
        bail!("overrides must be a JSON object of scenario tables, e.g. {{\"plant\": {{\"latency\": 0.02}}}}");
    }
    let over: toml::Table =
        toml::Table::try_from(json).context("overrides cannot be expressed in TOML (null values?)")?;
    let mut base: toml::Table = scenario_toml.parse().context("scenario is not valid TOML")?;
    merge(&mut base, over);
    toml::to_string(&base).context("re-encoding the scenario")
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_tables_merge_and_scalars_replace() {
        let out = apply("name = \"a\"\n[plant]\nkh = 0.009\nlatency = 0.0\n", r#"{"plant": {"latency": 0.02}}"#)
            .expect("merges");
        let t: toml::Table = out.parse().expect("toml");
        assert_eq!(t["plant"]["latency"].as_float(), Some(0.02));
        assert_eq!(t["plant"]["kh"].as_float(), Some(0.009));
    }

    #[test]
    fn non_object_overrides_are_rejected() {
        assert!(apply("name = \"a\"\n", "[1, 2]").is_err());
    }
}
