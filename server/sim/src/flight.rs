//! One closed-loop flight: the reference, the controller and the plant, stepped at the
//! control rate.

use crate::control::{ControlOutput, Controller, ControllerParams, Estimate, RateCommand};
use crate::crash::{Crash, CrashLimits};
use crate::frames::{Quat, Vec3};
use crate::plant::{Plant, PlantParams, State};
use crate::trajectory::{FlatOutput, Reference};

/// Everything logged for one control step (the `--csv` row, the viewer's data).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    /// Time at the start of the step, s.
    pub t: f64,
    /// True position, m.
    pub p: Vec3,
    /// Reference position, m.
    pub p_ref: Vec3,
    /// True velocity, m/s.
    pub v: Vec3,
    /// Reference velocity, m/s.
    pub v_ref: Vec3,
    /// True attitude, world from body.
    pub q: Quat,
    /// True body rates, rad/s.
    pub w: Vec3,
    /// The command sent this step.
    pub command: RateCommand,
    /// Collective thrust acting at the start of the step (including k_h v_h^2), m/s^2.
    pub c: f64,
    /// Rotor thrusts at the start of the step, N.
    pub rotor_thrust: [f64; 4],
    /// |E_p| = |p - p_ref| at the start of the step, m (P (39)).
    pub e_p: f64,
    /// Rotor-drag acceleration at the start of the step, world, m/s^2.
    pub drag: Vec3,
}

/// A flight: a plant, a controller and a reference, with the crash limits.
#[derive(Debug, Clone)]
pub struct Flight {
    plant: Plant,
    controller: Controller,
    reference: Reference,
    control_dt: f64,
    crash: CrashLimits,
    crashed: Option<Crash>,
    /// The reference sampled at the last time it was asked for, which the next question
    /// usually repeats: a control step ends where the next one starts.
    sampled: Option<(f64, FlatOutput)>,
}

impl Flight {
    /// A flight that has not been reset yet; call `reset` before stepping.
    pub fn new(
        plant: PlantParams,
        controller: ControllerParams,
        reference: Reference,
        control_hz: f64,
        crash: CrashLimits,
    ) -> Self {
        Self {
            plant: Plant::new(plant),
            controller: Controller::new(controller),
            reference,
            control_dt: 1.0 / control_hz,
            crash,
            crashed: None,
            sampled: None,
        }
    }

    /// Starts at t = 0 exactly on the reference: position, velocity, attitude, rates and rotor
    /// thrusts are those the reference asks for. `seed` seeds noise and wind.
    pub fn reset(&mut self, seed: u64) {
        let flat = self.reference.sample(0.0);
        let ff = crate::control::reference_inputs(&flat, &self.controller.params().drag, &Vec3::x(), &Vec3::z());
        let cmd = RateCommand { c_cmd: ff.c_cmd, w_des: ff.w_body, w_dot_des: ff.w_dot_body };
        let mut state = State { p: flat.p, v: flat.v, q: ff.q_world_from_body, w: ff.w_body, rotor_thrust: [0.0; 4] };
        state.rotor_thrust = self.plant.trimmed_rotors(&state.w, &cmd);
        self.plant.reset(state, 0.0, cmd, seed);
        self.crashed = None;
        self.sampled = None;
    }

    /// Replaces the reference (for example with a new random trajectory); takes effect at
    /// the next `reset`.
    pub fn set_reference(&mut self, reference: Reference) {
        self.reference = reference;
        self.sampled = None;
    }

    /// Replaces the controller's parameters.
    pub fn set_controller(&mut self, params: ControllerParams) {
        self.controller = Controller::new(params);
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.plant.time()
    }

    /// The control period, s.
    pub fn control_dt(&self) -> f64 {
        self.control_dt
    }

    /// The reference now.
    pub fn reference_now(&self) -> FlatOutput {
        let t = self.plant.time();
        match self.sampled {
            Some((at, flat)) if at == t => flat,
            _ => self.reference.sample(t),
        }
    }

    /// `reference_now`, kept for the next call at the same time.
    fn sample_now(&mut self) -> FlatOutput {
        let flat = self.reference_now();
        self.sampled = Some((self.plant.time(), flat));
        flat
    }

    /// The reference trajectory.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The crash that ended the flight, if any.
    pub fn crashed(&self) -> Option<Crash> {
        self.crashed
    }

    /// The baseline controller's output for the current estimate.
    pub fn nominal(&mut self) -> ControlOutput {
        self.observe().1
    }

    /// Draws the state estimate the controller sees now (advancing the noise stream) and the
    /// baseline controller's output for it.
    pub fn observe(&mut self) -> (Estimate, ControlOutput) {
        let flat = self.sample_now();
        let est = self.plant.estimate();
        let out = if self.controller.params().rate_feedforward_midpoint {
            let mid = self.reference.sample(self.plant.time() + 0.5 * self.control_dt);
            self.controller.compute_split(&flat, &mid, &est)
        } else {
            self.controller.compute(&flat, &est)
        };
        (est, out)
    }

    /// Replaces the plant's parameters (for domain randomisation); takes effect at the next
    /// `reset`.
    pub fn set_plant(&mut self, params: PlantParams) {
        self.plant = Plant::new(params);
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Sends `cmd` and advances one control period. Returns the record of the step's start.
    pub fn apply(&mut self, cmd: RateCommand) -> StepRecord {
        let flat = self.sample_now();
        let s = *self.plant.state();
        let record = StepRecord {
            t: self.plant.time(),
            p: s.p,
            p_ref: flat.p,
            v: s.v,
            v_ref: flat.v,
            q: s.q,
            w: s.w,
            command: cmd,
            c: self.plant.collective_thrust(),
            rotor_thrust: s.rotor_thrust,
            e_p: (s.p - flat.p).norm(),
            drag: self.plant.drag_acceleration(),
        };
        self.plant.send(cmd);
        self.plant.advance(self.control_dt);
        let after = self.plant.state().p;
        let p_ref = self.sample_now().p;
        self.crashed = self.crash.check(&after, &p_ref);
        record
    }

    /// One step of the baseline controller alone.
    pub fn step(&mut self) -> StepRecord {
        let out = self.nominal();
        self.apply(out.command)
    }
}
