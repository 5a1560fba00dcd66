//! Bad scenario text gives errors that name the source, the key and what is allowed.

use quadzen_sim::{scenario::Scenario, scenario::ScenarioError};

const GOOD: &str = r#"
name = "t"
[episode]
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

/// The key and value of a scenario's value error; panics on a parse error or none.
fn invalid_key_of(text: &str) -> (String, String) {
    match Scenario::from_toml(text, "bad.toml") {
        Err(ScenarioError::Invalid { key, value, .. }) => (key, value),
        Err(other) => panic!("expected a value error, got `{other}` for:\n{text}"),
        Ok(_) => panic!("expected an error for:\n{text}"),
    }
}

/// Every trajectory and heading check names its own dotted key as the error's key, not just
/// somewhere in the message (the error once said `trajectory` = (see message) with the real
/// key inside the text).
#[test]
fn every_trajectory_and_heading_error_names_its_key() {
    let trajectory = |body: &str| GOOD.replace("kind = \"circle\"\nradius = 1.8\nspeed = 4.0", body);
    let cases = [
        (trajectory("kind = \"circle\"\nradius = -1.0"), "trajectory.radius", "-1"),
        (trajectory("kind = \"circle\"\nspeed = 0.0"), "trajectory.speed", "0"),
        (trajectory("kind = \"circle\"\ncenter = [0.0, nan, 1.0]"), "trajectory.center[1]", "NaN"),
        (trajectory("kind = \"circle\"\nphase = inf"), "trajectory.phase", "inf"),
        (trajectory("kind = \"circle\"\nramp = { duration = 0.0 }"), "trajectory.ramp.duration", "0"),
        (trajectory("kind = \"circle\"\nramp = { max_speed = -2.0 }"), "trajectory.ramp.max_speed", "-2"),
        (
            trajectory("kind = \"circle\"\nspeed = 4.0\nramp = { max_speed = 5.0 }"),
            "trajectory.speed",
            "(given with `trajectory.ramp`)",
        ),
        (
            trajectory("kind = \"lemniscate\"\nspeed = 4.0\nramp = { max_speed = 5.0 }"),
            "trajectory.speed",
            "(given with `trajectory.ramp`)",
        ),
        (trajectory("kind = \"lemniscate\"\nsize = 0.0"), "trajectory.size", "0"),
        (trajectory("kind = \"lemniscate\"\nspeed = nan"), "trajectory.speed", "NaN"),
        (trajectory("kind = \"hover\"\nposition = [inf, 0.0, 0.0]"), "trajectory.position[0]", "inf"),
        (trajectory("kind = \"random\"\nmin_period = 5.0\nmax_period = 4.0"), "trajectory.min_period", "5"),
        (trajectory("kind = \"random\"\nmin_period = 0.0"), "trajectory.min_period", "0"),
        (trajectory("kind = \"random\"\nmax_period = 0.0"), "trajectory.max_period", "0"),
        (trajectory("kind = \"random\"\nterms = 0"), "trajectory.terms", "0"),
        (trajectory("kind = \"random\"\nextent = [1.0, -1.0, 0.0]"), "trajectory.extent[1]", "-1"),
        (trajectory("kind = \"random\"\ncenter = [0.0, 0.0, 1e9]"), "trajectory.center[2]", "1000000000"),
        (trajectory("kind = \"random\"\nv_max = 0.0"), "trajectory.v_max", "0"),
        (trajectory("kind = \"random\"\na_max = -1.0"), "trajectory.a_max", "-1"),
        (format!("{GOOD}[heading]\nkind = \"constant\"\npsi = 1e4\n"), "heading.psi", "10000"),
        (format!("{GOOD}[heading]\nkind = \"rate\"\npsi0 = -1e4\nrate = 0.1\n"), "heading.psi0", "-10000"),
        (format!("{GOOD}[heading]\nkind = \"rate\"\nrate = nan\n"), "heading.rate", "NaN"),
    ];
    for (text, key, value) in cases {
        assert_eq!(invalid_key_of(&text), (key.to_string(), value.to_string()), "{text}");
    }
}

