//! The vehicle's sensors as the flight controller sees them: gyroscope,
//! accelerometer with bias, GPS position and velocity, magnetometer, sonar
//! and barometer, each at its own rate with seeded, reproducible noise.
//!
//! The figures are datasheet-class values for the Pixhawk 4 generation of
//! hardware the paper proposes (section 2), with vibration on a real airframe
//! taken into account where it dominates the chip's own noise. Samples are
//! taken on control-period boundaries: the drivers of a real autopilot
//! low-pass and decimate the raw streams to the controller's rate, and the
//! noise levels below are those of the decimated output.

use serde::{Deserialize, Serialize};

use crate::schema::Field;

/// The `[sensors]` declarations.
pub const FIELDS: &[Field] =
    &[Field::flag("sensors.noise", "Sensor noise and biases").doc("seeded noise and biases on every sensor")];

use crate::dynamics::PlantState;
use crate::math::{Attitude, Vec3};
use crate::rng::Rng;

/// Gyroscope white noise per sample, 0.2 °/s `[rad/s]`. ICM-20689 class
/// (Pixhawk 4): noise density 0.008 °/s/√Hz gives about 0.09 °/s through the
/// 80 Hz driver filter; airframe vibration typically doubles it.
pub const GYRO_NOISE_RADPS: f64 = 0.2 * DEG;
/// The gyroscope's full-scale range per axis, ±2000 °/s `[rad/s]`: the
/// ICM-20689's widest setting, the one PX4 uses. A reading beyond it is
/// clipped to it, as the chip's 16-bit output saturates; a relaxed hover's
/// 20-23 rad/s (1150-1300 °/s) stays within it.
pub const GYRO_RANGE_RADPS: f64 = 2000.0 * DEG;
/// Standard deviation of the gyroscope's constant bias per axis, 0.1 °/s
/// `[rad/s]`: what is left after the at-rest calibration made at boot.
pub const GYRO_BIAS_RADPS: f64 = 0.1 * DEG;
/// Accelerometer white noise per sample `[m/s²]`. ICM-20689 class: 100 µg/√Hz
/// gives about 0.011 m/s² in the driver's band; tripled for vibration.
pub const ACCEL_NOISE_MPS2: f64 = 0.03;
/// Standard deviation of the accelerometer's constant bias per axis `[m/s²]`
/// (about 5 mg, the residual of a six-position calibration).
pub const ACCEL_BIAS_MPS2: f64 = 0.05;
/// Magnetometer white noise per axis `[µT]`. IST8310 class (Pixhawk 4 GPS
/// mast): 0.3 µT chip noise plus motor-current interference.
pub const MAG_NOISE_UT: f64 = 0.5;
/// Earth's field in the world frame (x east, y north, z up) `[µT]`: 21 µT
/// horizontal pointing north, 43 µT vertical pointing down, a mid-latitude
/// northern-hemisphere value.
pub const MAG_FIELD_WORLD_UT: Vec3 = Vec3::new(0.0, 21.0, -43.0);
/// GPS horizontal position white noise `[m]`. u-blox NEO-M8N class: its
/// 2.5 m CEP is dominated by errors that drift over minutes and are shared by
/// a reference given in GPS coordinates; the sample-to-sample noise is a few
/// decimetres.
pub const GPS_HORIZONTAL_NOISE_M: f64 = 0.3;
/// GPS vertical position white noise `[m]` (about 1.7 × horizontal, as usual).
pub const GPS_VERTICAL_NOISE_M: f64 = 0.5;
/// GPS velocity white noise per horizontal axis `[m/s]` (M8N: 0.05 m/s).
pub const GPS_HORIZONTAL_VELOCITY_NOISE_MPS: f64 = 0.05;
/// GPS vertical velocity white noise `[m/s]`.
pub const GPS_VERTICAL_VELOCITY_NOISE_MPS: f64 = 0.1;
/// Sonar range white noise `[m]`. MaxBotix MB1242 (I2CXL-MaxSonar-EZ4)
/// class: 1 cm resolution, a couple of centimetres of jitter.
pub const SONAR_NOISE_M: f64 = 0.02;
/// Shortest range the sonar reports `[m]` (MB1242: 20 cm).
pub const SONAR_MIN_RANGE_M: f64 = 0.2;
/// Longest range the sonar reports `[m]` (MB1242: 7.65 m; 7 m usable).
pub const SONAR_MAX_RANGE_M: f64 = 7.0;
/// Largest tilt at which the sonar still sees the ground `[rad]`: half its
/// beam width, about 30°.
pub const SONAR_MAX_TILT_RAD: f64 = 30.0 * DEG;
/// Barometric altitude white noise `[m]`. MS5611 class: 0.012 mbar RMS at
/// the highest oversampling is about 0.1 m; 0.15 m with propwash.
pub const BARO_NOISE_M: f64 = 0.15;
/// Standard deviation of the barometer's constant offset `[m]`, what is left
/// of the ground-level reference taken at arming.
pub const BARO_BIAS_M: f64 = 0.2;

