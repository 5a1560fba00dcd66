#!/usr/bin/env python3
"""Mutants of quadzen-sim's plant: every physical effect must be guarded by a test.

Each mutant below removes one effect of the plant (docs/plant.md) or flips its sign with a
one-line edit. The script copies the repository (without .git) to
$CARGO_TARGET_DIR/mutants/quadzen, which builds into its own target directory,
$CARGO_TARGET_DIR/mutants/target (cargo names a workspace's artifacts by their path inside the
workspace, so a copy sharing the real tree's target directory would overwrite its builds and be
taken for them). It checks that the unmutated suite passes in the copy, then for each mutant
applies the edit to the copy, runs

    cargo test --release --locked -p quadzen-sim --no-fail-fast

and restores the file. A mutant the suite fails on is killed; one it passes survives. The
script exits 0 only when every mutant was killed (1 if any survived, 2 if the baseline failed
or a mutant is stale: its text is not found exactly once, or the mutated crate does not build).
The real tree is never edited, so an interrupted run leaves nothing to restore.

Slow: every mutant rebuilds the crate and its tests (about two minutes each on two cores; the
first run also builds the dependencies into the copy's target directory), so it is
`make mutants`, not part of `make test`. docs/checks.md#mutants says when to run it and
how to add a mutant.

    server/sim/mutants.py              # all mutants
    server/sim/mutants.py --list       # the list, without running
    server/sim/mutants.py gyro wind    # only mutants whose name contains one of the words

Python 3 standard library only. CARGO_TARGET_DIR defaults to ~/.cache/quadzen/target, as in
the Makefile.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

CRATE = Path("server/sim")
CARGO_TEST = ["cargo", "test", "--release", "--locked", "-p", "quadzen-sim", "--no-fail-fast"]
# A suite run takes seconds; a mutant that makes it hang is reported as killed by the timeout.
TEST_TIMEOUT_SECS = 600
BUILD_TIMEOUT_SECS = 1800


@dataclass(frozen=True)
class Mutant:
    """One edit: in `file` (relative to server/sim), `original` (which must occur exactly
    once) becomes `replacement`, which removes or flips `effect`."""

    name: str
    file: str
    original: str
    replacement: str
    effect: str


RB = "src/plant/rigid_body.rs"
MOTORS = "src/plant/motors.rs"
PLANT = "src/plant/mod.rs"
PAIR = "src/plant/pair.rs"
MIXER = "src/plant/mixer.rs"
RATE_LOOP = "src/plant/rate_loop.rs"
SINES = "src/trajectory/sine_pair.rs"

# One mutant per effect and way of breaking it, grouped as docs/plant.md lists the effects.
# fmt: off
MUTANTS = [
    # Rotor drag, P (2), and the airspeed it acts on.
    Mutant("drag-sign", RB, "let drag_body = f.drag.component_mul(v_air_body);",
           "let drag_body = f.drag.component_mul(v_air_body).scale(T::splat(-1.0));", "rotor drag -R D R^T v, P (2): sign flipped"),
    Mutant("drag-removed", RB, "let drag_body = f.drag.component_mul(v_air_body);",
           "let drag_body = V3::new(T::splat(0.0), T::splat(0.0), T::splat(0.0));", "rotor drag, P (2): removed"),
    Mutant("drag-frame", RB, "let mut v_dot = mul(&r, V3::new(-drag_body.x, -drag_body.y, c - drag_body.z));",
           "let mut v_dot = mul(&r, V3::new(T::splat(0.0), T::splat(0.0), c)).sub(drag_body);",
           "rotor drag, P (2): D v_body not rotated back to the world"),
    Mutant("wind-sign", RB, "let v_air = x.v.sub(u.wind);", "let v_air = x.v.add(u.wind);",
           "wind (f): v + w instead of the airspeed v - w"),
    Mutant("wind-ignored", RB, "let v_air = x.v.sub(u.wind);", "let v_air = x.v;",
           "wind (f): drag and v_h on the ground speed"),
    Mutant("wind-mean-removed", "src/plant/wind.rs", "self.mean + self.gust", "self.gust",
           "wind (f): the mean wind dropped"),
    # Thrust model, P (5).
    Mutant("kh-removed", RB, "let c = f.c + u.kh * v_h * v_h; // P (5)", "let c = f.c; // P (5)",
           "thrust model k_h v_h^2, P (5): removed"),
    Mutant("kh-sign", RB, "let c = f.c + u.kh * v_h * v_h; // P (5)", "let c = f.c - u.kh * v_h * v_h; // P (5)",
           "thrust model k_h v_h^2, P (5): sign flipped"),
    Mutant("kh-ground-speed", RB, "let v_h = v_air_body.x + v_air_body.y;",
           "let v_h = tr_mul(&r, x.v).x + tr_mul(&r, x.v).y;",
           "thrust model, P (5): v_h on the ground speed, not the airspeed"),
    Mutant("kh-world-horizontal", RB, "let v_h = v_air_body.x + v_air_body.y;",
           "let v_h = (v_air.x * v_air.x + v_air.y * v_air.y).sqrt();",
           "thrust model, P (5): v_h as the world-horizontal speed (the public code's)"),
    # Effect (a): drag grows with rotor speed.
    Mutant("rotor-drag-scale-one", RB, "sqrt_thrust_sum / (T::splat(4.0) * sqrt_f_hover)", "T::splat(1.0)",
           "(a) rotor-speed drag: scale forced to 1"),
    Mutant("rotor-drag-by-thrust", MOTORS, "rotor_speed_drag_scale(omega[0] + omega[1] + omega[2] + omega[3], self.sqrt_f_hover)",
           "rotor_speed_drag_scale((f[0] + f[1] + f[2] + f[3]) / self.sqrt_f_hover, self.sqrt_f_hover)",
           "(a) rotor-speed drag: scaled by thrust, not rotor speed"),
    Mutant("rotor-drag-collective", MOTORS, "rotor_speed_drag_scale(omega[0] + omega[1] + omega[2] + omega[3], self.sqrt_f_hover)",
           "rotor_speed_drag_scale(T::splat(4.0) * (total / T::splat(4.0)).sqrt(), self.sqrt_f_hover)",
           "(a) rotor-speed drag: from the mean thrust, not each rotor's speed"),
    Mutant("constant-drag-scaled", MOTORS, "DragModel::Constant => self.drag,",
           "DragModel::Constant => self.drag.scale(rotor_speed_drag_scale(omega[0] + omega[1] + omega[2] + omega[3], self.sqrt_f_hover)),",
           "(a) constant drag model scaled by rotor speed"),
    # Effect (b): rotors, motor lag, limits.
    Mutant("motor-lag-removed", MOTORS,
           "let tau = if params.motor_lag { params.vehicle.motor_time_constant } else { 0.0 };",
           "let tau = 0.0;", "(b) motor lag: removed"),
    Mutant("motor-lag-slow", MOTORS, "self.decay = ((-0.5 * dt / self.tau).exp(), (-dt / self.tau).exp());",
           "self.decay = ((-0.25 * dt / self.tau).exp(), (-0.5 * dt / self.tau).exp());",
           "(b) motor lag: twice the time constant"),
    Mutant("motor-stage-times", MOTORS,
           "[start(&f0), model.forces(&f_half), model.forces(&f_end)]",
           "[start(&f0), model.forces(&f_end), model.forces(&f_end)]",
           "(b) motors: the RK4 mid-step stages see the thrust at the step's end"),
    Mutant("rotor-max-removed", "src/plant/mixer.rs", "f_max: vehicle.rotor_thrust_max(),", "f_max: f64::MAX,",
           "(b) rotor thrust limit f_max removed"),
    Mutant("rotor-idle-removed", "src/plant/mixer.rs", "f_min: vehicle.rotor_thrust_min,", "f_min: 0.0,",
           "(b) rotor idle thrust f_min removed"),
    Mutant("roll-arm-sign", MOTORS, "tau.x = tau.x + T::splat(SIGN_Y[i]) * f[i];", "tau.x = tau.x - T::splat(SIGN_Y[i]) * f[i];",
           "(b) roll torque of the rotors: sign flipped"),
    Mutant("pitch-arm-sign", MOTORS, "tau.y = tau.y - T::splat(SIGN_X[i]) * f[i];", "tau.y = tau.y + T::splat(SIGN_X[i]) * f[i];",
           "(b) pitch torque of the rotors: sign flipped"),
    Mutant("yaw-moment-sign", MOTORS, "tau.z = tau.z + T::splat(SPIN[i]) * f[i];", "tau.z = tau.z - T::splat(SPIN[i]) * f[i];",
           "(b) rotor yaw moment kappa f: sign flipped"),
    Mutant("yaw-moment-removed", MOTORS, "tau.z = tau.z + T::splat(SPIN[i]) * f[i];", "tau.z = tau.z + T::splat(0.0) * f[i];",
           "(b) rotor yaw moment kappa f: removed"),
    # Effect (c): rate loop and mixer.
    Mutant("rate-loop-kd-sign", RATE_LOOP, "self.kd.component_mul(w_dot_des.sub(w_dot))",
           "self.kd.component_mul(w_dot.sub(w_dot_des))", "(c) rate loop K_d term: sign flipped"),
    Mutant("rate-loop-kd-removed", RATE_LOOP, "self.kd.component_mul(w_dot_des.sub(w_dot))",
           "self.kd.component_mul(w_dot_des.sub(w_dot)).scale(T::splat(0.0))", "(c) rate loop K_d term: removed"),
    Mutant("rate-loop-ff-removed", RATE_LOOP, "(w_dot_des.sub(w_dot))).add(w_dot_des);",
           "(w_dot_des.sub(w_dot)));", "(c) rate loop feed-forward of w'_des: removed"),
    Mutant("rate-loop-euler-removed", RATE_LOOP,
           "inertia.component_mul(acc).add(w.cross(inertia.component_mul(w)))", "inertia.component_mul(acc)",
           "(c) rate loop w x J w: removed"),
    Mutant("ideal-loop-ff-removed", "src/plant/rate_loop.rs", "(cmd.w_des - w)) + cmd.w_dot_des))",
           "(cmd.w_des - w))))", "(c) ideal rate loop feed-forward of w'_des: removed"),
    Mutant("ideal-loop-euler-removed", "src/plant/rate_loop.rs",
           "cmd.w_dot_des)) + w.cross(&inertia.component_mul(w))", "cmd.w_dot_des))",
           "(c) ideal rate loop w x J w: removed"),
    Mutant("mixer-rp-scaling-removed", "src/plant/mixer.rs", "if hi - lo > span {", "if false {",
           "(c) mixer: roll and pitch not scaled into range (priority lost)"),
    Mutant("mixer-collective-unclamped", "src/plant/mixer.rs",
           "let base = (thrust / 4.0).clamp(self.f_min - lo, (self.f_max - hi).max(self.f_min - lo));",
           "let base = thrust / 4.0;", "(c) mixer: collective not given up before roll and pitch"),
    Mutant("mixer-yaw-unclamped", "src/plant/mixer.rs",
           "let tau_z = if tau_z_lo <= tau_z_hi { tau.z.clamp(tau_z_lo, tau_z_hi) } else { 0.0 };",
           "let tau_z = tau.z;", "(c) mixer: yaw not given up first"),
    Mutant("mixer-airmode-raise-removed", MIXER,
           "let base = (thrust / 4.0).clamp(self.f_min - lo, (self.f_max - hi).max(self.f_min - lo));",
           "let base = (thrust / 4.0).min((self.f_max - hi).max(self.f_min - lo));",
           "(c) mixer airmode: the collective not raised for roll and pitch at low thrust"),
    Mutant("mixer-fast-path-unchecked", MIXER,
           "&& f.iter().all(|fi| *fi > self.f_min + margin && *fi < self.f_max - margin)", "",
           "(c) mixer: the unsaturated shortcut taken without checking the rotor limits"),
    # P (3), (4): the rigid body.
    Mutant("attitude-world-rates", RB, "let q_v_dot = half_w.scale(qw).add(q_v.cross(half_w));",
           "let q_v_dot = half_w.scale(qw).add(half_w.cross(q_v));", "P (3): body rates integrated as world rates"),
    Mutant("euler-torque-removed", RB, "let mut angular_momentum = u.inertia.component_mul(x.w);",
           "let mut angular_momentum = V3::new(T::splat(0.0), T::splat(0.0), T::splat(0.0));", "P (4) w x J w: removed"),
    Mutant("euler-torque-sign", RB, "let mut angular_momentum = u.inertia.component_mul(x.w);",
           "let mut angular_momentum = u.inertia.component_mul(x.w).scale(T::splat(-1.0));", "P (4) w x J w: sign flipped"),
    Mutant("gyro-sign", RB, "angular_momentum.z = angular_momentum.z + f.h_z;", "angular_momentum.z = angular_momentum.z - f.h_z;",
           "gyroscopic torque tau_g, P (4): sign flipped"),
    Mutant("gyro-off", MOTORS, "gyro: params.gyroscopic.then(", "gyro: false.then(",
           "gyroscopic torque tau_g, P (4): removed"),
    Mutant("gyro-spin-swapped", MOTORS, "let spin = |i: usize| T::splat(-SPIN[i]) * omega[i];",
           "let spin = |i: usize| T::splat(SPIN[i]) * omega[i];", "gyroscopic torque, P (4): rotor spin directions swapped"),
    Mutant("torque-a-sign", RB, "moment = moment.sub(a.component_mul(v_air_body));",
           "moment = moment.add(a.component_mul(v_air_body));",
           "P (4) A R^T v: sign flipped"),
    Mutant("torque-b-sign", RB, "moment = moment.sub(b.component_mul(x.w));", "moment = moment.add(b.component_mul(x.w));",
           "P (4) B w: sign flipped"),
    # Effect (d): latency.
    Mutant("latency-removed", "src/plant/latency.rs", "self.pending.push_back((t + self.delay, cmd));",
           "self.pending.push_back((t, cmd));", "(d) latency: removed"),
    Mutant("latency-halved", "src/plant/latency.rs", "self.pending.push_back((t + self.delay, cmd));",
           "self.pending.push_back((t + 0.5 * self.delay, cmd));", "(d) latency: halved"),
    # Effect (e): estimate noise.
    Mutant("noise-position-removed", "src/plant/noise.rs", "est.p += noise.position * normal3(rng);",
           "est.p += 0.0 * noise.position * normal3(rng);", "(e) position noise: removed"),
    Mutant("noise-velocity-swapped", "src/plant/noise.rs", "est.v += noise.velocity * normal3(rng);",
           "est.v += noise.position * normal3(rng);", "(e) velocity noise with the position's deviation"),
    Mutant("noise-attitude-removed", "src/plant/noise.rs", "noise.attitude * normal3(rng)",
           "0.0 * noise.attitude * normal3(rng)", "(e) attitude noise: removed"),
    Mutant("noise-rate-removed", "src/plant/noise.rs", "est.w += noise.rate * normal3(rng);",
           "est.w += 0.0 * noise.rate * normal3(rng);", "(e) rate noise: removed"),
    # Effect (f): gusts.
    Mutant("gusts-not-advanced", PLANT, "self.wind.advance(dt, &mut self.rng_wind);", "",
           "(f) gusts frozen at their first draw"),
    Mutant("gusts-start-at-zero", "src/plant/wind.rs",
           "if self.has_gusts() { self.std.component_mul(&normal3(rng)) } else { Vec3::zeros() }",
           "Vec3::zeros()", "(f) gusts not drawn from their stationary distribution at a reset"),
    Mutant("gusts-variance", "src/plant/wind.rs", "self.k = (1.0 - self.phi * self.phi).sqrt();",
           "self.k = 1.0 - self.phi;", "(f) gust discretisation: wrong stationary variance"),
    Mutant("gusts-time-constant", "src/plant/wind.rs", "self.phi = (-dt / self.tau).exp();",
           "self.phi = (-2.0 * dt / self.tau).exp();", "(f) gust time constant halved"),
    # Effects (g), (h) of the paper preset.
    Mutant("estimate-delay-removed", "src/plant/sampled_estimate.rs", "if taken + self.delay > t + EPS {",
           "if *taken > t + EPS {", "(g) estimate delay: removed"),
    Mutant("estimate-sampling-continuous", "src/plant/sampled_estimate.rs",
           "self.next_sample = if self.period > 0.0 { self.next_sample + self.period } else { t };",
           "self.next_sample = t;", "(g) estimate sampled every physics step instead of at its rate"),
    Mutant("thrust-error-sign", PLANT, "1.0 + self.params.thrust_error",
           "1.0 - self.params.thrust_error", "(h) thrust error: sign flipped"),
    Mutant("thrust-error-removed", PLANT, "1.0 + self.params.thrust_error", "1.0", "(h) thrust error: removed"),
    Mutant("feedforward-e3-c3-term-dropped", "src/control/flatness.rs", "        - wx * wz * y_c.dot(&z_b);",
           "        - 0.0 * wx * wz * y_c.dot(&z_b);",
           "angular-acceleration feed-forward: TR (108) without the C_3' w_z part, not the rates' derivative"),
    Mutant("thrust-error-past-limits", PLANT, "(f_cmd * gain).max(f_min).min(f_max)",
           "{ let _ = (f_min, f_max); f_cmd * gain }", "(h) thrust error applied past the rotors' limits"),
    Mutant("thrust-error-pair-past-limits", "src/plant/pair.rs",
           "produced_thrust(f, self.gain, f_min, f_max)", "f * self.gain + 0.0 * (f_min + f_max)",
           "(h) thrust error past the rotors' limits in paired plants only"),
    # Effects (j), (k), (l) of the paper preset.
    Mutant("battery-sag-sign", "src/plant/rotor_gains.rs", "let g = gain + params.thrust_error_rate * t + ripple; // (j)",
           "let g = gain - params.thrust_error_rate * t + ripple; // (j)", "(j) battery sag: drift sign flipped"),
    Mutant("battery-sag-removed", "src/plant/rotor_gains.rs", "let g = gain + params.thrust_error_rate * t + ripple; // (j)",
           "let g = gain + ripple; // (j)", "(j) battery sag: drift removed"),
    Mutant("battery-ripple-removed", "src/plant/rotor_gains.rs", "let g = gain + params.thrust_error_rate * t + ripple; // (j)",
           "let g = gain + params.thrust_error_rate * t; // (j)", "(j) battery ripple: removed"),
    Mutant("battery-ripple-frozen", PLANT, "self.ripple.advance(dt, &mut self.rng_ripple);", "",
           "(j) battery ripple: not advanced"),
    Mutant("key-thrust-error-std-dropped", "src/scenario/schema.rs", "p.thrust_error_std = x;", "let _ = x;",
           "[plant] thrust_error_std ignored"),
    Mutant("rotor-spread-sign", "src/plant/rotor_gains.rs", "g * (1.0 + s)) // (k)", "g * (1.0 - s)) // (k)",
           "(k) rotor spread: sign flipped"),
    Mutant("rotor-spread-removed", "src/plant/rotor_gains.rs", "params.rotor_thrust_spread.map(|s| g * (1.0 + s)) // (k)",
           "[g; 4] // (k)", "(k) rotor spread: removed"),
    Mutant("airframe-drag-removed", RB, "Some(k) => drag_body.add(airframe_drag::quadratic(k, v_air_body)), // (l)",
           "Some(_) => drag_body, // (l)", "(l) quadratic airframe drag: removed"),
    Mutant("airframe-drag-sign", RB, "Some(k) => drag_body.add(airframe_drag::quadratic(k, v_air_body)), // (l)",
           "Some(k) => drag_body.sub(airframe_drag::quadratic(k, v_air_body)), // (l)", "(l) quadratic airframe drag: sign flipped"),
    Mutant("airframe-drag-linear", "src/plant/airframe_drag.rs", "k.component_mul(v_air_body).scale(speed)",
           "k.component_mul(v_air_body)", "(l) quadratic airframe drag: linear in the airspeed"),
    Mutant("key-thrust-error-rate-dropped", "src/scenario/schema.rs", "p.thrust_error_rate = x;", "let _ = x;",
           "[plant] thrust_error_rate ignored"),
    Mutant("key-rotor-spread-dropped", "src/scenario/schema.rs", "p.rotor_thrust_spread = x;", "let _ = x;",
           "[plant] rotor_thrust_spread ignored"),
    Mutant("key-drag-quadratic-dropped", "src/scenario/schema.rs", "p.drag_quadratic = x;", "let _ = x;",
           "[plant] drag_quadratic ignored"),
    Mutant("predictor-horizon-halved", "src/control/predictor.rs", "let end = t + self.horizon;",
           "let end = t + 0.5 * self.horizon;", "latency compensation: predicts half as far as it says"),
    Mutant("predictor-drag-removed", "src/control/predictor.rs",
           "+ c * z_b - r * (self.d * (r.transpose() * v)); // P (2)", "+ c * z_b; // P (2)",
           "latency compensation: the controller's drag left out of the prediction"),
    Mutant("predictor-kh-removed", "src/control/predictor.rs", "let c = c_motors + self.kh * v_h * v_h;",
           "let c = c_motors + 0.0 * v_h;", "latency compensation: k_h left out of the prediction"),
    Mutant("predictor-thrust-from-command", "src/control/predictor.rs", "let mut c = self.thrust_at(t);",
           "let mut c = { let _ = self.thrust_at(t); self.queue.iter().rev()"
           ".find(|(due, _)| *due <= t + 1e-9).map_or(0.0, |(_, cmd)| cmd.c_cmd) };",
           "latency compensation: the thrust starts at the command, not where the motors are"),
    Mutant("predictor-one-rate-constant", "src/control/predictor.rs",
           "rate_bandwidth: kp.component_div(&kd.add_scalar(1.0))",
           "rate_bandwidth: Vec3::repeat(kp.x / (1.0 + kd.x))",
           "latency compensation: the roll time constant for all three rates"),
    Mutant("predictor-w-dot-dropped", "src/control/predictor.rs", "let settled = cmd.w_des[i] + w_dot / a;",
           "let settled = cmd.w_des[i] + 0.0 * w_dot;", "latency compensation: w'_des does not drive the rates"),
    # The mass the controller believes against the true one (`[controller] mass`, mass_scale).
    Mutant("mixer-true-mass", PLANT, "self.model_mass * cmd.c_cmd",
           "self.params.vehicle.mass * cmd.c_cmd",
           "thrust mapping with the true mass: the controller knows it"),
    Mutant("ideal-true-mass", PLANT, "let ideal = RateCommand { c_cmd: self.produced(cmd.c_cmd), ..cmd };",
           "let ideal = cmd;",
           "ideal actuation with the true mass: the controller knows it"),
    Mutant("mass-scale-drag-kept", "src/plant/params.rs", "self.drag.iter_mut().for_each(|d| *d *= drag);", "",
           "mass scale: mass-normalised drag kept, so the drag force grows with the mass"),
    Mutant("mass-scale-rotors-scaled", "src/plant/params.rs", "self.vehicle.thrust_to_weight /= k;", "",
           "mass scale: the rotor thrust limit grows with the mass"),
    Mutant("key-controller-mass-dropped", "src/scenario/schema.rs", "mass: self.mass,", "mass: None,",
           "[controller] mass ignored"),
    # What the plant reports (StepRecord::drag and ::c, read by the viewer and identification).
    Mutant("reported-drag-wind-sign", PLANT, "r.transpose() * (self.state.v - self.wind.velocity());",
           "r.transpose() * (self.state.v + self.wind.velocity());", "reported drag: v + w"),
    Mutant("reported-drag-scale-one", PLANT, "let scale = match (self.params.actuation, self.params.drag_model) {",
           "let scale = match (self.params.actuation, DragModel::Constant) {",
           "reported drag: rotor-speed scale forced to 1"),
    Mutant("reported-thrust-kh-removed", PLANT, "produced + self.params.kh * v_h * v_h", "produced",
           "reported thrust: k_h v_h^2 left out"),
    # The `[plant]` keys that switch the effects on (docs/plant.md), as a scenario gives them.
    Mutant("key-drag-model-dropped", "src/scenario/schema.rs", "p.drag_model = x;", "let _ = x;",
           "[plant] drag_model ignored"),
    Mutant("key-motor-lag-dropped", "src/scenario/schema.rs", "p.motor_lag = x;", "let _ = x;",
           "[plant] motor_lag ignored"),
    Mutant("key-gyroscopic-dropped", "src/scenario/schema.rs", "p.gyroscopic = x;", "let _ = x;",
           "[plant] gyroscopic ignored"),
    Mutant("key-latency-dropped", "src/scenario/schema.rs", "p.latency = x;", "let _ = x;",
           "[plant] latency ignored"),
    Mutant("key-noise-dropped", "src/scenario/schema.rs", "p.noise = x;", "let _ = x;",
           "[plant] noise ignored"),
    Mutant("key-wind-dropped", "src/scenario/schema.rs", "p.wind = x;", "let _ = x;",
           "[plant] wind ignored"),
    # Integration.
    Mutant("rk4-second-stage", RB, "let x2 = x0.add_scaled(&k1, half);",
           "let x2 = x0.add_scaled(&k1, T::splat(0.0));", "RK4: second stage at the step's start"),
    # Two plants in one lane pair (`Plant::advance_pair`, `batch::step_pair`): each must end
    # where it ends alone.
    Mutant("pair-wind-lane", PAIR, "u.wind = V3::pair(V3::of(&a.wind.velocity()), V3::of(&b.wind.velocity()));",
           "u.wind = V3::pair(V3::of(&a.wind.velocity()), V3::of(&a.wind.velocity()));",
           "paired plants: both lanes fly in the first plant's wind"),
    Mutant("pair-rates-stale", PAIR, "a.state.w = wa.vec3();", "",
           "paired plants: the first plant's rate loop, ticking alone, reads the rates of the period's start"),
    Mutant("pair-chain-joins-at-reset", RATE_LOOP, "let (pa, pb) = (a.w_prev?, b.w_prev?);",
           "let (pa, pb) = (a.w_prev.unwrap_or(a.kp), b.w_prev.unwrap_or(b.kp));",
           "paired rate loops: a loop fresh from its reset joins at once, with a made-up previous rate"),
    Mutant("pair-chain-gain-lane", PAIR, "gain: Pair::new([a.thrust_gain(), b.thrust_gain()]),",
           "gain: Pair::new([a.thrust_gain(), a.thrust_gain()]),",
           "paired chains: both lanes get the first plant's thrust error (h)"),
    Mutant("pair-chain-decay-lane", PAIR, "(Pair::new([ha, hb]), Pair::new([fa, fb]))",
           "(Pair::new([ha, ha]), Pair::new([fa, fa]))",
           "paired chains: both lanes' motors decay at the first plant's time constant"),
    Mutant("pair-chain-not-stored", PAIR, "(a.state.rotor_thrust, b.state.rotor_thrust) = split4(&self.thrust);", "",
           "paired chains: the rotor thrusts are not given back to the plants"),
    Mutant("pair-chain-kinds-mixed", MOTORS, "(a.drag_model == b.drag_model).then(|| Self {", "true.then(|| Self {",
           "paired rotor models: plants of different drag models share the first one's"),
    Mutant("pair-mixer-unchecked", MIXER, "|ok, fi| ok & fi.simd_gt(inner_lo) & fi.simd_lt(inner_hi),", "|ok, _| ok,",
           "paired mixers: the unsaturated shortcut taken without checking the rotor limits"),
    Mutant("pair-mixer-fallback-lane", MIXER, "let fb = if fits & 2 != 0 { fb }", "let fb = if fits & 1 != 0 { fb }",
           "paired mixers: the second lane's limits read from the first lane's test"),
    Mutant("pair-through-reset", "src/env/batch.rs",
           "let resets = mode == AutoresetMode::NextStep && ended.iter().any(|e| *e);",
           "let resets = mode == AutoresetMode::NextStep && ended.iter().all(|e| *e);",
           "paired envs: a pair stays together when one of them is due to reset, which then steps"),
    # Not an effect of the plant: the random trajectory's sines, taken two at a time.
    Mutant("sine-cos-quadrant", SINES, "let cos_sign = ((quadrant + one) & u64x2::splat(2)) << 62;",
           "let cos_sign = (quadrant & u64x2::splat(2)) << 62;",
           "sine pairs: the cosine's sign read from the sine's quadrant"),
    Mutant("sine-reduction-short", SINES, " - j * f64x2::splat(DP3);", ";",
           "sine pairs: pi/2 in two parts, not three (an error of a few eps at tens of radians)"),
    Mutant("random-pair-lanes", "src/trajectory/random.rs", "visit(&pair[1], s[1], c[1]);",
           "visit(&pair[1], s[0], c[0]);",
           "random trajectory: a pair's second term given the first one's sine and cosine"),
    # Not an effect of the plant: what cannot fly (docs/scenarios.md#what-cannot-fly).
    Mutant("feasible-start-unchecked", "src/scenario/mod.rs",
           "    feasibility::check_start_in_volume(&file.initial, &reference, &file.crash)?;\n", "",
           "what cannot fly: a start below the ground or outside the crash box accepted"),
    Mutant("feasible-reference-unchecked", "src/scenario/mod.rs",
           "    feasibility::check_reference_in_volume(&file.trajectory, &reference, warmup + duration, &file.crash)?;\n",
           "", "what cannot fly: a reference that leaves the flight volume accepted"),
    Mutant("feasible-hover-one-sided", "src/scenario/feasibility.rs", "if need.abs() <= authority {",
           "if need <= authority {", "what cannot fly: a believed mass too large to hold height not warned about"),
    Mutant("feasible-hover-thrust-error-ignored", "src/scenario/feasibility.rs",
           "let need = GRAVITY * (mass / (believed * gain) - 1.0);", "let need = GRAVITY * (mass / believed - 1.0);",
           "what cannot fly: the hover rule without the rotors' thrust error"),
    # Not an effect of the plant: the position loop's optional integral term (docs/tuning.md).
    Mutant("integral-sign", "src/control/mod.rs", "a_fb += self.integral.acceleration();",
           "a_fb -= self.integral.acceleration();",
           "integral term: its acceleration subtracted, so it pushes the error up instead of out"),
    Mutant("integral-unclamped", "src/control/integral.rs",
           "clamp(a + ki * clamp(e, e_max) * dt, a_max)", "a + ki * clamp(e, e_max) * dt",
           "integral term: no anti-windup clamp on its state"),
    # Not an effect of the plant: the observation's memory (docs/observation.md, Memory).
    Mutant("obs-history-pushed-first", "src/env/track_env.rs",
           "        self.memory.integrate(&now);\n",
           "        self.memory.integrate(&now);\n        self.memory.push(&now);\n",
           "observation history: the present taken into the history before it is shown"),
    Mutant("obs-integral-no-leak", "src/env/memory.rs",
           "self.integral = decay * self.integral + dt * now.pos_err;",
           "self.integral = self.integral + dt * now.pos_err + 0.0 * decay * now.pos_err;",
           "observation integral: the leak exp(-dt/tau) removed"),
]
# fmt: on

STATUS_KILLED = "killed"
STATUS_SURVIVED = "SURVIVED"
STATUS_STALE = "STALE"


def repo_root() -> Path:
    return Path(__file__).resolve().parents[2]


def target_dir() -> Path:
    env = os.environ.get("CARGO_TARGET_DIR")
    return Path(env) if env else Path.home() / ".cache" / "quadzen" / "target"


def copy_repo(src: Path, dst: Path) -> None:
    """A fresh copy of the repository. Files get new mtimes (shutil.copy, not copy2), so
    cargo never takes a previous run's mutated build for the restored source."""
    if dst.exists():
        shutil.rmtree(dst)
    ignore = shutil.ignore_patterns(".git", "target", "__pycache__", "*.egg-info", ".venv", "out", "runs")
    shutil.copytree(src, dst, ignore=ignore, copy_function=shutil.copy)


