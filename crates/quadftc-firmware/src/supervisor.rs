//! Arming and failsafes: whether the motors may turn, decided outside the
//! flight code from what the firmware sees (sensor samples arriving, the
//! estimator's health, the ground station's HEARTBEATs, arm and disarm
//! commands). Arming is refused, with a reason, until the estimator has
//! aligned and every sensor it fuses is delivering; once armed, losing the
//! ground station or an aiding sensor lands in place, and losing the IMU or
//! the estimate (nothing left to land with) kills the motors.
//!
//! Plain logic over a clock the caller gives (`now_s`): the lockstep
//! period's time in hardware-in-the-loop, the board's timer in flight.

use quadftc_flight::emergency::EmergencyConfig;
use quadftc_flight::estimator::{EstimatorHealth, StateEstimate};
use quadftc_flight::math::Vec3;
use quadftc_flight::measurements::SensorInputs;
use quadftc_flight::trajectory::Trajectory;

/// `param2` of `MAV_CMD_COMPONENT_ARM_DISARM` that forces the command
/// (MAVLink's common.xml): a forced disarm in flight is the kill.
pub const FORCE_MAGIC: f32 = 21196.0;

/// Minimum-jerk peak speed over mean speed, 15/8: a move of `d` metres in
/// `T` seconds peaks at `15 d / (8 T)`.
const MINIMUM_JERK_PEAK_RATIO: f32 = 1.875;

/// The sensors the estimator fuses, each watched for samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sensor {
    /// Gyroscope and accelerometer.
    Imu,
    /// GPS position and velocity.
    Gps,
    /// Magnetometer.
    Magnetometer,
    /// Barometer.
    Barometer,
}

impl Sensor {
    /// Every watched sensor.
    pub const ALL: [Sensor; 4] = [Sensor::Imu, Sensor::Gps, Sensor::Magnetometer, Sensor::Barometer];

    /// Its name in messages to the operator.
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Imu => "IMU",
            Sensor::Gps => "GPS",
            Sensor::Magnetometer => "magnetometer",
            Sensor::Barometer => "barometer",
        }
    }

    /// Whether `inputs` holds a sample of it.
    fn sampled(self, inputs: &SensorInputs) -> bool {
        match self {
            Sensor::Imu => inputs.imu.is_some(),
            Sensor::Gps => inputs.gps.is_some(),
            Sensor::Magnetometer => inputs.magnetic_field_body_ut.is_some(),
            Sensor::Barometer => inputs.barometer_altitude_m.is_some(),
        }
    }
}

/// The failsafes' thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FailsafeConfig {
    /// A ground station that has sent a HEARTBEAT is lost after this long
    /// without one (PX4's `COM_DL_LOSS_T` default) `[s]`.
    pub ground_station_timeout_s: f32,
    /// The IMU is lost after this long without a sample: five control
    /// periods at 100 Hz `[s]`.
    pub imu_timeout_s: f32,
    /// GPS, magnetometer and barometer are lost after this long without a
    /// sample: several samples at their slowest usual rate (GPS, 5 Hz) `[s]`.
    pub aiding_timeout_s: f32,
    /// The estimator's divergence flag held this long kills the motors: it
    /// re-aligns within a few steps after a transient `[s]`.
    pub divergence_timeout_s: f32,
    /// Peak descent speed of the landing in place (PX4's `MPC_LAND_SPEED`
    /// default) `[m/s]`.
    pub land_speed_mps: f32,
    /// Height of the ground in the world frame `[m]`.
    pub ground_height_m: f32,
    /// The landing aims this far below the ground, so that it is still
    /// descending, slowly, when it touches, and then presses down `[m]`.
    pub land_below_ground_m: f32,
    /// Within this height of the ground (by the estimate) and below
    /// [`FailsafeConfig::landed_speed_mps`], a disarm is accepted `[m]`.
    pub landed_height_m: f32,
    /// Speed under which the vehicle counts as landed `[m/s]`.
    pub landed_speed_mps: f32,
    /// Demanded thrust over the weight under which a slow vehicle is
    /// pressing on the ground: the estimate's height alone can be off by
    /// the barometer's bias, and stopping the motors a few centimetres up
    /// drops the vehicle (PX4's land detector also uses the thrust) `[-]`.
    pub landed_thrust_fraction: f32,
    /// How long it must stay landed before the motors stop `[s]`.
    pub landed_for_s: f32,
    /// A landing in place has touched down, and the motors stop, once the
    /// estimated height is this far below the ground: the flight code's
    /// contact rule (`EmergencyConfig::touchdown_below_site_m`, whose value
    /// this is). After the contact the estimate sinks on with the
    /// landing's reference, aimed below the ground (0.3 m/s in the host
    /// test), while the demanded thrust stays near the weight, so the
    /// thrust rule alone stopped the motors only seconds later `[m]`.
    pub touchdown_below_ground_m: f32,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        FailsafeConfig {
            ground_station_timeout_s: 10.0,
            imu_timeout_s: 0.05,
            aiding_timeout_s: 2.0,
            divergence_timeout_s: 0.5,
            land_speed_mps: 0.7,
            ground_height_m: 0.0,
            land_below_ground_m: 1.0,
            landed_height_m: 0.3,
            landed_speed_mps: 0.3,
            landed_thrust_fraction: 0.7,
            landed_for_s: 1.0,
            touchdown_below_ground_m: EmergencyConfig::default().touchdown_below_site_m,
        }
    }
}

