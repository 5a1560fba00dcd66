//! The vertical-loop family of docs/plant.md#vertical-loops: 2 m loops at 5 m/s, where the top
//! of the loop is within 2 to 3 m/s^2 of free fall, flown for one warm-up and five measured
//! loops with turning and oblique headings under both controllers.
//!
//! What crashes them on the realistic plant is the motors' 33 ms lag, not the mixer's torque
//! budget: the mixer already spends the rotors' range on roll and pitch first, moves the
//! collective for them (airmode) and lets yaw give, and with motors of 10 ms the same plant,
//! controller and mixer fly every member. The first test holds that; the second is the goal
//! of issue 26 (defect 2) on the realistic plant itself, which is not met yet.

use quadzen_sim::scenario::Scenario;

/// `scenarios/circle.toml`'s plant, with `vehicle` appended (a `[vehicle]` table or nothing).
fn plant(vehicle: &str) -> String {
    format!(
        "[plant]\npreset = \"realistic\"\ndrag_model = \"rotor_speed\"\n\
         drag = {{ dx = 0.468, dy = 0.332, dz = 0.0, kh = 0.009 }}\n\
         actuation = \"rotors\"\nmotor_lag = true\ngyroscopic = true\n{vehicle}"
    )
}

#[derive(Debug, Clone, Copy)]
enum Heading {
    Rate(f64),
    Constant(f64),
}

/// A representative subset of the family: the issue's x-z loop at +0.5 rad/s, the y-z loops
/// that crashed both controllers, the fastest turn, and an oblique constant heading.
const SUBSET: [(&str, Heading); 5] = [
    ("vertical_xz", Heading::Rate(0.5)),
    ("vertical_xz", Heading::Rate(-1.0)),
    ("vertical_xz", Heading::Constant(0.4)),
    ("vertical_yz", Heading::Rate(0.5)),
    ("vertical_yz", Heading::Rate(-1.0)),
];

fn scenario(plant: &str, variant: &str, plane: &str, heading: Heading) -> Scenario {
    let heading = match heading {
        Heading::Rate(r) => format!("kind = \"rate\"\nrate = {r:?}"),
        Heading::Constant(psi) => format!("kind = \"constant\"\npsi = {psi:?}"),
    };
    let text = format!(
        r#"name = "loop"
[episode]
loops = 5
warmup_loops = 1
{plant}
[controller]
variant = "{variant}"
rate_hz = 55.0
drag = {{ dx = 0.544, dy = 0.386, dz = 0.0, kh = 0.009 }}
[trajectory]
kind = "circle"
center = [0.0, 0.0, 4.0]
radius = 2.0
speed = 5.0
plane = "{plane}"
[heading]
{heading}
"#
    );
    Scenario::from_toml(&text, "loop").unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// Each member's E_a under both controllers; the lines of those that crashed or where the
/// drag-aware controller tracks worse than the drag-unaware one.
fn broken(plant: &str) -> Vec<String> {
    let mut broken = Vec::new();
    for (plane, heading) in SUBSET {
        let [aware, unaware] =
            ["drag-aware", "no-drag"].map(|v| quadzen_sim::fly(&scenario(plant, v, plane, heading), |_, _| {}));
        let what = format!(
            "{plane}, {heading:?}: drag-aware {:?} / {:?}, drag-unaware {:?} / {:?}",
            aware.e_a(),
            aware.crash,
            unaware.e_a(),
            unaware.crash
        );
        eprintln!("{what}");
        match (aware.e_a(), unaware.e_a()) {
            (Some(a), Some(u)) if a <= u => {}
            _ => broken.push(what),
        }
    }
    broken
}

/// With motors of 10 ms (the realistic plant otherwise) every member of the subset flies its
/// five loops under both controllers, the drag-aware one tracking better: the controller, the
/// rate loop and the mixer's priorities have the authority the loop needs once the thrust
/// follows its command. Catches a mixer that gives up roll or pitch before yaw at the top of
/// the loop (the mutant `mixer-yaw-unclamped`); the collective's part is the mixer's unit
/// tests' (a collective never moved, `mixer-collective-unclamped`, still flies these).
#[test]
fn the_loop_family_flies_when_the_motors_follow() {
    let broken = broken(&plant("[vehicle]\nmotor_time_constant = 0.010"));
    assert!(broken.is_empty(), "{} broke:\n{}", broken.len(), broken.join("\n"));
}

/// The goal on the realistic plant's own 33 ms motors. Fails today:
/// see docs/plant.md#vertical-loops.
#[test]
#[ignore = "issue 26 defect 2 is open: with 33 ms motors 11 of the family's 36 flights crash (docs/plant.md#vertical-loops)"]
fn the_loop_family_flies_on_the_realistic_plant() {
    let broken = broken(&plant(""));
    assert!(broken.is_empty(), "{} broke:\n{}", broken.len(), broken.join("\n"));
}
