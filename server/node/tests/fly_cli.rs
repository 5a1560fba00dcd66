//! `quadzen fly` and `quadzen eval` end to end: what a flight that crashed reports.

use std::process::{Command, Output};

fn quadzen(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadzen")).args(args).output().expect("the quadzen binary runs")
}

/// A circle far too tight for its speed: it crashes within its warm-up loop.
const CRASHES_IN_WARMUP: &str = r#"
name = "crashes-in-warmup"
[episode]
loops = 2
warmup_loops = 20
[trajectory]
kind = "circle"
radius = 0.3
speed = 12.0
"#;

#[test]
fn a_flight_that_crashed_has_no_e_a_rather_than_the_best_one() {
    let dir = std::env::temp_dir().join(format!("quadzen-fly-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("crash.toml");
    std::fs::write(&path, CRASHES_IN_WARMUP).expect("write scenario");
    let path = path.to_str().expect("UTF-8 path");

    let o = quadzen(&["fly", "-s", path, "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON flight");
    assert!(v["crash"].is_string(), "{v}");
    assert!(v["rmse_cm"].is_null(), "a crashed flight reports an E_a: {v}");
    assert_eq!(v["samples"], 0, "{v}");
    assert!(v["max_cm"].is_null() && v["std_cm"].is_null(), "nothing was measured: {v}");
    let text = String::from_utf8_lossy(&quadzen(&["fly", "-s", path]).stdout).into_owned();
    assert!(text.contains("E_a       none") && !text.contains("E_a    0.00"), "{text}");

    let o = quadzen(&["eval", "-s", path, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON table");
    let rows = v["rows"].as_array().expect("rows");
    assert!(!rows.is_empty() && rows.iter().all(|r| r["rmse_cm"].is_null() && r["crash"].is_string()), "{v}");
    let table = String::from_utf8_lossy(&quadzen(&["eval", "-s", path]).stdout).into_owned();
    assert!(table.contains("crashed"), "{table}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A hover whose controller believes a third of the racer's mass: legal, and it cannot hover.
const CANNOT_HOVER: &str = r#"
name = "cannot-hover"
[episode]
duration = 20.0
[controller]
mass = 0.2
[trajectory]
kind = "hover"
position = [0.0, 0.0, 2.0]
"#;

fn scenario_file(name: &str, text: &str) -> (std::path::PathBuf, String) {
    let dir = std::env::temp_dir().join(format!("quadzen-fly-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("write scenario");
    let s = path.to_str().expect("UTF-8 path").to_string();
    (dir, s)
}

#[test]
fn fly_and_eval_warn_about_what_will_not_fly() {
    let (dir, path) = scenario_file("cannot-hover", CANNOT_HOVER);
    let o = quadzen(&["fly", "-s", &path, "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON flight");
    let warnings = v["warnings"].as_array().expect("warnings");
    assert_eq!(warnings.len(), 1, "{v}");
    assert_eq!(warnings[0]["key"], "controller.mass", "{v}");
    assert_eq!(warnings[0]["value"], "0.2", "{v}");
    assert!(v["crash"].is_string(), "the warning's claim: it crashes: {v}");
    let text = String::from_utf8_lossy(&quadzen(&["fly", "-s", &path]).stdout).into_owned();
    assert!(text.contains("warning    cannot-hover: `controller.mass` = 0.2: ") && text.contains("sinks"), "{text}");
    let table = String::from_utf8_lossy(&quadzen(&["eval", "-s", &path]).stdout).into_owned();
    assert!(table.contains("`controller.mass` = 0.2"), "{table}");
    let v: serde_json::Value =
        serde_json::from_slice(&quadzen(&["eval", "-s", &path, "--json"]).stdout).expect("JSON table");
    assert_eq!(v["warnings"]["cannot-hover"][0]["key"], "controller.mass", "{v}");
    // A scenario that can fly has none.
    let v: serde_json::Value =
        serde_json::from_slice(&quadzen(&["fly", "-s", "hover", "--json"]).stdout).expect("JSON flight");
    assert_eq!(v["warnings"], serde_json::json!([]), "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fly_flies_the_randomize_draw_for_the_scenarios_seed_and_says_so() {
    // recover.toml draws the mass in [0.8, 1.2] x 0.61 kg.
    let o = quadzen(&["fly", "-s", "recover", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON flight");
    let drawn = v["randomized"].as_array().expect("randomized lists the draw");
    assert!(drawn[0].as_str().is_some_and(|d| d.contains("drawn for seed 0")), "{v}");
    assert!(
        drawn.iter().any(|d| d.as_str().is_some_and(|d| d.starts_with("mass ") && d.contains("(scenario 0.6100 kg)"))),
        "{v}"
    );
    let text = String::from_utf8_lossy(&quadzen(&["fly", "-s", "recover"]).stdout).into_owned();
    assert!(text.contains("randomized [env.randomize] drawn for seed 0, mass "), "{text}");
    // Another seed draws another flight.
    let (dir, path) = scenario_file(
        "recover-seed",
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/recover.toml"))
            .expect("recover.toml")
            .replace("seed = 0", "seed = 5"),
    );
    let w: serde_json::Value =
        serde_json::from_slice(&quadzen(&["fly", "-s", &path, "--json"]).stdout).expect("JSON flight");
    assert_ne!(v["randomized"], w["randomized"], "{v}\n{w}");
    // A scenario without [env.randomize] flies as written.
    let v: serde_json::Value =
        serde_json::from_slice(&quadzen(&["fly", "-s", "circle", "--json"]).stdout).expect("JSON flight");
    assert!(v["randomized"].is_null(), "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}
