//! The observation's memory (`[env] history_steps`, `history_stride`, `integral_tau`) in a
//! flying env: off, the observation is the default one bit for bit; on, its first values are
//! still that observation, each history entry repeats what an earlier observation showed, and
//! the integral sums the position errors shown.

use std::sync::Arc;

use quadzen_sim::env::{AutoresetMode, BatchOutput, TrackEnvBatch};
use quadzen_sim::scenario::Scenario;

fn scenario(env: &str) -> Arc<Scenario> {
    let text = format!(
        "name = \"t\"\n[episode]\nduration = 1.0\n[plant]\npreset = \"realistic\"\nlatency = 0.02\n\
         [plant.noise]\nposition = 0.002\nvelocity = 0.02\n[plant.wind]\ngust_std = [0.8, 0.8, 0.3]\n\
         [trajectory]\nkind = \"circle\"\nradius = 1.8\nspeed = 4.0\n[env]\n{env}"
    );
    Arc::new(Scenario::from_toml(&text, "test").expect("valid"))
}

/// Every observation of one env's episode (the reset's first), under varied actions.
fn episode(s: &Arc<Scenario>) -> Vec<Vec<f32>> {
    let mut batch = TrackEnvBatch::new(s.clone(), 1, 3, AutoresetMode::Disabled);
    let mut out = BatchOutput::default();
    batch.reset(Some(&[3]), None, &mut out).expect("reset");
    let mut obs = vec![out.obs.clone()];
    for k in 0..40 {
        let a = (k as f32 * 0.7).sin() * 0.6;
        batch.step(&[a, -a, 0.5 * a, 0.1], &mut out).expect("step");
        obs.push(out.obs.clone());
    }
    obs
}

#[test]
fn memory_off_is_the_default_observation_and_on_only_appends_to_it() {
    let default = episode(&scenario(""));
    let off = episode(&scenario("history_steps = 0\nintegral_tau = 0.0\n"));
    assert_eq!(default, off);
    let on = episode(&scenario("history_steps = 3\nhistory_stride = 2\nintegral_tau = 0.5\n"));
    assert_eq!(on[0].len(), 35 + 30 + 3);
    for (a, b) in default.iter().zip(&on) {
        assert_eq!(a[..], b[..35]);
    }
}

#[test]
fn each_history_entry_repeats_an_earlier_observation_and_the_integral_sums_the_errors() {
    let obs = episode(&scenario("history_steps = 3\nhistory_stride = 2\nintegral_tau = 0.5\n"));
    let (pos, vel, last_action) = (0..3, 3..6, 27..31);
    let dt = 1.0 / 55.0;
    let decay = (-dt / 0.5f64).exp();
    let mut integral = [0.0f64; 3];
    for (k, o) in obs.iter().enumerate() {
        for entry in 1..=3 {
            let base = 35 + 10 * (entry - 1);
            // Before the episode's start the past is the first observation.
            let then = &obs[k.saturating_sub(2 * entry)];
            assert_eq!(o[base..base + 3], then[pos.clone()], "step {k}, entry {entry}: position error");
            assert_eq!(o[base + 3..base + 6], then[vel.clone()], "step {k}, entry {entry}: velocity error");
            assert_eq!(o[base + 6..base + 10], then[last_action.clone()], "step {k}, entry {entry}: action");
        }
        // The integral runs in f64 on the unrounded errors; the shown errors are f32.
        for (i, x) in integral.iter_mut().enumerate() {
            *x = decay * *x + dt * f64::from(o[i]);
            assert!((f64::from(o[65 + i]) - *x).abs() < 1e-6, "step {k}: integral {i}");
        }
    }
    // The errors moved over the episode, so the checks above compared moving values.
    assert_ne!(obs[0][0..3], obs[40][0..3]);
}
