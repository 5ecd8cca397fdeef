//! The state estimator of paper eqs. (23)-(24): an error-state extended
//! Kalman filter that fuses the IMU with GPS, magnetometer, barometer and
//! sonar into position, velocity, attitude and bias-corrected body rates.
//!
//! # Design
//!
//! The paper names an EKF and its predict/update equations but leaves the
//! states and noise figures open (docs/paper.md); this is a small coupled
//! error-state filter in the style of PX4's EKF2.
//!
//! - **Nominal state**: position and velocity in the world frame, the
//!   attitude quaternion (body to world), gyroscope bias, accelerometer bias
//!   and barometer offset. The IMU drives the prediction ("strapdown"
//!   integration), so the estimate follows the vehicle at the IMU rate
//!   however violent a rotor fault makes the motion.
//! - **Error state** (16): δp (3), δv (3), δθ (3), δb_g (3), δb_a (3),
//!   δb_baro (1). The attitude error δθ is a small rotation in the *world*
//!   frame, true attitude = exp(δθ) ⊗ estimate, so that its z component is
//!   the heading error and x, y the tilt error.
//! - **Prediction** with the current IMU sample, trapezoidal between the
//!   previous and current samples (second order, exact for a constant rate),
//!   and covariance propagation P ← F P Fᵀ + Q written over the known
//!   nonzero blocks of F (no dense 16×16 products).
//! - **Updates** as sequential scalar Kalman updates (no matrix inverse):
//!   GPS position (3) and velocity (3), one heading from the tilt-compensated
//!   magnetometer, barometer (z + offset), sonar (z / cos tilt over flat
//!   ground at z = 0). The heading update corrects only the heading and the
//!   gyroscope bias about the vertical, so the magnetometer never moves roll
//!   or pitch; its Jacobian still carries the tilt sensitivity (the vertical
//!   field seen through a tilt error looks like heading), without which the
//!   filter grows overconfident in heading and then wrong in tilt as soon as
//!   the vehicle flies tilted. Each has a χ² innovation gate; a measurement that
//!   keeps failing its gate for [`EstimatorConfig::reset_after_rejected_s`]
//!   resets its state to the measurement instead, so a filter that has gone
//!   wrong cannot lock its own aiding out.
//! - **Alignment** on the first update with an IMU and a magnetometer
//!   sample: tilt from the accelerometer, heading from the tilt-compensated
//!   field, position and velocity from GPS if a fix is there.
//!
//! Observability: at a fixed heading a tilt error and a horizontal
//! accelerometer bias produce the same specific force, so in a long hover
//! the tilt is known only to about |b_a,xy|/g (0.3-0.4° with the default
//! figures); any change of heading or horizontal acceleration separates them.
//!
//! Every input is checked: a non-finite sample is rejected and flagged, a
//! non-finite state or covariance (or one beyond sane bounds) is reported as
//! divergence and the filter re-aligns from the next measurements.

use crate::math::{AllFinite, EulerAngles, Mat3, Quaternion, Vec3, hypot, sin_cos, wrap_angle_rad};
use crate::measurements::{ImuMeasurement, SensorInputs};

/// One degree `[rad]`.
const DEG: f32 = core::f32::consts::PI / 180.0;

/// Dimension of the error state.
const N: usize = 16;
/// First index of δp, the position error `[m]`.
const POS: usize = 0;
/// First index of δv, the velocity error `[m/s]`.
const VEL: usize = 3;
/// First index of δθ, the attitude error as a world-frame rotation `[rad]`.
const ATT: usize = 6;
/// First index of δb_g, the gyroscope bias error `[rad/s]`.
const GYRO_BIAS: usize = 9;
/// First index of δb_a, the accelerometer bias error `[m/s²]`.
const ACCEL_BIAS: usize = 12;
/// Index of δb_baro, the barometer offset error `[m]`.
const BARO_OFFSET: usize = 15;

/// Error-state covariance, row-major, kept symmetric.
type Covariance = [[f32; N]; N];

/// Longest step the prediction integrates `[s]`. The loop runs at 100 Hz; a
/// longer gap means the caller stalled, and a first-order covariance step
/// over it would be meaningless, so it is integrated as this long.
const MAX_DT_S: f32 = 0.1;

/// Smallest variance a diagonal of P may take: rounding in f32 must never
/// make a variance zero or negative, which would freeze or invert a gain.
const MIN_VARIANCE: f32 = 1e-12;

/// Position variance beyond which the filter counts as diverged `[m²]`
/// (1 km standard deviation: a GPS-denied drift long past usefulness).
const MAX_POSITION_VARIANCE_M2: f32 = 1e6;
/// Velocity variance beyond which the filter counts as diverged `[m²/s²]`
/// (100 m/s standard deviation).
const MAX_VELOCITY_VARIANCE_M2PS2: f32 = 1e4;
/// Attitude variance beyond which the filter counts as diverged `[rad²]`
/// (about 57°: far beyond what the small-angle error model describes).
const MAX_ATTITUDE_VARIANCE_RAD2: f32 = 1.0;
/// Gyroscope bias estimate beyond which the filter counts as diverged
/// `[rad/s]` (20 °/s: two hundred times the calibrated chip's spread).
const MAX_GYRO_BIAS_RADPS: f32 = 20.0 * DEG;
/// Accelerometer bias estimate beyond which the filter counts as diverged
/// `[m/s²]` (about 0.2 g: forty times the calibrated chip's spread).
const MAX_ACCEL_BIAS_MPS2: f32 = 2.0;
/// Barometer offset estimate beyond which the filter counts as diverged `[m]`.
const MAX_BARO_OFFSET_M: f32 = 100.0;

/// Range of accelerometer magnitudes, as fractions of g, in which the
/// reading is taken as gravity for the initial tilt: outside it the vehicle
/// is clearly accelerating (or the sample is broken) and alignment waits.
const ALIGNMENT_SPECIFIC_FORCE_RANGE_G: (f32, f32) = (0.5, 1.5);

/// Smallest horizontal field, as a fraction of the reference's horizontal
/// component, from which a heading is taken: a weaker horizontal field means
/// a disturbed magnetometer or a badly wrong tilt.
const MIN_HORIZONTAL_FIELD_FRACTION: f32 = 0.5;

/// Noise figures, references and thresholds of the filter. The defaults
/// mirror the datasheet-class sensors the simulator models (Pixhawk 4
/// generation, see quadftc-sim's `sensors.rs`); the flight code keeps its
/// own copy because it must not depend on the simulator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// Gravitational acceleration; world gravity is (0, 0, −g) `[m/s²]`.
    pub gravity_mps2: f32,
    /// Gyroscope white noise per sample `[rad/s]`, 0.2 °/s: the ICM-20689
    /// class driver output with airframe vibration. Enters as an angular
    /// random walk, (σ·dt)² per step on δθ.
    pub gyro_noise_radps: f32,
    /// Accelerometer white noise per sample `[m/s²]`, 0.03: ICM-20689 class
    /// with vibration. Enters as a velocity random walk, (σ·dt)² per step.
    pub accel_noise_mps2: f32,
    /// Initial standard deviation of the gyroscope bias per axis `[rad/s]`,
    /// 0.1 °/s: what is left after the at-rest calibration made at boot.
    pub gyro_bias_std_radps: f32,
    /// Initial standard deviation of the accelerometer bias per axis
    /// `[m/s²]`, 0.05 (5 mg, the residual of a six-position calibration).
    pub accel_bias_std_mps2: f32,
    /// Gyroscope bias random walk `[rad/s/√s]`, 2·10⁻⁵: a few thousandths of
    /// a degree per second per minute of thermal drift. Small, so the
    /// learned bias is kept, but not zero, so the filter never becomes
    /// certain of it and stops learning.
    pub gyro_bias_random_walk_radps_per_sqrt_s: f32,
    /// Accelerometer bias random walk `[m/s²/√s]`, 5·10⁻⁴: thermal drift of
    /// under a milli-g per minute, for the same reason.
    pub accel_bias_random_walk_mps2_per_sqrt_s: f32,
    /// Initial standard deviation of the barometer offset `[m]`, 0.2: the
    /// residual of the ground-level reference taken at arming.
    pub barometer_offset_std_m: f32,
    /// Barometer offset random walk `[m/√s]`, 0.01: weather, temperature
    /// and propwash move a barometer's zero by decimetres over minutes.
    pub barometer_offset_random_walk_m_per_sqrt_s: f32,
    /// The Earth's field in the world frame (x east, y north, z up) `[µT]`,
    /// (0, 21, −43): a mid-latitude northern-hemisphere value. Its
    /// horizontal part gives the heading reference.
    pub magnetic_field_world_ut: Vec3,
    /// Magnetometer white noise per axis `[µT]`, 0.5: IST8310 class with
    /// motor-current interference. Over the 21 µT horizontal field this is
    /// about 1.4° of heading noise per sample.
    pub magnetometer_noise_ut: f32,
    /// GPS horizontal position white noise `[m]`, 0.3 (M8N sample-to-sample).
    pub gps_horizontal_position_noise_m: f32,
    /// GPS vertical position white noise `[m]`, 0.5 (about 1.7 × horizontal).
    pub gps_vertical_position_noise_m: f32,
    /// GPS horizontal velocity white noise `[m/s]`, 0.05 (M8N datasheet).
    pub gps_horizontal_velocity_noise_mps: f32,
    /// GPS vertical velocity white noise `[m/s]`, 0.1.
    pub gps_vertical_velocity_noise_mps: f32,
    /// Barometric altitude white noise `[m]`, 0.15 (MS5611 class with propwash).
    pub barometer_noise_m: f32,
    /// Sonar range white noise `[m]`, 0.02 (MB1242 class jitter).
    pub sonar_noise_m: f32,
    /// Shortest sonar range used `[m]` (MB1242: 20 cm).
    pub sonar_min_range_m: f32,
    /// Longest sonar range used `[m]` (MB1242: 7 m usable).
    pub sonar_max_range_m: f32,
    /// Largest estimated tilt at which the sonar is used `[rad]`, 30°: half
    /// the beam width, beyond which the echo is not from straight below.
    pub sonar_max_tilt_rad: f32,
    /// Initial tilt standard deviation `[rad]`, 3°. The accelerometer bias
    /// alone gives 0.3°, but the accelerometer sees thrust, not gravity:
    /// a vehicle that is accelerating while it aligns is tilted by a few
    /// degrees more than the reading says.
    pub initial_tilt_std_rad: f32,
    /// Initial heading standard deviation `[rad]`, 10°: 1.4° of magnetometer
    /// noise plus the initial tilt error, which the 43 µT vertical field
    /// turns into about twice as much heading error.
    pub initial_yaw_std_rad: f32,
    /// Position standard deviation when aligning without a GPS fix `[m]`,
    /// 100: the position is unknown until the first fix, which this lets
    /// through the gate.
    pub unaided_position_std_m: f32,
    /// Velocity standard deviation when aligning without a GPS fix `[m/s]`,
    /// 1: the vehicle aligns at hover or at rest.
    pub unaided_velocity_std_mps: f32,
    /// Innovation gate in standard deviations, 5: a measurement whose
    /// innovation² exceeds gate²·S is rejected. Five sigma passes Gaussian
    /// noise essentially always and stops outliers and glitches.
    pub gate_sigma: f32,
    /// How long a GPS, magnetometer or barometer channel may fail its gate
    /// before its state is reset to the measurement `[s]`, 5: longer than a
    /// multipath glitch, short enough that a wrong filter recovers.
    pub reset_after_rejected_s: f32,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            gravity_mps2: 9.81,
            gyro_noise_radps: 0.2 * DEG,
            accel_noise_mps2: 0.03,
            gyro_bias_std_radps: 0.1 * DEG,
            accel_bias_std_mps2: 0.05,
            gyro_bias_random_walk_radps_per_sqrt_s: 2e-5,
            accel_bias_random_walk_mps2_per_sqrt_s: 5e-4,
            barometer_offset_std_m: 0.2,
            barometer_offset_random_walk_m_per_sqrt_s: 0.01,
            magnetic_field_world_ut: Vec3::new(0.0, 21.0, -43.0),
            magnetometer_noise_ut: 0.5,
            gps_horizontal_position_noise_m: 0.3,
            gps_vertical_position_noise_m: 0.5,
            gps_horizontal_velocity_noise_mps: 0.05,
            gps_vertical_velocity_noise_mps: 0.1,
            barometer_noise_m: 0.15,
            sonar_noise_m: 0.02,
            sonar_min_range_m: 0.2,
            sonar_max_range_m: 7.0,
            sonar_max_tilt_rad: 30.0 * DEG,
            initial_tilt_std_rad: 3.0 * DEG,
            initial_yaw_std_rad: 10.0 * DEG,
            unaided_position_std_m: 100.0,
            unaided_velocity_std_mps: 1.0,
            gate_sigma: 5.0,
            reset_after_rejected_s: 5.0,
        }
    }
}

