//! `[initial]`: a flight starts at the reference plus an offset, fixed or drawn at every reset,
//! and the controller recovers from it.

mod common;

use std::sync::Arc;

use quadzen_sim::env::TrackEnv;
use quadzen_sim::frames::Vec3;
use quadzen_sim::{fly, scenario::Scenario};

/// A 4 m/s circle on the ideal plant with `initial` as its `[initial]` section.
fn circle(initial: &str) -> Arc<Scenario> {
    let text = format!(
        "name = \"i\"\nseed = 5\n[episode]\nduration = 4.0\n[plant]\npreset = \"ideal\"\n\
         [trajectory]\nkind = \"circle\"\nradius = 1.8\nspeed = 4.0\n[initial]\n{initial}"
    );
    Arc::new(Scenario::from_toml(&text, "test").unwrap_or_else(|e| panic!("{e}")))
}

fn close(a: &Vec3, b: &Vec3) -> bool {
    (a - b).norm() < 1e-12
}

/// The start is the reference's state at t = 0 plus the offset: position, velocity and rates
/// added, the attitude turned by the body-frame rotation vector after the reference's.
#[test]
fn a_fixed_offset_moves_the_start_off_the_reference() {
    let on = *circle("").flight().plant().state();
    let off = *circle(
        "position = [0.3, -0.2, 0.1]\nvelocity = [1.0, 0.0, -0.5]\nattitude = [0.2, -0.1, 0.3]\nrates = [1.0, 2.0, -3.0]",
    )
    .flight()
    .plant()
    .state();
    assert!(close(&(off.p - on.p), &Vec3::new(0.3, -0.2, 0.1)), "{:?}", off.p - on.p);
    assert!(close(&(off.v - on.v), &Vec3::new(1.0, 0.0, -0.5)));
    assert!(close(&(off.w - on.w), &Vec3::new(1.0, 2.0, -3.0)));
    let turn = on.q.inverse() * off.q;
    assert!(close(&turn.scaled_axis(), &Vec3::new(0.2, -0.1, 0.3)), "{:?}", turn.scaled_axis());
    // And nothing else moves: with no offset the start is exactly the reference's.
    let flat = circle("").flight().reference_now();
    assert!(close(&on.p, &flat.p) && close(&on.v, &flat.v));
}

/// With spreads, every reset draws a new start in the box `offset ± spread`: the same seed the
/// same start, another seed another one; a fixed offset is the same at every seed.
#[test]
fn spreads_draw_a_new_start_per_reset_seed() {
    let s = circle("position = [0.1, 0.0, 0.0]\nposition_spread = [0.2, 0.2, 0.1]\nattitude_spread = [0.3, 0.3, 0.0]");
    let start = |seed: u64| {
        let mut f = s.flight();
        f.reset(seed);
        let st = *f.plant().state();
        (st.p - f.reference_now().p, st.q)
    };
    let q_ref = {
        let mut f = circle("").flight();
        f.reset(0);
        f.plant().state().q
    };
    let mut draws = Vec::new();
    for seed in 0..64 {
        let (dp, q) = start(seed);
        assert!((dp.x - 0.1).abs() <= 0.2 && dp.y.abs() <= 0.2 && dp.z.abs() <= 0.1, "seed {seed}: {dp:?}");
        let turn = (q_ref.inverse() * q).scaled_axis();
        assert!(turn.x.abs() <= 0.3 + 1e-12 && turn.y.abs() <= 0.3 + 1e-12 && turn.z.abs() < 1e-12, "{turn:?}");
        assert_eq!(start(seed), (dp, q), "seed {seed} drew two starts");
        draws.push(dp);
    }
    // 64 uniform draws per axis span most of the box: not a constant, not stuck at the centre.
    let span = |f: fn(&Vec3) -> f64| {
        let xs: Vec<f64> = draws.iter().map(f).collect();
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min)
    };
    assert!(span(|d| d.x) > 0.3 && span(|d| d.y) > 0.3 && span(|d| d.z) > 0.15);

    let fixed = circle("position = [0.1, 0.0, 0.0]");
    let p = |seed| {
        let mut f = fixed.flight();
        f.reset(seed);
        f.plant().state().p - f.reference_now().p
    };
    assert_eq!(p(1), p(2));
}

