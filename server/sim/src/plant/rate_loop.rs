//! The flight controller's body-rate loop, run at the physics rate
//! (docs/reference-choices.md, Rate loop), in lanes (`lane`): one plant's or two at once.

use crate::control::RateCommand;
use crate::frames::Vec3;
use crate::plant::RateLoopParams;
use crate::plant::lane::{Lane, Pair, V3};

/// Discrete PD body-rate controller with feed-forward of w'_des:
/// J is the diagonal of principal moments.
/// tau = J (K_p (w_des - w) + K_d (w'_des - w') + w'_des) + w x J w.
#[derive(Debug, Clone)]
pub(crate) struct RateLoop<T = f64> {
    kp: V3<T>,
    kd: V3<T>,
    /// The previous measured rate, for the finite-difference w'. `None` until the first tick.
    w_prev: Option<V3<T>>,
}

impl RateLoop {
    pub fn new(params: &RateLoopParams) -> Self {
        Self { kp: V3::of(&Vec3::from(params.kp)), kd: V3::of(&Vec3::from(params.kd)), w_prev: None }
    }

    pub fn reset(&mut self) {
        self.w_prev = None;
    }

    /// The torque for one tick of length `dt` given the measured rates `w`.
    pub fn torque(&mut self, cmd: &RateCommand, w: &Vec3, inertia: &Vec3, dt: f64) -> Vec3 {
        self.tick(V3::of(&cmd.w_des), V3::of(&cmd.w_dot_des), V3::of(w), V3::of(inertia), dt).vec3()
    }
}

impl<T: Lane> RateLoop<T> {
    /// The torque for one tick of length `dt` given the commanded rates and their derivative,
    /// the measured rates `w` and the principal moments of inertia.
    #[inline(always)]
    pub fn tick(&mut self, w_des: V3<T>, w_dot_des: V3<T>, w: V3<T>, inertia: V3<T>, dt: T) -> V3<T> {
        let w_dot = self.w_prev.map_or(w_dot_des, |prev| w.sub(prev).unscale(dt));
        self.w_prev = Some(w);
        let acc = self.kp.component_mul(w_des.sub(w)).add(self.kd.component_mul(w_dot_des.sub(w_dot))).add(w_dot_des);
        inertia.component_mul(acc).add(w.cross(inertia.component_mul(w)))
    }
}

impl RateLoop<Pair> {
    /// Lane 0 `a`'s loop, lane 1 `b`'s; `None` unless both have ticked since their reset
    /// (a first tick takes w' from the command instead).
    pub fn pair(a: &RateLoop, b: &RateLoop) -> Option<Self> {
        let (pa, pb) = (a.w_prev?, b.w_prev?);
        Some(Self { kp: V3::pair(a.kp, b.kp), kd: V3::pair(a.kd, b.kd), w_prev: Some(V3::pair(pa, pb)) })
    }

    /// Gives each loop back the last rate its lane saw.
    pub fn store(&self, a: &mut RateLoop, b: &mut RateLoop) {
        if let Some(prev) = self.w_prev {
            let (pa, pb) = prev.split();
            (a.w_prev, b.w_prev) = (Some(pa), Some(pb));
        }
    }
}

/// The ideal plant's loop: continuous, torque applied as commanded, no derivative term.
#[inline]
pub(crate) fn ideal_torque(cmd: &RateCommand, kp: &Vec3, w: &Vec3, inertia: &Vec3) -> Vec3 {
    inertia.component_mul(&(kp.component_mul(&(cmd.w_des - w)) + cmd.w_dot_des)) + w.cross(&inertia.component_mul(w))
}
