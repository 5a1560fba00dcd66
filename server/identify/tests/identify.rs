//! The identification against the simulated plant (issue 5 §3): recovery of a known constant
//! D, never ending worse than the start, resuming from a checkpoint, and clear errors.

use std::path::{Path, PathBuf};

use quadzen_identify::{
    Coefficient, IdentifyConfig, IdentifyError, IdentifyOutcome, StopReason, controller_toml, evaluate, identify,
    read_controller_toml,
};
use quadzen_sim::scenario::ControllerVariant;
use quadzen_sim::{control::DragCoefficients, scenario::Scenario};

fn scenarios_dir() -> PathBuf {
    // At run time: cargo sets it for the test, while the value compiled in may name another
    // checkout whose build this binary is (CI's clone shares the target dir).
    PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()))
        .join("../../scenarios")
}

fn load(name: &str) -> Scenario {
    let path = scenarios_dir().join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Scenario::from_toml(&text, &path.display().to_string()).unwrap_or_else(|e| panic!("{e}"))
}

/// The paper's circle on a plant whose drag is a known constant D: the realistic rotors, motors
/// and rate loop, but no thrust dependence of D, no noise, no latency, no wind.
fn constant_drag_circle(dx: f64, dy: f64) -> Scenario {
    let text = format!(
        r#"
        name = "circle_constant_drag"
        [episode]
        loops = 1
        [plant]
        preset = "realistic"
        drag_model = "constant"
        drag = {{ dx = {dx:?}, dy = {dy:?}, dz = 0.0, kh = 0.009 }}
        latency = 0.0
        [trajectory]
        kind = "circle"
        center = [0.0, 0.0, 2.0]
        radius = 1.8
        speed = 4.0
        "#
    );
    let s = Scenario::from_toml(&text, "constant-drag circle").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.plant().noise, Default::default());
    assert_eq!(s.plant().wind, Default::default());
    s
}

/// A fresh, empty folder for one test's files.
fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadzen-identify-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn run(config: &IdentifyConfig) -> IdentifyOutcome {
    identify(config, |_| {}).unwrap_or_else(|e| panic!("identification failed: {e}"))
}

#[test]
fn recovers_a_known_constant_drag_within_five_percent_starting_from_zero() {
    let (dx, dy) = (0.5, 0.3);
    let mut config = IdentifyConfig::new(constant_drag_circle(dx, dy));
    // d_x, d_y from zero; d_z = 0 and k_h = 0.009 held at the plant's values.
    config.set_start(&[0.0, 0.0, 0.0, 0.009]).expect("start");
    let o = run(&config);
    assert_eq!(o.stop, StopReason::Converged, "{o:?}");
    let d = o.coefficients;
    assert!((d.dx - dx).abs() < 0.05 * dx, "d_x {} vs {dx}", d.dx);
    assert!((d.dy - dy).abs() < 0.05 * dy, "d_y {} vs {dy}", d.dy);
    assert_eq!((d.dz, d.kh), (0.0, 0.009), "held coefficients moved");
    assert!(o.cost < 0.2 * o.start_cost, "E_a {} from {}", o.cost, o.start_cost);
}

#[test]
fn identified_coefficients_are_never_worse_than_the_start() {
    let scenario = load("circle");
    for start in [[0.0, 0.0], [0.544, 0.386], [1.5, 0.05], [0.55, 0.37]] {
        let mut config = IdentifyConfig::new(scenario.clone());
        config.loops = 1.0;
        config.max_iter = 40;
        config.set_start(&start).expect("start");
        let o = run(&config);
        assert!(o.cost <= o.start_cost, "start {start:?}: E_a {} > {}", o.cost, o.start_cost);
        // Both figures are what a flight of the coefficients gives.
        assert_eq!(evaluate(&config, o.coefficients).expect("evaluate").to_bits(), o.cost.to_bits());
        assert_eq!(evaluate(&config, o.start).expect("evaluate").to_bits(), o.start_cost.to_bits());
        for w in o.history.windows(2) {
            assert!(w[1].best_cost <= w[0].best_cost, "best E_a rose at iteration {}", w[1].iteration);
        }
    }
}

