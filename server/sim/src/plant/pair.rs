//! Two plants stepped in lockstep, bit for bit as each alone: both rigid bodies in one lane
//! pair (`lane`), and, once both rate loops have ticked since their reset, both actuation
//! chains too (rate loop, mixer, motors, rotor forces). Measured in docs/benchmarks.md ("Two
//! plants per register").

use crate::control::RateCommand;
use crate::plant::lane::{Pair, V3, pair4, split4};
use crate::plant::mixer::MixerPair;
use crate::plant::motors::{self, RotorModel};
use crate::plant::rate_loop::RateLoop;
use crate::plant::rigid_body::{self, Body, Inputs, Stage};
use crate::plant::{Actuation, Plant, physics_steps, produced_thrust, rotor_gains};

impl Plant {
    /// `a.advance(duration)` then `b.advance(duration)`, bit for bit, with both plants stepped
    /// in lanes when they can be (`pairs_with`): two plants cost about 0.6 of two alone.
    pub fn advance_pair(a: &mut Plant, b: &mut Plant, duration: f64) {
        if !a.pairs_with(b) {
            a.advance(duration);
            b.advance(duration);
            return;
        }
        let n = physics_steps(duration, a.params.rate_loop.rate_hz) as usize;
        let dt = duration / n as f64;
        // The bodies stay in lanes from step to step. What reads a plant's own state gets it
        // back: its rate loop the rates, every step, while it ticks alone; the motion-capture
        // samples (effect (g)) all of it, every step; everyone else, at the end.
        let whole = a.sampled.is_some() || b.sampled.is_some();
        let mut x = Body::pair(&Body::of(&a.state), &Body::of(&b.state));
        let mut p = V3::pair(V3::of(&a.state.p), V3::of(&b.state.p));
        let mut u = Inputs::pair(&a.inputs(), &b.inputs());
        let mut rotors = None;
        for k in 0..n {
            let (cmd_a, cmd_b) = (a.latency.active(a.t), b.latency.active(b.t));
            a.active_cmd = cmd_a;
            b.active_cmd = cmd_b;
            // The wind moves every physics step (gusts).
            u.wind = V3::pair(V3::of(&a.wind.velocity()), V3::of(&b.wind.velocity()));
            // A loop fresh from its reset takes its first tick alone (its w' comes from the
            // command then), so the chains may join one step late.
            if k < 2 && rotors.is_none() {
                rotors = Rotors::new(a, b, dt, u.inertia);
            }
            let stages = match &mut rotors {
                Some(r) => r.stages(a, b, (&cmd_a, &cmd_b), x.w, Pair::splat(dt)),
                None => {
                    let (sa, sb) = (a.rotor_stages(&cmd_a, dt), b.rotor_stages(&cmd_b, dt));
                    std::array::from_fn(|i| Stage::pair(&sa[i], &sb[i]))
                }
            };
            x = rigid_body::step(&mut p, &x, Pair::splat(dt), &u, |i, _| stages[i]);
            if whole || k + 1 == n {
                let ((ya, yb), (pa, pb)) = (x.split(), p.split());
                ya.store(pa, &mut a.state);
                yb.store(pb, &mut b.state);
            } else if rotors.is_none() {
                let (wa, wb) = x.w.split();
                a.state.w = wa.vec3();
                b.state.w = wb.vec3();
            }
            a.finish_step(dt);
            b.finish_step(dt);
        }
        if let Some(r) = rotors {
            r.store(a, b);
        }
    }

    /// Whether `advance_pair` can step the two in lockstep: both with rotors (the ideal
    /// plant's rate loop acts inside the stages), the same physics steps, and the A and B
    /// terms present in both or neither.
    fn pairs_with(&self, other: &Plant) -> bool {
        self.params.actuation == Actuation::Rotors
            && other.params.actuation == Actuation::Rotors
            && self.params.rate_loop.rate_hz == other.params.rate_loop.rate_hz
            && self.torque_ab().is_some() == other.torque_ab().is_some()
            && (self.params.drag_quadratic == [0.0; 3]) == (other.params.drag_quadratic == [0.0; 3])
            && !rotor_gains::varying(&self.params)
            && !rotor_gains::varying(&other.params)
    }
}

