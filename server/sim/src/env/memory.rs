//! What the observation remembers of an episode (`[env] history_steps`, `history_stride`,
//! `integral_tau`): past position and velocity errors and actions, and a leaky integral of
//! the position error. A memoryless policy can only add feedback on the errors it sees now;
//! a slow disturbance (a gust with tau = 3 s) shows in how the errors persist, which is what
//! these carry. Both are off by default, and then this holds nothing and does nothing.

use crate::frames::Vec3;
use crate::scenario::EnvSpec;

/// What one observation shows of the present, for the history: the estimated position and
/// velocity errors and the last (clipped) action.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Snapshot {
    /// Estimated p − p_ref, world, m.
    pub pos_err: Vec3,
    /// Estimated v − v_ref, world, m/s.
    pub vel_err: Vec3,
    /// The last action as that observation showed it.
    pub last_action: [f32; 4],
}

/// The env's memory of its episode, kept per env and cleared at every reset.
#[derive(Debug, Clone)]
pub(crate) struct ObsMemory {
    /// The last `history_steps * history_stride` snapshots, a ring; `head` is the newest.
    ring: Vec<Snapshot>,
    head: usize,
    stride: usize,
    /// exp(−dt / tau) and dt of the leaky integral; `None` when it is off.
    integral_step: Option<(f64, f64)>,
    integral: Vec3,
}

impl ObsMemory {
    /// The memory `spec` asks for, at the control period `dt` (s).
    pub fn new(spec: &EnvSpec, dt: f64) -> Self {
        let stride = spec.history_stride.max(1);
        let integral_step = (spec.integral_tau > 0.0).then(|| ((-dt / spec.integral_tau).exp(), dt));
        Self {
            ring: vec![Snapshot::default(); spec.history_steps * stride],
            head: 0,
            stride,
            integral_step,
            integral: Vec3::zeros(),
        }
    }

    /// Bytes this holds on the heap for `spec` (for `Scenario::cost`).
    pub fn heap_bytes(spec: &EnvSpec) -> usize {
        spec.history_steps * spec.history_stride.max(1) * size_of::<Snapshot>()
    }

    /// Starts an episode whose first observation shows `now`: every past entry is `now`
    /// (the vehicle is taken to have been where it starts), the integral is zero.
    pub fn start(&mut self, now: &Snapshot) {
        self.ring.fill(*now);
        self.integral = Vec3::zeros();
    }

    /// Takes the present into the integral, before an observation shows it:
    /// I_k = exp(−dt/tau) I_(k−1) + dt e_p,k, so that a constant error e settles at tau e.
    pub fn integrate(&mut self, now: &Snapshot) {
        if let Some((decay, dt)) = self.integral_step {
            self.integral = decay * self.integral + dt * now.pos_err;
        }
    }

    /// Keeps the present for later observations, after this one has shown the past.
    pub fn push(&mut self, now: &Snapshot) {
        if !self.ring.is_empty() {
            self.head = (self.head + 1) % self.ring.len();
            self.ring[self.head] = *now;
        }
    }

    /// History entry `k` (1 = the most recent), `k * history_stride` control steps back.
    pub fn entry(&self, k: usize) -> &Snapshot {
        let n = self.ring.len();
        let back = k * self.stride - 1;
        &self.ring[(self.head + n - back) % n]
    }

    /// The leaky integral of the position error, world, m s.
    pub fn integral(&self) -> &Vec3 {
        &self.integral
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap(x: f64) -> Snapshot {
        Snapshot { pos_err: Vec3::new(x, 0.0, 0.0), vel_err: Vec3::new(0.0, x, 0.0), last_action: [x as f32; 4] }
    }

    #[test]
    fn entries_go_back_stride_steps_each_and_start_at_the_first_observation() {
        let spec = EnvSpec { history_steps: 3, history_stride: 2, ..EnvSpec::default() };
        let mut m = ObsMemory::new(&spec, 0.01);
        m.start(&snap(0.0));
        m.push(&snap(0.0));
        // Before any step every entry is the reset's.
        assert!((1..=3).all(|k| *m.entry(k) == snap(0.0)));
        for step in 1..=10 {
            // Observation `step` shows entries k at step - 2k (the reset's before 0).
            for k in 1..=3 {
                let back = (step as i64 - 2 * k as i64).max(0) as f64;
                assert_eq!(m.entry(k).pos_err.x, back, "step {step}, entry {k}");
            }
            m.push(&snap(f64::from(step)));
        }
    }

    #[test]
    fn the_integral_of_a_constant_error_settles_at_tau_times_the_error() {
        let spec = EnvSpec { integral_tau: 0.5, ..EnvSpec::default() };
        let mut m = ObsMemory::new(&spec, 0.01);
        m.start(&snap(0.2));
        for _ in 0..2000 {
            m.integrate(&snap(0.2));
        }
        // The discrete sum settles at dt e / (1 − exp(−dt/tau)) ≈ tau e (1 + dt / (2 tau)).
        let settled = 0.01 * 0.2 / (1.0 - (-0.01f64 / 0.5).exp());
        assert!((m.integral().x - settled).abs() < 1e-12, "{}", m.integral().x);
        assert!((settled / (0.5 * 0.2) - 1.0).abs() < 0.011);
        assert_eq!((m.integral().y, m.integral().z), (0.0, 0.0));
        m.start(&snap(0.2));
        assert_eq!(*m.integral(), Vec3::zeros());
    }

    #[test]
    fn off_holds_nothing_and_integrates_nothing() {
        let mut m = ObsMemory::new(&EnvSpec::default(), 0.01);
        m.start(&snap(1.0));
        m.integrate(&snap(1.0));
        m.push(&snap(1.0));
        assert!(m.ring.is_empty());
        assert_eq!(*m.integral(), Vec3::zeros());
        assert_eq!(ObsMemory::heap_bytes(&EnvSpec::default()), 0);
    }
}
