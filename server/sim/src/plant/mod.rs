//! The simulated vehicle: P (1)–(5) plus the effects the controller's model leaves out
//! (drag growing with rotor speed, motors, rate loop and mixer, latency, noise, wind).
//!
//! The plant takes rate commands (`RateCommand`) and gives state estimates; all time inside
//! it advances in fixed physics steps of the rate loop's period, integrated with RK4 (the
//! motors in closed form, `motors`).

mod airframe_drag;
mod lane;
mod latency;
mod mixer;
mod motors;
mod noise;
mod pair;
mod params;
mod rate_loop;
mod rigid_body;
mod rotor_gains;
mod sampled_estimate;
mod state;
mod wind;

pub use mixer::Mixer;
pub use params::{
    Actuation, DragModel, EstimateParams, NoiseParams, PAPER_COMMAND_LATENCY, PAPER_ESTIMATE_DELAY,
    PAPER_QUADRATIC_SHARE, PAPER_THRUST_ERROR, PlantParams, RateLoopParams, WindParams,
};
pub use state::State;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::control::{Estimate, RateCommand};
use crate::frames::{GRAVITY, Vec3};
use lane::{Lane, V3};
use latency::Latency;
pub(crate) use latency::queue_bytes as latency_queue_bytes;
use motors::{Motors, RotorForces, RotorModel};
use rate_loop::{RateLoop, ideal_torque};
use rigid_body::{Body, Inputs, Stage};
use sampled_estimate::SampledEstimate;
use wind::Wind;

/// The number of equal physics steps `Plant::advance(duration)` takes at the rate loop's
/// `rate_hz`: the nearest whole number, at least one. A float, so that a scenario check can
/// compare counts too large for an integer.
pub(crate) fn physics_steps(duration: f64, rate_hz: f64) -> f64 {
    (duration * rate_hz).round().max(1.0)
}

/// Effect (h) where the physics puts it: the thrust error scales what the rotor produces for
/// the mixer's command `f_cmd` (a thrust mapping off by `gain`, as a battery-voltage
/// compensation that is off), and the rotor cannot produce more than at its top speed, f_max,
/// nor less than at idle, f_min, whatever the mapping. Applied after the mixer's clamp, the
/// error alone let a rotor give (1 + e) f_max.
#[inline(always)]
pub(crate) fn produced_thrust<T: Lane>(f_cmd: T, gain: T, f_min: T, f_max: T) -> T {
    (f_cmd * gain).max(f_min).min(f_max)
}

/// The simulated quadrotor and its surroundings.
#[derive(Debug, Clone)]
pub struct Plant {
    params: PlantParams,
    state: State,
    t: f64,
    mixer: Mixer,
    rate_loop: RateLoop,
    latency: Latency,
    wind: Wind,
    rng_wind: ChaCha8Rng,
    rng_noise: ChaCha8Rng,
    /// Effect (j)'s ripple and its own random stream, so that the other streams draw as before.
    ripple: rotor_gains::Ripple,
    rng_ripple: ChaCha8Rng,
    /// Principal moments of inertia: J is diagonal in the body frame.
    inertia: Vec3,
    drag: Vec3,
    torque_a: Vec3,
    torque_b: Vec3,
    /// The rotor thrusts the mixer asked for in the last physics step.
    rotor_cmd: [f64; 4],
    /// The command in effect during the last physics step.
    active_cmd: RateCommand,
    /// The mass the flight controller believes when it turns c_cmd into thrust, kg.
    model_mass: f64,
    /// Effect (g); `None` for a continuous, immediate estimate.
    sampled: Option<SampledEstimate>,
    motors: Motors,
    rotor_model: RotorModel,
    /// `rotor_model`'s forces for `state.rotor_thrust`, once known: the start of a physics
    /// step is the end of the last one.
    forces_now: Option<RotorForces>,
}

impl Plant {
    /// A plant at rest at the origin. Call `reset` to place it.
    pub fn new(params: PlantParams) -> Self {
        let inertia = Vec3::from(params.vehicle.inertia);
        let hover = params.vehicle.mass * GRAVITY / 4.0;
        Self {
            state: State::at_rest(Vec3::zeros(), hover),
            t: 0.0,
            mixer: Mixer::new(&params.vehicle),
            rate_loop: RateLoop::new(&params.rate_loop),
            latency: Latency::new(params.latency),
            wind: Wind::new(&params.wind),
            rng_wind: ChaCha8Rng::seed_from_u64(0),
            rng_noise: ChaCha8Rng::seed_from_u64(1),
            ripple: rotor_gains::Ripple::new(&params),
            rng_ripple: ChaCha8Rng::seed_from_u64(2),
            inertia,
            drag: Vec3::from(params.drag),
            torque_a: Vec3::from(params.torque_drag_a),
            torque_b: Vec3::from(params.torque_drag_b),
            rotor_cmd: [hover; 4],
            active_cmd: RateCommand::default(),
            model_mass: params.vehicle.mass,
            sampled: SampledEstimate::new(&params.estimate),
            motors: Motors::new(&params),
            rotor_model: RotorModel::new(&params),
            forces_now: None,
            params,
        }
    }

