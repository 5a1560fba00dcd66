//! Every scenario number has a finite range, the keys that multiply one env's cost have caps,
//! and `docs/scenarios.md` lists exactly the ranges the code checks.

use std::collections::BTreeMap;
use std::path::PathBuf;

use proptest::prelude::*;
use quadzen_sim::control::DragCoefficients;
use quadzen_sim::plant::{Actuation, DragModel, EstimateParams, NoiseParams, RateLoopParams, WindParams};
use quadzen_sim::scenario::bounds::{self, BOUNDS, Bound, LENGTHS, LIMITS};
use quadzen_sim::scenario::{ControllerSpec, EpisodeSpec, PlantPreset, PlantSpec, ScenarioFile};
use quadzen_sim::scenario::{EnvSpec, Randomize};
use quadzen_sim::trajectory::{CircleSpec, HeadingSpec, HoverSpec, LemniscateSpec, PathSpec, RampSpec, RandomSpec};
use quadzen_sim::{CrashLimits, InitialOffset, VehicleParams, scenario::Scenario};

// ---------------------------------------------------------------------------------------------
// Scenario text helpers

const CIRCLE: &str = r#"
name = "t"
[episode]
duration = 1.0
[controller]
drag = { dx = 0.544, dy = 0.386, dz = 0.0, kh = 0.009 }
[trajectory]
kind = "circle"
radius = 1.8
speed = 4.0
"#;

fn parse(text: &str) -> Result<Scenario, String> {
    Scenario::from_toml(text, "b.toml").map_err(|e| e.to_string())
}

fn accepted(text: &str) -> Scenario {
    parse(text).unwrap_or_else(|e| panic!("should be accepted: {e}\n{text}"))
}

/// The error for `text`, which must name `key` (as `key` or an element `key[i]`).
fn refused(text: &str, key: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("should be refused naming `{key}`:\n{text}"),
        Err(e) => {
            assert!(e.contains(&format!("`{key}`")) || e.contains(&format!("`{key}[")), "`{key}` not named in: {e}");
            e
        }
    }
}

/// The widest flight volume and position-error limit.
const WIDE_CRASH: &str = "[crash]\nground_z = -10000.0\nbox_min = [-10000.0, -10000.0, -10000.0]\n\
    box_max = [10000.0, 10000.0, 10000.0]\nmax_position_error = 10000.0\n";

/// A scenario in which `key` takes effect: the right trajectory and heading kind, loops or
/// a time.
fn base_for(key: &str) -> String {
    let circle = |extra: &str| format!("{CIRCLE}{extra}");
    let trajectory = |body: &str| CIRCLE.replace("kind = \"circle\"\nradius = 1.8\nspeed = 4.0\n", body);
    // A reference and a start must stay inside the flight volume, and a start within the
    // crash limit on the position error (2 m by default): the widest limits let every value
    // of the keys that place them fly.
    let wide = |body: &str| format!("{}{WIDE_CRASH}", trajectory(body));
    match key {
        "episode.loops" | "episode.warmup_loops" => CIRCLE.replace("duration = 1.0", "loops = 2\nwarmup_loops = 1"),
        "trajectory.position" => wide("kind = \"hover\"\n"),
        "crash.ground_z" => wide("kind = \"hover\"\nposition = [0.0, 0.0, 10000.0]\n"),
        // A random path of no extent sits at its centre, so the centre's ends fit the box.
        "trajectory.center" => wide("kind = \"random\"\nextent = [0.0, 0.0, 0.0]\n"),
        "initial.position" | "initial.position_spread" | "trajectory.radius" => circle(WIDE_CRASH),
        "trajectory.ramp.max_speed" | "trajectory.ramp.duration" => {
            trajectory("kind = \"circle\"\nramp = { max_speed = 5.0, duration = 30.0 }\n")
        }
        "trajectory.size" => wide("kind = \"lemniscate\"\n"),
        "trajectory.extent" => wide("kind = \"random\"\n"),
        "trajectory.terms"
        | "trajectory.min_period"
        | "trajectory.max_period"
        | "trajectory.v_max"
        | "trajectory.a_max" => trajectory("kind = \"random\"\n"),
        // The four coefficients come together, as in `[controller] drag`.
        k if k.starts_with("plant.drag.") => circle("[plant]\ndrag = { dx = 0.5, dy = 0.5, dz = 0.0, kh = 0.009 }\n"),
        "heading.psi" => circle("[heading]\nkind = \"constant\"\n"),
        "heading.psi0" | "heading.rate" => circle("[heading]\nkind = \"rate\"\nrate = 0.1\n"),
        _ => CIRCLE.to_string(),
    }
}

