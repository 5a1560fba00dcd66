//! What cannot fly (`docs/scenarios.md#what-cannot-fly`): a reference or a start outside the
//! flight volume is refused naming the key, the value and the limit; what is legal but will
//! not fly is warned about, and each warning's claim is flown on both sides of its limit.

use std::path::PathBuf;
use std::sync::Arc;

use quadzen_sim::env::{TrackEnv, episode_flight};
use quadzen_sim::scenario::Scenario;

const HOVER: &str = r#"
name = "t"
[episode]
duration = 30.0
[trajectory]
kind = "hover"
position = [0.0, 0.0, 2.0]
"#;

const CIRCLE: &str = r#"
name = "t"
[episode]
duration = 3.0
[trajectory]
kind = "circle"
radius = 1.8
speed = 4.0
"#;

fn parse(text: &str) -> Result<Scenario, String> {
    Scenario::from_toml(text, "f.toml").map_err(|e| e.to_string())
}

fn accepted(text: &str) -> Scenario {
    parse(text).unwrap_or_else(|e| panic!("should be accepted: {e}\n{text}"))
}

fn refused(text: &str, parts: &[&str]) -> String {
    let msg = match parse(text) {
        Ok(_) => panic!("should be refused:\n{text}"),
        Err(e) => e,
    };
    for p in parts {
        assert!(msg.contains(p), "`{p}` not in: {msg}");
    }
    msg
}

fn warnings(s: &Scenario) -> Vec<String> {
    s.warnings().iter().map(|w| w.to_string()).collect()
}

/// The one warning of `s`, which must name `key` and mention `parts`.
fn warned(s: &Scenario, key: &str, parts: &[&str]) -> String {
    let w = warnings(s);
    assert_eq!(w.len(), 1, "one warning expected: {w:#?}");
    assert!(w[0].starts_with(&format!("`{key}` = ")), "{}", w[0]);
    for p in parts {
        assert!(w[0].contains(p), "`{p}` not in: {}", w[0]);
    }
    w[0].clone()
}

fn crashes(s: &Scenario) -> bool {
    quadzen_sim::fly(s, |_, _| {}).crash.is_some()
}

// ---------------------------------------------------------------------------------------------
// Refused: outside the flight volume

#[test]
fn a_start_below_the_ground_is_refused_naming_the_offset_and_the_ground() {
    let text = format!("{HOVER}[initial]\nposition = [0.0, 0.0, -2.5]\n[crash]\nmax_position_error = 3.0\n");
    refused(
        &text,
        &[
            "f.toml",
            "`initial.position[2]`",
            "= -2.5",
            "the reference starts at z = 2 m",
            "-0.5 m",
            "below crash.ground_z = 0 m",
            "before its first step",
        ],
    );
    // Its spread alone can put the lowest start there too, and is named then.
    let spread = format!("{HOVER}[initial]\nposition_spread = [0.0, 0.0, 2.1]\n[crash]\nmax_position_error = 3.0\n");
    refused(&spread, &["`initial.position_spread[2]`", "= 2.1", "lowest start", "-0.1 m"]);
    // At the ground the start is inside.
    accepted(&format!("{HOVER}[initial]\nposition = [0.0, 0.0, -1.9]\n[crash]\nmax_position_error = 3.0\n"));
}

#[test]
fn a_start_outside_the_crash_box_is_refused() {
    let text = format!(
        "{HOVER}[initial]\nposition = [1.5, 0.0, 0.0]\n[crash]\nbox_min = [-1.0, -1.0, -1.0]\nbox_max = [1.0, 1.0, 5.0]\n"
    );
    refused(&text, &["`initial.position[0]`", "= 1.5", "highest start", "= 1.5 m", "above crash.box_max[0] = 1 m"]);
}

#[test]
fn a_reference_below_the_ground_is_refused_naming_where_it_goes() {
    // A vertical loop of 1.8 m about a centre 1 m up dips 0.8 m into the ground.
    let text = CIRCLE.replace("speed = 4.0", "speed = 4.0\nplane = \"vertical_xz\"\ncenter = [0.0, 0.0, 1.0]");
    refused(&text, &["f.toml", "`trajectory.center`", "= [0, 0, 1]", "z = -0.8 m", "below crash.ground_z = 0 m"]);
    accepted(&text.replace("center = [0.0, 0.0, 1.0]", "center = [0.0, 0.0, 2.0]"));
    // A raised ground refuses a hover under it; the hover names its own key.
    refused(&format!("{HOVER}[crash]\nground_z = 2.5\n"), &["`trajectory.position`", "below crash.ground_z = 2.5 m"]);
}