/// Why a failsafe engaged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailsafeReason {
    /// No HEARTBEAT from the ground station within its timeout.
    GroundStationLost,
    /// A sensor stopped delivering.
    SensorLost(Sensor),
    /// The estimator stayed diverged.
    EstimatorDiverged,
    /// The operator forced a disarm in flight.
    KillCommand,
}

impl FailsafeReason {
    /// What the failsafe does: without an IMU or an estimate there is
    /// nothing to land with, so those, and the operator's kill, stop the motors.
    pub fn action(self) -> FailsafeAction {
        match self {
            FailsafeReason::GroundStationLost
            | FailsafeReason::SensorLost(Sensor::Gps | Sensor::Magnetometer | Sensor::Barometer) => {
                FailsafeAction::LandInPlace
            }
            FailsafeReason::SensorLost(Sensor::Imu)
            | FailsafeReason::EstimatorDiverged
            | FailsafeReason::KillCommand => FailsafeAction::Kill,
        }
    }
}

impl core::fmt::Display for FailsafeReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FailsafeReason::GroundStationLost => f.write_str("ground station lost"),
            FailsafeReason::SensorLost(sensor) => write!(f, "{} lost", sensor.name()),
            FailsafeReason::EstimatorDiverged => f.write_str("estimator diverged"),
            FailsafeReason::KillCommand => f.write_str("kill commanded"),
        }
    }
}

/// What a failsafe does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailsafeAction {
    /// Descend where the vehicle is, then stop the motors once landed.
    LandInPlace,
    /// Stop the motors now.
    Kill,
}

/// Whether the motors may turn, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Motors stopped; arming is possible.
    Disarmed,
    /// Flying the flight code's trajectory.
    Armed,
    /// Landing in place because of this failsafe.
    Landing(FailsafeReason),
    /// Motors stopped by this failsafe; arming again is possible once it has cleared.
    Killed(FailsafeReason),
}

/// Why an arm or disarm command was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// The estimator has not aligned yet.
    NotAligned,
    /// The estimator is diverged.
    EstimatorDiverged,
    /// A sensor is not delivering.
    SensorMissing(Sensor),
    /// A failsafe landing is under way.
    Landing,
    /// A normal disarm in flight (a forced one is the kill).
    Flying,
}

impl core::fmt::Display for Refusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Refusal::NotAligned => f.write_str("Arming refused: estimator not aligned"),
            Refusal::EstimatorDiverged => f.write_str("Arming refused: estimator diverged"),
            Refusal::SensorMissing(sensor) => write!(f, "Arming refused: no {} data", sensor.name()),
            Refusal::Landing => f.write_str("Refused: failsafe landing under way"),
            Refusal::Flying => f.write_str("Disarm refused: flying (force to kill)"),
        }
    }
}

/// A change of [`Mode`] the operator is told about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transition {
    /// Armed by command.
    Armed,
    /// Disarmed by command.
    Disarmed,
    /// A failsafe engaged.
    Failsafe(FailsafeReason),
    /// The landing in place touched down; the motors stopped.
    Landed,
}

