//! One closed-loop flight: the reference, the controller and the plant, stepped at the
//! control rate.

use crate::control::{ControlOutput, Controller, ControllerParams, Estimate, Predictor, RateCommand};
use crate::crash::{Crash, CrashLimits};
use crate::frames::{Quat, Vec3};
use crate::initial::InitialOffset;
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
    /// The plant's mass as built, kg: what the controller believes when its `mass` is unset,
    /// and what a randomised plant (`set_plant`) is measured against.
    nominal_mass: f64,
    /// The start relative to the reference, drawn at every reset.
    initial: InitialOffset,
    /// The controller's latency compensation, when it has one.
    predictor: Option<Predictor>,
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
        let nominal_mass = plant.vehicle.mass;
        let mut flight = Self {
            plant: Plant::new(plant),
            controller: Controller::new(controller),
            reference,
            control_dt: 1.0 / control_hz,
            crash,
            crashed: None,
            nominal_mass,
            initial: InitialOffset::default(),
            predictor: predictor(&controller),
            sampled: None,
        };
        flight.plant.set_model_mass(flight.model_mass());
        flight
    }

    /// The mass the controller believes, kg.
    pub fn model_mass(&self) -> f64 {
        self.controller.params().mass.unwrap_or(self.nominal_mass)
    }

    /// Starts at t = 0 on the reference: position, velocity, attitude, rates and rotor thrusts
    /// are those the reference asks for, plus the `[initial]` offset drawn for `seed`. `seed`
    /// seeds noise and wind too. The rotors are trimmed to the reference's command, which is
    /// the one in effect until the first command arrives.
    pub fn reset(&mut self, seed: u64) {
        let flat = self.reference.sample(0.0);
        let ff = crate::control::reference_inputs(&flat, &self.controller.params().drag, &Vec3::x(), &Vec3::z());
        let cmd = RateCommand { c_cmd: ff.c_cmd, w_des: ff.w_body, w_dot_des: ff.w_dot_body };
        let mut state = State { p: flat.p, v: flat.v, q: ff.q_world_from_body, w: ff.w_body, rotor_thrust: [0.0; 4] };
        if !self.initial.is_zero() {
            let d = self.initial.draw(seed);
            state.p += d.p;
            state.v += d.v;
            state.q *= d.q;
            state.w += d.w;
        }
        state.rotor_thrust = self.plant.trimmed_rotors(&state.w, &cmd);
        self.plant.reset(state, 0.0, cmd, seed);
        if let Some(p) = &mut self.predictor {
            p.reset(0.0, cmd);
        }
        self.controller.reset_integral();
        self.crashed = None;
        self.sampled = None;
    }

    /// Sets where the flight starts relative to the reference; takes effect at the next
    /// `reset`.
    pub fn set_initial(&mut self, initial: InitialOffset) {
        self.initial = initial;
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
        self.plant.set_model_mass(self.model_mass());
        self.predictor = predictor(&params);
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
    /// With latency compensation, the estimate is the one predicted ahead by the compensated
    /// latency, flown against the reference as far ahead. An integral term, if the gains have
    /// one, integrates this estimate's error over one control period: call this once per
    /// control step.
    pub fn observe(&mut self) -> (Estimate, ControlOutput) {
        let now = self.plant.time();
        let mut est = self.plant.estimate();
        let ahead = match &mut self.predictor {
            Some(p) => {
                est = p.predict(&est, now);
                p.horizon()
            }
            None => 0.0,
        };
        let flat = if ahead > 0.0 { self.reference.sample(now + ahead) } else { self.sample_now() };
        self.controller.advance_integral(&flat, &est, self.control_dt);
        let out = if self.controller.params().rate_feedforward_midpoint {
            let mid = self.reference.sample(now + ahead + 0.5 * self.control_dt);
            self.controller.compute_split(&flat, &mid, &est)
        } else {
            self.controller.compute(&flat, &est)
        };
        (est, out)
    }

    /// Replaces the plant's parameters (for domain randomisation); takes effect at the next
    /// `reset`. The controller keeps believing the mass it did: a randomised mass is a
    /// mismatch it must reject.
    pub fn set_plant(&mut self, params: PlantParams) {
        self.plant = Plant::new(params);
        self.plant.set_model_mass(self.model_mass());
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Sends `cmd` and advances one control period. Returns the record of the step's start.
    pub fn apply(&mut self, cmd: RateCommand) -> StepRecord {
        let record = self.begin_apply(cmd);
        self.plant.advance(self.control_dt);
        self.end_apply();
        record
    }

    /// `a.apply(cmd_a)` and `b.apply(cmd_b)`, bit for bit, with the two plants stepped in
    /// lockstep where they can be (`Plant::advance_pair`).
    pub fn apply_pair(
        a: &mut Flight,
        b: &mut Flight,
        cmd_a: RateCommand,
        cmd_b: RateCommand,
    ) -> (StepRecord, StepRecord) {
        let records = (a.begin_apply(cmd_a), b.begin_apply(cmd_b));
        if a.control_dt == b.control_dt {
            Plant::advance_pair(&mut a.plant, &mut b.plant, a.control_dt);
        } else {
            a.plant.advance(a.control_dt);
            b.plant.advance(b.control_dt);
        }
        a.end_apply();
        b.end_apply();
        records
    }

    /// The record of the step's start, and `cmd` sent (and given to the predictor).
    fn begin_apply(&mut self, cmd: RateCommand) -> StepRecord {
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
        if let Some(p) = &mut self.predictor {
            p.send(self.plant.time(), cmd);
        }
        self.plant.send(cmd);
        record
    }

    /// After the plant's advance: the crash check against the reference now.
    fn end_apply(&mut self) {
        let after = self.plant.state().p;
        let p_ref = self.sample_now().p;
        self.crashed = self.crash.check(&after, &p_ref);
    }

    /// One step of the baseline controller alone.
    pub fn step(&mut self) -> StepRecord {
        let out = self.nominal();
        self.apply(out.command)
    }
}

/// The latency compensation `params` ask for, if any.
fn predictor(params: &ControllerParams) -> Option<Predictor> {
    (params.latency_compensation > 0.0).then(|| Predictor::new(params.latency_compensation))
}
