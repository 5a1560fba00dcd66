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