#[test]
fn a_reference_that_leaves_the_crash_box_is_refused() {
    let text = format!("{}[crash]\nbox_min = [-1.0, -20.0, -1.0]\n", CIRCLE);
    refused(&text, &["`trajectory.center`", "x = -1.8 m, below crash.box_min[0] = -1 m"]);
}

#[test]
fn a_compensated_latency_holds_at_most_1000_commands() {
    let at = |h: f64| {
        CIRCLE.replace(
            "[trajectory]",
            &format!("[plant.rate_loop]\nrate_hz = 2000.0\n[controller]\nrate_hz = 2000.0\nlatency_compensation = {h:?}\n[trajectory]"),
        )
    };
    accepted(&at(0.5));
    refused(&at(0.5005), &["`controller.latency_compensation`", "0.5005", "1000 commands in flight"]);
}

// ---------------------------------------------------------------------------------------------
// Warned: legal, will not fly. Each claim is flown on both sides of its limit.

#[test]
fn a_believed_mass_that_cannot_hover_is_warned_about_and_falls() {
    // kp_z = 15 and max_pos_err_z = 0.3 add at most 4.5 m/s^2 at rest: a believed mass below
    // 0.61 / (1 + 4.5 / 9.81) = 0.418 kg cannot hold the 0.61 kg racer up.
    let believed = |m: f64| HOVER.replace("[trajectory]", &format!("[controller]\nmass = {m:?}\n[trajectory]"));
    let s = accepted(&believed(0.2));
    warned(&s, "controller.mass", &["= 0.2", "0.61 kg", "29.9205 m/s^2", "4.5 m/s^2", "sinks"]);
    assert!(crashes(&s));
    let s = accepted(&believed(0.40));
    warned(&s, "controller.mass", &["sinks"]);
    assert!(crashes(&s), "0.40 kg, just past the limit, must fall within 30 s");
    let s = accepted(&believed(0.44));
    assert!(warnings(&s).is_empty(), "{:?}", warnings(&s));
    assert!(!crashes(&s), "0.44 kg, just inside the limit, hovers");
    // Believing too much climbs: 0.61 / (1 - 4.5 / 9.81) = 1.127 kg.
    let s = accepted(&believed(1.3));
    warned(&s, "controller.mass", &["climbs"]);
    assert!(crashes(&s));
    let s = accepted(&believed(1.05));
    assert!(warnings(&s).is_empty() && !crashes(&s));
}

#[test]
fn the_rotors_thrust_error_counts_in_the_hover_rule() {
    // Rotors that give half the thrust asked for cannot hold the racer up, whatever it weighs.
    let s = accepted(&HOVER.replace("[trajectory]", "[plant]\nthrust_error = -0.5\n[trajectory]"));
    warned(&s, "plant.thrust_error", &["= -0.5", "sinks"]);
    assert!(crashes(&s));
    // 10 % more thrust carries a believed 0.40 kg, which falls without it (above).
    let s =
        accepted(&HOVER.replace("[trajectory]", "[plant]\nthrust_error = 0.1\n[controller]\nmass = 0.4\n[trajectory]"));
    assert!(warnings(&s).is_empty(), "{:?}", warnings(&s));
    assert!(!crashes(&s));
}

#[test]
fn a_drawn_mass_beyond_the_thrust_is_warned_about() {
    let s = accepted(&format!("{HOVER}[env.randomize]\nmass_scale = [0.8, 1.2]\n"));
    assert!(warnings(&s).is_empty(), "{:?}", warnings(&s));
    let s = accepted(&format!("{HOVER}[env.randomize]\nmass_scale = [1.0, 1.6]\n"));
    warned(&s, "env.randomize.mass_scale", &["[1, 1.6]", "sinks"]);
    let ttw = s.plant().vehicle.thrust_to_weight;
    let s = accepted(&format!("{HOVER}[env.randomize]\nmass_scale = [1.0, {}]\n", ttw + 0.5));
    assert!(warnings(&s).iter().any(|w| w.contains("cannot hover and fall")), "{:?}", warnings(&s));
}