/// Gyroscope and accelerometer rate `[Hz]`: every control period at the
/// default 100 Hz (the drivers sample at 1-8 kHz and decimate).
pub const IMU_RATE_HZ: f64 = 100.0;
/// Magnetometer rate `[Hz]` (IST8310 is run at 50-100 Hz by PX4).
pub const MAG_RATE_HZ: f64 = 50.0;
/// GPS rate `[Hz]` (M8N navigation rate with GPS + GLONASS).
pub const GPS_RATE_HZ: f64 = 5.0;
/// Sonar rate `[Hz]` (MB1242 needs about 100 ms per ranging).
pub const SONAR_RATE_HZ: f64 = 10.0;
/// Barometer rate `[Hz]`.
pub const BARO_RATE_HZ: f64 = 50.0;

const DEG: f64 = core::f64::consts::PI / 180.0;

/// Scenario options for the sensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorOptions {
    /// Add noise and biases (true) or report the truth exactly (false).
    pub noise: bool,
}

impl Default for SensorOptions {
    fn default() -> Self {
        SensorOptions { noise: true }
    }
}

/// One inertial sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImuSample {
    /// Measured body angular velocity `[rad/s]`.
    pub angular_velocity_body_radps: Vec3,
    /// Measured specific force (acceleration minus gravity) in the body frame
    /// `[m/s²]`; +g along body z at rest.
    pub specific_force_body_mps2: Vec3,
}

/// One GPS fix.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpsFix {
    /// Position in the world frame `[m]`.
    pub position_world_m: Vec3,
    /// Velocity in the world frame `[m/s]`.
    pub velocity_world_mps: Vec3,
}

/// What the sensors delivered at one control instant; a sensor that has no
/// new sample at this instant reports `None`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorReadings {
    /// Sample time `[s]`.
    pub time_s: f64,
    /// Gyroscope and accelerometer.
    pub imu: Option<ImuSample>,
    /// Magnetic field in the body frame `[µT]`.
    pub magnetic_field_body_ut: Option<Vec3>,
    /// GPS position and velocity.
    pub gps: Option<GpsFix>,
    /// Sonar slant range to the ground along body -z `[m]`; `None` also when
    /// the ground is out of range or too oblique to echo.
    pub sonar_range_m: Option<f64>,
    /// Barometric altitude above the take-off reference `[m]`.
    pub barometer_altitude_m: Option<f64>,
}

/// Independent random streams, one per sensor, so that the noise of one
/// sensor does not depend on how many samples another drew.
#[derive(Clone, Copy)]
enum Stream {
    Gyro = 1,
    Accel,
    Mag,
    Gps,
    Sonar,
    Baro,
    Biases,
}

/// The sensor suite: rates, biases drawn once per run, and noise streams.
#[derive(Clone, Debug)]
pub struct SensorSuite {
    noise: bool,
    gyro_bias_radps: Vec3,
    accel_bias_mps2: Vec3,
    baro_bias_m: f64,
    periods: SamplePeriods,
    gyro: Rng,
    accel: Rng,
    mag: Rng,
    gps: Rng,
    sonar: Rng,
    baro: Rng,
}

/// How many control periods lie between two samples of each sensor.
#[derive(Clone, Copy, Debug)]
struct SamplePeriods {
    imu: u64,
    mag: u64,
    gps: u64,
    sonar: u64,
    baro: u64,
}

fn periods_between_samples(rate_hz: f64, control_period_s: f64) -> u64 {
    // At least one: a sensor faster than the control loop is decimated to it.
    let periods = libm::round(1.0 / (rate_hz * control_period_s));
    if periods < 1.0 { 1 } else { periods as u64 }
}