/// Sets the dotted `key` of `text` to `value`, creating tables on the way.
fn set(text: &str, key: &str, value: toml::Value) -> String {
    let mut table: toml::Table = text.parse().expect("base scenario is TOML");
    let mut parts: Vec<&str> = key.split('.').collect();
    let leaf = parts.pop().expect("a key");
    let mut t = &mut table;
    for p in parts {
        t = t
            .entry(p)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .expect("a table on the way");
    }
    t.insert(leaf.to_string(), value);
    toml::to_string(&table).expect("re-encodes")
}

/// The keys that take integers: their out-of-range values are the integers next to the ends.
const INTEGER_KEYS: &[&str] = &["trajectory.terms", "env.history_steps", "env.history_stride"];

/// `key` set to `x`: every element of an array key (its length from `shapes`), both ends of
/// a randomisation range.
fn with_value(key: &str, x: f64, shapes: &BTreeMap<String, usize>) -> String {
    let value = if INTEGER_KEYS.contains(&key) {
        toml::Value::Integer(x as i64)
    } else if key.starts_with("env.randomize.") {
        let lo = bound(key).min;
        toml::Value::Array(vec![toml::Value::Float(lo.min(x)), toml::Value::Float(x)])
    } else {
        match shapes.get(key) {
            Some(n) => toml::Value::Array(vec![toml::Value::Float(x); *n]),
            None => toml::Value::Float(x),
        }
    };
    set(&base_for(key), key, value)
}

fn bound(key: &str) -> Bound {
    *BOUNDS.iter().find(|b| b.key == key).unwrap_or_else(|| panic!("no bound for `{key}`"))
}

// ---------------------------------------------------------------------------------------------
// Every numeric key has a bound

/// Scenario files with every optional key given, one per trajectory and heading kind, so that
/// serialising them shows every key a file can hold.
fn full_files() -> Vec<ScenarioFile> {
    let plant = PlantSpec {
        preset: PlantPreset::Realistic,
        drag: Some(DragCoefficients { dx: 0.5, dy: 0.5, dz: 0.5, kh: 0.01 }),
        drag_model: Some(DragModel::Constant),
        torque_drag_a: Some([0.0; 3]),
        torque_drag_b: Some([0.0; 3]),
        actuation: Some(Actuation::Rotors),
        motor_lag: Some(true),
        gyroscopic: Some(true),
        rate_loop: Some(RateLoopParams::default()),
        latency: Some(0.0),
        noise: Some(NoiseParams::default()),
        wind: Some(WindParams::default()),
        estimate: Some(EstimateParams::default()),
        thrust_error: Some(0.0),
        thrust_error_rate: Some(0.0),
        thrust_error_std: Some(0.0),
        thrust_error_time_constant: Some(0.0),
        rotor_thrust_spread: Some([0.0; 4]),
        drag_quadratic: Some([0.0; 3]),
    };
    let range = Some([1.0, 1.0]);
    let env = EnvSpec {
        randomize: Randomize {
            mass_scale: range,
            drag_scale: range,
            kh_scale: range,
            motor_time_constant: range,
            latency: range,
            wind_speed: range,
            speed_scale: range,
            trajectory_seed: Some(true),
        },
        ..EnvSpec::default()
    };
    let file = |trajectory: PathSpec, heading: HeadingSpec| ScenarioFile {
        name: "full".into(),
        description: "every key".into(),
        seed: 1,
        episode: EpisodeSpec { duration: Some(1.0), loops: Some(1.0), warmup: Some(1.0), warmup_loops: Some(1.0) },
        vehicle: VehicleParams::default(),
        plant: plant.clone(),
        controller: ControllerSpec { mass: Some(0.61), ..ControllerSpec::default() },
        trajectory,
        heading,
        initial: InitialOffset::default(),
        crash: CrashLimits::default(),
        env: env.clone(),
    };
    let ramp = Some(RampSpec::default());
    vec![
        file(PathSpec::Hover(HoverSpec::default()), HeadingSpec::Constant { psi: 0.0 }),
        file(
            PathSpec::Circle(CircleSpec {
                speed: Some(4.0),
                ramp,
                tilt: Some(0.5),
                tilt_axis: Some(0.0),
                ..CircleSpec::default()
            }),
            HeadingSpec::Rate { psi0: 0.0, rate: 0.0 },
        ),
        file(
            PathSpec::Lemniscate(LemniscateSpec { speed: Some(4.0), ramp, ..LemniscateSpec::default() }),
            HeadingSpec::Velocity {},
        ),
        file(PathSpec::Random(RandomSpec::default()), HeadingSpec::default()),
    ]
}

