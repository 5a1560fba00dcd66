//! The vehicle: mass, inertia, rotor geometry and limits.
//!
//! The default is the paper's racer (P §VII-A): 610 g, thrust-to-weight 4, six-inch stiff
//! propellers, a frame wider than long. Where the paper gives no number, the value comes from
//! published values of nearby vehicles, as each field says (`docs/plant.md`, Vehicle).

use serde::{Deserialize, Serialize};

use crate::frames::{GRAVITY, Mat3, Vec3};
use crate::scenario::Invalid;
use crate::scenario::bounds as b;

/// Physical parameters of the quadrotor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Mass, kg. Paper: 0.61.
    pub mass: f64,
    /// Principal moments of inertia (J_xx, J_yy, J_zz), kg m^2. About a third of the
    /// Hummingbird's diag(0.007, 0.007, 0.012) (docs/plant.md, Vehicle), with roll above pitch
    /// because the frame is wider than long.
    pub inertia: [f64; 3],
    /// Half the distance between the front and rear rotors (along x_B), m.
    pub arm_x: f64,
    /// Half the distance between the left and right rotors (along y_B), m. Larger than `arm_x`:
    /// the frame is wider than long, which is why the paper finds d_x > d_y.
    pub arm_y: f64,
    /// Thrust-to-weight ratio with all rotors at `rotor_thrust_max`. Paper: 4.
    pub thrust_to_weight: f64,
    /// Lowest thrust one rotor can hold while armed, N.
    pub rotor_thrust_min: f64,
    /// Rotor yaw moment per newton of thrust, m. Hummingbird value 0.016 (docs/plant.md, Vehicle).
    pub yaw_moment_ratio: f64,
    /// Rotor thrust coefficient k_f in f = k_f Omega^2, N/(rad/s)^2; sets rotor speeds for the
    /// gyroscopic torque and the rotor-speed-dependent drag.
    pub thrust_coefficient: f64,
    /// Rotor and propeller inertia about its axis, kg m^2 (gyroscopic torque tau_g, P (4)).
    pub rotor_inertia: f64,
    /// First-order motor time constant, s. Same group's agile stack default 0.033
    /// (docs/plant.md, Vehicle).
    pub motor_time_constant: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self::racer()
    }
}

impl VehicleParams {
    /// The paper's 0.61 kg racer.
    pub fn racer() -> Self {
        Self {
            mass: 0.61,
            inertia: [0.0026, 0.0021, 0.0040],
            arm_x: 0.075,
            arm_y: 0.100,
            thrust_to_weight: 4.0,
            rotor_thrust_min: 0.05,
            yaw_moment_ratio: 0.016,
            // A six-inch propeller giving f_max ~ 6 N near 2,600 rad/s (25,000 rpm).
            thrust_coefficient: 8.8e-7,
            // Six-inch propeller plus bell: ~2e-6 kg m^2.
            rotor_inertia: 2.0e-6,
            motor_time_constant: 0.033,
        }
    }

    /// The inertia matrix J.
    pub fn inertia_matrix(&self) -> Mat3 {
        Mat3::from_diagonal(&Vec3::from(self.inertia))
    }

    /// Highest thrust of one rotor, N: thrust-to-weight times weight, over four rotors.
    pub fn rotor_thrust_max(&self) -> f64 {
        self.thrust_to_weight * self.mass * GRAVITY / 4.0
    }

    /// Highest mass-normalised collective thrust, m/s^2.
    pub fn collective_max(&self) -> f64 {
        4.0 * self.rotor_thrust_max() / self.mass
    }

    /// Lowest mass-normalised collective thrust, m/s^2.
    pub fn collective_min(&self) -> f64 {
        4.0 * self.rotor_thrust_min / self.mass
    }

    /// Checks every field against its range (`scenario::bounds`), and that a rotor's idle
    /// thrust lies below its maximum.
    pub(crate) fn validate(&self) -> Result<(), Invalid> {
        b::MASS.check(self.mass)?;
        b::INERTIA.check_each(&self.inertia)?;
        b::ARM_X.check(self.arm_x)?;
        b::ARM_Y.check(self.arm_y)?;
        b::THRUST_TO_WEIGHT.check(self.thrust_to_weight)?;
        b::ROTOR_THRUST_MIN.check(self.rotor_thrust_min)?;
        if self.rotor_thrust_min >= self.rotor_thrust_max() {
            return Err(Invalid::number(
                b::ROTOR_THRUST_MIN.key,
                self.rotor_thrust_min,
                format!(
                    "a thrust in N, >= 0 and below the rotor maximum thrust_to_weight * mass * g / 4 = {} N",
                    crate::scenario::rounded(self.rotor_thrust_max())
                ),
            ));
        }
        b::YAW_MOMENT_RATIO.check(self.yaw_moment_ratio)?;
        b::THRUST_COEFFICIENT.check(self.thrust_coefficient)?;
        b::ROTOR_INERTIA.check(self.rotor_inertia)?;
        b::MOTOR_TIME_CONSTANT.check(self.motor_time_constant)?;
        Ok(())
    }
}
