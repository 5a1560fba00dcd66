//! Bad scenario text gives errors that name the source, the key and what is allowed.

use quadzen_sim::Scenario;

const GOOD: &str = r#"
name = "t"
[run]
duration = 1.0
[trajectory]
kind = "circle"
radius = 1.8
speed = 4.0
"#;

fn error_of(text: &str) -> String {
    match Scenario::from_toml(text, "bad.toml") {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn assert_mentions(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "error `{msg}` does not mention `{p}`");
    }
}

#[test]
fn good_minimal_scenario_parses() {
    Scenario::from_toml(GOOD, "good.toml").expect("parses");
}

#[test]
fn unknown_top_level_key_names_file_key_and_allowed_keys() {
    let msg = error_of(&format!("sed = 3\n{GOOD}"));
    assert_mentions(&msg, &["bad.toml", "sed", "seed", "trajectory"]);
}

#[test]
fn unknown_nested_key_names_its_dotted_path() {
    let msg = error_of(&GOOD.replace("radius = 1.8", "radus = 1.8"));
    assert_mentions(&msg, &["bad.toml", "trajectory", "radus", "radius"]);
}

#[test]
fn unknown_plant_key_names_its_path_and_line() {
    let msg = error_of(&format!("{GOOD}\n[plant]\nlatncy = 0.1\n"));
    assert_mentions(&msg, &["bad.toml", "plant", "latncy", "latency", "line"]);
}

#[test]
fn unknown_enum_value_lists_the_allowed_values() {
    let msg = error_of(&format!("{GOOD}\n[plant]\nactuation = \"magic\"\n"));
    assert_mentions(&msg, &["plant.actuation", "magic", "ideal", "rotors"]);
}

#[test]
fn unknown_trajectory_kind_lists_the_kinds() {
    let msg = error_of(&GOOD.replace("kind = \"circle\"", "kind = \"spiral\""));
    assert_mentions(&msg, &["spiral", "circle", "lemniscate", "hover", "random"]);
}

#[test]
fn wrong_type_names_the_key() {
    let msg = error_of(&format!("{GOOD}\n[plant]\nlatency = \"fast\"\n"));
    assert_mentions(&msg, &["plant.latency"]);
}

#[test]
fn negative_latency_names_key_value_and_range() {
    let msg = error_of(&format!("{GOOD}\n[plant]\nlatency = -0.5\n"));
    assert_mentions(&msg, &["bad.toml", "plant.latency", "-0.5", "between 0 and 1"]);
}

#[test]
fn negative_radius_names_the_trajectory_key() {
    let msg = error_of(&GOOD.replace("radius = 1.8", "radius = -1.8"));
    assert_mentions(&msg, &["bad.toml", "trajectory.radius", "-1.8"]);
}

#[test]
fn zero_control_rate_is_rejected() {
    let msg = error_of(&format!("{GOOD}\n[controller]\nrate_hz = 0.0\n"));
    assert_mentions(&msg, &["controller.rate_hz", "> 0"]);
}

#[test]
fn loops_on_a_non_periodic_trajectory_is_rejected() {
    let text = GOOD
        .replace("duration = 1.0", "loops = 2")
        .replace("speed = 4.0", "ramp = { max_speed = 5.0, duration = 30.0 }");
    let msg = error_of(&text);
    assert_mentions(&msg, &["run.loops", "periodic"]);
}

#[test]
fn missing_duration_says_what_to_give() {
    let msg = error_of(&GOOD.replace("duration = 1.0", ""));
    assert_mentions(&msg, &["run", "run.duration", "run.loops"]);
}

#[test]
fn ideal_actuation_with_motor_lag_is_rejected() {
    let msg = error_of(&format!("{GOOD}\n[plant]\nactuation = \"ideal\"\nmotor_lag = true\n"));
    assert_mentions(&msg, &["plant.actuation", "rotors"]);
}

#[test]
fn not_toml_at_all_is_a_parse_error_naming_the_file() {
    let msg = error_of("this is = = not toml");
    assert_mentions(&msg, &["bad.toml"]);
}