/// Every numeric leaf of `table` by dotted key, with the array length (1 for a scalar).
fn numeric_keys(prefix: &str, table: &toml::Table, out: &mut BTreeMap<String, usize>) {
    for (k, v) in table {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Float(_) | toml::Value::Integer(_) => {
                out.insert(key, 1);
            }
            toml::Value::Array(xs) if xs.iter().all(|x| x.is_float() || x.is_integer()) => {
                out.insert(key, xs.len());
            }
            toml::Value::Table(t) => numeric_keys(&key, t, out),
            _ => {}
        }
    }
}

/// Numeric keys of a scenario file and their array lengths (1 for scalars). Seeds are any
/// u64 and have no bound.
fn all_numeric_keys() -> BTreeMap<String, usize> {
    let mut keys = BTreeMap::new();
    for file in full_files() {
        let text = toml::to_string(&file).expect("serialises");
        numeric_keys("", &text.parse().expect("TOML"), &mut keys);
    }
    keys.remove("seed");
    keys.remove("trajectory.seed");
    keys
}

/// The array keys and their lengths, for `with_value`.
fn shapes() -> BTreeMap<String, usize> {
    let mut shapes = all_numeric_keys();
    shapes.retain(|k, n| *n > 1 || k == "env.horizons");
    shapes
}

#[test]
fn every_numeric_key_has_a_bound_and_every_bound_is_a_key() {
    let keys: Vec<String> = all_numeric_keys().into_keys().collect();
    let mut bounded: Vec<String> = BOUNDS.iter().map(|b| b.key.to_string()).collect();
    bounded.sort();
    assert_eq!(keys, bounded);
    assert!(keys.len() > 70, "{keys:?}");
}

// ---------------------------------------------------------------------------------------------
// Every bound is checked: outside and non-finite refused naming the key, the ends accepted

/// Ends that another key's default forbids in `base_for`'s scenario; each is checked with a
/// suitable partner in its own test below.
const ENDS_HELD_BY_ANOTHER_KEY: &[&str] = &[
    "vehicle.rotor_thrust_min", // max above the default vehicle's rotor maximum
    "controller.rate_hz",       // max above the default rate loop; min gives > 1000 physics steps
    "plant.rate_loop.rate_hz",  // min below the default control rate
    "crash.box_min",            // max at or above crash.box_max
    "crash.box_max",            // min at or below crash.box_min
    "trajectory.min_period",    // max above trajectory.max_period
    "trajectory.max_period",    // min below trajectory.min_period
];

#[test]
fn values_outside_every_bound_and_non_finite_values_are_refused_naming_the_key() {
    let shapes = shapes();
    for b in BOUNDS {
        let below = if b.min_exclusive { b.min } else { b.min.next_down() };
        let outside = if INTEGER_KEYS.contains(&b.key) {
            vec![b.min - 1.0, b.max + 1.0]
        } else {
            vec![below, b.max.next_up(), b.max * 2.0 + 1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300]
        };
        for x in outside {
            let msg = refused(&with_value(b.key, x, &shapes), b.key);
            if !INTEGER_KEYS.contains(&b.key) && !b.key.starts_with("env.randomize.") && x.is_finite() {
                assert!(msg.contains(&b.allowed()), "{} = {x}: {msg} lacks the range `{}`", b.key, b.allowed());
            }
        }
    }
}

