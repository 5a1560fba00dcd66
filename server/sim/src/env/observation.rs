//! The observation (gym-pybullet-drones' `_computeObs`): what the policy sees after each
//! reset and step. [`ObsLayout::parts`] is the one list of its parts, in order; the names
//! and bounds of the observation space and the values written per step both come from it,
//! and `docs/observation.md` is checked against it (`tests/observation_doc.rs`).

use crate::control::{Estimate, RateCommand};
use crate::env::memory::ObsMemory;
use crate::env::spaces::BoxSpace;
use crate::frames::Vec3;
use crate::scenario::{ActionMode, AttitudeRepr, EnvSpec};
use crate::trajectory::{FlatOutput, Reference};

const AXES: [&str; 3] = ["x", "y", "z"];

/// One part of the observation: consecutive elements of one meaning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObsPart {
    /// Estimated p − p_ref, world, m: `pos_err_x..z`.
    PosErr,
    /// Estimated v − v_ref, world, m/s: `vel_err_x..z`.
    VelErr,
    /// Entries of R = world_from_body, row by row, in [-1, 1]: `rot_<row><col>`, all nine
    /// for `rotation_matrix`, the first two columns for `six_d`.
    Rotation(AttitudeRepr),
    /// Estimated body rates, rad/s: `w_x..z`.
    BodyRate,
    /// p_ref(t + h) − estimated p for the horizon h (s), world, m: `ref_<h>s_x..z`, h with
    /// three decimals.
    RefAhead(f64),
    /// The previous action, clipped, in [-1, 1]: `last_action_0..3`.
    LastAction,
    /// The baseline's command for the estimate shown, which a residual corrects (residual
    /// mode only): `nominal_c_cmd` (m/s^2), `nominal_w_x..z` (rad/s).
    Nominal,
    /// What the observation `n` control steps back showed (`[env] history_steps`, one part
    /// per entry, `n` = entry x `history_stride`): its position and velocity errors and its
    /// last action, `past<n>_pos_err_x..z`, `past<n>_vel_err_x..z`, `past<n>_action_0..3`.
    Past {
        /// Entry number, 1 = the most recent.
        entry: usize,
        /// Control steps back.
        steps_back: usize,
    },
    /// The leaky integral of the estimated position error, time constant `[env]
    /// integral_tau`, world, m s: `pos_err_int_x..z`.
    ErrorIntegral,
}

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
    /// The past observations and the error integral.
    pub memory: &'a ObsMemory,
}

/// Columns of R in the observation.
fn rotation_columns(repr: AttitudeRepr) -> usize {
    match repr {
        AttitudeRepr::RotationMatrix => 3,
        AttitudeRepr::SixD => 2,
    }
}

impl ObsPart {
    /// Number of elements.
    pub fn width(&self) -> usize {
        match self {
            Self::PosErr | Self::VelErr | Self::BodyRate | Self::RefAhead(_) | Self::ErrorIntegral => 3,
            Self::Rotation(repr) => 3 * rotation_columns(*repr),
            Self::LastAction | Self::Nominal => 4,
            Self::Past { .. } => 10,
        }
    }

    /// Lower and upper bound of every element.
    pub fn bounds(&self) -> Vec<(f32, f32)> {
        const FREE: (f32, f32) = (f32::NEG_INFINITY, f32::INFINITY);
        match self {
            Self::Rotation(_) | Self::LastAction => vec![(-1.0, 1.0); self.width()],
            // Errors are unbounded, the past action is clipped.
            Self::Past { .. } => [vec![FREE; 6], vec![(-1.0, 1.0); 4]].concat(),
            Self::PosErr | Self::VelErr | Self::BodyRate | Self::RefAhead(_) | Self::Nominal | Self::ErrorIntegral => {
                vec![FREE; self.width()]
            }
        }
    }

    /// The element names, `width()` of them.
    pub fn names(&self) -> Vec<String> {
        let axes = |prefix: &str| AXES.iter().map(|ax| format!("{prefix}_{ax}")).collect();
        match self {
            Self::PosErr => axes("pos_err"),
            Self::VelErr => axes("vel_err"),
            Self::Rotation(repr) => {
                let cols = rotation_columns(*repr);
                (0..3).flat_map(|r| (0..cols).map(move |c| format!("rot_{r}{c}"))).collect()
            }
            Self::BodyRate => axes("w"),
            Self::RefAhead(h) => axes(&format!("ref_{h:.3}s")),
            Self::LastAction => (0..4).map(|i| format!("last_action_{i}")).collect(),
            Self::Nominal => ["nominal_c_cmd", "nominal_w_x", "nominal_w_y", "nominal_w_z"].map(String::from).into(),
            Self::Past { steps_back, .. } => {
                let p = format!("past{steps_back}");
                let mut names: Vec<String> = axes(&format!("{p}_pos_err"));
                names.extend(axes(&format!("{p}_vel_err")));
                names.extend((0..4).map(|i| format!("{p}_action_{i}")));
                names
            }
            Self::ErrorIntegral => axes("pos_err_int"),
        }
    }