    /// Places the vehicle in `state` at time `t` with `cmd` already in effect, and reseeds the
    /// wind and noise streams from `seed`.
    pub fn reset(&mut self, state: State, t: f64, cmd: RateCommand, seed: u64) {
        self.state = state;
        self.t = t;
        self.rng_wind = ChaCha8Rng::seed_from_u64(seed);
        self.rng_noise = ChaCha8Rng::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15);
        self.wind.reset(&mut self.rng_wind);
        self.rng_ripple = ChaCha8Rng::seed_from_u64(seed ^ 0x6A09_E667_F3BC_C908);
        self.ripple.reset(&mut self.rng_ripple);
        self.latency.reset(cmd);
        self.active_cmd = cmd;
        self.rate_loop.reset();
        self.rotor_cmd = state.rotor_thrust;
        self.forces_now = None;
        if let Some(s) = &mut self.sampled {
            s.reset(&self.state, t, &self.params.noise, &mut self.rng_noise);
        }
    }

    /// Sets the mass the on-board thrust mapping assumes, kg: a command c_cmd asks the rotors
    /// for `model_mass * c_cmd` newtons, whatever the vehicle really weighs. Default the true
    /// mass; a different one is the model-vs-plant mass mismatch of a payload or a wrong scale.
    pub fn set_model_mass(&mut self, model_mass: f64) {
        self.model_mass = model_mass;
    }

    /// The thrust the on-board mapping makes of the mass-normalised command `c_cmd`, as the
    /// true mass-normalised thrust, m/s^2.
    fn produced(&self, c_cmd: f64) -> f64 {
        // The ratio first: exactly 1 without a mismatch, so the ideal plant stays bit-identical.
        c_cmd * (self.model_mass / self.params.vehicle.mass)
    }

    /// The parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// The true state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The wind velocity now, world, m/s.
    pub fn wind_velocity(&self) -> Vec3 {
        self.wind.velocity()
    }

    /// The rotor thrust commands of the last physics step, N.
    pub fn rotor_commands(&self) -> [f64; 4] {
        self.rotor_cmd
    }

    /// The rotor-drag acceleration acting now, world, m/s^2 (P (2), with the rotor-speed
    /// scaling of `DragModel::RotorSpeed`).
    pub fn drag_acceleration(&self) -> Vec3 {
        let r = self.state.q.to_rotation_matrix().into_inner();
        let v_air_body = r.transpose() * (self.state.v - self.wind.velocity());
        let scale = match (self.params.actuation, self.params.drag_model) {
            (Actuation::Rotors, DragModel::RotorSpeed) => rigid_body::rotor_speed_drag_scale(
                self.state.rotor_thrust.iter().map(|f| f.max(0.0).sqrt()).sum(),
                (self.params.vehicle.mass * GRAVITY / 4.0).sqrt(),
            ),
            _ => 1.0,
        };
        let rotor = rigid_body::drag_acceleration(&r, &v_air_body, &self.drag, scale);
        let k = V3::of(&Vec3::from(self.params.drag_quadratic));
        rotor - r * airframe_drag::quadratic(k, V3::of(&v_air_body)).vec3() // (l)
    }

    /// The mass-normalised collective thrust acting now, including the k_h term, m/s^2.
    pub fn collective_thrust(&self) -> f64 {
        let r = self.state.q.to_rotation_matrix().into_inner();
        let v_air = self.state.v - self.wind.velocity();
        let v_h = v_air.dot(&(r.column(0) + r.column(1)));
        let produced = match self.params.actuation {
            Actuation::Ideal => self.produced(self.active_cmd.c_cmd),
            Actuation::Rotors => self.state.rotor_thrust.iter().sum::<f64>() / self.params.vehicle.mass,
        };
        produced + self.params.kh * v_h * v_h
    }

    /// The state estimate the controller sees now: truth plus noise, or with effect (g) the
    /// last motion-capture sample delivered.
    pub fn estimate(&mut self) -> Estimate {
        match self.sampled.as_ref().and_then(SampledEstimate::current) {
            Some(est) => est,
            None => noise::estimate(&self.state, &self.params.noise, &mut self.rng_noise),
        }
    }

    /// The state that flies `cmd` in steady conditions: rotor thrusts mixed from the commanded
    /// thrust and the torque `J w' + w x J w` (A, B and tau_g neglected).
    pub fn trimmed_rotors(&self, w: &Vec3, cmd: &RateCommand) -> [f64; 4] {
        let tau = self.inertia.component_mul(&cmd.w_dot_des) + w.cross(&self.inertia.component_mul(w));
        self.mixer.mix(self.mixer_thrust(cmd), &tau)
    }

    /// Sends a command now; it takes effect after the plant's latency.
    pub fn send(&mut self, cmd: RateCommand) {
        self.latency.send(self.t, cmd);
    }

    /// Advances by `duration` seconds in equal physics steps no longer than the rate loop's
    /// period (at least one step).
    pub fn advance(&mut self, duration: f64) {
        let n = physics_steps(duration, self.params.rate_loop.rate_hz) as usize;
        let dt = duration / n as f64;
        for _ in 0..n {
            self.physics_step(dt);
        }
    }

    /// One rate-loop tick and one RK4 step of length `dt`.
    pub fn physics_step(&mut self, dt: f64) {
        let cmd = self.latency.active(self.t);
        self.active_cmd = cmd;
        let u = self.inputs();
        let x0 = Body::of(&self.state);
        let mut p = V3::of(&self.state.p);
        let x1 = match self.params.actuation {
            Actuation::Ideal => {
                let ideal = RateCommand { c_cmd: self.produced(cmd.c_cmd), ..cmd };
                let (kp, inertia, drag) = (Vec3::from(self.params.rate_loop.kp), self.inertia, V3::of(&self.drag));
                // The continuous rate loop acts on each stage's own rates.
                rigid_body::step(&mut p, &x0, dt, &u, |_, w| Stage {
                    c: ideal.c_cmd,
                    tau: V3::of(&ideal_torque(&ideal, &kp, &w.vec3(), &inertia)),
                    drag,
                    h_z: 0.0,
                })
            }
            Actuation::Rotors => {
                let stages = self.rotor_stages(&cmd, dt);
                rigid_body::step(&mut p, &x0, dt, &u, |k, _| stages[k])
            }
        };
        x1.store(p, &mut self.state);
        self.finish_step(dt);
    }

    /// The A and B torque terms of P (4), `None` when both are zero (every shipped plant).
    fn torque_ab(&self) -> Option<(V3<f64>, V3<f64>)> {
        let zero = self.torque_a == Vec3::zeros() && self.torque_b == Vec3::zeros();
        (!zero).then(|| (V3::of(&self.torque_a), V3::of(&self.torque_b)))
    }

    fn inputs(&self) -> Inputs<f64> {
        Inputs {
            inertia: V3::of(&self.inertia),
            kh: self.params.kh,
            torque_ab: self.torque_ab(),
            wind: V3::of(&self.wind.velocity()),
            drag_quadratic: (self.params.drag_quadratic != [0.0; 3])
                .then(|| V3::of(&Vec3::from(self.params.drag_quadratic))),
        }
    }

    /// The rate loop's tick, the mixer and the motors over a step of `dt` under `cmd`: what
    /// the rotors exert at the step's start, middle and end (the RK4 stages' times). Leaves
    /// the rotor thrusts at the step's end.
    fn rotor_stages(&mut self, cmd: &RateCommand, dt: f64) -> [RotorForces; 3] {
        let tau = self.rate_loop.torque(cmd, &self.state.w, &self.inertia, dt);
        self.rotor_cmd = self.mixer.mix(self.mixer_thrust(cmd), &tau);
        let gains = rotor_gains::rotor_gains(&self.params, self.thrust_gain(), self.t, self.ripple.now());
        let (f_min, f_max) = self.rotor_limits();
        let f_cmd: [f64; 4] = std::array::from_fn(|i| produced_thrust(self.rotor_cmd[i], gains[i], f_min, f_max));
        let decay = self.motors.lag().then(|| self.motors.decay(dt));
        let (model, now) = (&self.rotor_model, &self.forces_now);
        let forces = motors::stages(
            model,
            decay,
            &mut self.state.rotor_thrust,
            |f0| now.unwrap_or_else(|| model.forces(f0)),
            &f_cmd,
        );
        self.forces_now = Some(forces[2]);
        forces
    }

    /// The collective thrust the mixer is asked for, N: the on-board mapping of c_cmd with
    /// the mass it believes (`set_model_mass`).
    #[inline]
    fn mixer_thrust(&self, cmd: &RateCommand) -> f64 {
        self.model_mass * cmd.c_cmd
    }

    /// Effect (h): the rotors give (1 + e) times the thrust the mixer asks for
    /// (`produced_thrust`).
    #[inline]
    fn thrust_gain(&self) -> f64 {
        1.0 + self.params.thrust_error
    }

    /// The thrust one rotor can give, [f_min, f_max], N: idle and top speed.
    #[inline]
    fn rotor_limits(&self) -> (f64, f64) {
        (self.params.vehicle.rotor_thrust_min, self.params.vehicle.rotor_thrust_max())
    }

    /// What follows the rigid body's step: the wind, the clock, the motion-capture samples.
    fn finish_step(&mut self, dt: f64) {
        self.wind.advance(dt, &mut self.rng_wind);
        self.ripple.advance(dt, &mut self.rng_ripple);
        self.t += dt;
        if let Some(s) = &mut self.sampled {
            s.update(&self.state, self.t, &self.params.noise, &mut self.rng_noise);
        }
    }
}