#[test]
fn the_ends_of_every_bound_are_accepted() {
    let shapes = shapes();
    for b in BOUNDS.iter().filter(|b| !ENDS_HELD_BY_ANOTHER_KEY.contains(&b.key)) {
        let low = if b.min_exclusive { b.min.next_up() } else { b.min };
        for x in [low, b.max] {
            accepted(&with_value(b.key, x, &shapes));
        }
    }
}

#[test]
fn ends_held_by_another_key_are_accepted_with_a_partner_that_allows_them() {
    let heavy = format!("{CIRCLE}[vehicle]\nmass = 100.0\nthrust_to_weight = 30.0\nrotor_thrust_min = 1000.0\n");
    accepted(&heavy); // rotor maximum 30 * 100 * 9.81 / 4 = 7357 N
    let fast = format!("{CIRCLE}[plant.rate_loop]\nrate_hz = 20000.0\n");
    accepted(&fast.replace("[controller]", "[controller]\nrate_hz = 20000.0"));
    accepted(&fast.replace("[controller]", "[controller]\nrate_hz = 20.0"));
    let slow = format!("{CIRCLE}[plant.rate_loop]\nrate_hz = 50.0\n");
    accepted(&slow.replace("[controller]", "[controller]\nrate_hz = 50.0"));
    accepted(&format!(
        "{CIRCLE}[crash]\nbox_min = [-10000.0, -10000.0, -10000.0]\nbox_max = [10000.0, 10000.0, 10000.0]\n"
    ));
    let random = base_for("trajectory.min_period");
    accepted(&set(
        &set(&random, "trajectory.max_period", toml::Value::Float(3600.0)),
        "trajectory.min_period",
        toml::Value::Float(3600.0),
    ));
    let tiny = f64::MIN_POSITIVE;
    accepted(&set(&set(&random, "trajectory.min_period", tiny.into()), "trajectory.max_period", tiny.into()));
}

#[test]
fn a_crash_box_that_is_empty_is_refused() {
    refused(&format!("{CIRCLE}[crash]\nbox_min = [0.0, 0.0, 5.0]\nbox_max = [1.0, 1.0, 5.0]\n"), "crash.box_min[2]");
}

// ---------------------------------------------------------------------------------------------
// The keys that multiply cost

fn rates(rate_loop_hz: f64, control_hz: f64) -> String {
    CIRCLE.replace(
        "[controller]",
        &format!("[plant.rate_loop]\nrate_hz = {rate_loop_hz:?}\n[controller]\nrate_hz = {control_hz:?}"),
    )
}

#[test]
fn a_vanishing_control_rate_is_refused_naming_key_value_and_range() {
    let msg = refused(&rates(1000.0, 1e-300), "controller.rate_hz");
    for part in ["b.toml", "1e-300", "1000 physics steps per control step", "plant.rate_loop.rate_hz / 1000 = 1"] {
        assert!(msg.contains(part), "`{part}` not in: {msg}");
    }
    assert!(msg.len() < 400, "{msg}");
}

#[test]
fn physics_steps_per_control_step_are_capped_at_1000() {
    for loop_hz in [1000.0, 4000.0, 20_000.0] {
        let lowest = loop_hz / 1000.0;
        let s = accepted(&rates(loop_hz, lowest));
        assert_eq!(s.physics_steps_per_control_step(), 1000);
        assert_eq!(s.cost().physics_steps_per_control_step, 1000);
        // Half a step more rounds up to 1001.
        refused(&rates(loop_hz, loop_hz / 1000.5001), "controller.rate_hz");
        assert_eq!(accepted(&rates(loop_hz, loop_hz)).physics_steps_per_control_step(), 1);
        refused(&rates(loop_hz, loop_hz.next_up()), "controller.rate_hz");
    }
    // The shipped scenarios: 1/55 s in 18 steps of 1.01 ms (docs/plant.md).
    assert_eq!(accepted(CIRCLE).physics_steps_per_control_step(), 18);
}