/// The key and ` (line N)` of a scenario's decoding error; panics on a value error or none.
fn parse_key_of(text: &str) -> (String, String) {
    match Scenario::from_toml(text, "bad.toml") {
        Err(ScenarioError::Parse { key, line, .. }) => (key, line),
        Err(other) => panic!("expected a decoding error, got `{other}` for:\n{text}"),
        Ok(_) => panic!("expected an error for:\n{text}"),
    }
}

/// A wrong type or an unknown key inside `[trajectory]` or `[heading]` names its dotted key
/// and its own line, as everywhere else in the file; serde's own error named only the table,
/// at the table's line. An error of the table as a whole still names the table.
#[test]
fn decoding_errors_inside_trajectory_and_heading_name_the_key_and_its_line() {
    // GOOD's [trajectory] starts on line 5; a replacement of its radius line is line 7.
    let radius = |line: &str| GOOD.replace("radius = 1.8", line);
    let random = |line: &str| {
        GOOD.replace("kind = \"circle\"\nradius = 1.8\nspeed = 4.0", &format!("kind = \"random\"\n{line}"))
    };
    let heading = |body: &str| format!("{GOOD}[heading]\n{body}\n");
    let cases = [
        (radius("radius = \"abc\""), "trajectory.radius", 7),
        (radius("radiuss = 1.8"), "trajectory.radiuss", 7),
        (radius("plane = \"diag\""), "trajectory.plane", 7),
        (radius("center = [0.0, 0.0]"), "trajectory.center", 7),
        (radius("ramp = { max_speed = \"x\" }"), "trajectory.ramp.max_speed", 7),
        (radius("ramp = { time = 2.0 }"), "trajectory.ramp.time", 7),
        (random("extent = [1.0, \"a\", 1.0]"), "trajectory.extent[1]", 7),
        (random("terms = 1.5"), "trajectory.terms", 7),
        (random("seed = -1"), "trajectory.seed", 7),
        (heading("kind = \"rate\"\nrate = \"x\""), "heading.rate", 11),
        (heading("kind = \"constant\"\nyaw = 1.0"), "heading.yaw", 11),
        (heading("kind = \"velocity\"\npsi = 1.0"), "heading.psi", 11),
        (heading("kind = \"rate\""), "heading", 9),
        (heading("psi = 1.0"), "heading", 9),
        (GOOD.replace("kind = \"circle\"\n", ""), "trajectory", 5),
        (GOOD.replace("kind = \"circle\"", "kind = \"spiral\""), "trajectory.kind", 6),
    ];
    for (text, key, line) in cases {
        assert_eq!(parse_key_of(&text), (key.to_string(), format!(" (line {line})")), "{text}");
    }
}

/// `set_episode` checks a new `[episode]` as a file's is checked, and leaves the scenario as it was
/// when the check fails.
#[test]
fn set_episode_checks_the_episode_as_the_file_does() {
    use quadzen_sim::scenario::EpisodeSpec;
    let mut s = Scenario::from_toml(GOOD, "good.toml").expect("parses");
    let period = s.reference().period().expect("a constant-speed circle repeats");
    s.set_episode(EpisodeSpec { loops: Some(3.0), warmup_loops: Some(0.5), ..EpisodeSpec::default() }).expect("valid");
    assert_eq!((s.warmup(), s.duration()), (0.5 * period, 3.0 * period));
    assert_eq!(s.file().episode.loops, Some(3.0));
    for (episode, key) in [
        (EpisodeSpec { loops: Some(5000.0), ..EpisodeSpec::default() }, "episode.loops"),
        (
            EpisodeSpec { duration: Some(1.0), warmup_loops: Some(-1.0), ..EpisodeSpec::default() },
            "episode.warmup_loops",
        ),
        (EpisodeSpec { duration: Some(1.0), loops: Some(1.0), ..EpisodeSpec::default() }, "episode"),
    ] {
        match s.set_episode(episode) {
            Err(ScenarioError::Invalid { source_name, key: k, .. }) => {
                assert_eq!((source_name.as_str(), k.as_str()), ("t", key));
            }
            other => panic!("expected an error naming {key}, got {other:?}"),
        }
        assert_eq!((s.warmup(), s.duration()), (0.5 * period, 3.0 * period));
    }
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
    assert_mentions(&msg, &["episode.loops", "periodic"]);
}