/// Two plants' actuation chains in lanes: `Plant::rotor_stages` of both at once, bit for
/// bit. While it runs, it holds what the chains carry from one physics step to the next;
/// `store` gives it back to the plants.
struct Rotors {
    rate_loop: RateLoop<Pair>,
    mixer: MixerPair,
    model: RotorModel<Pair>,
    inertia: V3<Pair>,
    /// `Plant::thrust_gain`.
    gain: Pair,
    /// `Plant::rotor_limits`.
    limits: (Pair, Pair),
    /// The motors' decay over half a step and a whole one (`Motors::decay`), `None` without
    /// motor lag.
    decay: Option<(Pair, Pair)>,
    /// The rotor thrusts now, N, and what they exert.
    thrust: [Pair; 4],
    forces_now: Stage<Pair>,
    rotor_cmd: [Pair; 4],
}

impl Rotors {
    /// The chains of `a` and `b` for physics steps of `dt`; `None` unless both rate loops have
    /// ticked since their reset and the two have the same kind of motors and rotor forces.
    fn new(a: &mut Plant, b: &mut Plant, dt: f64, inertia: V3<Pair>) -> Option<Self> {
        if a.motors.lag() != b.motors.lag() {
            return None;
        }
        let model = RotorModel::pair(&a.rotor_model, &b.rotor_model)?;
        let rate_loop = RateLoop::pair(&a.rate_loop, &b.rate_loop)?;
        let decay = a.motors.lag().then(|| {
            let ((ha, fa), (hb, fb)) = (a.motors.decay(dt), b.motors.decay(dt));
            (Pair::new([ha, hb]), Pair::new([fa, fb]))
        });
        let now = |p: &Plant| p.forces_now.unwrap_or_else(|| p.rotor_model.forces(&p.state.rotor_thrust));
        Some(Self {
            rate_loop,
            mixer: MixerPair::new(&a.mixer, &b.mixer),
            model,
            inertia,
            gain: Pair::new([a.thrust_gain(), b.thrust_gain()]),
            limits: {
                let ((lo_a, hi_a), (lo_b, hi_b)) = (a.rotor_limits(), b.rotor_limits());
                (Pair::new([lo_a, lo_b]), Pair::new([hi_a, hi_b]))
            },
            decay,
            thrust: pair4(&a.state.rotor_thrust, &b.state.rotor_thrust),
            forces_now: Stage::pair(&now(a), &now(b)),
            rotor_cmd: pair4(&a.rotor_cmd, &b.rotor_cmd),
        })
    }

    /// `Plant::rotor_stages` of `a` under `cmd.0` in lane 0 and of `b` under `cmd.1` in
    /// lane 1, with their bodies' rates `w`.
    #[inline]
    fn stages(
        &mut self,
        a: &Plant,
        b: &Plant,
        cmd: (&RateCommand, &RateCommand),
        w: V3<Pair>,
        dt: Pair,
    ) -> [Stage<Pair>; 3] {
        let (ca, cb) = cmd;
        let w_des = V3::pair(V3::of(&ca.w_des), V3::of(&cb.w_des));
        let w_dot_des = V3::pair(V3::of(&ca.w_dot_des), V3::of(&cb.w_dot_des));
        let tau = self.rate_loop.tick(w_des, w_dot_des, w, self.inertia, dt);
        let thrust = Pair::new([a.mixer_thrust(ca), b.mixer_thrust(cb)]);
        self.rotor_cmd = self.mixer.mix(&a.mixer, &b.mixer, thrust, &tau);
        let (f_min, f_max) = self.limits;
        let f_cmd = self.rotor_cmd.map(|f| produced_thrust(f, self.gain, f_min, f_max));
        let now = self.forces_now;
        let forces = motors::stages(&self.model, self.decay, &mut self.thrust, |_| now, &f_cmd);
        self.forces_now = forces[2];
        forces
    }

    /// Gives each plant back its lane: the rate loop's last rate, the rotor thrusts and their
    /// forces, the mixer's last command.
    fn store(&self, a: &mut Plant, b: &mut Plant) {
        self.rate_loop.store(&mut a.rate_loop, &mut b.rate_loop);
        (a.state.rotor_thrust, b.state.rotor_thrust) = split4(&self.thrust);
        (a.rotor_cmd, b.rotor_cmd) = split4(&self.rotor_cmd);
        let (fa, fb) = self.forces_now.split();
        (a.forces_now, b.forces_now) = (Some(fa), Some(fb));
    }
}