#[test]
fn the_rate_loop_rate_is_bounded_at_both_ends() {
    accepted(&rates(50.0, 50.0));
    refused(&rates(50.0f64.next_down(), 20.0), "plant.rate_loop.rate_hz");
    accepted(&rates(20_000.0, 55.0));
    refused(&rates(20_000.0f64.next_up(), 55.0), "plant.rate_loop.rate_hz");
    refused(&rates(1e300, 55.0), "plant.rate_loop.rate_hz");
}

#[test]
fn flight_times_are_bounded_at_both_ends() {
    let long = CIRCLE.replace("duration = 1.0", "duration = 3600.0\nwarmup = 3600.0");
    let s = accepted(&long);
    assert_eq!(s.cost().control_steps_per_episode, 7200 * 55);
    refused(&CIRCLE.replace("duration = 1.0", "duration = 3600.001"), "episode.duration");
    refused(&CIRCLE.replace("duration = 1.0", "duration = 1.0\nwarmup = 3600.001"), "episode.warmup");
    refused(&CIRCLE.replace("duration = 1.0", "duration = 1e300"), "episode.duration");
}

#[test]
fn control_steps_per_episode_are_capped_at_ten_million() {
    let at = |duration: &str| rates(20_000.0, 20_000.0).replace("duration = 1.0", duration);
    let s = accepted(&at("duration = 500.0"));
    assert_eq!(s.cost().control_steps_per_episode, 10_000_000);
    assert_eq!(s.total_steps(), 10_000_000);
    let msg = refused(&at("duration = 500.001"), "episode.duration");
    assert!(msg.contains("10000000 control steps per episode"), "{msg}");
    refused(&at("duration = 400.0\nwarmup = 100.001"), "episode.duration");
    // Loops name themselves.
    let loops = rates(20_000.0, 20_000.0).replace("duration = 1.0", "loops = 200.0");
    refused(&loops, "episode.loops"); // 200 loops of 2.83 s = 565 s at 20 kHz
}

#[test]
fn loops_are_bounded_in_number_and_in_the_time_they_take() {
    let loops = |n: &str, trajectory: &str| {
        let text = CIRCLE.replace("duration = 1.0", n).replace("radius = 1.8\nspeed = 4.0", trajectory);
        format!("{text}{WIDE_CRASH}")
    };
    let paper = "radius = 1.8\nspeed = 4.0"; // 2.83 s a loop
    accepted(&loops("loops = 1000.0", paper));
    refused(&loops("loops = 1000.001", paper), "episode.loops");
    accepted(&loops("loops = 1.0\nwarmup_loops = 1000.0", paper));
    refused(&loops("loops = 1.0\nwarmup_loops = 1000.001", paper), "episode.warmup_loops");
    // A slow, wide circle: 2 pi 100 m / 1 m/s = 628 s a loop, so six loops exceed an hour.
    let slow = "radius = 100.0\nspeed = 1.0";
    accepted(&loops("loops = 5.0", slow));
    let msg = refused(&loops("loops = 6.0", slow), "episode.loops");
    assert!(msg.contains("3600"), "{msg}");
    refused(&loops("loops = 1.0\nwarmup_loops = 6.0", slow), "episode.warmup_loops");
}

#[test]
fn latency_queues_are_capped_at_1000_commands() {
    let at = |hz: f64, latency: f64| {
        rates(hz, hz).replace("[controller]", &format!("[plant]\nlatency = {latency:?}\n[controller]"))
    };
    accepted(&at(2000.0, 0.5));
    let msg = refused(&at(2000.0, 0.5001), "plant.latency");
    assert!(msg.contains("1000 commands in flight") && msg.contains("0.5001"), "{msg}");
    accepted(&at(1000.0, 1.0));
    let randomized = |hi: f64| format!("{}[env.randomize]\nlatency = [0.0, {hi:?}]\n", rates(2000.0, 2000.0));
    accepted(&randomized(0.5));
    refused(&randomized(0.5001), "env.randomize.latency");
    refused(&at(55.0, 1.001), "plant.latency");
}