#[test]
fn missing_duration_says_what_to_give() {
    let msg = error_of(&GOOD.replace("duration = 1.0", ""));
    assert_mentions(&msg, &["`episode`", "episode.duration", "episode.loops"]);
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

#[test]
fn plant_drag_in_the_old_array_form_says_how_to_write_it() {
    let msg = error_of(&format!("{GOOD}\n[plant]\ndrag = [0.5, 0.3, 0.0]\n"));
    assert_mentions(&msg, &["plant.drag", "drag = { dx ="]);
}

/// A value out of range names the line its key is written on, inside tables, inline tables
/// and arrays alike.
#[test]
fn a_value_error_names_the_line_of_its_key_when_the_file_writes_it() {
    let line_of = |text: &str| match Scenario::from_toml(text, "bad.toml") {
        Err(ScenarioError::Invalid { key, line, .. }) => (key, line),
        Err(other) => panic!("expected a value error, got `{other}`"),
        Ok(_) => panic!("expected an error for:\n{text}"),
    };
    let radius = GOOD.replace("radius = 1.8", "radius = -1.8");
    assert_eq!(line_of(&radius), ("trajectory.radius".into(), " (line 7)".into()));
    assert!(error_of(&radius).contains("key `trajectory.radius` (line 7) = -1.8"), "{}", error_of(&radius));
    let drag = format!("{GOOD}[plant]\ndrag = {{ dx = 0.4, dy = 0.3, dz = -1.0, kh = 0.0 }}\n");
    assert_eq!(line_of(&drag), ("plant.drag.dz".into(), " (line 10)".into()));
    let horizons = format!("{GOOD}[env]\nhorizons = [0.1,\n  -0.2]\n");
    let (key, line) = line_of(&horizons);
    assert!(key.starts_with("env.horizons") && line == " (line 10)", "{key}{line}");
    // A check across keys (the episode's step cap) names the key it reports.
    let long = GOOD.replace("duration = 1.0", "duration = 1e9");
    assert_eq!(line_of(&long), ("episode.duration".into(), " (line 4)".into()));
}

/// Rotor speeds exist with per-rotor actuation only: rotor-speed drag on an ideal plant would
/// silently be constant drag.
#[test]
fn rotor_speed_drag_on_an_ideal_plant_is_refused() {
    let text = format!(
        "{GOOD}[plant]\npreset = \"realistic\"\nactuation = \"ideal\"\nmotor_lag = false\ngyroscopic = false\n"
    );
    let msg = error_of(&text);
    assert_mentions(&msg, &["plant.drag_model", "rotor_speed", "constant", "ideal"]);
    let constant = text.replace("actuation = \"ideal\"", "actuation = \"ideal\"\ndrag_model = \"constant\"");
    Scenario::from_toml(&constant, "ok.toml").expect("constant drag flies an ideal plant");
}

#[test]
fn a_name_with_control_or_bidi_characters_is_refused_naming_the_character() {
    for (name, what) in [
        ("a\\u0000b", "U+0000 (NUL)"),
        ("a\\nb", "U+000A (newline)"),
        ("a\\u001b[2J", "U+001B (escape)"),
        ("ab\\u202Ec", "U+202E"),
    ] {
        let msg = error_of(&GOOD.replace(r#"name = "t""#, &format!(r#"name = "{name}""#)));
        assert_mentions(&msg, &["bad.toml", "key `name`", what]);
        assert!(!msg.chars().any(|c| c.is_control() || c == '\u{202e}'), "the error echoes it raw: {msg:?}");
    }
}