/// What the filter says about itself at one update. Every flag is false in
/// a healthy, aligned step except `aligned`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EstimatorHealth {
    /// The filter has aligned (initial attitude found) and the estimate is
    /// meaningful. False before the first IMU + magnetometer sample and
    /// after a divergence until re-alignment.
    pub aligned: bool,
    /// The state or covariance became non-finite or left its sane bounds;
    /// the filter is re-initialising from the next measurements. Stays set
    /// until it has re-aligned.
    pub diverged: bool,
    /// No usable IMU sample this step (missing or non-finite): the prediction
    /// reused the last good sample, and the rates are that sample's.
    pub no_imu: bool,
    /// A GPS position component was rejected (gate or non-finite).
    pub gps_position_rejected: bool,
    /// A GPS velocity component was rejected (gate or non-finite).
    pub gps_velocity_rejected: bool,
    /// The magnetometer heading was rejected (gate, non-finite or too weak a
    /// horizontal field).
    pub magnetometer_rejected: bool,
    /// The barometer sample was rejected (gate or non-finite).
    pub barometer_rejected: bool,
    /// The sonar sample was rejected (gate or non-finite). Samples outside
    /// the usable range or tilt are ignored, not rejected.
    pub sonar_rejected: bool,
}

/// Running totals since construction, for telemetry and tests; saturating.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EstimatorCounters {
    /// GPS fixes with a rejected position component.
    pub gps_position_rejections: u32,
    /// GPS fixes with a rejected velocity component.
    pub gps_velocity_rejections: u32,
    /// Rejected magnetometer samples.
    pub magnetometer_rejections: u32,
    /// Rejected barometer samples.
    pub barometer_rejections: u32,
    /// Rejected sonar samples.
    pub sonar_rejections: u32,
    /// Updates without a usable IMU sample.
    pub missing_imu_samples: u32,
    /// Channels reset to their measurement after failing their gate for
    /// [`EstimatorConfig::reset_after_rejected_s`].
    pub channel_resets: u32,
    /// Divergences detected (each followed by a re-alignment).
    pub divergences: u32,
}

/// The estimate handed to the controllers at one update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StateEstimate {
    /// Position in the world frame `[m]`.
    pub position_world_m: Vec3,
    /// Velocity in the world frame `[m/s]`.
    pub velocity_world_mps: Vec3,
    /// Acceleration in the world frame, gravity included, from the current
    /// bias-corrected accelerometer sample `[m/s²]`.
    pub acceleration_world_mps2: Vec3,
    /// Attitude, body to world.
    pub attitude: Quaternion,
    /// The same attitude as ZYX Euler angles `[rad]`.
    pub euler: EulerAngles,
    /// Body rates: the current gyroscope sample minus the estimated bias
    /// `[rad/s]`. Deliberately not low-pass filtered: the fault detector
    /// differences it over one control period (eqs. 26-27), so it must show
    /// a rate jump in the very update the jump is measured.
    pub angular_velocity_body_radps: Vec3,
    /// Flags of this update.
    pub health: EstimatorHealth,
}

/// Standard deviations of the estimate, the square roots of P's diagonal.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimateStdDev {
    /// Position, per world axis `[m]`.
    pub position_world_m: Vec3,
    /// Velocity, per world axis `[m/s]`.
    pub velocity_world_mps: Vec3,
    /// Attitude error as a rotation about each world axis `[rad]`; z is the
    /// heading uncertainty, x and y the tilt uncertainty.
    pub attitude_world_rad: Vec3,
}

/// The sensor errors the filter has learned.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorErrorEstimates {
    /// Gyroscope bias `[rad/s]`.
    pub gyro_bias_body_radps: Vec3,
    /// Accelerometer bias `[m/s²]`.
    pub accel_bias_body_mps2: Vec3,
    /// Barometer offset: barometric altitude minus true altitude `[m]`.
    pub barometer_offset_m: f32,
}

/// The nominal (full) state the error state is measured from.
#[derive(Clone, Copy, Debug)]
struct NominalState {
    /// Position in the world frame `[m]`.
    position_world_m: Vec3,
    /// Velocity in the world frame `[m/s]`.
    velocity_world_mps: Vec3,
    /// Attitude, body to world.
    attitude: Quaternion,
    /// Gyroscope bias, subtracted from every rate sample `[rad/s]`: it would
    /// otherwise integrate into a growing attitude error.
    gyro_bias_body_radps: Vec3,
    /// Accelerometer bias `[m/s²]`: at hover a horizontal bias of 0.05 m/s²
    /// looks like a 0.3° tilt, so the filter must tell the two apart (it
    /// can whenever the heading changes).
    accel_bias_body_mps2: Vec3,
    /// Barometer offset `[m]`, so the barometer's smooth altitude can be
    /// used without its offset biasing the height.
    barometer_offset_m: f32,
}

impl NominalState {
    /// The state before alignment, and after a divergence.
    const ZERO: NominalState = NominalState {
        position_world_m: Vec3::new(0.0, 0.0, 0.0),
        velocity_world_mps: Vec3::new(0.0, 0.0, 0.0),
        attitude: Quaternion::IDENTITY,
        gyro_bias_body_radps: Vec3::new(0.0, 0.0, 0.0),
        accel_bias_body_mps2: Vec3::new(0.0, 0.0, 0.0),
        barometer_offset_m: 0.0,
    };

    fn is_finite(&self) -> bool {
        self.position_world_m.is_finite()
            && self.velocity_world_mps.is_finite()
            && self.attitude.is_finite()
            && self.gyro_bias_body_radps.is_finite()
            && self.accel_bias_body_mps2.is_finite()
            && self.barometer_offset_m.is_finite()
    }
}

/// A measurement channel whose gate rejections are timed, so that a state
/// the measurement keeps contradicting is eventually reset to it. The sonar
/// has none: an obstacle below is a good reason for it to disagree forever.
#[derive(Clone, Copy, Debug)]
enum Channel {
    GpsPositionX,
    GpsPositionY,
    GpsPositionZ,
    GpsVelocityX,
    GpsVelocityY,
    GpsVelocityZ,
    Heading,
    Barometer,
}

/// Number of [`Channel`]s.
const CHANNELS: usize = 8;

impl Channel {
    /// The GPS position channels, by world axis.
    const GPS_POSITION: [Channel; 3] = [Channel::GpsPositionX, Channel::GpsPositionY, Channel::GpsPositionZ];
    /// The GPS velocity channels, by world axis.
    const GPS_VELOCITY: [Channel; 3] = [Channel::GpsVelocityX, Channel::GpsVelocityY, Channel::GpsVelocityZ];

    /// The error-state component a reset moves so that the innovation
    /// vanishes (each channel's measurement has unit sensitivity to it).
    fn reset_index(self) -> usize {
        match self {
            Channel::GpsPositionX => POS,
            Channel::GpsPositionY => POS + 1,
            Channel::GpsPositionZ => POS + 2,
            Channel::GpsVelocityX => VEL,
            Channel::GpsVelocityY => VEL + 1,
            Channel::GpsVelocityZ => VEL + 2,
            Channel::Heading => ATT + 2,
            Channel::Barometer => BARO_OFFSET,
        }
    }
}

/// Which error-state components a scalar update may correct.
#[derive(Clone, Copy, Debug, PartialEq)]
enum GainMask {
    /// All of them: the optimal update.
    Full,
    /// Only the heading (δθ_z) and the gyroscope bias along `up_body`, the
    /// world's up axis in the body frame (the part of the bias that drifts
    /// the heading): the magnetometer update. Everything else it would
    /// reach only through correlations with the tilt, which the heading
    /// measurement sees through the vertical field; cutting those paths is
    /// what keeps a disturbed magnetometer from ever tilting the attitude.
    HeadingOnly { up_body: Vec3 },
}