#[test]
fn a_run_stopped_and_resumed_from_its_checkpoint_ends_as_an_uninterrupted_one() {
    let dir = temp_dir("resume");
    let mut config = IdentifyConfig::new(load("lemniscate"));
    config.tol = 1e-4;
    let whole = run(&config);
    assert_eq!(whole.stop, StopReason::Converged);
    assert!(whole.iterations > 12);

    config.checkpoint = Some(dir.join("lemniscate.json"));
    config.max_iter = 7;
    let first = run(&config);
    assert_eq!((first.iterations, first.stop, first.resumed_from), (7, StopReason::MaxIterations, None));
    assert_eq!(first.history[..], whole.history[..8]);

    // Resumed: a new process would do exactly this.
    config.max_iter = 200;
    let mut seen = Vec::new();
    let resumed = identify(&config, |r| seen.push(r.iteration)).expect("resumed identification");
    assert_eq!(resumed.resumed_from, Some(7));
    assert_eq!(seen.first(), Some(&7), "the progress starts at the checkpoint");
    assert_eq!(resumed.coefficients, whole.coefficients);
    assert_eq!(resumed.cost.to_bits(), whole.cost.to_bits());
    assert_eq!(resumed.start_cost.to_bits(), whole.start_cost.to_bits());
    assert_eq!((resumed.iterations, resumed.stop), (whole.iterations, whole.stop));
    assert_eq!(resumed.history, whole.history);
    assert_eq!(resumed.flights, whole.flights);

    // Resuming a finished search flies nothing more.
    let again = run(&config);
    assert_eq!((again.coefficients, again.flights), (whole.coefficients, whole.flights));
    assert_eq!(again.resumed_from, Some(whole.iterations));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_result_does_not_depend_on_how_many_flights_run_at_once() {
    let mut config = IdentifyConfig::new(load("circle"));
    config.loops = 1.0;
    config.params = Coefficient::ALL.to_vec();
    config.steps = Coefficient::ALL.iter().map(|c| c.default_step()).collect();
    config.max_iter = 25;
    config.parallelism = 1;
    let serial = run(&config);
    config.parallelism = 3;
    let parallel = run(&config);
    assert_eq!(serial.coefficients, parallel.coefficients);
    assert_eq!(serial.cost.to_bits(), parallel.cost.to_bits());
    let strip =
        |o: &IdentifyOutcome| o.history.iter().map(|r| (r.iteration, r.best, r.action.clone())).collect::<Vec<_>>();
    assert_eq!(strip(&serial), strip(&parallel));
    assert!(parallel.flights >= serial.flights, "speculative flights are extra, never fewer");
}

#[test]
fn the_controller_fragment_is_accepted_by_a_scenario_as_it_is() {
    let mut config = IdentifyConfig::new(load("circle"));
    config.loops = 1.0;
    config.max_iter = 5;
    let o = run(&config);
    let fragment = controller_toml(&o, "circle", "dx,dy");
    let spec = read_controller_toml(&fragment).expect("fragment parses");
    assert_eq!((spec.variant, spec.drag), (ControllerVariant::DragAware, o.coefficients));

    // circle.toml with its own [controller] table replaced by the fragment.
    let text = std::fs::read_to_string(scenarios_dir().join("circle.toml")).expect("circle.toml");
    let mut kept = Vec::new();
    let mut in_controller = false;
    for line in text.lines() {
        if line.starts_with('[') {
            in_controller = line.trim() == "[controller]";
        }
        if !in_controller {
            kept.push(line);
        }
    }
    let patched = format!("{}\n{fragment}", kept.join("\n"));
    let s = Scenario::from_toml(&patched, "circle with the fragment").unwrap_or_else(|e| panic!("{e}\n{patched}"));
    assert_eq!(s.variant(), ControllerVariant::DragAware);
    assert_eq!(s.controller().drag, o.coefficients);
}

#[test]
fn crashes_cost_a_large_finite_amount_never_nan() {
    let config = IdentifyConfig::new(load("circle"));
    let limit = config.scenario.crash().max_position_error;
    for drag in [
        DragCoefficients { dx: 40.0, dy: -40.0, dz: 0.0, kh: 0.0 },
        DragCoefficients { dx: f64::NAN, dy: 0.0, dz: 0.0, kh: 0.0 },
        DragCoefficients { dx: 0.0, dy: 0.0, dz: 0.0, kh: 5.0 },
    ] {
        let c = evaluate(&config, drag).expect("evaluate");
        assert!(c.is_finite() && c > limit && c <= 2.0 * limit, "{drag:?}: cost {c}");
    }
}

fn expect_err(config: &IdentifyConfig) -> IdentifyError {
    match identify(config, |_| {}) {
        Ok(o) => panic!("expected an error, got {o:?}"),
        Err(e) => e,
    }
}

#[test]
fn bad_settings_are_refused_with_clear_errors() {
    let circle = load("circle");
    let mut config = IdentifyConfig::new(circle.clone());
    config.tol = -0.01;
    let e = expect_err(&config);
    assert!(matches!(e, IdentifyError::BadTolerance(_)), "{e}");
    assert!(e.to_string().contains("tolerance -0.01: must be a finite number >= 0"), "{e}");

    let e = Coefficient::parse_list("dx,drag").expect_err("unknown name");
    assert_eq!(
        e.to_string(),
        "unknown parameter `drag`: expected a comma-separated list of dx, dy, dz, kh (e.g. `dx,dy`)"
    );

    let mut config = IdentifyConfig::new(circle.clone());
    let e = config.set_start(&[0.1, 0.2, 0.3]).expect_err("three values for two parameters");
    assert!(e.to_string().contains("one per parameter (dx,dy), or four"), "{e}");
    let e = config.set_steps(&[0.1, 0.0]).map(|_| expect_err(&config)).expect("two steps");
    assert!(e.to_string().starts_with("step = 0.1,0"), "{e}");

    let mut config = IdentifyConfig::new(circle.clone());
    config.loops = 0.0;
    assert!(matches!(expect_err(&config), IdentifyError::BadSetting { what: "loops", .. }));

    // The flights are scenarios: their loops lie within a scenario's `episode.loops` and
    // `episode.warmup_loops`.
    let mut config = IdentifyConfig::new(circle.clone());
    config.loops = 5000.0;
    let e = expect_err(&config);
    assert!(matches!(&e, IdentifyError::BadSetting { what: "loops", .. }), "{e}");
    assert!(e.to_string().starts_with("loops = 5000: a number of loops"), "{e}");
    let mut config = IdentifyConfig::new(circle);
    config.warmup_loops = 5000.0;
    let e = expect_err(&config);
    assert!(matches!(&e, IdentifyError::BadSetting { what: "warmup_loops", .. }), "{e}");

    let e = expect_err(&IdentifyConfig::new(load("hover")));
    assert!(matches!(&e, IdentifyError::NotPeriodic { scenario } if scenario == "hover"), "{e}");
}

fn with_checkpoint(scenario: Scenario, path: &Path) -> IdentifyConfig {
    let mut config = IdentifyConfig::new(scenario);
    config.loops = 1.0;
    config.max_iter = 2;
    config.checkpoint = Some(path.to_path_buf());
    config
}

#[test]
fn unreadable_corrupt_and_foreign_checkpoints_are_refused_with_clear_errors() {
    let dir = temp_dir("bad-checkpoints");
    let circle = load("circle");

    // A folder where the file should be cannot be read.
    let e = expect_err(&with_checkpoint(circle.clone(), &dir));
    assert!(matches!(e, IdentifyError::CheckpointRead { .. }), "{e}");
    assert!(e.to_string().starts_with("cannot read checkpoint"), "{e}");

    // Not JSON, JSON of something else, a cut-off checkpoint.
    let path = dir.join("c.json");
    let good = {
        run(&with_checkpoint(circle.clone(), &path));
        std::fs::read_to_string(&path).expect("checkpoint written")
    };
    for (text, says) in [
        ("battery swapped\n".to_string(), "not JSON"),
        ("{\"simplex\": []}".to_string(), "no `\"format\""),
        (good.replace("\"version\":1", "\"version\":99"), "format version Some(99)"),
        (good[..good.len() / 2].to_string(), "not JSON"),
        (good.replace("\"params\":[\"dx\",\"dy\"]", "\"params\":[\"dx\",\"dy\"],\"extra\":1"), "unknown field"),
    ] {
        std::fs::write(&path, text).expect("write");
        let e = expect_err(&with_checkpoint(circle.clone(), &path));
        assert!(matches!(e, IdentifyError::CheckpointCorrupt { .. }), "{e}");
        assert!(e.to_string().contains(says), "{e} (expected `{says}`)");
    }

    // A good checkpoint, for another search.
    std::fs::write(&path, &good).expect("write");
    let e = expect_err(&with_checkpoint(load("lemniscate"), &path));
    assert!(e.to_string().contains("it is for scenario `circle`, this run flies `lemniscate`"), "{e}");
    let e = expect_err(&with_checkpoint(circle.clone(), &path).with_params(Coefficient::ALL.to_vec()));
    assert!(e.to_string().contains("it identifies dx,dy, this run asks for dx,dy,dz,kh"), "{e}");
    let mut config = with_checkpoint(circle.clone(), &path);
    config.loops = 2.0;
    let e = expect_err(&config);
    assert!(matches!(e, IdentifyError::CheckpointMismatch { .. }), "{e}");
    let mut file = circle.file().clone();
    let drag = file.plant.drag.expect("the circle sets its plant's drag");
    file.plant.drag = Some(DragCoefficients { kh: 0.0, ..drag });
    let changed = Scenario::from_file(file, "circle with k_h = 0").unwrap_or_else(|e| panic!("{e}"));
    let e = expect_err(&with_checkpoint(changed, &path));
    assert!(e.to_string().contains("scenario `circle` differs"), "{e}");

    // The good one still resumes.
    let mut config = with_checkpoint(circle, &path);
    config.max_iter = 4;
    assert_eq!(run(&config).resumed_from, Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}
