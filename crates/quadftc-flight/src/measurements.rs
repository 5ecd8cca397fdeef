//! What the sensors hand the flight code at one control instant: each
//! sensor's sample if it produced one since the last instant, in SI units
//! and the frames its name gives. The simulator and the firmware both fill
//! this, so the flight code cannot tell them apart.

use crate::math::Vec3;

/// One inertial sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImuMeasurement {
    /// Gyroscope: body rates as measured, bias and noise included `[rad/s]`.
    pub angular_velocity_body_radps: Vec3,
    /// Accelerometer: specific force (acceleration minus gravity) in the
    /// body frame `[m/s²]`; about (0, 0, 9.81) at hover.
    pub specific_force_body_mps2: Vec3,
}

/// One GPS fix, already converted to the local world frame (x east, y
/// north, z up).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpsMeasurement {
    /// Position `[m]`.
    pub position_world_m: Vec3,
    /// Velocity `[m/s]`.
    pub velocity_world_mps: Vec3,
}

/// Every sensor's sample at one control instant; `None` where a sensor
/// produced nothing (a slower rate, or a sonar out of range).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorInputs {
    /// Gyroscope and accelerometer.
    pub imu: Option<ImuMeasurement>,
    /// Magnetometer: the Earth's field in the body frame `[µT]`.
    pub magnetic_field_body_ut: Option<Vec3>,
    /// GPS.
    pub gps: Option<GpsMeasurement>,
    /// Downward sonar: slant range to the ground along the body's −z axis `[m]`.
    pub sonar_range_m: Option<f32>,
    /// Barometric altitude, with the sensor's slowly varying offset `[m]`.
    pub barometer_altitude_m: Option<f32>,
}