/// What became of one scalar measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fusion {
    /// Fused.
    Accepted,
    /// Failed the innovation gate.
    Gated,
    /// Unusable: non-finite innovation or innovation variance.
    Invalid,
}

/// Inputs that passed the finiteness checks.
#[derive(Clone, Copy, Debug, Default)]
struct CheckedInputs {
    imu: Option<ImuMeasurement>,
    magnetic_field_body_ut: Option<Vec3>,
    gps_position_world_m: Option<Vec3>,
    gps_velocity_world_mps: Option<Vec3>,
    sonar_range_m: Option<f32>,
    barometer_altitude_m: Option<f32>,
}

/// The state estimator: see the module documentation.
#[derive(Clone, Copy, Debug)]
pub struct Estimator {
    config: EstimatorConfig,
    /// Heading of the reference field's horizontal part `[rad]` (π/2: north).
    reference_heading_rad: f32,
    /// Magnitude of the reference field's horizontal part `[µT]`.
    reference_horizontal_ut: f32,
    /// ∂(heading innovation)/∂(δθ_x, δθ_y): −m_x·m_z/|m_h|², −m_y·m_z/|m_h|²
    /// of the reference field m, how a tilt error turns its vertical part
    /// into apparent heading.
    heading_tilt_sensitivity: (f32, f32),
    /// Cosine of [`EstimatorConfig::sonar_max_tilt_rad`].
    sonar_min_cos_tilt: f32,
    state: NominalState,
    covariance: Covariance,
    /// True while fused measurements have updated the covariance's upper
    /// triangle alone (see [`Estimator::fuse`]).
    lower_triangle_stale: bool,
    /// The last usable IMU sample: the previous sample of the trapezoidal
    /// prediction, and the stand-in for a missing one.
    last_imu: Option<ImuMeasurement>,
    aligned: bool,
    diverged: bool,
    /// For each [`Channel`], how long it has been failing its gate `[s]`.
    rejected_for_s: [Option<f32>; CHANNELS],
    counters: EstimatorCounters,
    output: StateEstimate,
}

impl Estimator {
    /// A filter waiting for its first IMU and magnetometer samples to align.
    pub fn new(config: EstimatorConfig) -> Self {
        let field = config.magnetic_field_world_ut;
        let horizontal_squared = field.x * field.x + field.y * field.y;
        // A field with no horizontal part gives no heading; its sensitivity
        // is never used, as the alignment refuses such a reference.
        let per_horizontal = if horizontal_squared > 0.0 { 1.0 / horizontal_squared } else { 0.0 };
        Estimator {
            config,
            reference_heading_rad: libm::atan2f(field.y, field.x),
            reference_horizontal_ut: libm::sqrtf(horizontal_squared),
            heading_tilt_sensitivity: (-field.x * field.z * per_horizontal, -field.y * field.z * per_horizontal),
            sonar_min_cos_tilt: sin_cos(config.sonar_max_tilt_rad).1,
            state: NominalState::ZERO,
            covariance: [[0.0; N]; N],
            lower_triangle_stale: false,
            last_imu: None,
            aligned: false,
            diverged: false,
            rejected_for_s: [None; CHANNELS],
            counters: EstimatorCounters::default(),
            output: StateEstimate::default(),
        }
    }

    /// One filter step over `dt_s` `[s]` since the previous call: predict
    /// with the IMU sample, fuse whatever other samples arrived, and return
    /// the estimate. A non-finite or non-positive `dt_s` skips the
    /// prediction; one above 0.1 s is integrated as 0.1 s.
    pub fn update(&mut self, inputs: &SensorInputs, dt_s: f32) -> StateEstimate {
        let dt_s = if dt_s.is_finite() && dt_s > 0.0 { dt_s.min(MAX_DT_S) } else { 0.0 };
        let mut health = EstimatorHealth::default();
        let checked = self.check_inputs(inputs, &mut health);
        if checked.imu.is_none() {
            health.no_imu = true;
            self.counters.missing_imu_samples = self.counters.missing_imu_samples.saturating_add(1);
        }

        if !self.aligned {
            if !self.align(&checked) {
                return self.hold(checked.imu, health);
            }
            // GPS and magnetometer went into the initial state; fusing them
            // again would count the same information twice.
            self.fuse_height_sensors(&checked, &mut health);
        } else {
            let current = checked.imu.or(self.last_imu);
            let previous = self.last_imu.or(current);
            if let (Some(previous), Some(current)) = (previous, current) {
                self.predict(previous, current, dt_s);
                self.last_imu = Some(current);
            }
            for timer in self.rejected_for_s.iter_mut().flatten() {
                *timer += dt_s;
            }
            self.fuse_gps(&checked, &mut health);
            if let Some(field) = checked.magnetic_field_body_ut {
                health.magnetometer_rejected = self.fuse_magnetometer(field) != Fusion::Accepted;
            }
            self.fuse_height_sensors(&checked, &mut health);
        }
        if self.lower_triangle_stale {
            mirror_upper_triangle(&mut self.covariance);
            self.lower_triangle_stale = false;
        }

        if self.is_diverged() {
            self.aligned = false;
            self.diverged = true;
            self.counters.divergences = self.counters.divergences.saturating_add(1);
            self.state = NominalState::ZERO;
            self.covariance = [[0.0; N]; N];
            self.last_imu = None;
            return self.hold(checked.imu, health);
        }
        self.count_rejections(&health);
        self.diverged = false;
        health.aligned = true;
        self.output = self.aligned_output(health);
        self.output
    }

    /// The estimate returned by the last [`Estimator::update`] (the default,
    /// unaligned estimate before the first).
    pub fn estimate(&self) -> StateEstimate {
        self.output
    }

    /// Standard deviations of position, velocity and attitude, from the
    /// covariance's diagonal (zero before alignment).
    pub fn standard_deviations(&self) -> EstimateStdDev {
        let sd = |i: usize| libm::sqrtf(self.covariance[i][i].max(0.0));
        let block = |start: usize| Vec3::new(sd(start), sd(start + 1), sd(start + 2));
        EstimateStdDev { position_world_m: block(POS), velocity_world_mps: block(VEL), attitude_world_rad: block(ATT) }
    }

    /// The learned gyroscope and accelerometer biases and barometer offset.
    pub fn sensor_errors(&self) -> SensorErrorEstimates {
        SensorErrorEstimates {
            gyro_bias_body_radps: self.state.gyro_bias_body_radps,
            accel_bias_body_mps2: self.state.accel_bias_body_mps2,
            barometer_offset_m: self.state.barometer_offset_m,
        }
    }

    /// Rejection, reset and divergence totals since construction.
    pub fn counters(&self) -> EstimatorCounters {
        self.counters
    }

    /// Drops every non-finite sample, flagging and counting it as rejected.
    fn check_inputs(&mut self, inputs: &SensorInputs, health: &mut EstimatorHealth) -> CheckedInputs {
        let imu = inputs
            .imu
            .filter(|imu| imu.angular_velocity_body_radps.is_finite() && imu.specific_force_body_mps2.is_finite());
        let magnetic_field_body_ut = inputs.magnetic_field_body_ut.filter(|field| field.is_finite());
        health.magnetometer_rejected = inputs.magnetic_field_body_ut.is_some() && magnetic_field_body_ut.is_none();
        let gps_position_world_m = inputs.gps.map(|gps| gps.position_world_m).filter(|p| p.is_finite());
        health.gps_position_rejected = inputs.gps.is_some() && gps_position_world_m.is_none();
        let gps_velocity_world_mps = inputs.gps.map(|gps| gps.velocity_world_mps).filter(|v| v.is_finite());
        health.gps_velocity_rejected = inputs.gps.is_some() && gps_velocity_world_mps.is_none();
        let sonar_range_m = inputs.sonar_range_m.filter(|r| r.is_finite());
        health.sonar_rejected = inputs.sonar_range_m.is_some() && sonar_range_m.is_none();
        let barometer_altitude_m = inputs.barometer_altitude_m.filter(|h| h.is_finite());
        health.barometer_rejected = inputs.barometer_altitude_m.is_some() && barometer_altitude_m.is_none();
        CheckedInputs {
            imu,
            magnetic_field_body_ut,
            gps_position_world_m,
            gps_velocity_world_mps,
            sonar_range_m,
            barometer_altitude_m,
        }
    }

    /// Adds this step's rejection flags to the running totals.
    fn count_rejections(&mut self, health: &EstimatorHealth) {
        let c = &mut self.counters;
        for (flag, count) in [
            (health.gps_position_rejected, &mut c.gps_position_rejections),
            (health.gps_velocity_rejected, &mut c.gps_velocity_rejections),
            (health.magnetometer_rejected, &mut c.magnetometer_rejections),
            (health.barometer_rejected, &mut c.barometer_rejections),
            (health.sonar_rejected, &mut c.sonar_rejections),
        ] {
            *count = count.saturating_add(u32::from(flag));
        }
    }

    /// The output of a step without a usable state (before alignment or
    /// right after a divergence): the last estimate held, with this step's
    /// flags and, if there is a gyroscope sample, its uncorrected rates.
    fn hold(&mut self, imu: Option<ImuMeasurement>, mut health: EstimatorHealth) -> StateEstimate {
        self.count_rejections(&health);
        health.aligned = false;
        health.diverged = self.diverged;
        let rates = imu.map(|imu| imu.angular_velocity_body_radps);
        self.output = StateEstimate {
            angular_velocity_body_radps: rates.unwrap_or(self.output.angular_velocity_body_radps),
            health,
            ..self.output
        };
        self.output
    }

