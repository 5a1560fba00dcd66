//! Domain randomisation per reset: everything drawn from one seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::flight::Flight;
use crate::plant::PlantParams;
use crate::scenario::{Randomize, Scenario};
use crate::trajectory::DEFAULT_SPEED;
use crate::trajectory::PathSpec;

fn draw(rng: &mut ChaCha8Rng, range: Option<[f64; 2]>) -> Option<f64> {
    range.map(|[lo, hi]| if hi > lo { rng.random_range(lo..=hi) } else { lo })
}

/// The plant for one episode: the scenario's plant with the randomised parameters applied.
/// Draws happen in a fixed order so a seed always gives the same plant.
pub(crate) fn plant(base: &PlantParams, r: &Randomize, rng: &mut ChaCha8Rng) -> PlantParams {
    let mut p = base.clone();
    if let Some(k) = draw(rng, r.mass_scale) {
        p.scale_mass(k);
    }
    if let Some(k) = draw(rng, r.drag_scale) {
        p.drag.iter_mut().for_each(|d| *d *= k);
    }
    if let Some(k) = draw(rng, r.kh_scale) {
        p.kh *= k;
    }
    if let Some(tau) = draw(rng, r.motor_time_constant) {
        p.vehicle.motor_time_constant = tau;
    }
    if let Some(l) = draw(rng, r.latency) {
        p.latency = l;
    }
    if let Some(speed) = draw(rng, r.wind_speed) {
        let heading = rng.random_range(0.0..std::f64::consts::TAU);
        p.wind.mean[0] += speed * heading.cos();
        p.wind.mean[1] += speed * heading.sin();
    }
    p
}

/// The path for one episode: the speed scaled and, for random paths, a fresh seed.
pub(crate) fn path(base: &PathSpec, r: &Randomize, rng: &mut ChaCha8Rng) -> (PathSpec, Option<u64>) {
    let mut path = base.clone();
    if let Some(k) = draw(rng, r.speed_scale) {
        match &mut path {
            PathSpec::Circle(c) => match c.ramp.as_mut() {
                Some(ramp) => ramp.max_speed *= k,
                None => c.speed = Some(c.speed.unwrap_or(DEFAULT_SPEED) * k),
            },
            PathSpec::Lemniscate(l) => match l.ramp.as_mut() {
                Some(ramp) => ramp.max_speed *= k,
                None => l.speed = Some(l.speed.unwrap_or(DEFAULT_SPEED) * k),
            },
            PathSpec::Hover(_) | PathSpec::Random(_) => {}
        }
    }
    let seed = (matches!(path, PathSpec::Random(_)) && r.trajectory_seed.unwrap_or(true)).then(|| rng.random::<u64>());
    (path, seed)
}

/// Sets `flight` up for the next episode of `scenario` drawn from `rng`: the randomised plant
/// and reference, then the reset with a seed from the same stream. An env's reset and
/// [`episode_flight`] both draw through here, so they draw alike.
pub(crate) fn start_episode(scenario: &Scenario, rng: &mut ChaCha8Rng, flight: &mut Flight) {
    let r = &scenario.env().randomize;
    let plant = plant(scenario.plant(), r, rng);
    let (path, path_seed) = path(scenario.path(), r, rng);
    let built = match path_seed {
        Some(s) => path.build_with_seed(scenario.heading(), s),
        None => path.build(scenario.heading()),
    };
    // The scenario validated its path; a randomised copy that fails (a scale making a value
    // invalid) falls back to the scenario's own reference.
    flight.set_reference(built.unwrap_or_else(|_| scenario.reference().clone()));
    flight.set_plant(plant);
    let noise_seed = rng.random::<u64>();
    flight.reset(noise_seed);
}

/// The flight of the episode an env of `scenario` starts when reset with `seed`: its plant and
/// reference drawn by `[env.randomize]`, exactly as `TrackEnv::reset(Some(seed))` draws them.
/// `quadzen fly` flies this for the scenario's own seed when the scenario randomises.
pub fn episode_flight(scenario: &Scenario, seed: u64) -> Flight {
    let mut flight = scenario.flight();
    start_episode(scenario, &mut ChaCha8Rng::seed_from_u64(seed), &mut flight);
    flight
}