    /// Writes the part's values of `x` at `w`'s position, `width()` of them.
    fn write(&self, x: &ObsInputs<'_>, w: &mut Cursor<'_>) {
        match self {
            Self::PosErr => w.put3(&(x.est.p - x.flat.p)),
            Self::VelErr => w.put3(&(x.est.v - x.flat.v)),
            Self::Rotation(repr) => {
                let r = x.est.q.to_rotation_matrix().into_inner();
                let cols = rotation_columns(*repr);
                for row in 0..3 {
                    for col in 0..cols {
                        w.put(r[(row, col)]);
                    }
                }
            }
            Self::BodyRate => w.put3(&x.est.w),
            Self::RefAhead(h) => w.put3(&(x.reference.position(x.t + h) - x.est.p)),
            Self::LastAction => x.last_action.iter().for_each(|a| w.put(f64::from(*a))),
            Self::Nominal => {
                w.put(x.nominal.c_cmd);
                w.put3(&x.nominal.w_des);
            }
            Self::Past { entry, .. } => {
                let past = x.memory.entry(*entry);
                w.put3(&past.pos_err);
                w.put3(&past.vel_err);
                past.last_action.iter().for_each(|a| w.put(f64::from(*a)));
            }
            Self::ErrorIntegral => w.put3(x.memory.integral()),
        }
    }
}

/// Writes values into an observation buffer one after another, as f32.
struct Cursor<'o> {
    obs: &'o mut [f32],
    k: usize,
}

impl Cursor<'_> {
    #[inline]
    fn put(&mut self, x: f64) {
        self.obs[self.k] = x as f32;
        self.k += 1;
    }

    #[inline]
    fn put3(&mut self, v: &Vec3) {
        v.iter().for_each(|x| self.put(*x));
    }
}

/// The observation's layout for an `[env]` section: its parts in order.
#[derive(Debug, Clone, Copy)]
pub struct ObsLayout<'a> {
    spec: &'a EnvSpec,
}

impl<'a> ObsLayout<'a> {
    /// The layout of `spec`'s observation.
    pub fn new(spec: &'a EnvSpec) -> Self {
        Self { spec }
    }

    /// The parts, in order: the one place that lists them.
    pub fn parts(&self) -> impl Iterator<Item = ObsPart> + 'a {
        let s = self.spec;
        [ObsPart::PosErr, ObsPart::VelErr, ObsPart::Rotation(s.attitude), ObsPart::BodyRate]
            .into_iter()
            .chain(s.horizons.iter().map(|h| ObsPart::RefAhead(*h)))
            .chain([ObsPart::LastAction])
            .chain((s.action_mode == ActionMode::Residual).then_some(ObsPart::Nominal))
            .chain(
                (1..=s.history_steps)
                    .map(move |entry| ObsPart::Past { entry, steps_back: entry * s.history_stride.max(1) }),
            )
            .chain((s.integral_tau > 0.0).then_some(ObsPart::ErrorIntegral))
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.parts().map(|p| p.width()).sum()
    }

    /// Whether the observation has no elements (never: the state parts are always there).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The element names in order.
    pub fn names(&self) -> Vec<String> {
        self.parts().flat_map(|p| p.names()).collect()
    }

    /// The observation space: names and bounds per element.
    pub fn space(&self) -> BoxSpace {
        let mut s = BoxSpace { low: Vec::new(), high: Vec::new(), names: Vec::new() };
        for part in self.parts() {
            for (lo, hi) in part.bounds() {
                s.low.push(lo);
                s.high.push(hi);
            }
            s.names.extend(part.names());
        }
        s
    }

    /// Writes the observation of `x` into `obs`, `len()` long. No allocation.
    pub(crate) fn write(&self, x: &ObsInputs<'_>, obs: &mut [f32]) {
        let mut w = Cursor { obs, k: 0 };
        self.parts().for_each(|part| part.write(x, &mut w));
        debug_assert_eq!(w.k, w.obs.len(), "the observation buffer's length is not the layout's");
    }
}

