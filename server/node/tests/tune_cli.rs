//! `quadzen tune` end to end: held-out inputs are refused naming why, a short run writes a
//! `[controller]` fragment that a scenario and `quadzen fly` accept, and a rerun resumes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn quadzen(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadzen")).args(args).output().expect("the quadzen binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn tune_fails(args: &[&str]) -> String {
    let o = quadzen(&[&["tune"], args].concat());
    assert!(!o.status.success(), "`quadzen tune {}` succeeded", args.join(" "));
    stderr(&o)
}

fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadzen-tune-cli-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temp path")
}

fn scenario_text(name: &str) -> String {
    let dir =
        PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()))
            .join("../../scenarios");
    std::fs::read_to_string(dir.join(format!("{name}.toml"))).expect("scenario file")
}

#[test]
fn held_out_seeds_and_scenarios_are_refused_naming_why() {
    let e = tune_fails(&["-s", "train_random", "--seeds", "995-1002"]);
    assert!(e.contains("seed 1000") && e.contains("held out"), "{e}");
    for name in ["circle_gusts", "lemniscate_gusts", "paper_circle"] {
        let e = tune_fails(&["-s", "train_random", "-s", name, "--seeds", "0-3"]);
        assert!(e.contains(&format!("scenario `{name}`")) && e.contains("held out"), "{e}");
    }
    // The same flights under another name are held out too.
    let dir = temp_dir("copy");
    let copy = dir.join("my_circle.toml");
    let text = scenario_text("circle_gusts").replace("name = \"circle_gusts\"", "name = \"my_circle\"");
    std::fs::write(&copy, text).expect("write copy");
    let e = tune_fails(&["-s", s(&copy), "--seeds", "0-3"]);
    assert!(e.contains("circle_gusts") && e.contains("held out"), "{e}");
    let e = tune_fails(&["-s", "train_random", "--seeds", "5-2"]);
    assert!(e.contains("ends before it starts"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_short_run_writes_a_fragment_a_scenario_takes_and_a_rerun_resumes() {
    let dir = temp_dir("run");
    let out = dir.join("controller.toml");
    let checkpoint = dir.join("tune.json");
    let args = [
        "tune",
        "-s",
        "train_random",
        "--seeds",
        "0-1",
        "--duration",
        "2",
        "--params",
        "kp_xy,kd_xy,ki_xy",
        "--checkpoint",
        s(&checkpoint),
        "--out",
        s(&out),
    ];
    let o = quadzen(&[&args[..], &["--max-iter", "3"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for line in ["start      cost", "tuned      cost", "after 3 iterations", "gains      kp_xy"] {
        assert!(text.contains(line), "no `{line}` in\n{text}");
    }
    let o = quadzen(&[&args[..], &["--max-iter", "5", "--json"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON outcome");
    assert_eq!(v["outcome"]["resumed_from"], 3);
    assert_eq!(v["outcome"]["iterations"], 5);
    let kp = v["outcome"]["gains"]["kp_xy"].as_f64().expect("kp_xy");

    // The fragment's gains line goes into train_random's [controller] table; `fly` flies it.
    let fragment = std::fs::read_to_string(&out).expect("fragment written");
    assert!(fragment.contains(&format!("kp_xy = {kp:?}")), "{fragment}");
    let gains = fragment.lines().find(|l| l.starts_with("gains = ")).expect("a gains line");
    let scenario = dir.join("train_random_tuned.toml");
    let text = scenario_text("train_random").replace("[controller]\n", &format!("[controller]\n{gains}\n"));
    std::fs::write(&scenario, text).expect("write scenario");
    let o = quadzen(&["fly", "--scenario", s(&scenario), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}