    /// The initial state, if this step has what alignment needs: tilt from
    /// the accelerometer (taken as gravity), heading from the magnetometer
    /// compensated with that tilt, position and velocity from GPS or, without
    /// a fix, zero with the unaided uncertainty; biases zero.
    fn align(&mut self, checked: &CheckedInputs) -> bool {
        let (Some(imu), Some(field_body_ut)) = (checked.imu, checked.magnetic_field_body_ut) else {
            return false;
        };
        let cfg = self.config;
        let specific_force = imu.specific_force_body_mps2;
        let magnitude = specific_force.norm();
        let (low, high) = ALIGNMENT_SPECIFIC_FORCE_RANGE_G;
        let plausible = magnitude >= low * cfg.gravity_mps2 && magnitude <= high * cfg.gravity_mps2;
        let heading_reference_usable = self.reference_horizontal_ut > 0.0;
        if !(plausible && heading_reference_usable) {
            return false;
        }
        // At rest or hover the accelerometer reads the world's up axis in the
        // body frame, the third row of R: (−sin θ, sin φ cos θ, cos φ cos θ).
        let up = specific_force * (1.0 / magnitude);
        let roll_rad = libm::atan2f(up.y, up.z);
        let pitch_rad = libm::atan2f(-up.x, hypot(up.y, up.z));
        let level = Quaternion::from_euler(EulerAngles { roll_rad, pitch_rad, yaw_rad: 0.0 });
        let field_levelled = level.rotate_body_to_world(field_body_ut);
        if hypot(field_levelled.x, field_levelled.y) < MIN_HORIZONTAL_FIELD_FRACTION * self.reference_horizontal_ut {
            return false;
        }
        let yaw_rad = wrap_angle_rad(self.reference_heading_rad - libm::atan2f(field_levelled.y, field_levelled.x));

        let (position_world_m, position_var) = match checked.gps_position_world_m {
            Some(p) => (p, self.gps_position_variances()),
            None => (Vec3::zeros(), [square(cfg.unaided_position_std_m); 3]),
        };
        let (velocity_world_mps, velocity_var) = match checked.gps_velocity_world_mps {
            Some(v) => (v, self.gps_velocity_variances()),
            None => (Vec3::zeros(), [square(cfg.unaided_velocity_std_mps); 3]),
        };
        self.state = NominalState {
            position_world_m,
            velocity_world_mps,
            attitude: Quaternion::from_euler(EulerAngles { roll_rad, pitch_rad, yaw_rad }),
            ..NominalState::ZERO
        };
        let tilt_var = square(cfg.initial_tilt_std_rad);
        let diagonal: [f32; N] = [
            position_var[0],
            position_var[1],
            position_var[2],
            velocity_var[0],
            velocity_var[1],
            velocity_var[2],
            tilt_var,
            tilt_var,
            square(cfg.initial_yaw_std_rad),
            square(cfg.gyro_bias_std_radps),
            square(cfg.gyro_bias_std_radps),
            square(cfg.gyro_bias_std_radps),
            square(cfg.accel_bias_std_mps2),
            square(cfg.accel_bias_std_mps2),
            square(cfg.accel_bias_std_mps2),
            square(cfg.barometer_offset_std_m),
        ];
        self.covariance = [[0.0; N]; N];
        for (i, (row, variance)) in self.covariance.iter_mut().zip(diagonal).enumerate() {
            row[i] = variance.max(MIN_VARIANCE);
        }
        self.last_imu = Some(imu);
        self.rejected_for_s = [None; CHANNELS];
        self.aligned = true;
        true
    }

    /// GPS position noise variances per world axis `[m²]`.
    fn gps_position_variances(&self) -> [f32; 3] {
        let horizontal = square(self.config.gps_horizontal_position_noise_m);
        [horizontal, horizontal, square(self.config.gps_vertical_position_noise_m)]
    }

    /// GPS velocity noise variances per world axis `[m²/s²]`.
    fn gps_velocity_variances(&self) -> [f32; 3] {
        let horizontal = square(self.config.gps_horizontal_velocity_noise_mps);
        [horizontal, horizontal, square(self.config.gps_vertical_velocity_noise_mps)]
    }

    /// Strapdown prediction over `dt_s` from the previous to the current IMU
    /// sample (trapezoidal), and the covariance with it.
    fn predict(&mut self, previous: ImuMeasurement, current: ImuMeasurement, dt_s: f32) {
        if dt_s <= 0.0 {
            return;
        }
        let s = &mut self.state;
        let rate_previous = previous.angular_velocity_body_radps - s.gyro_bias_body_radps;
        let rate_current = current.angular_velocity_body_radps - s.gyro_bias_body_radps;
        let attitude_start = s.attitude;
        let attitude_end = attitude_start
            .multiply(Quaternion::from_rotation_vector((rate_previous + rate_current) * (0.5 * dt_s)))
            .normalized();
        let specific_force_world = (attitude_start
            .rotate_body_to_world(previous.specific_force_body_mps2 - s.accel_bias_body_mps2)
            + attitude_end.rotate_body_to_world(current.specific_force_body_mps2 - s.accel_bias_body_mps2))
            * 0.5;
        let acceleration_world = specific_force_world + Vec3::new(0.0, 0.0, -self.config.gravity_mps2);
        let velocity_end = s.velocity_world_mps + acceleration_world * dt_s;
        s.position_world_m += (s.velocity_world_mps + velocity_end) * (0.5 * dt_s);
        s.velocity_world_mps = velocity_end;
        s.attitude = attitude_end;
        self.propagate_covariance(dt_s, specific_force_world, &attitude_end.rotation_matrix());
    }

    /// P ← F P Fᵀ + Q with F = I + A·dt over A's nonzero blocks:
    /// δṗ = δv, δv̇ = −[R f]× δθ − R δb_a, δθ̇ = −R δb_g (world-frame
    /// attitude error), biases constant but for their random walks.
    fn propagate_covariance(&mut self, dt_s: f32, specific_force_world: Vec3, rotation: &Mat3) {
        // −[R f]× dt, the velocity error a tilt error makes.
        let velocity_from_tilt = (-(specific_force_world * dt_s)).cross_matrix();
        // −R dt: how a body-frame bias error enters the world-frame errors,
        // the same for δb_a → δv and δb_g → δθ.
        let from_bias = rotation * -dt_s;
        let transition = Transition { dt_s, velocity_from_tilt, from_bias };
        let p = &mut self.covariance;
        // F P Fᵀ = F (P Fᵀ): a column pass, then a row pass. P is symmetric
        // bit for bit (every write sets p[i][j] and p[j][i] alike), so the
        // column pass makes exactly the transpose of the row pass's F P, and
        // no transpose of 120 pairs is needed between the two.
        transition.apply_to_columns(p);
        transition.apply_to_rows(p);

        // Q: white sensor noise integrated over one sample (random walks of
        // velocity and angle), bias random walks over dt. Isotropic per
        // block, so rotating it into the world frame changes nothing.
        let cfg = &self.config;
        let velocity_noise = square(cfg.accel_noise_mps2 * dt_s);
        let angle_noise = square(cfg.gyro_noise_radps * dt_s);
        let gyro_bias_noise = square(cfg.gyro_bias_random_walk_radps_per_sqrt_s) * dt_s;
        let accel_bias_noise = square(cfg.accel_bias_random_walk_mps2_per_sqrt_s) * dt_s;
        for i in 0..3 {
            p[VEL + i][VEL + i] += velocity_noise;
            p[ATT + i][ATT + i] += angle_noise;
            p[GYRO_BIAS + i][GYRO_BIAS + i] += gyro_bias_noise;
            p[ACCEL_BIAS + i][ACCEL_BIAS + i] += accel_bias_noise;
        }
        p[BARO_OFFSET][BARO_OFFSET] += square(cfg.barometer_offset_random_walk_m_per_sqrt_s) * dt_s;
        symmetrize(p);
    }

    /// GPS position then velocity, one world axis at a time.
    fn fuse_gps(&mut self, checked: &CheckedInputs, health: &mut EstimatorHealth) {
        if let Some(measured) = checked.gps_position_world_m {
            for (axis, (channel, variance)) in
                Channel::GPS_POSITION.into_iter().zip(self.gps_position_variances()).enumerate()
            {
                let innovation = measured[axis] - self.state.position_world_m[axis];
                let fusion = self.fuse_channel(channel, &[(POS + axis, 1.0)], innovation, variance, GainMask::Full);
                health.gps_position_rejected |= fusion != Fusion::Accepted;
            }
        }
        if let Some(measured) = checked.gps_velocity_world_mps {
            for (axis, (channel, variance)) in
                Channel::GPS_VELOCITY.into_iter().zip(self.gps_velocity_variances()).enumerate()
            {
                let innovation = measured[axis] - self.state.velocity_world_mps[axis];
                let fusion = self.fuse_channel(channel, &[(VEL + axis, 1.0)], innovation, variance, GainMask::Full);
                health.gps_velocity_rejected |= fusion != Fusion::Accepted;
            }
        }
    }

    /// Barometer and sonar.
    fn fuse_height_sensors(&mut self, checked: &CheckedInputs, health: &mut EstimatorHealth) {
        if let Some(altitude_m) = checked.barometer_altitude_m {
            let innovation = altitude_m - (self.state.position_world_m.z + self.state.barometer_offset_m);
            let variance = square(self.config.barometer_noise_m);
            let jacobian = [(POS + 2, 1.0), (BARO_OFFSET, 1.0)];
            let fusion = self.fuse_channel(Channel::Barometer, &jacobian, innovation, variance, GainMask::Full);
            health.barometer_rejected = fusion != Fusion::Accepted;
        }
        if let Some(range_m) = checked.sonar_range_m {
            health.sonar_rejected = self.fuse_sonar(range_m).is_some_and(|fusion| fusion != Fusion::Accepted);
        }
    }

    /// The magnetometer as one heading measurement. The measured field is
    /// rotated into the world frame with the estimated attitude; the angle
    /// from its horizontal part to the reference's is the heading error
    /// about world z (δθ_z), plus what a tilt error makes of the vertical
    /// field (2° of apparent heading per degree of tilt about the east axis
    /// here). That tilt sensitivity is kept in the Jacobian, so the tilt
    /// error, which lasts, is not mistaken for white noise, but the tilt
    /// gains are zeroed: the magnetometer never moves roll or pitch.
    fn fuse_magnetometer(&mut self, field_body_ut: Vec3) -> Fusion {
        let field_world = self.state.attitude.rotate_body_to_world(field_body_ut);
        let horizontal_ut = hypot(field_world.x, field_world.y);
        if horizontal_ut < MIN_HORIZONTAL_FIELD_FRACTION * self.reference_horizontal_ut {
            return Fusion::Invalid;
        }
        let innovation = wrap_angle_rad(self.reference_heading_rad - libm::atan2f(field_world.y, field_world.x));
        let variance = square(self.config.magnetometer_noise_ut / self.reference_horizontal_ut);
        let (tilt_x, tilt_y) = self.heading_tilt_sensitivity;
        let jacobian = [(ATT, tilt_x), (ATT + 1, tilt_y), (ATT + 2, 1.0)];
        let up_body = self.state.attitude.rotate_world_to_body(Vec3::new(0.0, 0.0, 1.0));
        self.fuse_channel(Channel::Heading, &jacobian, innovation, variance, GainMask::HeadingOnly { up_body })
    }