/// The env's reset seed draws the start: two seeds, two first observations; the info's true
/// |E_p| after reset is the drawn offset.
#[test]
fn env_resets_draw_the_start_from_their_seed() {
    let s = circle("position_spread = [0.4, 0.4, 0.2]");
    let mut env = TrackEnv::new(s, 0);
    let mut obs = vec![0.0; env.observation_len()];
    let a = env.reset(Some(1), &mut obs);
    let obs_a = obs.clone();
    let b = env.reset(Some(2), &mut obs);
    assert_ne!(obs_a, obs);
    assert!(a.e_p > 0.0 && b.e_p > 0.0 && a.e_p != b.e_p, "{} {}", a.e_p, b.e_p);
    assert_eq!(env.reset(Some(1), &mut obs).e_p, a.e_p);
}

/// The baseline recovers from a start 0.5 m off, 1 m/s the wrong way and tilted 0.3 rad: the
/// error starts at the offset and is back under 2 cm within 3 s (on the ideal plant the
/// controller tracks to integrator order once recovered).
#[test]
fn the_baseline_recovers_from_a_bad_start() {
    let s = circle("position = [0.5, 0.0, 0.0]\nvelocity = [0.0, -1.0, 0.0]\nattitude = [0.3, 0.0, 0.0]");
    let mut errors = Vec::new();
    let report = fly(&s, |rec, _| errors.push((rec.t, rec.e_p)));
    assert_eq!(report.crash, None);
    assert!((errors[0].1 - 0.5).abs() < 1e-9, "first error {}", errors[0].1);
    let late = errors.iter().filter(|(t, _)| *t > 3.0).map(|(_, e)| *e).fold(0.0, f64::max);
    assert!(late < 0.02, "error after 3 s: {late} m");
    let on_reference = fly(&circle(""), |_, _| {});
    assert!(report.e_a().unwrap_or(0.0) > 10.0 * on_reference.e_a().unwrap_or(f64::INFINITY));
}

/// A start that could lie beyond the crash limit would end every episode at once: refused,
/// naming the key and the limit. Out-of-range values and unknown keys name theirs.
#[test]
fn impossible_starts_are_refused_naming_the_key() {
    let err = |initial: &str| {
        let text = format!(
            "name = \"i\"\n[episode]\nduration = 1.0\n[trajectory]\nkind = \"hover\"\nposition = [0.0, 0.0, 2.0]\n[initial]\n{initial}"
        );
        Scenario::from_toml(&text, "mine.toml").err().map(|e| e.to_string()).unwrap_or_default()
    };
    let e = err("position = [1.5, 0.0, 0.0]\nposition_spread = [0.6, 0.0, 0.0]");
    assert!(e.contains("initial.position") && e.contains("crash.max_position_error = 2"), "{e}");
    assert!(err("position = [1.5, 0.0, 0.0]").is_empty());
    let e = err("attitude = [4.0, 0.0, 0.0]");
    assert!(e.contains("initial.attitude[0]") && e.contains("4"), "{e}");
    let e = err("rates_spread = [-1.0, 0.0, 0.0]");
    assert!(e.contains("initial.rates_spread[0]"), "{e}");
    let e = err("orientation = [0.0, 0.0, 0.0]");
    assert!(e.contains("orientation") && e.contains("attitude"), "{e}");
}

/// `scenarios/recover.toml` is a task the baseline can do, and leaves something to learn: over
/// 64 resets, each a new start and mass, it never crashes, and it ends within the mass
/// mismatch's hover offset of the point, g 0.2 / k_p,z = 13 cm at ±20 % (plus 2 cm of noise
/// and settling), which a residual policy can remove. The starts are spread (the mean first
/// |E_p| is tens of centimetres).
#[test]
fn the_recover_scenario_is_recoverable_by_the_baseline_from_every_start() {
    let text = common::text("recover");
    let s = Arc::new(Scenario::from_toml(&text, "recover.toml").unwrap_or_else(|e| panic!("{e}")));
    let mut env = TrackEnv::new(s, 0);
    let mut obs = vec![0.0; env.observation_len()];
    let (mut first, mut worst_last) = (0.0, 0.0_f32);
    for seed in 0..64 {
        first += env.reset(Some(seed), &mut obs).e_p / 64.0;
        let mut last = 0.0;
        while !env.done() {
            let r = env.step(&[0.0; 4], &mut obs);
            assert_eq!(r.info.crash, 0, "seed {seed} crashed at t = {}", r.info.t);
            last = r.info.e_p;
        }
        worst_last = worst_last.max(last);
    }
    assert!(first > 0.2, "mean start error {first} m");
    assert!(worst_last < 0.15, "worst final error {worst_last} m");
}