def mutants_dir() -> Path:
    """Where the copy and its own target directory live."""
    return target_dir() / "mutants"


def run(cmd: list[str], cwd: Path, timeout: int) -> tuple[int | None, str]:
    """Runs `cmd` in the copy `cwd`, building into the copy's own target directory; returns
    (exit code or None on timeout, combined output)."""
    env = dict(os.environ, CARGO_TARGET_DIR=str(mutants_dir() / "target"), CARGO_TERM_COLOR="never")
    # A session of its own, so that a timeout ends cargo and the test binary it runs.
    with subprocess.Popen(
        cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    ) as p:
        # The child's own session does not get the terminal's ^C nor a kill of this script's
        # group: end it here too, or a stopped run leaves cargo building in the background.
        def end_child(signum: int, _frame: object) -> None:
            os.killpg(p.pid, signal.SIGKILL)
            raise SystemExit(128 + signum)

        previous = {s: signal.signal(s, end_child) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            out, _ = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            out, _ = p.communicate()
            return None, out
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
    return p.returncode, out


def failed_tests(output: str) -> list[str]:
    """Names of the tests the output reports as failed, with their test binary."""
    names = []
    binary = "?"
    for line in output.splitlines():
        m = re.match(r"\s*Running (?:unittests )?(\S+)", line)
        if m:
            binary = Path(m.group(1)).stem
        m = re.match(r"test (\S+) \.\.\. FAILED", line)
        if m:
            names.append(f"{binary}::{m.group(1)}")
    return names


def check_text(m: Mutant, root: Path) -> str | None:
    """Why `m` cannot be applied in `root`, or None."""
    path = root / CRATE / m.file
    if not path.is_file():
        return f"{CRATE / m.file} does not exist"
    count = path.read_text().count(m.original)
    if count != 1:
        return f"original text found {count} times in {CRATE / m.file}, want exactly once"
    return None


def try_mutant(m: Mutant, root: Path) -> tuple[str, str]:
    """Applies `m` in the copy `root`, runs the suite, restores the file. Returns (status,
    detail)."""
    why = check_text(m, root)
    if why:
        return STATUS_STALE, why
    path = root / CRATE / m.file
    text = path.read_text()
    path.write_text(text.replace(m.original, m.replacement, 1))
    try:
        code, out = run([*CARGO_TEST, "--no-run"], root, BUILD_TIMEOUT_SECS)
        if code != 0:
            errors = [line for line in out.splitlines() if line.startswith("error")]
            return STATUS_STALE, "mutated crate does not build: " + ("; ".join(errors[:2]) or f"exit {code}")
        code, out = run(CARGO_TEST, root, TEST_TIMEOUT_SECS)
        if code is None:
            return STATUS_KILLED, f"suite timed out after {TEST_TIMEOUT_SECS} s"
        if code == 0:
            return STATUS_SURVIVED, "the whole suite passed"
        tests = failed_tests(out)
        return STATUS_KILLED, ", ".join(tests) if tests else f"suite failed (exit {code})"
    finally:
        path.write_text(text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("words", nargs="*", help="run only mutants whose name contains one of these")
    parser.add_argument("--list", action="store_true", help="list the mutants and check their text, run nothing")
    args = parser.parse_args()

    names = [m.name for m in MUTANTS]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        print(f"duplicate mutant names: {sorted(duplicates)}", file=sys.stderr)
        return 2
    chosen = [m for m in MUTANTS if not args.words or any(w in m.name for w in args.words)]
    if not chosen:
        print(f"no mutant matches {args.words}", file=sys.stderr)
        return 2

    root = repo_root()
    if args.list:
        stale = 0
        for m in chosen:
            why = check_text(m, root)
            stale += why is not None
            print(f"{m.name:28} {m.file:26} {m.effect}" + (f"  [STALE: {why}]" if why else ""))
        return 2 if stale else 0

    copy = mutants_dir() / "quadzen"
    print(f"copying {root} to {copy}", flush=True)
    copy_repo(root, copy)

    print("baseline: the unmutated suite must pass ...", flush=True)
    start = time.monotonic()
    code, out = run(CARGO_TEST, copy, BUILD_TIMEOUT_SECS)
    if code != 0:
        print(out[-4000:])
        print("baseline failed: fix the suite before judging mutants", file=sys.stderr)
        return 2
    print(f"baseline passed ({time.monotonic() - start:.0f} s)", flush=True)

    results = []
    for i, m in enumerate(chosen, 1):
        start = time.monotonic()
        status, detail = try_mutant(m, copy)
        secs = time.monotonic() - start
        results.append((m, status, detail))
        print(f"[{i}/{len(chosen)}] {status:8} {m.name:28} ({secs:.0f} s) {m.effect}\n    {detail}", flush=True)

    survived = [m for m, s, _ in results if s == STATUS_SURVIVED]
    stale = [m for m, s, _ in results if s == STATUS_STALE]
    killed = len(results) - len(survived) - len(stale)
    print(f"\n{killed} of {len(results)} mutants killed, {len(survived)} survived, {len(stale)} stale")
    for m in survived:
        print(f"  survived: {m.name}: {m.effect} ({CRATE / m.file})")
    for m in stale:
        print(f"  stale:    {m.name}: {m.effect} ({CRATE / m.file})")
    if stale:
        return 2
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