    /// The sonar's slant range to flat ground at z = 0, h = z / cos(tilt)
    /// with cos(tilt) = R₂₂. `None` when the sample is outside the usable
    /// range or the estimated tilt too large: not used, but not wrong either.
    fn fuse_sonar(&mut self, range_m: f32) -> Option<Fusion> {
        let cfg = &self.config;
        let body_z_world = self.state.attitude.rotation_matrix().column(2).into_owned();
        let cos_tilt = body_z_world.z;
        let usable = (cfg.sonar_min_range_m..=cfg.sonar_max_range_m).contains(&range_m)
            && cos_tilt >= self.sonar_min_cos_tilt
            && cos_tilt > 0.0;
        if !usable {
            return None;
        }
        let height_m = self.state.position_world_m.z;
        let innovation = range_m - height_m / cos_tilt;
        // ∂R₂₂/∂δθ = (r₃ × e_z) with r₃ the body z axis in the world frame.
        let d_range_d_cos = -height_m / (cos_tilt * cos_tilt);
        let jacobian = [
            (POS + 2, 1.0 / cos_tilt),
            (ATT, d_range_d_cos * body_z_world.y),
            (ATT + 1, -d_range_d_cos * body_z_world.x),
        ];
        Some(self.fuse(&jacobian, innovation, square(cfg.sonar_noise_m), GainMask::Full))
    }

    /// A gated scalar update on a timed channel: a channel that has failed
    /// its gate for longer than the reset time has its state reset to the
    /// measurement (counted as accepted).
    fn fuse_channel(
        &mut self,
        channel: Channel,
        jacobian: &[(usize, f32)],
        innovation: f32,
        variance: f32,
        mask: GainMask,
    ) -> Fusion {
        let fusion = self.fuse(jacobian, innovation, variance, mask);
        let reset_after_s = self.config.reset_after_rejected_s;
        let timer = &mut self.rejected_for_s[channel as usize];
        match (fusion, *timer) {
            (Fusion::Accepted, _) => *timer = None,
            (Fusion::Gated, None) => *timer = Some(0.0),
            (Fusion::Gated, Some(rejected_s)) if rejected_s >= reset_after_s => {
                *timer = None;
                self.reset_state(channel.reset_index(), innovation, variance);
                self.counters.channel_resets = self.counters.channel_resets.saturating_add(1);
                return Fusion::Accepted;
            }
            (Fusion::Gated, Some(_)) | (Fusion::Invalid, _) => {}
        }
        fusion
    }

    /// One scalar Kalman update with measurement Jacobian `jacobian` (sparse:
    /// (error-state index, ∂h/∂δx) pairs), innovation z − h(x̂) and noise
    /// variance. Gated on innovation² ≤ gate²·S. The covariance update is
    /// the Joseph form written for a scalar, P − K cᵀ − c Kᵀ + S K Kᵀ with
    /// c = P Hᵀ, which stays symmetric and is right for any gain, including
    /// the masked one of the heading update.
    ///
    /// The update writes the upper triangle of P alone, row by row (a row
    /// pass that also wrote each value's mirror image down a column would
    /// not vectorise on a host, and every write costs the Cortex-M4F an
    /// instruction), and reads P's row `index` as its upper triangle has
    /// it: the column above the diagonal, then the row. The lower triangle
    /// is mirrored once, after the step's last measurement.
    fn fuse(&mut self, jacobian: &[(usize, f32)], innovation: f32, variance: f32, mask: GainMask) -> Fusion {
        let p = &mut self.covariance;
        let mut c = [0.0f32; N];
        for &(index, sensitivity) in jacobian {
            for (j, cj) in c.iter_mut().enumerate().take(index) {
                *cj += sensitivity * p[j][index];
            }
            for (cj, pk) in c[index..].iter_mut().zip(&p[index][index..]) {
                *cj += sensitivity * pk;
            }
        }
        let innovation_var = jacobian.iter().fold(variance, |s, &(index, sensitivity)| s + sensitivity * c[index]);
        if !(innovation.is_finite() && innovation_var.is_finite() && innovation_var > 0.0) {
            return Fusion::Invalid;
        }
        if innovation * innovation > square(self.config.gate_sigma) * innovation_var {
            return Fusion::Gated;
        }
        let mut gain = c.map(|ci| ci / innovation_var);
        if let GainMask::HeadingOnly { up_body } = mask {
            let along_up = up_body.dot(&Vec3::new(gain[GYRO_BIAS], gain[GYRO_BIAS + 1], gain[GYRO_BIAS + 2]));
            let mut heading_only = [0.0f32; N];
            heading_only[ATT + 2] = gain[ATT + 2];
            heading_only[GYRO_BIAS] = along_up * up_body.x;
            heading_only[GYRO_BIAS + 1] = along_up * up_body.y;
            heading_only[GYRO_BIAS + 2] = along_up * up_body.z;
            gain = heading_only;
        }
        for i in 0..N {
            let (gain_i, c_i, scaled_gain_i) = (gain[i], c[i], innovation_var * gain[i]);
            for j in joseph_row_start(i)..N {
                p[i][j] = p[i][j] - gain_i * c[j] - c_i * gain[j] + scaled_gain_i * gain[j];
            }
            p[i][i] = p[i][i].max(MIN_VARIANCE);
        }
        self.lower_triangle_stale = true;
        self.inject(&gain.map(|k| k * innovation));
        Fusion::Accepted
    }

    /// Makes the measurement of a channel exact: moves error-state component
    /// `index` by `innovation`, forgets its correlations and gives it the
    /// measurement's variance.
    fn reset_state(&mut self, index: usize, innovation: f32, variance: f32) {
        let mut correction = [0.0f32; N];
        correction[index] = innovation;
        self.inject(&correction);
        let p = &mut self.covariance;
        for row in p.iter_mut() {
            row[index] = 0.0;
        }
        p[index] = [0.0; N];
        p[index][index] = variance.max(MIN_VARIANCE);
    }

    /// Adds an error-state correction to the nominal state; the attitude
    /// correction is a world-frame rotation applied on the left.
    fn inject(&mut self, dx: &[f32; N]) {
        let block = |start: usize| Vec3::new(dx[start], dx[start + 1], dx[start + 2]);
        let s = &mut self.state;
        s.position_world_m += block(POS);
        s.velocity_world_mps += block(VEL);
        s.attitude = Quaternion::from_rotation_vector(block(ATT)).multiply(s.attitude).normalized();
        s.gyro_bias_body_radps += block(GYRO_BIAS);
        s.accel_bias_body_mps2 += block(ACCEL_BIAS);
        s.barometer_offset_m += dx[BARO_OFFSET];
    }

    /// True when the state or covariance is non-finite or beyond the sane
    /// bounds above.
    fn is_diverged(&self) -> bool {
        let p = &self.covariance;
        let sum: f32 = p.iter().flatten().sum();
        let s = &self.state;
        let variance_beyond = |start: usize, len: usize, bound: f32| (start..start + len).any(|i| p[i][i] > bound);
        !(s.is_finite() && sum.is_finite())
            || variance_beyond(POS, 3, MAX_POSITION_VARIANCE_M2)
            || variance_beyond(VEL, 3, MAX_VELOCITY_VARIANCE_M2PS2)
            || variance_beyond(ATT, 3, MAX_ATTITUDE_VARIANCE_RAD2)
            || s.gyro_bias_body_radps.norm() > MAX_GYRO_BIAS_RADPS
            || s.accel_bias_body_mps2.norm() > MAX_ACCEL_BIAS_MPS2
            || libm::fabsf(s.barometer_offset_m) > MAX_BARO_OFFSET_M
    }

    /// The estimate of an aligned step, from the state and the IMU sample
    /// the prediction used.
    fn aligned_output(&self, health: EstimatorHealth) -> StateEstimate {
        let s = &self.state;
        let imu = self.last_imu.unwrap_or_default();
        let gravity_world = Vec3::new(0.0, 0.0, -self.config.gravity_mps2);
        StateEstimate {
            position_world_m: s.position_world_m,
            velocity_world_mps: s.velocity_world_mps,
            acceleration_world_mps2: s
                .attitude
                .rotate_body_to_world(imu.specific_force_body_mps2 - s.accel_bias_body_mps2)
                + gravity_world,
            attitude: s.attitude,
            euler: s.attitude.to_euler(),
            angular_velocity_body_radps: imu.angular_velocity_body_radps - s.gyro_bias_body_radps,
            health,
        }
    }
}

/// The nonzero off-diagonal blocks of the transition F = I + A·dt.
struct Transition {
    /// dt `[s]`: δp gains δv·dt.
    dt_s: f32,
    /// −[R f]× dt: δv gains from δθ.
    velocity_from_tilt: Mat3,
    /// −R dt: δv gains from δb_a, and δθ from δb_g.
    from_bias: Mat3,
}

impl Transition {
    /// P ← F P, over the block rows F changes. Each is updated from rows not
    /// yet changed: δp from δv, then δv from δθ and δb_a, then δθ from δb_g.
    fn apply_to_rows(&self, p: &mut Covariance) {
        for i in 0..3 {
            let velocity_row = p[VEL + i];
            add_scaled(&mut p[POS + i], self.dt_s, &velocity_row);
        }
        let tilt_rows = [p[ATT], p[ATT + 1], p[ATT + 2]];
        let accel_bias_rows = [p[ACCEL_BIAS], p[ACCEL_BIAS + 1], p[ACCEL_BIAS + 2]];
        for i in 0..3 {
            for j in 0..3 {
                add_scaled(&mut p[VEL + i], self.velocity_from_tilt[(i, j)], &tilt_rows[j]);
                add_scaled(&mut p[VEL + i], self.from_bias[(i, j)], &accel_bias_rows[j]);
            }
        }
        let gyro_bias_rows = [p[GYRO_BIAS], p[GYRO_BIAS + 1], p[GYRO_BIAS + 2]];
        for i in 0..3 {
            for j in 0..3 {
                add_scaled(&mut p[ATT + i], self.from_bias[(i, j)], &gyro_bias_rows[j]);
            }
        }
    }

