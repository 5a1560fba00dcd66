//! The RL environment's semantics: the residual's zero is the baseline, seeds determine
//! everything, autoreset modes, and bad input changes nothing.

use std::sync::Arc;

use quadzen_sim::env::{AutoresetMode, BatchOutput, EnvError, TrackEnvBatch, observation_space};
use quadzen_sim::{fly, scenario::Scenario};

fn scenario(extra: &str, duration: f64) -> Arc<Scenario> {
    let text = format!(
        "name = \"t\"\n[episode]\nduration = {duration}\n[trajectory]\nkind = \"circle\"\nradius = 1.8\nspeed = 4.0\n{extra}"
    );
    Arc::new(Scenario::from_toml(&text, "test").expect("valid"))
}

const RANDOMIZED: &str = r#"
[env.randomize]
mass_scale = [0.9, 1.1]
drag_scale = [0.5, 1.5]
latency = [0.0, 0.02]
wind_speed = [0.0, 2.0]
speed_scale = [0.5, 1.0]
"#;

fn run(batch: &mut TrackEnvBatch, steps: usize, action: impl Fn(usize) -> f32) -> Vec<BatchOutput> {
    let mut outs = Vec::new();
    let mut out = BatchOutput::default();
    for k in 0..steps {
        let a = vec![action(k); 4 * batch.len()];
        batch.step(&a, &mut out).expect("valid step");
        outs.push(out.clone());
    }
    outs
}

#[test]
fn zero_residual_flies_exactly_the_baseline() {
    let s = scenario("", 2.0);
    let mut baseline = Vec::new();
    fly(&s, |rec, _| baseline.push(rec.p));
    let mut batch = TrackEnvBatch::new(s.clone(), 1, 0, AutoresetMode::Disabled);
    let mut out = BatchOutput::default();
    batch.reset(Some(&[s.seed()]), None, &mut out).expect("reset");
    let mut positions = vec![batch.envs()[0].flight().plant().state().p];
    for _ in 1..baseline.len() {
        batch.step(&[0.0; 4], &mut out).expect("step");
        positions.push(batch.envs()[0].flight().plant().state().p);
    }
    assert_eq!(positions, baseline);
}

#[test]
fn same_seed_and_actions_give_identical_episodes_and_different_seeds_differ() {
    let s = scenario(RANDOMIZED, 1.0);
    let act = |k: usize| ((k as f32) * 0.37).sin() * 0.5;
    let mut a = TrackEnvBatch::new(s.clone(), 3, 7, AutoresetMode::NextStep);
    let mut b = TrackEnvBatch::new(s.clone(), 3, 7, AutoresetMode::NextStep);
    let mut out = BatchOutput::default();
    a.reset(Some(&[1, 2, 3]), None, &mut out).expect("reset");
    let first = out.clone();
    b.reset(Some(&[1, 2, 3]), None, &mut out).expect("reset");
    assert_eq!(first, out);
    assert_eq!(run(&mut a, 80, act), run(&mut b, 80, act));
    // Randomised privileged truth differs between envs of different seeds.
    assert_ne!(first.privileged[0..10], first.privileged[10..20]);
}