impl SensorSuite {
    /// A suite for one run, its biases and noise fixed by `seed`.
    pub fn new(options: &SensorOptions, seed: u64, control_period_s: f64) -> Self {
        let stream = |s: Stream| Rng::new(seed, s as u64);
        let mut biases = stream(Stream::Biases);
        let mut draw_vec = |sigma: f64| Vec3::new(biases.normal(sigma), biases.normal(sigma), biases.normal(sigma));
        let (gyro_bias_radps, accel_bias_mps2) = if options.noise {
            (draw_vec(GYRO_BIAS_RADPS), draw_vec(ACCEL_BIAS_MPS2))
        } else {
            (Vec3::zeros(), Vec3::zeros())
        };
        let baro_bias_m = if options.noise { biases.normal(BARO_BIAS_M) } else { 0.0 };
        SensorSuite {
            noise: options.noise,
            gyro_bias_radps,
            accel_bias_mps2,
            baro_bias_m,
            periods: SamplePeriods {
                imu: periods_between_samples(IMU_RATE_HZ, control_period_s),
                mag: periods_between_samples(MAG_RATE_HZ, control_period_s),
                gps: periods_between_samples(GPS_RATE_HZ, control_period_s),
                sonar: periods_between_samples(SONAR_RATE_HZ, control_period_s),
                baro: periods_between_samples(BARO_RATE_HZ, control_period_s),
            },
            gyro: stream(Stream::Gyro),
            accel: stream(Stream::Accel),
            mag: stream(Stream::Mag),
            gps: stream(Stream::Gps),
            sonar: stream(Stream::Sonar),
            baro: stream(Stream::Baro),
        }
    }

    /// The readings at control step `step` (time `t_s`), from the true state
    /// and the true specific force in the body frame `[m/s²]`.
    pub fn sample(
        &mut self,
        step: u64,
        t_s: f64,
        truth: &PlantState,
        specific_force_body_mps2: Vec3,
    ) -> SensorReadings {
        let due = |every: u64| step.is_multiple_of(every);
        let noise = self.noise;
        let mut readings = SensorReadings { time_s: t_s, ..SensorReadings::default() };

        if due(self.periods.imu) {
            let gyro = truth.angular_velocity_body_radps
                + self.gyro_bias_radps
                + noisy_vec(&mut self.gyro, noise, GYRO_NOISE_RADPS);
            let saturate = |w: f64| w.clamp(-GYRO_RANGE_RADPS, GYRO_RANGE_RADPS);
            readings.imu = Some(ImuSample {
                angular_velocity_body_radps: Vec3::new(saturate(gyro.x), saturate(gyro.y), saturate(gyro.z)),
                specific_force_body_mps2: specific_force_body_mps2
                    + self.accel_bias_mps2
                    + noisy_vec(&mut self.accel, noise, ACCEL_NOISE_MPS2),
            });
        }
        if due(self.periods.mag) {
            readings.magnetic_field_body_ut = Some(
                truth.attitude.rotate_world_to_body(MAG_FIELD_WORLD_UT) + noisy_vec(&mut self.mag, noise, MAG_NOISE_UT),
            );
        }
        if due(self.periods.gps) {
            let gps = &mut self.gps;
            let position_noise = Vec3::new(
                noisy(gps, noise, GPS_HORIZONTAL_NOISE_M),
                noisy(gps, noise, GPS_HORIZONTAL_NOISE_M),
                noisy(gps, noise, GPS_VERTICAL_NOISE_M),
            );
            let velocity_noise = Vec3::new(
                noisy(gps, noise, GPS_HORIZONTAL_VELOCITY_NOISE_MPS),
                noisy(gps, noise, GPS_HORIZONTAL_VELOCITY_NOISE_MPS),
                noisy(gps, noise, GPS_VERTICAL_VELOCITY_NOISE_MPS),
            );
            readings.gps = Some(GpsFix {
                position_world_m: truth.position_world_m + position_noise,
                velocity_world_mps: truth.velocity_world_mps + velocity_noise,
            });
        }
        if due(self.periods.sonar) {
            // Draw the noise whether or not there is an echo, so that the
            // stream stays aligned with time rather than with altitude.
            let jitter = noisy(&mut self.sonar, noise, SONAR_NOISE_M);
            readings.sonar_range_m = sonar_slant_range_m(truth).map(|range| range + jitter);
        }
        if due(self.periods.baro) {
            readings.barometer_altitude_m =
                Some(truth.position_world_m.z + self.baro_bias_m + noisy(&mut self.baro, noise, BARO_NOISE_M));
        }
        readings
    }
}

/// Distance along body -z to flat ground at z = 0, if the sonar can see it.
fn sonar_slant_range_m(truth: &PlantState) -> Option<f64> {
    let tilt = truth.attitude.tilt_rad();
    if tilt > SONAR_MAX_TILT_RAD {
        return None;
    }
    let range = truth.position_world_m.z / libm::cos(tilt);
    (SONAR_MIN_RANGE_M..=SONAR_MAX_RANGE_M).contains(&range).then_some(range)
}

fn noisy(rng: &mut Rng, enabled: bool, sigma: f64) -> f64 {
    if enabled { rng.normal(sigma) } else { 0.0 }
}