impl core::fmt::Display for Transition {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Transition::Armed => f.write_str("Armed"),
            Transition::Disarmed => f.write_str("Disarmed"),
            Transition::Failsafe(reason) => match reason.action() {
                FailsafeAction::LandInPlace => write!(f, "Failsafe: {reason}: landing in place"),
                FailsafeAction::Kill => write!(f, "Failsafe: {reason}: motors killed"),
            },
            Transition::Landed => f.write_str("Landed: motors stopped"),
        }
    }
}

/// The arming state machine and its failsafes.
#[derive(Clone, Copy, Debug)]
pub struct Supervisor {
    config: FailsafeConfig,
    mode: Mode,
    /// When each of [`Sensor::ALL`] last delivered `[s]`.
    last_sample_s: [Option<f64>; 4],
    /// When the ground station last sent a HEARTBEAT, once it has `[s]`.
    ground_station_s: Option<f64>,
    /// The estimator's last health.
    health: EstimatorHealth,
    /// Since when the estimator has been diverged `[s]`.
    diverged_since_s: Option<f64>,
    /// Since when the vehicle has been pressing on the ground `[s]`.
    landed_since_s: Option<f64>,
    /// Whether the estimate puts it on the ground, slow.
    on_ground: bool,
}

impl Supervisor {
    /// Disarmed, with nothing seen yet.
    pub fn new(config: FailsafeConfig) -> Self {
        Supervisor {
            config,
            mode: Mode::Disarmed,
            last_sample_s: [None; 4],
            ground_station_s: None,
            health: EstimatorHealth::default(),
            diverged_since_s: None,
            landed_since_s: None,
            on_ground: false,
        }
    }