#[test]
fn observation_length_matches_the_space_and_values_are_finite() {
    for extra in ["", "[env]\nattitude = \"six_d\"\naction_mode = \"ctbr\"\nhorizons = [0.2]\n"] {
        let s = scenario(extra, 1.0);
        let space = observation_space(s.env());
        let mut batch = TrackEnvBatch::new(s, 2, 0, AutoresetMode::NextStep);
        let mut out = BatchOutput::default();
        batch.reset(None, None, &mut out).expect("reset");
        assert_eq!(out.obs.len(), 2 * space.len());
        assert!(out.obs.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn next_step_autoreset_resets_on_the_step_after_the_end() {
    let s = scenario("", 0.2);
    let steps = s.total_steps();
    let mut batch = TrackEnvBatch::new(s, 2, 0, AutoresetMode::NextStep);
    let mut out = BatchOutput::default();
    batch.reset(None, None, &mut out).expect("reset");
    let outs = run(&mut batch, steps + 1, |_| 0.0);
    assert_eq!(outs[steps - 1].truncated, vec![1, 1]);
    assert_eq!(outs[steps].reset_mask, vec![1, 1]);
    assert_eq!(outs[steps].reward, vec![0.0, 0.0]);
    assert_eq!(outs[steps].truncated, vec![0, 0]);
    assert!(outs[steps].t.iter().all(|t| *t == 0.0));
    // The ending step applied a command; the resetting step applied none.
    assert!(outs[steps - 1].command[0] > 0.0 && outs[steps - 1].command[4] > 0.0);
    assert_eq!(outs[steps].command, vec![0.0; 8]);
}

#[test]
fn same_step_autoreset_returns_the_final_observation_separately() {
    let s = scenario("", 0.2);
    let steps = s.total_steps();
    let mut batch = TrackEnvBatch::new(s.clone(), 1, 0, AutoresetMode::SameStep);
    let mut out = BatchOutput::default();
    batch.reset(None, None, &mut out).expect("reset");
    let outs = run(&mut batch, steps, |_| 0.0);
    let last = &outs[steps - 1];
    assert_eq!((last.truncated[0], last.final_mask[0], last.reset_mask[0]), (1, 1, 1));
    assert_ne!(last.final_obs, last.obs);
    assert_eq!(last.t[0], 0.0);
    assert_eq!(outs[steps - 2].final_mask[0], 0);
    // The info describes the new episode except the command: the ending step's own, as the
    // same episode without autoreset applies it.
    let mut plain = TrackEnvBatch::new(s, 1, 0, AutoresetMode::Disabled);
    plain.reset(None, None, &mut out).expect("reset");
    let plain_outs = run(&mut plain, steps, |_| 0.0);
    assert_eq!(last.command, plain_outs[steps - 1].command);
    assert_ne!(last.command, vec![0.0; 4]);
}

#[test]
fn reset_reports_a_zero_command() {
    let s = scenario("", 1.0);
    let mut batch = TrackEnvBatch::new(s, 2, 0, AutoresetMode::NextStep);
    let mut out = BatchOutput::default();
    batch.reset(None, None, &mut out).expect("reset");
    assert_eq!(out.command, vec![0.0; 8]);
    batch.step(&[0.5; 8], &mut out).expect("step");
    assert!(out.command[0] > 0.0, "c_cmd of a flying step is positive");
    batch.reset(None, None, &mut out).expect("reset");
    assert_eq!(out.command, vec![0.0; 8]);
}

#[test]
fn disabled_autoreset_refuses_to_step_an_ended_env_until_masked_reset() {
    let s = scenario("", 0.2);
    let steps = s.total_steps();
    let mut batch = TrackEnvBatch::new(s, 2, 0, AutoresetMode::Disabled);
    let mut out = BatchOutput::default();
    batch.reset(None, None, &mut out).expect("reset");
    run(&mut batch, steps, |_| 0.0);
    assert_eq!(batch.step(&[0.0; 8], &mut out), Err(EnvError::NeedsReset { env: 0 }));
    batch.reset(None, Some(&[true, true]), &mut out).expect("masked reset");
    batch.step(&[0.0; 8], &mut out).expect("steps again");
}

#[test]
fn bad_actions_are_rejected_and_change_nothing() {
    let s = scenario("", 1.0);
    let mut a = TrackEnvBatch::new(s.clone(), 2, 0, AutoresetMode::NextStep);
    let mut b = TrackEnvBatch::new(s, 2, 0, AutoresetMode::NextStep);
    let mut out = BatchOutput::default();
    a.reset(None, None, &mut out).expect("reset");
    b.reset(None, None, &mut out).expect("reset");
    assert_eq!(a.step(&[0.0; 7], &mut out), Err(EnvError::ActionShape { expected: 8, num_envs: 2, got: 7 }));
    let mut bad = [0.0f32; 8];
    bad[6] = f32::NAN;
    assert!(matches!(a.step(&bad, &mut out), Err(EnvError::NonFinite { env: 1, element: 2, .. })));
    assert_eq!(a.reset(Some(&[1]), None, &mut out), Err(EnvError::SeedCount { expected: 2, got: 1 }));
    // a saw three rejected requests, b none: they still agree.
    assert_eq!(run(&mut a, 10, |_| 0.3), run(&mut b, 10, |_| 0.3));
}

#[test]
fn large_batches_step_in_parallel_like_sequential_ones() {
    let s = scenario(RANDOMIZED, 0.5);
    let mut big = TrackEnvBatch::new(s.clone(), 40, 3, AutoresetMode::NextStep);
    let mut out = BatchOutput::default();
    big.reset(None, None, &mut out).expect("reset");
    let outs = run(&mut big, 5, |k| 0.1 * k as f32);
    // Env 39 alone, with the same stream seed (3 + 39).
    let mut one = TrackEnvBatch::new(s, 1, 42, AutoresetMode::NextStep);
    let mut out1 = BatchOutput::default();
    one.reset(None, None, &mut out1).expect("reset");
    let singles = run(&mut one, 5, |k| 0.1 * k as f32);
    let d = big.observation_len();
    for (o, s1) in outs.iter().zip(&singles) {
        assert_eq!(o.obs[39 * d..40 * d], s1.obs[..]);
        assert_eq!(o.reward[39], s1.reward[0]);
    }
}

#[test]
fn a_crash_terminates_with_the_crash_penalty() {
    // Full-scale ctbr with zero thrust falls to the ground.
    let s = scenario("[env]\naction_mode = \"ctbr\"\n", 5.0);
    let mut batch = TrackEnvBatch::new(s, 1, 0, AutoresetMode::Disabled);
    let mut out = BatchOutput::default();
    batch.reset(None, None, &mut out).expect("reset");
    let mut ended = None;
    for k in 0..400 {
        batch.step(&[-1.0, 0.0, 0.0, 0.0], &mut out).expect("step");
        if out.terminated[0] == 1 {
            ended = Some(k);
            break;
        }
    }
    assert!(ended.is_some(), "never crashed");
    assert!(out.crash[0] > 0);
    assert!(out.reward[0] < -50.0);
}

#[test]
fn ref_speed_is_the_reference_speed_on_a_circle_and_zero_on_hover() {
    let speed = 4.0;
    let text = format!(
        "name = \"t\"\n[episode]\nwarmup = 0.5\nduration = 1.0\n[trajectory]\nkind = \"circle\"\nradius = 1.8\nspeed = {speed}\n"
    );
    let circle = Arc::new(Scenario::from_toml(&text, "test").expect("valid"));
    let mut batch = TrackEnvBatch::new(circle.clone(), 2, 0, AutoresetMode::Disabled);
    let mut out = BatchOutput::default();
    batch.reset(None, None, &mut out).expect("reset");
    for k in 0..circle.total_steps() {
        batch.step(&[0.0; 8], &mut out).expect("step");
        if k >= circle.warmup_steps() {
            for v in &out.ref_speed {
                assert!((v - speed).abs() <= 4.0 * f32::EPSILON * speed, "step {k}: {v} m/s on a {speed} m/s circle");
            }
        }
    }

    let hover = Arc::new(
        Scenario::from_toml(include_str!("../../../scenarios/hover.toml"), "hover.toml").expect("hover.toml parses"),
    );
    let mut batch = TrackEnvBatch::new(hover, 2, 0, AutoresetMode::NextStep);
    batch.reset(None, None, &mut out).expect("reset");
    assert_eq!(out.ref_speed, vec![0.0; 2]);
    for _ in 0..100 {
        batch.step(&[0.3; 8], &mut out).expect("step");
        assert_eq!(out.ref_speed, vec![0.0; 2]);
    }
}

#[test]
fn ref_speed_describes_the_time_after_the_step_in_every_autoreset_mode() {
    // A speed ramp makes the reference speed a function of time, and randomised speeds make it
    // differ per episode; the column must be each env's |v_ref| at its time after the call, as
    // `e_p` is (in same-step autoreset: the new episode's first).
    let ramp = "[trajectory]\nkind = \"circle\"\nradius = 1.8\nramp = { max_speed = 5.0, duration = 1.0 }\n";
    let text = format!("name = \"t\"\n[episode]\nduration = 0.3\n{ramp}[env.randomize]\nspeed_scale = [0.5, 1.0]\n");
    let s = Arc::new(Scenario::from_toml(&text, "test").expect("valid"));
    let speeds = |batch: &TrackEnvBatch| -> Vec<f32> {
        batch.envs().iter().map(|e| e.flight().reference_now().v.norm() as f32).collect()
    };
    for mode in [AutoresetMode::NextStep, AutoresetMode::SameStep, AutoresetMode::Disabled] {
        let mut batch = TrackEnvBatch::new(s.clone(), 3, 5, mode);
        let mut out = BatchOutput::default();
        batch.reset(None, None, &mut out).expect("reset");
        assert_eq!(out.ref_speed, speeds(&batch), "{mode:?}: reset");
        assert_eq!(out.ref_speed, vec![0.0; 3], "{mode:?}: the ramp starts at rest");
        let mut resets = 0;
        for k in 0..3 * s.total_steps() {
            let ended: Vec<bool> = (0..3).map(|i| out.terminated[i] == 1 || out.truncated[i] == 1).collect();
            if let Err(e) = batch.step(&[0.2; 12], &mut out) {
                assert!(matches!(e, EnvError::NeedsReset { .. }), "{e}");
                batch.reset(None, Some(&ended), &mut out).expect("masked reset");
            }
            resets += out.reset_mask.iter().filter(|r| **r == 1).count();
            assert_eq!(out.ref_speed, speeds(&batch), "{mode:?}: step {k}");
        }
        assert!(resets > 0, "{mode:?}: no episode ended");
    }
}

/// Env i of a batch, stepped with `actions(step, i)` and reset alone at `reset_at` if it is
/// `reset_env`, against the same env in a batch of one: every output to the bit. Envs step in
/// pairs whose plants share a SIMD kernel; a pair comes apart when one of them resets.
fn assert_batch_envs_step_as_alone(mode: AutoresetMode) {
    let s = scenario(RANDOMIZED, 0.4);
    let (n, steps, reset_env, reset_at) = (5, 70, 2, 9);
    let actions = |step: usize, i: usize| {
        std::array::from_fn::<f32, 4, _>(|j| (0.3 * step as f32 + i as f32 + j as f32).sin() * 0.8)
    };
    let outputs = |batch: &mut TrackEnvBatch, first: usize| {
        let mut out = BatchOutput::default();
        batch.reset(None, None, &mut out).expect("reset");
        let mut seen = Vec::new();
        for step in 0..steps {
            if step == reset_at && (first..first + batch.len()).contains(&reset_env) {
                let mask: Vec<bool> = (first..first + batch.len()).map(|i| i == reset_env).collect();
                batch.reset(None, Some(&mask), &mut out).expect("masked reset");
            }
            let a: Vec<f32> = (first..first + batch.len()).flat_map(|i| actions(step, i)).collect();
            batch.step(&a, &mut out).expect("valid step");
            seen.push(out.clone());
        }
        seen
    };
    let together = outputs(&mut TrackEnvBatch::new(s.clone(), n, 3, mode), 0);
    let d = together[0].obs.len() / n;
    for i in 0..n {
        let alone = outputs(&mut TrackEnvBatch::new(s.clone(), 1, 3 + i as u64, mode), i);
        for (step, (t, a)) in together.iter().zip(&alone).enumerate() {
            let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            let what = format!("env {i}, step {step}");
            assert_eq!(bits(&t.obs[i * d..(i + 1) * d]), bits(&a.obs), "{what}: obs");
            assert_eq!(bits(&t.privileged[i * 10..(i + 1) * 10]), bits(&a.privileged), "{what}: privileged");
            assert_eq!(bits(&t.final_obs[i * d..(i + 1) * d]), bits(&a.final_obs), "{what}: final obs");
            assert_eq!(t.reward[i].to_bits(), a.reward[0].to_bits(), "{what}: reward");
            assert_eq!(
                (t.terminated[i], t.truncated[i], t.reset_mask[i]),
                (a.terminated[0], a.truncated[0], a.reset_mask[0]),
                "{what}"
            );
        }
    }
}

#[test]
fn batch_envs_step_bit_for_bit_as_alone_next_step_autoreset() {
    assert_batch_envs_step_as_alone(AutoresetMode::NextStep);
}

#[test]
fn batch_envs_step_bit_for_bit_as_alone_same_step_autoreset() {
    assert_batch_envs_step_as_alone(AutoresetMode::SameStep);
}