#[test]
fn a_compensation_longer_than_every_delay_is_warned_about_and_crashes() {
    let compensated = |latency: f64, h: f64| {
        CIRCLE.replace(
            "[trajectory]",
            &format!("[plant]\nlatency = {latency:?}\n[controller]\nlatency_compensation = {h:?}\n[trajectory]"),
        )
    };
    let s = accepted(&compensated(0.0, 0.9));
    warned(&s, "controller.latency_compensation", &["= 0.9", "longer than every delay", "0.0181818 s"]);
    assert!(crashes(&s), "0.9 s of compensation on a plant without latency crashes");
    // Matched to the latency, or within one control period of it: no warning.
    assert!(warnings(&accepted(&compensated(0.032, 0.032))).is_empty());
    assert!(warnings(&accepted(&compensated(0.032, 0.05))).is_empty());
    // The top of a randomised latency counts.
    let randomized = format!("{}[env.randomize]\nlatency = [0.0, 0.1]\n", compensated(0.0, 0.1));
    assert!(warnings(&accepted(&randomized)).is_empty());
}

#[test]
fn a_reference_beyond_the_rotors_is_warned_about_and_crashes() {
    // 12 m/s on 0.3 m is 480 m/s^2 of centripetal acceleration.
    let s = accepted(&CIRCLE.replace("radius = 1.8\nspeed = 4.0", "radius = 0.3\nspeed = 12.0"));
    warned(&s, "trajectory.speed", &["= 12", "480.", "at most", "cannot follow"]);
    assert!(crashes(&s));
    assert!(warnings(&accepted(CIRCLE)).is_empty());
}

#[test]
fn a_random_envelope_outside_the_volume_is_warned_about() {
    let random = |extent: &str| {
        CIRCLE.replace(
            "kind = \"circle\"\nradius = 1.8\nspeed = 4.0",
            &format!("kind = \"random\"\ncenter = [0.0, 0.0, 2.5]\nextent = {extent}"),
        )
    };
    assert!(warnings(&accepted(&random("[2.0, 2.0, 0.6]"))).is_empty());
    let msg = warned(&accepted(&random("[2.0, 2.0, 3.0]")), "trajectory.extent", &["below crash.ground_z"]);
    assert!(msg.contains("z = -0.5 m"), "{msg}");
}

fn repo() -> PathBuf {
    PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
}

#[test]
fn no_shipped_scenario_warns() {
    for entry in std::fs::read_dir(repo().join("scenarios")).expect("scenarios/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = accepted(&std::fs::read_to_string(&path).expect("readable"));
            assert!(warnings(&s).is_empty(), "{}: {:#?}", path.display(), warnings(&s));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// `fly` on a randomised scenario

#[test]
fn fly_flies_the_draw_an_env_makes_for_the_scenarios_seed() {
    let text = std::fs::read_to_string(repo().join("scenarios/recover.toml")).expect("recover.toml");
    let s = accepted(&text.replace("seed = 0", "seed = 7"));
    let drawn = episode_flight(&s, s.seed());
    assert_ne!(drawn.plant().params().vehicle.mass, s.plant().vehicle.mass, "mass_scale draws a mass");

    let mut flown = Vec::new();
    let report = quadzen_sim::fly(&s, |rec, _| flown.push(rec.e_p));
    assert!(report.randomized);

    let mut none = s.clone();
    let file = none.file().clone();
    let mut file = file;
    file.env.action_mode = quadzen_sim::scenario::ActionMode::None;
    none = Scenario::from_file(file, "recover").expect("valid");
    let mut env = TrackEnv::new(Arc::new(none), 0);
    let mut obs = vec![0.0; env.observation_len()];
    env.reset(Some(s.seed()), &mut obs);
    let mut stepped = Vec::new();
    for _ in 0..flown.len() {
        env.step(&[0.0; 4], &mut obs);
        stepped.push(env.last_step().expect("a step").0.e_p);
    }
    assert_eq!(flown, stepped, "fly and an env reset with the scenario's seed fly the same flight");

    // Without randomisation the scenario flies as written.
    let plain = accepted(&text.replace("[env.randomize]\nmass_scale = [0.8, 1.2]\n", ""));
    assert!(!quadzen_sim::fly(&plain, |_, _| {}).randomized);
}