    /// Armed from the first step: a simulator's scenario starts with the
    /// vehicle in the air, flying, as PX4's simulation-in-hardware does.
    pub fn armed(config: FailsafeConfig) -> Self {
        Supervisor { mode: Mode::Armed, ..Supervisor::new(config) }
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Whether the motors may turn.
    pub fn motors_on(&self) -> bool {
        matches!(self.mode, Mode::Armed | Mode::Landing(_))
    }

    /// Notes a HEARTBEAT from the ground station at `now_s`.
    pub fn ground_station_heartbeat(&mut self, now_s: f64) {
        self.ground_station_s = Some(now_s);
    }

    /// Notes which sensors delivered a sample at `now_s`.
    pub fn sensors(&mut self, now_s: f64, inputs: &SensorInputs) {
        for (last, sensor) in self.last_sample_s.iter_mut().zip(Sensor::ALL) {
            if sensor.sampled(inputs) {
                *last = Some(now_s);
            }
        }
    }

    /// Whether each of [`Sensor::ALL`] delivered within its timeout at `now_s`.
    pub fn sensors_delivering(&self, now_s: f64) -> [bool; 4] {
        let mut delivering = [false; 4];
        for ((slot, sensor), last) in delivering.iter_mut().zip(Sensor::ALL).zip(self.last_sample_s) {
            *slot = last.is_some_and(|t| now_s - t <= self.timeout_s(sensor));
        }
        delivering
    }

    /// The timeout of `sensor` `[s]`.
    fn timeout_s(&self, sensor: Sensor) -> f64 {
        f64::from(match sensor {
            Sensor::Imu => self.config.imu_timeout_s,
            _ => self.config.aiding_timeout_s,
        })
    }

    /// The first sensor without a sample within its timeout at `now_s`.
    fn missing_sensor(&self, now_s: f64) -> Option<Sensor> {
        Sensor::ALL
            .into_iter()
            .zip(self.last_sample_s)
            .find(|&(sensor, last)| last.is_none_or(|t| now_s - t > self.timeout_s(sensor)))
            .map(|(sensor, _)| sensor)
    }

    /// The first sensor that delivered once and has stopped at `now_s`.
    fn lost_sensor(&self, now_s: f64) -> Option<Sensor> {
        Sensor::ALL
            .into_iter()
            .zip(self.last_sample_s)
            .find(|&(sensor, last)| last.is_some_and(|t| now_s - t > self.timeout_s(sensor)))
            .map(|(sensor, _)| sensor)
    }

    /// `MAV_CMD_COMPONENT_ARM_DISARM` at `now_s`: `arm` from its `param1`,
    /// `force` when its `param2` is [`FORCE_MAGIC`]. Arming is refused
    /// until the estimator is aligned and every sensor delivers; a disarm
    /// in flight is refused unless forced, and is then the kill.
    pub fn arm_disarm(&mut self, now_s: f64, arm: bool, force: bool) -> Result<Option<Transition>, Refusal> {
        match (arm, self.mode) {
            (true, Mode::Armed) | (false, Mode::Disarmed | Mode::Killed(_)) => Ok(None),
            (true, Mode::Landing(_)) => Err(Refusal::Landing),
            (true, Mode::Disarmed | Mode::Killed(_)) => {
                if !self.health.aligned {
                    return Err(Refusal::NotAligned);
                }
                if self.health.diverged {
                    return Err(Refusal::EstimatorDiverged);
                }
                if let Some(sensor) = self.missing_sensor(now_s) {
                    return Err(Refusal::SensorMissing(sensor));
                }
                self.mode = Mode::Armed;
                self.landed_since_s = None;
                Ok(Some(Transition::Armed))
            }
            (false, Mode::Armed | Mode::Landing(_)) if force => {
                self.mode = Mode::Killed(FailsafeReason::KillCommand);
                Ok(Some(Transition::Failsafe(FailsafeReason::KillCommand)))
            }
            (false, Mode::Armed | Mode::Landing(_)) if self.on_ground || self.landed_since_s.is_some() => {
                self.mode = Mode::Disarmed;
                Ok(Some(Transition::Disarmed))
            }
            (false, Mode::Armed | Mode::Landing(_)) => Err(Refusal::Flying),
        }
    }

    /// After the flight code's step at `now_s`, with its estimate and its
    /// demanded thrust over the vehicle's weight: engages a failsafe when
    /// something is lost, and stops the motors once a landing has touched
    /// down (the estimate through the ground, or pressing on it for a while).
    pub fn after_step(&mut self, now_s: f64, estimate: &StateEstimate, thrust_fraction: f32) -> Option<Transition> {
        self.health = estimate.health;
        self.diverged_since_s = match (estimate.health.diverged, self.diverged_since_s) {
            (true, None) => Some(now_s),
            (true, since) => since,
            (false, _) => None,
        };
        let c = &self.config;
        let height_m = estimate.position_world_m.z - c.ground_height_m;
        let slow = estimate.velocity_world_mps.norm() < c.landed_speed_mps;
        self.on_ground = slow && height_m < c.landed_height_m;
        let pressing = slow && thrust_fraction < c.landed_thrust_fraction;
        self.landed_since_s = match (pressing, self.landed_since_s) {
            (true, None) => Some(now_s),
            (true, since) => since,
            (false, _) => None,
        };
        match self.mode {
            Mode::Armed => {
                let reason = self.failsafe_reason(now_s)?;
                self.mode = match reason.action() {
                    FailsafeAction::LandInPlace => Mode::Landing(reason),
                    FailsafeAction::Kill => Mode::Killed(reason),
                };
                Some(Transition::Failsafe(reason))
            }
            Mode::Landing(_) => {
                // A landing cannot go on without an IMU or an estimate.
                if let Some(reason) = self.failsafe_reason(now_s).filter(|r| r.action() == FailsafeAction::Kill) {
                    self.mode = Mode::Killed(reason);
                    return Some(Transition::Failsafe(reason));
                }
                let touched = height_m <= -c.touchdown_below_ground_m;
                let pressed = self.landed_since_s.is_some_and(|t| now_s - t >= f64::from(c.landed_for_s));
                (touched || pressed).then(|| {
                    self.mode = Mode::Disarmed;
                    Transition::Landed
                })
            }
            Mode::Disarmed | Mode::Killed(_) => None,
        }
    }

    /// What calls for a failsafe at `now_s`, the kills first.
    fn failsafe_reason(&self, now_s: f64) -> Option<FailsafeReason> {
        let c = &self.config;
        let lost = self.lost_sensor(now_s);
        if lost == Some(Sensor::Imu) {
            return Some(FailsafeReason::SensorLost(Sensor::Imu));
        }
        if self.diverged_since_s.is_some_and(|t| now_s - t >= f64::from(c.divergence_timeout_s)) {
            return Some(FailsafeReason::EstimatorDiverged);
        }
        if self.ground_station_s.is_some_and(|t| now_s - t > f64::from(c.ground_station_timeout_s)) {
            return Some(FailsafeReason::GroundStationLost);
        }
        lost.map(FailsafeReason::SensorLost)
    }

    /// The landing in place from `estimate` at flight time `now_s`: a
    /// minimum-jerk descent straight down, the heading held, peaking at
    /// [`FailsafeConfig::land_speed_mps`], to
    /// [`FailsafeConfig::land_below_ground_m`] under the ground.
    pub fn land_in_place(&self, now_s: f64, estimate: &StateEstimate) -> Trajectory {
        let c = &self.config;
        let start = estimate.position_world_m;
        let target = Vec3::new(start.x, start.y, c.ground_height_m - c.land_below_ground_m);
        let drop_m = (start.z - target.z).max(0.0);
        Trajectory::HeadingRate {
            start_world_m: start,
            target_world_m: target,
            move_start_s: now_s as f32,
            move_duration_s: (MINIMUM_JERK_PEAK_RATIO * drop_m / c.land_speed_mps.max(0.1)).max(1.0),
            initial_yaw_rad: estimate.euler.yaw_rad,
            yaw_rate_radps: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_flight::measurements::{GpsMeasurement, ImuMeasurement};

    const DT: f64 = 0.01;

    fn all_sensors() -> SensorInputs {
        SensorInputs {
            imu: Some(ImuMeasurement::default()),
            gps: Some(GpsMeasurement::default()),
            magnetic_field_body_ut: Some(Vec3::new(20.0, 0.0, -43.0)),
            barometer_altitude_m: Some(0.0),
            sonar_range_m: None,
        }
    }

    fn estimate(height_m: f32, aligned: bool, diverged: bool) -> StateEstimate {
        let health = EstimatorHealth { aligned, diverged, ..EstimatorHealth::default() };
        StateEstimate { position_world_m: Vec3::new(3.0, -2.0, height_m), health, ..StateEstimate::default() }
    }

    /// Steps `supervisor` from `from_s` for `seconds` with `inputs` and
    /// `estimate`; returns the transitions with their times.
    fn fly(
        supervisor: &mut Supervisor,
        from_s: f64,
        seconds: f64,
        inputs: &SensorInputs,
        estimate: &StateEstimate,
    ) -> Vec<(f64, Transition)> {
        let steps = (seconds / DT).round() as u32;
        (0..steps)
            .filter_map(|i| {
                let now = from_s + f64::from(i) * DT;
                supervisor.sensors(now, inputs);
                // Hovering (thrust = weight) in the air; pressing down on the ground.
                let thrust_fraction = if estimate.position_world_m.z < 0.2 { 0.5 } else { 1.0 };
                supervisor.after_step(now, estimate, thrust_fraction).map(|t| (now, t))
            })
            .collect()
    }

    #[test]
    fn arming_is_refused_until_aligned_and_every_sensor_delivers() {
        let mut supervisor = Supervisor::new(FailsafeConfig::default());
        // Nothing seen: the estimator is not aligned.
        assert_eq!(supervisor.arm_disarm(0.0, true, false), Err(Refusal::NotAligned));
        // Aligned, but each sensor in turn silent.
        for silent in Sensor::ALL {
            let mut supervisor = Supervisor::new(FailsafeConfig::default());
            let mut inputs = all_sensors();
            match silent {
                Sensor::Imu => inputs.imu = None,
                Sensor::Gps => inputs.gps = None,
                Sensor::Magnetometer => inputs.magnetic_field_body_ut = None,
                Sensor::Barometer => inputs.barometer_altitude_m = None,
            }
            fly(&mut supervisor, 0.0, 1.0, &inputs, &estimate(0.0, true, false));
            assert_eq!(supervisor.arm_disarm(1.0, true, false), Err(Refusal::SensorMissing(silent)));
            assert_eq!(supervisor.mode(), Mode::Disarmed);
        }
        // Diverged.
        fly(&mut supervisor, 0.0, 1.0, &all_sensors(), &estimate(0.0, true, true));
        assert_eq!(supervisor.arm_disarm(1.0, true, false), Err(Refusal::EstimatorDiverged));
        // Healthy: armed, and arming again is accepted without a transition.
        fly(&mut supervisor, 1.0, 0.1, &all_sensors(), &estimate(0.0, true, false));
        assert_eq!(supervisor.arm_disarm(1.1, true, false), Ok(Some(Transition::Armed)));
        assert!(supervisor.motors_on());
        assert_eq!(supervisor.arm_disarm(1.1, true, false), Ok(None));
        // A sensor that delivered and then stopped for longer than its timeout refuses arming too.
        let mut later = Supervisor::new(FailsafeConfig::default());
        fly(&mut later, 0.0, 1.0, &all_sensors(), &estimate(0.0, true, false));
        let no_gps = SensorInputs { gps: None, ..all_sensors() };
        fly(&mut later, 1.0, 2.5, &no_gps, &estimate(0.0, true, false));
        assert_eq!(later.arm_disarm(3.5, true, false), Err(Refusal::SensorMissing(Sensor::Gps)));
    }

    #[test]
    fn disarm_in_flight_needs_force_and_is_then_the_kill() {
        let mut supervisor = Supervisor::armed(FailsafeConfig::default());
        let flying = estimate(10.0, true, false);
        fly(&mut supervisor, 0.0, 0.1, &all_sensors(), &flying);
        assert_eq!(supervisor.arm_disarm(0.1, false, false), Err(Refusal::Flying));
        assert_eq!(
            supervisor.arm_disarm(0.1, false, true),
            Ok(Some(Transition::Failsafe(FailsafeReason::KillCommand)))
        );
        assert!(!supervisor.motors_on());
        // On the ground for a moment, a normal disarm is accepted.
        let mut supervisor = Supervisor::armed(FailsafeConfig::default());
        fly(&mut supervisor, 0.0, 0.1, &all_sensors(), &estimate(0.05, true, false));
        assert_eq!(supervisor.arm_disarm(0.1, false, false), Ok(Some(Transition::Disarmed)));
    }

    /// Each failsafe: what is cut, when it engages, what it does.
    #[test]
    fn each_failsafe_engages_after_its_timeout() {
        let config = FailsafeConfig::default();
        struct Case {
            cut: fn(&mut SensorInputs),
            diverged: bool,
            ground_station: bool,
            reason: FailsafeReason,
            /// Seconds after the cut at which it must engage.
            after_s: f32,
        }
        let cases = [
            Case {
                cut: |_| {},
                diverged: false,
                ground_station: true,
                reason: FailsafeReason::GroundStationLost,
                after_s: config.ground_station_timeout_s,
            },
            Case {
                cut: |i| i.imu = None,
                diverged: false,
                ground_station: false,
                reason: FailsafeReason::SensorLost(Sensor::Imu),
                after_s: config.imu_timeout_s,
            },
            Case {
                cut: |i| i.gps = None,
                diverged: false,
                ground_station: false,
                reason: FailsafeReason::SensorLost(Sensor::Gps),
                after_s: config.aiding_timeout_s,
            },
            Case {
                cut: |i| i.magnetic_field_body_ut = None,
                diverged: false,
                ground_station: false,
                reason: FailsafeReason::SensorLost(Sensor::Magnetometer),
                after_s: config.aiding_timeout_s,
            },
            Case {
                cut: |i| i.barometer_altitude_m = None,
                diverged: false,
                ground_station: false,
                reason: FailsafeReason::SensorLost(Sensor::Barometer),
                after_s: config.aiding_timeout_s,
            },
            Case {
                cut: |_| {},
                diverged: true,
                ground_station: false,
                reason: FailsafeReason::EstimatorDiverged,
                after_s: config.divergence_timeout_s,
            },
        ];
        for case in cases {
            let mut supervisor = Supervisor::armed(config);
            let flying = estimate(10.0, true, false);
            // Ten healthy seconds, the ground station's HEARTBEAT each second when it is there.
            for second in 0..10 {
                if case.ground_station {
                    supervisor.ground_station_heartbeat(f64::from(second));
                }
                assert_eq!(fly(&mut supervisor, f64::from(second), 1.0, &all_sensors(), &flying), []);
            }
            let mut cut = all_sensors();
            (case.cut)(&mut cut);
            let after = estimate(10.0, true, case.diverged);
            let transitions = fly(&mut supervisor, 10.0, 15.0, &cut, &after);
            let (at_s, transition) = transitions[0];
            assert_eq!(transition, Transition::Failsafe(case.reason), "{:?}", case.reason);
            // The last sample (or HEARTBEAT) came at 9.99 s (9 s): engaged one step past the timeout.
            let last_s = if case.ground_station { 9.0 } else { 9.99 };
            let late_s = at_s - last_s - f64::from(case.after_s);
            assert!((0.0..=DT + 1e-9).contains(&late_s), "{:?}: engaged {late_s} s late", case.reason);
            match case.reason.action() {
                FailsafeAction::LandInPlace => assert_eq!(supervisor.mode(), Mode::Landing(case.reason)),
                FailsafeAction::Kill => assert_eq!(supervisor.mode(), Mode::Killed(case.reason)),
            }
            assert_eq!(supervisor.motors_on(), case.reason.action() == FailsafeAction::LandInPlace);
        }
    }

    #[test]
    fn no_ground_station_seen_is_no_ground_station_lost() {
        let mut supervisor = Supervisor::armed(FailsafeConfig::default());
        assert_eq!(fly(&mut supervisor, 0.0, 30.0, &all_sensors(), &estimate(10.0, true, false)), []);
    }

    #[test]
    fn a_landing_stops_the_motors_once_on_the_ground_and_an_imu_loss_kills_it() {
        let config = FailsafeConfig::default();
        let mut supervisor = Supervisor::armed(config);
        supervisor.ground_station_heartbeat(0.0);
        let transitions = fly(&mut supervisor, 0.0, 11.0, &all_sensors(), &estimate(10.0, true, false));
        assert_eq!(transitions.len(), 1);
        assert_eq!(supervisor.mode(), Mode::Landing(FailsafeReason::GroundStationLost));
        // Arming is refused while it lands; pressing on the ground for a second, the motors stop.
        assert_eq!(supervisor.arm_disarm(11.0, true, false), Err(Refusal::Landing));
        let transitions = fly(&mut supervisor, 11.0, 2.0, &all_sensors(), &estimate(0.1, true, false));
        assert_eq!(transitions, [(12.0, Transition::Landed)]);
        assert!(!supervisor.motors_on());
        // The estimate through the ground, the thrust still the weight's: touched down, the motors stop at once.
        let mut supervisor = Supervisor::armed(config);
        supervisor.ground_station_heartbeat(0.0);
        fly(&mut supervisor, 0.0, 11.0, &all_sensors(), &estimate(10.0, true, false));
        let through = estimate(-config.touchdown_below_ground_m, true, false);
        supervisor.sensors(11.0, &all_sensors());
        assert_eq!(supervisor.after_step(11.0, &through, 1.0), Some(Transition::Landed));
        assert!(!supervisor.motors_on());
        // A landing that loses its IMU is killed.
        let mut supervisor = Supervisor::armed(config);
        supervisor.ground_station_heartbeat(0.0);
        fly(&mut supervisor, 0.0, 11.0, &all_sensors(), &estimate(10.0, true, false));
        let no_imu = SensorInputs { imu: None, ..all_sensors() };
        let transitions = fly(&mut supervisor, 11.0, 1.0, &no_imu, &estimate(10.0, true, false));
        assert_eq!(transitions[0].1, Transition::Failsafe(FailsafeReason::SensorLost(Sensor::Imu)));
        assert!(!supervisor.motors_on());
    }

    #[test]
    fn the_landing_descends_below_where_it_is_at_the_land_speed() {
        let supervisor = Supervisor::armed(FailsafeConfig::default());
        let mut from = estimate(14.0, true, false);
        from.euler.yaw_rad = 0.5;
        let trajectory = supervisor.land_in_place(20.0, &from);
        let peak = (0..400)
            .map(|i| trajectory.reference_at(20.0 + i as f32 * 0.1))
            .inspect(|r| assert_eq!((r.position_world_m.x, r.position_world_m.y, r.yaw_rad), (3.0, -2.0, 0.5)))
            .map(|r| -r.velocity_world_mps.z)
            .fold(0.0, f32::max);
        assert!((peak - 0.7).abs() < 0.01, "peak descent {peak} m/s");
        assert_eq!(trajectory.reference_at(19.0).position_world_m.z, 14.0, "holds until the landing starts");
        assert_eq!(trajectory.reference_at(100.0).position_world_m.z, -1.0);
    }
}
