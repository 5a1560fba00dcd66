//! `quadzen identify` end to end: bad arguments give clear errors, a short run writes a
//! `[controller]` fragment that `quadzen fly` accepts, and a rerun resumes its checkpoint.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn quadzen(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadzen")).args(args).output().expect("the quadzen binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs `quadzen identify ARGS`, expects it to fail, and returns its stderr.
fn identify_fails(args: &[&str]) -> String {
    let mut all = vec!["identify"];
    all.extend_from_slice(args);
    let o = quadzen(&all);
    assert!(!o.status.success(), "`quadzen {}` succeeded:\n{}", all.join(" "), stdout(&o));
    stderr(&o)
}

fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadzen-identify-cli-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temp path")
}

#[test]
fn an_unknown_parameter_name_is_refused_naming_the_allowed_ones() {
    let err = identify_fails(&["--scenario", "circle", "--params", "dx,dq"]);
    assert!(err.contains("unknown parameter `dq`: expected a comma-separated list of dx, dy, dz, kh"), "{err}");
    let err = identify_fails(&["--scenario", "circle", "--params", "dx,dx"]);
    assert!(err.contains("parameter `dx` is given twice"), "{err}");
}

#[test]
fn a_negative_tolerance_is_refused() {
    for args in [["--tol", "-0.5"], ["--tol=-0.5", "--max-iter=1"]] {
        let mut all = vec!["--scenario", "circle"];
        all.extend_from_slice(&args);
        let err = identify_fails(&all);
        assert!(err.contains("error: tolerance -0.5: must be a finite number >= 0"), "{err}");
    }
}

#[test]
fn other_bad_values_are_refused() {
    let err = identify_fails(&["--scenario", "circle", "--start", "0.1,0.2,0.3"]);
    assert!(err.contains("start = 0.1,0.2,0.3: 2 value(s), one per parameter (dx,dy), or four"), "{err}");
    let err = identify_fails(&["--scenario", "circle", "--start", "0.1,zero"]);
    assert!(err.contains("invalid value '0.1,zero' for '--start <START>'"), "{err}");
    let err = identify_fails(&["--scenario", "circle", "--loops", "0"]);
    assert!(err.contains("loops = 0: a number of loops > 0"), "{err}");
    let err = identify_fails(&["--scenario", "hover"]);
    assert!(err.contains("scenario `hover` has no periodic trajectory"), "{err}");
    let err = identify_fails(&["--scenario", "no_such_scenario"]);
    assert!(err.contains("no scenario file `no_such_scenario`"), "{err}");
}

#[test]
fn unreadable_corrupt_and_foreign_checkpoints_are_refused() {
    let dir = temp_dir("checkpoints");
    let err = identify_fails(&["--scenario", "circle", "--checkpoint", s(&dir)]);
    assert!(err.contains("cannot read checkpoint"), "{err}");

    let corrupt = dir.join("corrupt.json");
    std::fs::write(&corrupt, "swap the battery\n").expect("write");
    let err = identify_fails(&["--scenario", "circle", "--checkpoint", s(&corrupt)]);
    assert!(err.contains("is not a valid identification checkpoint: not JSON"), "{err}");

    let good = dir.join("circle.json");
    let o = quadzen(&["identify", "-s", "circle", "--loops", "1", "--max-iter", "2", "--checkpoint", s(&good)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = identify_fails(&["--scenario", "lemniscate", "--loops", "1", "--checkpoint", s(&good)]);
    assert!(
        err.contains("belongs to another identification: it is for scenario `circle`, this run flies `lemniscate`")
    );
    let err = identify_fails(&["--scenario", "circle", "--loops", "1", "--params", "dx", "--checkpoint", s(&good)]);
    assert!(err.contains("it identifies dx,dy, this run asks for dx"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_short_run_writes_a_fragment_fly_accepts_and_a_rerun_resumes() {
    let dir = temp_dir("run");
    let out = dir.join("drag.toml");
    let checkpoint = dir.join("search.json");
    let args = ["identify", "-s", "circle", "--loops", "1", "--checkpoint", s(&checkpoint), "--out", s(&out)];
    let o = quadzen(&[&args[..], &["--max-iter", "3"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for line in ["E_a before", "E_a after", "identified dx", "after 3 iterations"] {
        assert!(text.contains(line), "no `{line}` in\n{text}");
    }
    // The command it prints runs as printed.
    let command = text.lines().find_map(|l| l.strip_prefix("fly with   quadzen ")).expect("a `fly with` line");
    let mut fly: Vec<&str> = command.split_whitespace().collect();
    fly.push("--json");
    let o = quadzen(&fly);
    assert!(o.status.success(), "`quadzen {}` failed: {}", fly.join(" "), stderr(&o));

    let o = quadzen(&[&args[..], &["--max-iter", "6", "--json"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON outcome");
    assert_eq!(v["outcome"]["resumed_from"], 3);
    assert_eq!(v["outcome"]["iterations"], 6);
    let dx = v["outcome"]["coefficients"]["dx"].as_f64().expect("dx");

    // The fragment replaces circle.toml's [controller] table, and `fly` flies it.
    let fragment = std::fs::read_to_string(&out).expect("fragment written");
    // CARGO_MANIFEST_DIR at run time, not the compiled-in one of whichever checkout built this.
    let circle = std::fs::read_to_string(
        PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()))
            .join("../../scenarios/circle.toml"),
    )
    .expect("circle.toml");
    let (head, tail) = circle.split_once("[controller]").expect("circle.toml has a [controller] table");
    let rest = tail.split_once("\n[").map_or(String::new(), |(_, r)| format!("[{r}"));
    let scenario = dir.join("circle_identified.toml");
    std::fs::write(&scenario, format!("{head}{rest}\n{fragment}")).expect("write scenario");
    let o = quadzen(&["fly", "--scenario", s(&scenario), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON flight");
    let label = v["controller"].as_str().expect("controller label");
    assert!(label.starts_with(&format!("drag-aware (dx {dx},")), "{label}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `fly --drag` takes what a scenario's `[controller] drag` takes: negative identified
/// coefficients included (written `--drag=` so that a leading minus is not an option), and
/// refuses the same values with the same key and range.
#[test]
fn fly_drag_takes_what_a_scenario_takes() {
    let ok = quadzen(&["fly", "-s", "hover", "--drag=-0.05,0.3,-0.0441,0.009", "--json"]);
    assert!(ok.status.success(), "{}", stderr(&ok));
    let o = quadzen(&["fly", "-s", "hover", "--drag", "0.4,0.3,11,0.009"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("--drag: key `controller.drag.dz` = 11") && err.contains("10"), "{err}");
}