#[test]
fn random_trajectory_terms_are_capped() {
    let random = base_for("trajectory.terms");
    accepted(&set(&random, "trajectory.terms", toml::Value::Integer(64)));
    let msg = refused(&set(&random, "trajectory.terms", toml::Value::Integer(65)), "trajectory.terms");
    assert!(msg.contains("between 1 and 64"), "{msg}");
    refused(&set(&random, "trajectory.terms", toml::Value::Integer(0)), "trajectory.terms");
    refused(&set(&random, "trajectory.terms", toml::Value::Integer(-1)), "trajectory.terms");
    refused(&set(&random, "trajectory.terms", toml::Value::Integer(i64::MAX)), "trajectory.terms");
}

#[test]
fn observation_horizons_are_capped_in_number_and_time() {
    let horizons = |hs: &[f64]| format!("{CIRCLE}[env]\nhorizons = {hs:?}\n");
    let s = accepted(&horizons(&[10.0; 16]));
    assert_eq!(quadzen_sim::env::observation_space(s.env()).len(), 3 + 3 + 9 + 3 + 16 * 3 + 4 + 4);
    let msg = refused(&horizons(&[0.1; 17]), "env.horizons");
    assert!(msg.contains("(17 entries)") && msg.contains("between 0 and 16"), "{msg}");
    accepted(&horizons(&[]));
    refused(&horizons(&[0.1, 10.001]), "env.horizons[1]");
}

#[test]
fn ramp_times_are_bounded() {
    let ramp = base_for("trajectory.ramp.duration");
    accepted(&ramp.replace("duration = 30.0", "duration = 3600.0"));
    refused(&ramp.replace("duration = 30.0", "duration = 3600.001"), "trajectory.ramp.duration");
    refused(&ramp.replace("duration = 30.0", "duration = 0.0"), "trajectory.ramp.duration");
}

// ---------------------------------------------------------------------------------------------
// String lengths

#[test]
fn names_and_descriptions_have_length_caps() {
    let named = |name: &str| CIRCLE.replace("name = \"t\"", &format!("name = \"{name}\""));
    accepted(&named(&"n".repeat(64)));
    refused(&named(&"n".repeat(65)), "name");
    refused(&named(""), "name");
    // Bytes, not characters: 32 two-byte characters fit, 33 do not.
    accepted(&named(&"é".repeat(32)));
    refused(&named(&"é".repeat(33)), "name");
    let described = |n: usize| format!("description = \"{}\"\n{CIRCLE}", "d".repeat(n));
    accepted(&described(1024));
    refused(&described(1025), "description");
}

#[test]
fn a_ten_mebibyte_description_is_refused_without_echoing_it() {
    let text = format!("description = \"{}\"\n{CIRCLE}", "x".repeat(10 << 20));
    let msg = refused(&text, "description");
    assert!(msg.contains("(10485760 bytes)") && msg.contains("between 0 and 1024"), "{}", &msg[..msg.len().min(300)]);
    assert!(msg.len() < 200, "the message is {} bytes", msg.len());
}

// ---------------------------------------------------------------------------------------------
// Shipped scenarios and the cost

fn repo() -> PathBuf {
    // At run time: cargo sets it for the test, while the value compiled in may name another
    // checkout whose build this binary is (CI's clone shares the target dir).
    PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
}

#[test]
fn every_shipped_scenario_is_inside_the_bounds_and_cheap() {
    let mut n = 0;
    for entry in std::fs::read_dir(repo().join("scenarios")).expect("scenarios/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).expect("readable");
            let s = accepted(&text);
            let cost = s.cost();
            // 1 kHz over 55 Hz; the paper preset's 4 kHz rate loop (P §VII-A) over 55 Hz.
            let want = if s.plant().rate_loop.rate_hz == 4000.0 { 73 } else { 18 };
            assert_eq!(cost.physics_steps_per_control_step, want, "{}", path.display());
            assert_eq!(cost.control_steps_per_episode, s.total_steps() as u64);
            assert!(cost.bytes_per_env < 16 << 10, "{}: {cost:?}", path.display());
            n += 1;
        }
    }
    assert!(n >= 9);
}

