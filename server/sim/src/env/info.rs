//! The step's information besides observation and reward (gym-pybullet-drones'
//! `_computeInfo`): simulated time, the true tracking error, the reference's speed, the crash
//! code, the privileged truth for asymmetric critics, and the rate command the step sent.

use crate::Crash;
use crate::control::RateCommand;
use crate::flight::Flight;
use crate::trajectory::FlatOutput;

/// Names of the privileged-truth entries in `info` (for asymmetric critics).
pub const PRIVILEGED_NAMES: [&str; 10] =
    ["mass", "drag_x", "drag_y", "drag_z", "kh", "motor_time_constant", "latency", "wind_x", "wind_y", "wind_z"];

/// Per-step information besides observation and reward. No wall-clock values.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// Simulated time after the step, s.
    pub t: f32,
    /// True |E_p| after the step, m.
    pub e_p: f32,
    /// The reference's own speed |v_ref| at `t`, from its flat output, m/s (not the
    /// vehicle's speed, and not estimated from the observation's look-aheads).
    pub ref_speed: f32,
    /// 0 no crash, 1 ground, 2 out of bounds, 3 position error, 4 diverged.
    pub crash: u8,
    /// True plant parameters and wind, in `PRIVILEGED_NAMES` order.
    pub privileged: [f32; 10],
    /// The rate command sent to the plant in the step: (c_cmd m/s^2, w_des x, y, z rad/s),
    /// after the action's residual or ctbr mapping (in `none` mode the baseline's), so that
    /// clients can measure control effort in every action mode. It is the command as sent:
    /// latency, the rate loop and mixer saturation act on it afterwards. Zero after
    /// a reset (no step taken). In same-step autoreset, where the ending step's other fields
    /// describe the new episode, this one stays the ending step's own command.
    pub command: [f32; 4],
}

impl StepInfo {
    /// The info of `flight` as it is now, `flat` being its reference now; `command` is zero
    /// (a step fills it in with [`command`]).
    pub(crate) fn now(flight: &Flight, flat: &FlatOutput) -> Self {
        let plant = flight.plant();
        let p = plant.params();
        let s = plant.state();
        let wind = plant.wind_velocity();
        let privileged = [
            p.vehicle.mass,
            p.drag[0],
            p.drag[1],
            p.drag[2],
            p.kh,
            p.vehicle.motor_time_constant,
            p.latency,
            wind.x,
            wind.y,
            wind.z,
        ]
        .map(|x| x as f32);
        StepInfo {
            t: plant.time() as f32,
            e_p: (s.p - flat.p).norm() as f32,
            ref_speed: flat.v.norm() as f32,
            crash: crash_code(flight.crashed()),
            privileged,
            command: [0.0; 4],
        }
    }
}

/// `StepInfo::crash` of a flight's crash.
fn crash_code(crash: Option<Crash>) -> u8 {
    crash.map_or(0, Crash::code)
}

/// `StepInfo::command` of the rate command a step sent.
pub(crate) fn command(cmd: &RateCommand) -> [f32; 4] {
    [cmd.c_cmd, cmd.w_des.x, cmd.w_des.y, cmd.w_des.z].map(|x| x as f32)
}