fn noisy_vec(rng: &mut Rng, enabled: bool, sigma: f64) -> Vec3 {
    Vec3::new(noisy(rng, enabled, sigma), noisy(rng, enabled, sigma), noisy(rng, enabled, sigma))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{EulerAngles, Quaternion};

    fn state_at(altitude_m: f64, angles: EulerAngles) -> PlantState {
        PlantState {
            position_world_m: Vec3::new(1.0, 2.0, altitude_m),
            velocity_world_mps: Vec3::new(0.5, 0.0, -0.2),
            attitude: Quaternion::from_euler(angles),
            angular_velocity_body_radps: Vec3::new(0.1, -0.2, 0.3),
            rotor_speed_rpm: [3000.0; 4],
        }
    }

    #[test]
    fn rates_follow_the_datasheet_figures() {
        let mut suite = SensorSuite::new(&SensorOptions::default(), 1, 0.01);
        let truth = state_at(3.0, EulerAngles::default());
        let mut counts = [0usize; 5];
        for step in 0..100 {
            let r = suite.sample(step, step as f64 * 0.01, &truth, Vec3::new(0.0, 0.0, 9.81));
            counts[0] += usize::from(r.imu.is_some());
            counts[1] += usize::from(r.magnetic_field_body_ut.is_some());
            counts[2] += usize::from(r.gps.is_some());
            counts[3] += usize::from(r.sonar_range_m.is_some());
            counts[4] += usize::from(r.barometer_altitude_m.is_some());
        }
        // One simulated second: IMU 100 Hz, magnetometer 50, GPS 5, sonar 10, barometer 50.
        assert_eq!(counts, [100, 50, 5, 10, 50]);
    }

    #[test]
    // `..Default::default()` so that a new sensors field leaves this test as it is.
    #[allow(clippy::needless_update)]
    fn noise_off_reports_truth() {
        let mut suite = SensorSuite::new(&SensorOptions { noise: false, ..Default::default() }, 9, 0.01);
        let angles = EulerAngles { roll_rad: 0.1, pitch_rad: -0.05, yaw_rad: 0.8 };
        let truth = state_at(2.0, angles);
        let f = Vec3::new(0.1, 0.2, 9.7);
        let r = suite.sample(0, 0.0, &truth, f);
        let imu = r.imu.expect("imu at step 0");
        assert_eq!(imu.angular_velocity_body_radps, truth.angular_velocity_body_radps);
        assert_eq!(imu.specific_force_body_mps2, f);
        assert_eq!(r.gps.expect("gps at step 0").position_world_m, truth.position_world_m);
        assert_eq!(r.barometer_altitude_m, Some(2.0));
        let expected_range = 2.0 / truth.attitude.tilt_rad().cos();
        assert!((r.sonar_range_m.expect("in range") - expected_range).abs() < 1e-12);
        let mag = r.magnetic_field_body_ut.expect("mag at step 0");
        assert!((mag.norm() - MAG_FIELD_WORLD_UT.norm()).abs() < 1e-12);
    }

    #[test]
    fn gyro_noise_has_the_stated_spread() {
        let mut suite = SensorSuite::new(&SensorOptions::default(), 3, 0.01);
        let truth = state_at(3.0, EulerAngles::default());
        let n = 20_000;
        let p: Vec<f64> = (0..n)
            .map(|step| suite.sample(step, 0.0, &truth, Vec3::zeros()).imu.expect("imu").angular_velocity_body_radps.x)
            .collect();
        let mean = p.iter().sum::<f64>() / n as f64;
        let sd = (p.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64).sqrt();
        assert!((sd - GYRO_NOISE_RADPS).abs() < 0.03 * GYRO_NOISE_RADPS, "sd {sd}");
        // The mean is the true rate plus this run's bias, which is small.
        assert!((mean - 0.1).abs() < 4.0 * GYRO_BIAS_RADPS, "mean {mean}");
    }

    #[test]
    fn sonar_sees_only_near_level_ground_in_range() {
        assert!(sonar_slant_range_m(&state_at(10.0, EulerAngles::default())).is_none());
        assert!(sonar_slant_range_m(&state_at(0.1, EulerAngles::default())).is_none());
        let steep = EulerAngles { roll_rad: 0.7, pitch_rad: 0.0, yaw_rad: 0.0 };
        assert!(sonar_slant_range_m(&state_at(2.0, steep)).is_none());
        assert_eq!(sonar_slant_range_m(&state_at(2.0, EulerAngles::default())), Some(2.0));
    }

    #[test]
    fn same_seed_same_readings() {
        let truth = state_at(3.0, EulerAngles::default());
        let run = |seed| {
            let mut suite = SensorSuite::new(&SensorOptions::default(), seed, 0.01);
            (0..50).map(|k| suite.sample(k, 0.0, &truth, Vec3::zeros())).collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }
}