#[test]
fn bytes_per_env_grow_with_what_allocates_per_env_and_stay_bounded() {
    let small = accepted(&format!("{CIRCLE}[env]\nhorizons = []\n")).cost().bytes_per_env;
    let default = accepted(CIRCLE).cost().bytes_per_env;
    assert!(small < default);
    let latency = accepted(&format!("{CIRCLE}[plant]\nlatency = 1.0\n")).cost().bytes_per_env;
    assert!(latency >= default + 55 * 64, "{latency} vs {default}");
    let random = base_for("trajectory.terms");
    let few = accepted(&random).cost().bytes_per_env;
    let many = accepted(&set(&random, "trajectory.terms", toml::Value::Integer(64))).cost().bytes_per_env;
    assert_eq!(many - few, 3 * 61 * 24);
    // The most one env can hold: 16 horizons, 64 terms, 1000 commands in flight.
    let worst = set(
        &set(&rates(1000.0, 1000.0), "env.horizons", toml::Value::Array(vec![toml::Value::Float(1.0); 16])),
        "plant.latency",
        toml::Value::Float(1.0),
    );
    let mut random_path = toml::Table::new();
    random_path.insert("kind".into(), "random".into());
    random_path.insert("terms".into(), toml::Value::Integer(64));
    let worst = set(&worst, "trajectory", toml::Value::Table(random_path));
    let bytes = accepted(&worst).cost().bytes_per_env;
    assert!((64 << 10..200 << 10).contains(&bytes), "{bytes}");
}

// ---------------------------------------------------------------------------------------------
// docs/scenarios.md against the table

/// The table rows of `docs/scenarios.md` by the `## ` section they stand in: cells trimmed.
fn doc_rows() -> Vec<(String, Vec<String>)> {
    let text = std::fs::read_to_string(repo().join("docs/scenarios.md")).expect("docs/scenarios.md");
    let mut section = String::new();
    let mut rows = Vec::new();
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            section = h.trim().to_string();
        } else if line.starts_with('|') && !line.starts_with("|---") {
            let cells: Vec<String> = line.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect();
            rows.push((section.clone(), cells));
        }
    }
    rows
}

fn unquote(cell: &str) -> Option<&str> {
    cell.strip_prefix('`')?.strip_suffix('`')
}

/// `[a, b]` or `(a, b]` as (min, min_exclusive, max).
fn interval(cell: &str) -> (f64, bool, f64) {
    let exclusive = match cell.chars().next() {
        Some('(') => true,
        Some('[') => false,
        _ => panic!("not an interval: {cell}"),
    };
    let inner = cell[1..].strip_suffix(']').unwrap_or_else(|| panic!("not an interval: {cell}"));
    let (a, b) = inner.split_once(',').unwrap_or_else(|| panic!("not an interval: {cell}"));
    let num = |s: &str| s.trim().parse::<f64>().unwrap_or_else(|e| panic!("{cell}: {e}"));
    (num(a), exclusive, num(b))
}

fn assert_row_matches(b: &Bound, cells: &[String]) {
    let (min, exclusive, max) = interval(&cells[1]);
    assert_eq!((min, exclusive, max), (b.min, b.min_exclusive, b.max), "docs/scenarios.md row `{}`", b.key);
    let unit = if cells[2] == "—" { "" } else { cells[2].as_str() };
    assert_eq!(unit, b.unit, "docs/scenarios.md unit of `{}`", b.key);
}

