//! `tune` on a tiny problem (issue 27 §1): from gains known to be too soft it finds clearly
//! better ones, never ends worse than the start, refuses the held-out seeds and scenarios,
//! resumes from its checkpoint to the same end, and writes a fragment a scenario accepts.

use std::path::PathBuf;
use std::time::Instant;

use quadzen_identify::{
    Gain, IdentifyError, TuneConfig, TuneOutcome, evaluate_gains, gains_toml, read_controller_toml, tune,
};
use quadzen_sim::control::Gains;
use quadzen_sim::scenario::Scenario;

fn load(name: &str) -> Scenario {
    let dir =
        PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()))
            .join("../../scenarios");
    let path = dir.join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Scenario::from_toml(&text, &path.display().to_string()).unwrap_or_else(|e| panic!("{e}"))
}

/// Soft gains: a third of the defaults' position and velocity gains, no integral.
fn soft() -> Gains {
    Gains { kp_xy: 3.0, kd_xy: 1.5, kp_z: 5.0, kd_z: 2.0, ..Gains::default() }
}

/// train_random over seeds 0-2, 4 s measured after its warm-up, tuning the xy and z PD gains
/// from soft ones.
fn tiny() -> TuneConfig {
    let mut c = TuneConfig::new(vec![load("train_random")], vec![0, 1, 2])
        .with_params(vec![Gain::KpXy, Gain::KdXy, Gain::KpZ, Gain::KdZ])
        .with_start(soft());
    c.duration = Some(4.0);
    c.max_iter = 12;
    c.tol = 0.0;
    c
}

fn run(c: &TuneConfig) -> TuneOutcome {
    tune(c, |_| {}).unwrap_or_else(|e| panic!("tuning failed: {e}"))
}

#[test]
fn from_gains_known_to_be_too_soft_it_finds_clearly_better_ones() {
    let started = Instant::now();
    let c = tiny();
    let o = run(&c);
    let (s, e) = (o.start_evaluation, o.evaluation);
    println!("{:.2?}: start {s:?}\nend {e:?}\ngains {:?}", started.elapsed(), o.gains);
    assert_eq!(e.crashes, 0);
    // Clearly better: E_a down by a third at least, and stiffer position gains.
    assert!(e.e_a < 0.67 * s.e_a, "E_a {} cm from {} cm", 100.0 * e.e_a, 100.0 * s.e_a);
    assert!(o.gains.kp_xy > soft().kp_xy, "{:?}", o.gains);
    // The search's best cost is the flights' own: the same episodes flown again.
    assert_eq!(o.history.last().map(|r| r.best_cost), Some(e.cost));
    assert_eq!(evaluate_gains(&c, &o.gains).expect("evaluation").cost, e.cost);
    // Untouched gains stay the start's.
    assert_eq!((o.gains.k_rp, o.gains.ki_xy), (soft().k_rp, soft().ki_xy));
    // The fragment is a [controller] table that reads back to these gains.
    let text = gains_toml(&o, "tiny test problem");
    let spec = read_controller_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(spec.gains, o.gains);
}

#[test]
fn a_run_stopped_and_resumed_from_its_checkpoint_ends_as_an_uninterrupted_one() {
    let dir = std::env::temp_dir().join(format!("quadzen-tune-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut c = tiny();
    c.max_iter = 6;
    c.duration = Some(2.0);
    let whole = run(&c);
    c.checkpoint = Some(dir.join("tune.json"));
    c.max_iter = 3;
    let first = run(&c);
    assert_eq!(first.iterations, 3);
    c.max_iter = 6;
    c.parallelism = 1;
    let mut seen = Vec::new();
    let resumed = tune(&c, |r| seen.push(r.iteration)).expect("resumed");
    assert_eq!(resumed.resumed_from, Some(3));
    assert_eq!(seen.first(), Some(&3), "the progress starts at the checkpoint");
    assert_eq!((resumed.gains, resumed.evaluation), (whole.gains, whole.evaluation));
    // The same records, but for the flights: how many were flown ahead depends on the width.
    let strip = |o: &TuneOutcome| o.history.iter().map(|r| (r.iteration, r.best, r.best_cost)).collect::<Vec<_>>();
    assert_eq!(strip(&resumed), strip(&whole));
    // Another problem does not resume it.
    c.seeds = vec![0, 1];
    let e = tune(&c, |_| {}).expect_err("another problem");
    assert!(e.to_string().contains("belongs to another") && e.to_string().contains("seeds"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn refused(c: &TuneConfig) -> String {
    let e = tune(c, |_| {}).expect_err("refused");
    assert!(matches!(e, IdentifyError::HeldOut { .. }), "{e:?}");
    assert!(evaluate_gains(c, &Gains::default()).is_err());
    e.to_string()
}

#[test]
fn held_out_seeds_and_scenarios_are_refused_naming_why() {
    let mut c = tiny();
    c.seeds = vec![0, 999, 1000];
    let e = refused(&c);
    assert!(e.contains("seed 1000") && e.contains("held out"), "{e}");
    for name in ["circle_gusts", "lemniscate_gusts", "paper_circle", "paper_lemniscate_ramp"] {
        let mut c = tiny();
        c.scenarios.push(load(name));
        let e = refused(&c);
        assert!(e.contains(&format!("scenario `{name}`")) && e.contains("test"), "{e}");
    }
}