    /// P ← P Fᵀ, over the block columns F changes: in each row, the same
    /// products and sums in the same order as [`Transition::apply_to_rows`]
    /// makes down the columns, so for a symmetric P this is (F P)ᵀ bit for bit.
    fn apply_to_columns(&self, p: &mut Covariance) {
        for row in p.iter_mut() {
            let old = *row;
            for i in 0..3 {
                row[POS + i] += self.dt_s * old[VEL + i];
            }
            for i in 0..3 {
                for j in 0..3 {
                    row[VEL + i] += self.velocity_from_tilt[(i, j)] * old[ATT + j];
                    row[VEL + i] += self.from_bias[(i, j)] * old[ACCEL_BIAS + j];
                }
            }
            for i in 0..3 {
                for j in 0..3 {
                    row[ATT + i] += self.from_bias[(i, j)] * old[GYRO_BIAS + j];
                }
            }
        }
    }
}

/// row ← row + scale · other.
fn add_scaled(row: &mut [f32; N], scale: f32, other: &[f32; N]) {
    for (r, o) in row.iter_mut().zip(other) {
        *r += scale * o;
    }
}

/// x².
fn square(x: f32) -> f32 {
    x * x
}

/// Where the Joseph update of row `i` starts. Where f32 vectors of four
/// lanes exist (x86-64's SSE2, wasm's simd128), each whole row: four full
/// vectors, no scalar tail, cheaper than the triangle's ragged rows
/// (`quadftc run` of paper-fig6 flown 60 s, callgrind), the entries left of
/// the diagonal overwritten by the mirror before anything reads them.
/// Elsewhere (the Cortex-M's scalar FPU) the upper triangle alone: each
/// entry costs its instructions.
const fn joseph_row_start(i: usize) -> usize {
    if cfg!(any(target_feature = "sse2", target_feature = "simd128")) { 0 } else { i }
}

/// Copies the upper triangle of P onto the lower.
fn mirror_upper_triangle(p: &mut Covariance) {
    for i in 1..N {
        for j in 0..i {
            p[i][j] = p[j][i];
        }
    }
}

/// The rows and columns the transition F changes: δp, δv and δθ.
const CHANGED_BY_TRANSITION: usize = ATT + 3;