#[test]
fn docs_scenarios_md_lists_exactly_the_bounds_lengths_and_limits_of_the_code() {
    let rows = doc_rows();
    let (mut values, mut lengths, mut limits) = (Vec::new(), Vec::new(), Vec::new());
    for (section, cells) in &rows {
        match (section.as_str(), unquote(&cells[0])) {
            ("Lengths", Some(key)) => lengths.push((key.to_string(), cells.clone())),
            ("Limits across keys", _) if !cells[0].is_empty() && cells[0] != "quantity" => {
                limits.push((cells[0].clone(), cells[2].replace(',', "")))
            }
            (_, Some(key)) => values.push((key.to_string(), cells.clone())),
            _ => {}
        }
    }
    let check = |documented: &[(String, Vec<String>)], table: &[Bound], what: &str| {
        let keys: Vec<&str> = documented.iter().map(|(k, _)| k.as_str()).collect();
        let expected: Vec<&str> = table.iter().map(|b| b.key).collect();
        assert_eq!(keys, expected, "{what}: the rows of docs/scenarios.md, in order, against the code");
        for ((_, cells), b) in documented.iter().zip(table) {
            assert_row_matches(b, cells);
        }
    };
    check(&values, BOUNDS, "numeric keys");
    check(&lengths, LENGTHS, "lengths");
    let documented: Vec<(String, u64)> =
        limits.iter().map(|(n, m)| (n.clone(), m.parse().unwrap_or_else(|e| panic!("{n}: {m}: {e}")))).collect();
    let expected: Vec<(String, u64)> = LIMITS.iter().map(|l| (l.name.to_string(), l.max)).collect();
    assert_eq!(documented, expected, "limits across keys");
    assert_eq!(bounds::PHYSICS_STEPS_PER_CONTROL_STEP.max, 1000);
}

// ---------------------------------------------------------------------------------------------
// Properties

/// Values near the ends of `b`, far outside it, and any bit pattern at all.
fn probe(b: Bound) -> impl Strategy<Value = f64> {
    prop_oneof![
        (-4i32..=4).prop_map(move |k| step(b.min, k)),
        (-4i32..=4).prop_map(move |k| step(b.max, k)),
        any::<u64>().prop_map(f64::from_bits),
        (b.min - 1.0..b.max + 1.0),
    ]
}

/// `x` moved `k` representable values up (k > 0) or down.
fn step(mut x: f64, k: i32) -> f64 {
    for _ in 0..k.unsigned_abs() {
        x = if k > 0 { x.next_up() } else { x.next_down() };
    }
    x
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// No value outside its key's bound is ever accepted, and a value inside is refused only
    /// for a relation with another key (`ENDS_HELD_BY_ANOTHER_KEY`).
    #[test]
    fn a_value_is_accepted_only_inside_its_bound(
        (i, x) in (0..BOUNDS.len()).prop_flat_map(|i| (Just(i), probe(BOUNDS[i])))
    ) {
        let b = BOUNDS[i];
        prop_assume!(!INTEGER_KEYS.contains(&b.key));
        let text = with_value(b.key, x, &shapes());
        let result = parse(&text);
        if !b.contains(x) {
            prop_assert!(result.is_err(), "{} = {x:e} accepted", b.key);
        } else if !ENDS_HELD_BY_ANOTHER_KEY.contains(&b.key) {
            prop_assert!(result.is_ok(), "{} = {x:e} refused: {:?}", b.key, result.err());
        }
    }

    /// A pair of rates is accepted exactly when both are in range, the control rate is not
    /// above the rate loop's and a control step runs at most 1000 physics steps; then the
    /// cost counts those steps.
    #[test]
    fn rate_pairs_are_accepted_exactly_when_the_physics_steps_are_capped(
        loop_exp in 1.5f64..4.5, control_exp in -3.0f64..4.5
    ) {
        let (loop_hz, control_hz) = (10f64.powf(loop_exp), 10f64.powf(control_exp));
        let steps = (1.0 / control_hz * loop_hz).round().max(1.0);
        let ok = (50.0..=20_000.0).contains(&loop_hz) && control_hz <= loop_hz && steps <= 1000.0;
        match parse(&rates(loop_hz, control_hz)) {
            Ok(s) => {
                prop_assert!(ok, "{loop_hz} / {control_hz} accepted");
                prop_assert_eq!(s.physics_steps_per_control_step(), steps as u64);
                prop_assert!(s.cost().bytes_per_env < 64 << 10);
            }
            Err(e) => prop_assert!(!ok, "{loop_hz} / {control_hz} refused: {e}"),
        }
    }
}
