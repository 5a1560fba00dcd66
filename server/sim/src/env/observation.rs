//! The observation (gym-pybullet-drones' `_computeObs`): what the policy sees after each
//! reset and step.

use crate::control::{Estimate, RateCommand};
use crate::env::{ActionMode, AttitudeRepr, EnvSpec};
use crate::trajectory::{FlatOutput, Reference};

/// What one observation is made of.
pub(crate) struct ObsInputs<'a> {
    /// The state estimate the controller sees now.
    pub est: &'a Estimate,
    /// The reference now.
    pub flat: &'a FlatOutput,
    /// The reference trajectory, for the look-ahead samples.
    pub reference: &'a Reference,
    /// Simulated time now, s.
    pub t: f64,
    /// The previous (clipped) action.
    pub last_action: &'a [f32; 4],
    /// The baseline's command for `est`.
    pub nominal: &'a RateCommand,
}

/// Writes the observation of `x` into `obs`, whose length is the observation space's.
pub(crate) fn write(spec: &EnvSpec, x: &ObsInputs<'_>, obs: &mut [f32]) {
    let (est, flat) = (x.est, x.flat);
    let mut k = 0;
    let mut put = |x: f64| {
        obs[k] = x as f32;
        k += 1;
    };
    (est.p - flat.p).iter().for_each(|x| put(*x));
    (est.v - flat.v).iter().for_each(|x| put(*x));
    let r = est.q.to_rotation_matrix().into_inner();
    let cols = match spec.attitude {
        AttitudeRepr::RotationMatrix => 3,
        AttitudeRepr::SixD => 2,
    };
    for row in 0..3 {
        for col in 0..cols {
            put(r[(row, col)]);
        }
    }
    est.w.iter().for_each(|x| put(*x));
    for h in &spec.horizons {
        let ahead = x.reference.sample(x.t + h).p - est.p;
        ahead.iter().for_each(|x| put(*x));
    }
    x.last_action.iter().for_each(|x| put(f64::from(*x)));
    if spec.action_mode == ActionMode::Residual {
        put(x.nominal.c_cmd);
        x.nominal.w_des.iter().for_each(|x| put(*x));
    }
    debug_assert_eq!(k, obs.len());
}