/// Makes P exactly symmetric after the propagation (rounding in it breaks
/// the symmetry slightly), over the block of the rows and columns F
/// changes alone: an entry in a bias row is the column pass's, its mirror
/// in the bias column the row pass's over a column the column pass leaves
/// alone, and the column pass on a symmetric P is the row pass's transpose
/// bit for bit, so the two are equal and their mean is either
/// (`the_propagation_keeps_the_bias_rows_symmetric_bit_for_bit`).
fn symmetrize(p: &mut Covariance) {
    // Plain loops: a flat_map over the index pairs cost twice the instructions.
    for i in 0..CHANGED_BY_TRANSITION {
        for j in i + 1..CHANGED_BY_TRANSITION {
            let mean = 0.5 * (p[i][j] + p[j][i]);
            p[i][j] = mean;
            p[j][i] = mean;
        }
    }
    for (i, row) in p.iter_mut().enumerate() {
        row[i] = row[i].max(MIN_VARIANCE);
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use std::{println, vec::Vec};

    use super::*;
    use crate::measurements::GpsMeasurement;
    use crate::test_support::Noise;

    /// Control period of the tests `[s]`.
    const DT: f32 = 0.01;
    /// Gravity of the synthetic world `[m/s²]`.
    const G: f32 = 9.81;
    /// Constant sensor errors of the synthetic sensors, about 1.5 σ of the
    /// figures the filter assumes so that convergence has work to do.
    const GYRO_BIAS_RADPS: Vec3 = Vec3::new(0.15 * DEG, -0.12 * DEG, 0.1 * DEG);
    const ACCEL_BIAS_MPS2: Vec3 = Vec3::new(0.06, -0.04, 0.05);
    const BARO_OFFSET_M: f32 = 0.3;

    /// A quadrotor motion with thrust along body z, known in closed form.
    #[derive(Clone, Copy)]
    enum Motion {
        /// Coordinated level turn, nose first, at constant speed and height:
        /// banked by atan(V·r/g), body rates Rᵀ(0, 0, r).
        Circle { speed_mps: f32, yaw_rate_radps: f32, height_m: f32 },
        /// Horizontal circle about the origin at constant height, with its
        /// own constant heading rate (the paper's section 5 trajectories):
        /// thrust along body z gives the tilt, the heading is independent.
        Orbit { radius_m: f32, orbit_rate_radps: f32, yaw_rate_radps: f32, height_m: f32 },
        /// Hover at a height (0: resting on the ground); the yaw rate steps
        /// from 0 to `yaw_rate_radps` at `step_time_s`.
        Hover { height_m: f32, yaw_rad: f32, yaw_rate_radps: f32, step_time_s: f32 },
    }

    #[derive(Clone, Copy, Debug)]
    struct Truth {
        position_world_m: Vec3,
        velocity_world_mps: Vec3,
        attitude: Quaternion,
        angular_velocity_body_radps: Vec3,
        specific_force_body_mps2: Vec3,
    }

    fn truth_at(motion: Motion, t_s: f32) -> Truth {
        match motion {
            Motion::Circle { speed_mps, yaw_rate_radps, height_m } => {
                let roll_rad = -(speed_mps * yaw_rate_radps / G).atan();
                let yaw_rad = 0.5 + yaw_rate_radps * t_s;
                let radius_m = speed_mps / yaw_rate_radps;
                Truth {
                    position_world_m: Vec3::new(radius_m * yaw_rad.sin(), -radius_m * yaw_rad.cos(), height_m),
                    velocity_world_mps: Vec3::new(speed_mps * yaw_rad.cos(), speed_mps * yaw_rad.sin(), 0.0),
                    attitude: Quaternion::from_euler(EulerAngles { roll_rad, pitch_rad: 0.0, yaw_rad }),
                    angular_velocity_body_radps: Vec3::new(
                        0.0,
                        yaw_rate_radps * roll_rad.sin(),
                        yaw_rate_radps * roll_rad.cos(),
                    ),
                    specific_force_body_mps2: Vec3::new(0.0, 0.0, G / roll_rad.cos()),
                }
            }
            Motion::Orbit { radius_m, orbit_rate_radps, yaw_rate_radps, height_m } => {
                let (sin_a, cos_a) = (orbit_rate_radps * t_s).sin_cos();
                let speed_mps = radius_m * orbit_rate_radps;
                let thrust_world =
                    Vec3::new(-speed_mps * orbit_rate_radps * cos_a, -speed_mps * orbit_rate_radps * sin_a, G);
                let euler_at = |t_s: f32| {
                    let (sin_a, cos_a) = (orbit_rate_radps * t_s).sin_cos();
                    let up = Vec3::new(-speed_mps * orbit_rate_radps * cos_a, -speed_mps * orbit_rate_radps * sin_a, G);
                    let up = up * (1.0 / up.norm());
                    let yaw_rad = 1.0 + yaw_rate_radps * t_s;
                    // The thrust axis in the yawed frame is (sin θ cos φ, −sin φ, cos θ cos φ).
                    let (sin_y, cos_y) = yaw_rad.sin_cos();
                    let along = cos_y * up.x + sin_y * up.y;
                    let across = -sin_y * up.x + cos_y * up.y;
                    EulerAngles { roll_rad: (-across).asin(), pitch_rad: along.atan2(up.z), yaw_rad }
                };
                let euler = euler_at(t_s);
                let h = 0.005;
                let (before, after) = (euler_at(t_s - h), euler_at(t_s + h));
                let euler_rates = Vec3::new(
                    after.roll_rad - before.roll_rad,
                    after.pitch_rad - before.pitch_rad,
                    after.yaw_rad - before.yaw_rad,
                ) * (0.5 / h);
                Truth {
                    position_world_m: Vec3::new(radius_m * cos_a, radius_m * sin_a, height_m),
                    velocity_world_mps: Vec3::new(-speed_mps * sin_a, speed_mps * cos_a, 0.0),
                    attitude: Quaternion::from_euler(euler),
                    angular_velocity_body_radps: euler.body_rates_from_rates(euler_rates),
                    specific_force_body_mps2: Vec3::new(0.0, 0.0, thrust_world.norm()),
                }
            }
            Motion::Hover { height_m, yaw_rad, yaw_rate_radps, step_time_s } => {
                let turning = t_s >= step_time_s;
                let yaw_rad = yaw_rad + if turning { yaw_rate_radps * (t_s - step_time_s) } else { 0.0 };
                Truth {
                    position_world_m: Vec3::new(3.0, -2.0, height_m),
                    velocity_world_mps: Vec3::zeros(),
                    attitude: Quaternion::from_euler(EulerAngles { roll_rad: 0.0, pitch_rad: 0.0, yaw_rad }),
                    angular_velocity_body_radps: Vec3::new(0.0, 0.0, if turning { yaw_rate_radps } else { 0.0 }),
                    specific_force_body_mps2: Vec3::new(0.0, 0.0, G),
                }
            }
        }
    }

    /// The simulator's sensors: figures, rates (IMU every step, magnetometer
    /// and barometer every 2nd, sonar every 10th, GPS every 20th, all at
    /// step 0) and behaviour mirrored from quadftc-sim's `sensors.rs`.
    fn sample(rng: &mut Noise, step: u32, truth: &Truth) -> SensorInputs {
        let due = |every: u32| step.is_multiple_of(every);
        let mut inputs = SensorInputs {
            imu: Some(ImuMeasurement {
                angular_velocity_body_radps: truth.angular_velocity_body_radps + GYRO_BIAS_RADPS + rng.vec(0.2 * DEG),
                specific_force_body_mps2: truth.specific_force_body_mps2 + ACCEL_BIAS_MPS2 + rng.vec(0.03),
            }),
            ..SensorInputs::default()
        };
        if due(2) {
            let field = truth.attitude.rotate_world_to_body(Vec3::new(0.0, 21.0, -43.0));
            inputs.magnetic_field_body_ut = Some(field + rng.vec(0.5));
        }
        if due(20) {
            let position_noise = Vec3::new(rng.normal(0.3), rng.normal(0.3), rng.normal(0.5));
            let velocity_noise = Vec3::new(rng.normal(0.05), rng.normal(0.05), rng.normal(0.1));
            inputs.gps = Some(GpsMeasurement {
                position_world_m: truth.position_world_m + position_noise,
                velocity_world_mps: truth.velocity_world_mps + velocity_noise,
            });
        }
        if due(10) {
            let jitter = rng.normal(0.02);
            let cos_tilt = truth.attitude.rotation_matrix()[(2, 2)];
            let range = truth.position_world_m.z / cos_tilt;
            let visible = cos_tilt >= (30.0 * DEG).cos() && (0.2..=7.0).contains(&range);
            inputs.sonar_range_m = visible.then_some(range + jitter);
        }
        if due(2) {
            inputs.barometer_altitude_m = Some(truth.position_world_m.z + BARO_OFFSET_M + rng.normal(0.15));
        }
        inputs
    }

    struct Record {
        t_s: f32,
        truth: Truth,
        inputs: SensorInputs,
        estimate: StateEstimate,
        gyro_bias_body_radps: Vec3,
    }

    /// Flies `motion` for `seconds`, letting `tamper` change each step's
    /// sensor samples before the filter sees them.
    fn fly(
        motion: Motion,
        seconds: f32,
        seed: u64,
        mut tamper: impl FnMut(u32, &mut SensorInputs),
    ) -> (Estimator, Vec<Record>) {
        let mut rng = Noise::new(seed);
        let mut estimator = Estimator::new(EstimatorConfig::default());
        let steps = (seconds / DT).round() as u32;
        let records = (0..steps)
            .map(|step| {
                let t_s = step as f32 * DT;
                let truth = truth_at(motion, t_s);
                let mut inputs = sample(&mut rng, step, &truth);
                tamper(step, &mut inputs);
                let estimate = estimator.update(&inputs, DT);
                Record {
                    t_s,
                    truth,
                    inputs,
                    estimate,
                    gyro_bias_body_radps: estimator.sensor_errors().gyro_bias_body_radps,
                }
            })
            .collect();
        (estimator, records)
    }

    /// RMS errors over the records after `from_s`.
    #[derive(Debug)]
    struct Errors {
        horizontal_m: f32,
        vertical_m: f32,
        velocity_mps: f32,
        roll_pitch_deg: f32,
        yaw_deg: f32,
    }

    fn rms_errors(records: &[Record], from_s: f32) -> Errors {
        let mut sums = [0.0f64; 5];
        let mut n = 0.0f64;
        for r in records.iter().filter(|r| r.t_s >= from_s) {
            let dp = r.estimate.position_world_m - r.truth.position_world_m;
            let dv = r.estimate.velocity_world_mps - r.truth.velocity_world_mps;
            let e = r.estimate.euler;
            let t = r.truth.attitude.to_euler();
            let d_roll = wrap_angle_rad(e.roll_rad - t.roll_rad);
            let d_pitch = wrap_angle_rad(e.pitch_rad - t.pitch_rad);
            let d_yaw = wrap_angle_rad(e.yaw_rad - t.yaw_rad);
            for (sum, value) in sums.iter_mut().zip([
                dp.x * dp.x + dp.y * dp.y,
                dp.z * dp.z,
                dv.dot(&dv),
                0.5 * (d_roll * d_roll + d_pitch * d_pitch),
                d_yaw * d_yaw,
            ]) {
                *sum += f64::from(value);
            }
            n += 1.0;
        }
        let rms = |i: usize| (sums[i] / n).sqrt() as f32;
        Errors {
            horizontal_m: rms(0),
            vertical_m: rms(1),
            velocity_mps: rms(2),
            roll_pitch_deg: rms(3) / DEG,
            yaw_deg: rms(4) / DEG,
        }
    }

    fn assert_all_finite(estimate: &StateEstimate) {
        let e = estimate;
        assert!(
            e.position_world_m.is_finite()
                && e.velocity_world_mps.is_finite()
                && e.acceleration_world_mps2.is_finite()
                && e.attitude.is_finite()
                && e.euler.roll_rad.is_finite()
                && e.euler.pitch_rad.is_finite()
                && e.euler.yaw_rad.is_finite()
                && e.angular_velocity_body_radps.is_finite(),
            "{e:?}"
        );
    }

    const CIRCLE: Motion = Motion::Circle { speed_mps: 5.0, yaw_rate_radps: 0.2, height_m: 5.0 };
    const ORBIT: Motion = Motion::Orbit { radius_m: 20.0, orbit_rate_radps: 0.25, yaw_rate_radps: 0.1, height_m: 20.0 };
    const HOVER: Motion = Motion::Hover { height_m: 20.0, yaw_rad: 2.0, yaw_rate_radps: 0.0, step_time_s: 0.0 };

    #[test]
    fn turns_are_tracked_to_the_sensor_figures_and_the_gyro_bias_is_learned() {
        // Bounds: about 1.5 × the worst of 20 seeds of each run after 10 s.
        // Vertical: sonar (2 cm) at 5 m, GPS + barometer at 20 m.
        for (name, motion, vertical_bound_m) in [("circle at 5 m", CIRCLE, 0.02), ("orbit at 20 m", ORBIT, 0.15)] {
            let (estimator, records) = fly(motion, 60.0, 1, |_, _| {});
            let errors = rms_errors(&records, 10.0);
            let bias_error = (estimator.sensor_errors().gyro_bias_body_radps - GYRO_BIAS_RADPS) * (1.0 / DEG);
            println!("{name}, RMS after 10 s of 60: {errors:?}");
            println!("{name}, gyro bias error at 60 s [deg/s]: {bias_error:?} (true bias 0.22 deg/s)");
            println!("{name}, standard deviations at 60 s: {:?}", estimator.standard_deviations());
            assert!(errors.horizontal_m < 0.15 && errors.vertical_m < vertical_bound_m, "{name}: {errors:?}");
            assert!(errors.velocity_mps < 0.05, "{name}: {errors:?}");
            assert!(errors.roll_pitch_deg < 0.5 && errors.yaw_deg < 1.0, "{name}: {errors:?}");
            assert!(bias_error.norm() < 0.08, "{name}: {bias_error:?}");
            assert_eq!(estimator.counters(), EstimatorCounters::default(), "{name}: no rejections");
            assert!(records.iter().all(|r| r.estimate.health.aligned && !r.estimate.health.diverged));
        }
    }

    #[test]
    fn a_hover_is_held_and_the_rates_follow_a_step_within_one_update() {
        let step_time_s = 10.0;
        let rate_step_radps = 10.0 * DEG;
        let motion = Motion::Hover { height_m: 20.0, yaw_rad: 2.0, yaw_rate_radps: rate_step_radps, step_time_s };
        let (estimator, records) = fly(motion, 20.0, 2, |_, _| {});
        let errors = rms_errors(&records, 5.0);
        let bias_error = (estimator.sensor_errors().gyro_bias_body_radps - GYRO_BIAS_RADPS) * (1.0 / DEG);
        println!("hover at 20 m (no sonar), RMS after 5 s of 20: {errors:?}");
        println!("hover, gyro bias error at 20 s [deg/s]: {bias_error:?}");
        // At a fixed heading a tilt error and a horizontal accelerometer bias
        // look alike: the tilt error is about |b_a,xy|/g = 0.4° here.
        assert!(errors.horizontal_m < 0.15 && errors.vertical_m < 0.2, "{errors:?}");
        assert!(errors.velocity_mps < 0.05, "{errors:?}");
        assert!(errors.roll_pitch_deg < 0.5 && errors.yaw_deg < 1.0, "{errors:?}");
        assert!(bias_error.norm() < 0.08, "{bias_error:?}");

        // The rate output is the gyro sample less the bias, every update.
        for r in &records {
            let gyro = r.inputs.imu.expect("imu every step").angular_velocity_body_radps;
            let expected = gyro - r.gyro_bias_body_radps;
            assert!((r.estimate.angular_velocity_body_radps - expected).norm() < 1e-6);
        }
        let k = records.iter().position(|r| r.t_s >= step_time_s).expect("step in the run");
        let jump =
            records[k].estimate.angular_velocity_body_radps.z - records[k - 1].estimate.angular_velocity_body_radps.z;
        println!("rate step of 10 deg/s seen as {:.2} deg/s in one update", jump / DEG);
        // Gyro noise of 0.2 °/s on each of two samples: 5 σ is 1.4 °/s.
        assert!((jump - rate_step_radps).abs() < 1.4 * DEG, "{}", jump / DEG);
    }

    #[test]
    fn a_gps_outlier_is_rejected_and_flagged_and_the_estimate_stays_put() {
        let outlier_step = 800;
        let (_, clean) = fly(HOVER, 12.0, 3, |_, _| {});
        let (estimator, records) = fly(HOVER, 12.0, 3, |step, inputs| {
            if step == outlier_step {
                let gps = inputs.gps.as_mut().expect("a fix at step 800");
                gps.position_world_m.x += 50.0;
            }
        });
        let flagged: Vec<usize> = records
            .iter()
            .enumerate()
            .filter(|(_, r)| r.estimate.health.gps_position_rejected)
            .map(|(i, _)| i)
            .collect();
        // Against the same run without the outlier: only the fix's x is lost.
        let k = outlier_step as usize;
        let moved_now = (records[k].estimate.position_world_m - clean[k].estimate.position_world_m).norm();
        let moved_later = records
            .iter()
            .zip(&clean)
            .map(|(a, b)| (a.estimate.position_world_m - b.estimate.position_world_m).norm())
            .fold(0.0, f32::max);
        println!(
            "GPS +50 m outlier: flagged at steps {flagged:?}; differs from the clean run by {moved_now:.4} m, at most {moved_later:.4} m"
        );
        assert_eq!(flagged, [k]);
        assert_eq!(estimator.counters().gps_position_rejections, 1);
        assert!(moved_later < 0.02, "{moved_later}");
        assert!(!records[k].estimate.health.gps_velocity_rejected);
    }

    #[test]
    fn nan_inputs_are_rejected_and_flagged_and_nothing_nan_comes_out() {
        let mut estimator = Estimator::new(EstimatorConfig::default());
        let mut rng = Noise::new(4);
        for step in 0..1000u32 {
            let mut inputs = sample(&mut rng, step, &truth_at(HOVER, step as f32 * DT));
            let mut dt = DT;
            if (300..320).contains(&step) {
                inputs.imu = Some(ImuMeasurement {
                    angular_velocity_body_radps: Vec3::new(f32::NAN, 0.0, 0.0),
                    specific_force_body_mps2: Vec3::new(0.0, f32::INFINITY, 9.81),
                });
                inputs.magnetic_field_body_ut = Some(Vec3::new(0.0, f32::NAN, -43.0));
                inputs.gps = Some(GpsMeasurement {
                    position_world_m: Vec3::new(f32::NAN, 0.0, 0.0),
                    velocity_world_mps: Vec3::new(0.0, 0.0, f32::NEG_INFINITY),
                });
                inputs.barometer_altitude_m = Some(f32::NAN);
                inputs.sonar_range_m = Some(f32::NAN);
                dt = if step % 2 == 0 { f32::NAN } else { -1.0 };
            }
            let estimate = estimator.update(&inputs, dt);
            assert_all_finite(&estimate);
            let h = estimate.health;
            assert!(h.aligned && !h.diverged);
            if (300..320).contains(&step) {
                assert!(
                    h.no_imu
                        && h.magnetometer_rejected
                        && h.gps_position_rejected
                        && h.gps_velocity_rejected
                        && h.barometer_rejected
                        && h.sonar_rejected,
                    "{h:?}"
                );
            }
        }
        let c = estimator.counters();
        println!("after 20 steps of NaN inputs: {c:?}");
        assert_eq!(c.missing_imu_samples, 20);
        assert_eq!((c.barometer_rejections, c.sonar_rejections, c.magnetometer_rejections), (20, 20, 20));
        let error = (estimator.estimate().position_world_m - truth_at(HOVER, 10.0).position_world_m).norm();
        assert!(error < 0.5, "{error}");
    }

    #[test]
    fn starting_on_the_ground_works() {
        let ground = Motion::Hover { height_m: 0.0, yaw_rad: -1.0, yaw_rate_radps: 0.0, step_time_s: 0.0 };
        let (estimator, records) = fly(ground, 20.0, 5, |_, _| {});
        let errors = rms_errors(&records, 5.0);
        println!("on the ground, RMS after 5 s: {errors:?}; sd {:?}", estimator.standard_deviations());
        assert!(records.iter().all(|r| r.estimate.health.aligned && r.inputs.sonar_range_m.is_none()));
        assert!(errors.horizontal_m < 0.3 && errors.vertical_m < 0.3, "{errors:?}");
        assert!(errors.velocity_mps < 0.1 && errors.roll_pitch_deg < 0.5 && errors.yaw_deg < 2.0, "{errors:?}");
    }

    #[test]
    fn alignment_waits_for_imu_and_magnetometer_and_works_without_gps() {
        let mut estimator = Estimator::new(EstimatorConfig::default());
        let mut rng = Noise::new(6);
        let truth = truth_at(HOVER, 0.0);
        let full = sample(&mut rng, 0, &truth);
        let imu_only = SensorInputs { imu: full.imu, ..SensorInputs::default() };
        let mag_only = SensorInputs { magnetic_field_body_ut: full.magnetic_field_body_ut, ..SensorInputs::default() };
        for inputs in [SensorInputs::default(), imu_only, mag_only] {
            let estimate = estimator.update(&inputs, DT);
            assert!(!estimate.health.aligned);
            assert_eq!(estimate, estimator.estimate());
        }
        // Aligned at the first IMU + magnetometer sample, GPS arriving 2 s later.
        let no_gps_before = 200;
        let mut last = StateEstimate::default();
        for step in 0..1000u32 {
            let mut inputs = sample(&mut rng, step, &truth_at(HOVER, step as f32 * DT));
            if step < no_gps_before {
                inputs.gps = None;
            }
            last = estimator.update(&inputs, DT);
            assert!(last.health.aligned);
            if step == 0 {
                let sd = estimator.standard_deviations();
                assert!(sd.position_world_m.x > 50.0, "{sd:?}");
                assert!(!last.health.no_imu && !last.health.gps_position_rejected);
            }
        }
        let error = (last.position_world_m - truth.position_world_m).norm();
        let sd = estimator.standard_deviations();
        println!("aligned without GPS, 8 s after the first fix: error {error:.3} m, sd {sd:?}");
        assert!(error < 0.3 && sd.position_world_m.x < 0.3, "{error} {sd:?}");
    }

    #[test]
    fn a_persistent_gps_jump_is_followed_after_the_reset_time() {
        let jump_step = 500;
        let (estimator, records) = fly(HOVER, 15.0, 7, |step, inputs| {
            if let Some(gps) = inputs.gps.as_mut().filter(|_| step >= jump_step) {
                gps.position_world_m.x += 20.0;
            }
        });
        let last = records.last().expect("records");
        let offset = last.estimate.position_world_m.x - last.truth.position_world_m.x;
        let counters = estimator.counters();
        println!("GPS jumped by 20 m for good: estimate offset {offset:.2} m at the end, {counters:?}");
        assert!(counters.channel_resets >= 1 && (offset - 20.0).abs() < 0.5, "{offset}");
        // Rejected while the reset time ran, taken after it.
        let rejected_from = records.iter().position(|r| r.estimate.health.gps_position_rejected).expect("rejected");
        assert_eq!(rejected_from, jump_step as usize);
        assert!(!last.estimate.health.gps_position_rejected);
    }

    #[test]
    fn a_diverged_filter_says_so_and_realigns() {
        let mut estimator = Estimator::new(EstimatorConfig::default());
        let mut rng = Noise::new(8);
        let mut events = Vec::new();
        for step in 0..600u32 {
            if step == 300 {
                estimator.covariance[VEL][ATT] = f32::NAN;
            }
            let estimate = estimator.update(&sample(&mut rng, step, &truth_at(HOVER, step as f32 * DT)), DT);
            assert_all_finite(&estimate);
            events.push((estimate.health.aligned, estimate.health.diverged));
        }
        // Diverged at the poisoned step, re-aligned at the next magnetometer
        // sample (every other step).
        assert_eq!(events[299], (true, false));
        assert_eq!(events[300], (false, true));
        assert_eq!(events[301], (false, true));
        assert_eq!(events[302], (true, false));
        assert_eq!(estimator.counters().divergences, 1);
        let error = (estimator.estimate().position_world_m - truth_at(HOVER, 6.0).position_world_m).norm();
        assert!(error < 0.5, "{error}");
    }

    #[test]
    fn a_missing_imu_sample_is_flagged_and_bridged() {
        let (_, records) = fly(HOVER, 5.0, 9, |step, inputs| {
            if step == 250 {
                inputs.imu = None;
            }
        });
        let flagged: Vec<usize> =
            records.iter().enumerate().filter(|(_, r)| r.estimate.health.no_imu).map(|(i, _)| i).collect();
        assert_eq!(flagged, [250]);
        // The rates are the last sample's, less the current bias estimate.
        let last_gyro = records[249].inputs.imu.expect("imu").angular_velocity_body_radps;
        let bridged = records[250].estimate.angular_velocity_body_radps;
        assert!((bridged - (last_gyro - records[250].gyro_bias_body_radps)).norm() < 1e-6);
        let step_m = (records[250].estimate.position_world_m - records[249].estimate.position_world_m).norm();
        assert!(step_m < 0.01, "{step_m}");
    }

    /// A symmetric covariance with every block filled (and some exact
    /// zeros and negative zeros) and a transition, both drawn from `rng`.
    fn random_propagation(rng: &mut Noise, case: usize) -> (Covariance, Transition) {
        let mut p: Covariance = [[0.0; N]; N];
        for i in 0..N {
            for j in i..N {
                let value = match (case + i * N + j) % 11 {
                    0 => 0.0,
                    1 => -0.0,
                    _ => rng.normal(1.0) * if i == j { 10.0 } else { 1.0 },
                };
                p[i][j] = value;
                p[j][i] = value;
            }
        }
        let rotation = Quaternion::from_rotation_vector(Vec3::new(rng.normal(1.0), rng.normal(1.0), rng.normal(1.0)))
            .rotation_matrix();
        let dt_s = 0.01 * (1.0 + rng.normal(0.1));
        let force = Vec3::new(rng.normal(2.0), rng.normal(2.0), 9.81 + rng.normal(2.0));
        (p, Transition { dt_s, velocity_from_tilt: (-(force * dt_s)).cross_matrix(), from_bias: rotation * -dt_s })
    }

    #[test]
    fn the_column_pass_is_the_transposed_row_pass_bit_for_bit() {
        // F P Fᵀ written the way it was before the column pass: a row pass,
        // a transpose, a row pass. On random symmetric covariances, the
        // column-then-row pass must give the same bits in every entry.
        let mut rng = Noise::new(14);
        for case in 0..200 {
            let (mut p, transition) = random_propagation(&mut rng, case);
            let mut reference = p;
            transition.apply_to_rows(&mut reference);
            for i in 0..N {
                for j in i + 1..N {
                    let upper = reference[i][j];
                    reference[i][j] = reference[j][i];
                    reference[j][i] = upper;
                }
            }
            transition.apply_to_rows(&mut reference);
            transition.apply_to_columns(&mut p);
            transition.apply_to_rows(&mut p);
            let bits = |m: &Covariance| m.map(|row| row.map(f32::to_bits));
            assert_eq!(bits(&p), bits(&reference), "case {case}");
        }
    }

    #[test]
    fn the_propagation_keeps_the_bias_rows_symmetric_bit_for_bit() {
        // What `symmetrize` leaves out: outside the block F changes, the
        // propagated P is symmetric in every bit; inside it, it is not.
        let mut rng = Noise::new(15);
        let mut asymmetric_in_block = 0;
        for case in 0..200 {
            let (mut p, transition) = random_propagation(&mut rng, case);
            transition.apply_to_columns(&mut p);
            transition.apply_to_rows(&mut p);
            for i in 0..N {
                for j in i + 1..N {
                    let equal = p[i][j].to_bits() == p[j][i].to_bits();
                    if j < CHANGED_BY_TRANSITION {
                        asymmetric_in_block += usize::from(!equal);
                    } else {
                        assert!(equal, "case {case}: p[{i}][{j}] {} against {}", p[i][j], p[j][i]);
                    }
                }
            }
        }
        assert!(asymmetric_in_block > 1000, "{asymmetric_in_block}");
    }
}