/// The observation space of `spec`; the layout is documented in `docs/observation.md`.
pub fn observation_space(spec: &EnvSpec) -> BoxSpace {
    ObsLayout::new(spec).space()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Quat;

    fn specs() -> Vec<EnvSpec> {
        let mut out = Vec::new();
        for action_mode in [ActionMode::Residual, ActionMode::Ctbr, ActionMode::None] {
            for attitude in [AttitudeRepr::RotationMatrix, AttitudeRepr::SixD] {
                for horizons in [vec![], vec![0.1, 0.3, 0.6], vec![0.05, 1.25]] {
                    out.push(EnvSpec { action_mode, attitude, horizons: horizons.clone(), ..EnvSpec::default() });
                    let memory =
                        EnvSpec { history_steps: 3, history_stride: 2, integral_tau: 1.0, ..EnvSpec::default() };
                    out.push(EnvSpec { action_mode, attitude, horizons, ..memory });
                }
            }
        }
        out
    }

    #[test]
    fn every_part_names_bounds_and_writes_exactly_its_width() {
        let text =
            "name = \"t\"\n[episode]\nduration = 1.0\n[trajectory]\nkind = \"circle\"\nradius = 1.8\nspeed = 4.0\n";
        let reference = crate::scenario::Scenario::from_toml(text, "test").expect("valid").reference().clone();
        let est = Estimate {
            p: Vec3::new(0.1, 0.2, 0.3),
            v: Vec3::new(1.0, 2.0, 3.0),
            q: Quat::from_euler_angles(0.1, 0.2, 0.3),
            w: Vec3::new(0.4, 0.5, 0.6),
        };
        let nominal = RateCommand { c_cmd: 9.0, w_des: Vec3::new(0.1, 0.2, 0.3), w_dot_des: Vec3::zeros() };
        let memory_spec = EnvSpec { history_steps: 3, history_stride: 2, integral_tau: 1.0, ..EnvSpec::default() };
        let mut memory = ObsMemory::new(&memory_spec, 0.02);
        let now = crate::env::memory::Snapshot {
            pos_err: Vec3::new(0.1, 0.2, 0.3),
            vel_err: Vec3::new(1.0, 2.0, 3.0),
            last_action: [0.25, -0.5, 0.75, -1.0],
        };
        memory.start(&now);
        memory.integrate(&now);
        let x = ObsInputs {
            est: &est,
            flat: &reference.sample(0.5),
            reference: &reference,
            t: 0.5,
            last_action: &[0.25, -0.5, 0.75, -1.0],
            nominal: &nominal,
            memory: &memory,
        };
        for spec in specs() {
            let layout = ObsLayout::new(&spec);
            let space = layout.space();
            assert_eq!(space.len(), layout.len());
            assert_eq!((space.low.len(), space.high.len()), (layout.len(), layout.len()));
            assert_eq!(space.names, layout.names());
            // Every element is written: none of the NaNs put there first is left.
            let mut obs = vec![f32::NAN; layout.len()];
            layout.write(&x, &mut obs);
            assert!(obs.iter().all(|v| v.is_finite()), "{spec:?}: {obs:?}");
            for part in layout.parts() {
                assert_eq!(part.names().len(), part.width(), "{part:?}");
                assert_eq!(part.bounds().len(), part.width(), "{part:?}");
                let mut out = vec![f32::NAN; part.width()];
                let mut w = Cursor { obs: &mut out, k: 0 };
                part.write(&x, &mut w);
                assert_eq!(w.k, part.width(), "{part:?} wrote {} values", w.k);
                assert!(out.iter().all(|v| v.is_finite()), "{part:?}: {out:?}");
            }
        }
    }

    #[test]
    fn the_default_layout_is_35_values_and_six_d_ctbr_drops_three_and_four() {
        let default = EnvSpec::default();
        assert_eq!(ObsLayout::new(&default).len(), 35);
        let small = EnvSpec { attitude: AttitudeRepr::SixD, action_mode: ActionMode::Ctbr, ..EnvSpec::default() };
        assert_eq!(ObsLayout::new(&small).len(), 28);
    }

    #[test]
    fn history_adds_ten_values_an_entry_after_the_defaults_and_the_integral_three() {
        let spec = EnvSpec { history_steps: 4, history_stride: 5, integral_tau: 2.0, ..EnvSpec::default() };
        let layout = ObsLayout::new(&spec);
        assert_eq!(layout.len(), 35 + 40 + 3);
        let names = layout.names();
        assert_eq!(names[..35], ObsLayout::new(&EnvSpec::default()).names()[..]);
        assert_eq!(names[35], "past5_pos_err_x");
        assert_eq!(names[35 + 30 + 9], "past20_action_3");
        assert_eq!(names[75..], ["pos_err_int_x", "pos_err_int_y", "pos_err_int_z"]);
    }
}
