//! The whole flight code in one step: estimator, fault detection, position
//! loop, attitude loop, rate loop and mixer, in the order of Fig. 3. This is
//! the only scheduling there is; each stage is a step function of its own
//! module, and this one only wires them. With the emergency logic enabled
//! (section 2), its reference replaces the scenario's once a fault is
//! identified, and it may stop the motors; disabled (the default), the
//! step is exactly what it was without it. In a safe crash for a loss
//! beyond the survivable limit the vehicle gives up yaw: the mixer trades
//! yaw torque for thrust and the reduced-attitude law steers the thrust
//! direction alone, so the spinning vehicle can still reach the emptiest
//! area.

use crate::attitude_loop::{AttitudeGains, AttitudeLoop, RateSetpoint};
use crate::emergency::decision::{self, Ranking};
use crate::emergency::{Emergency, EmergencyConfig, EmergencyInputs, EmergencyOutput, LandingReport, Phase, Verdict};
use crate::estimator::{Estimator, EstimatorConfig, StateEstimate};
use crate::fdi::{FaultDetector, FdiConfig, FdiStatus};
use crate::math::{EulerAngles, Vec3};
use crate::measurements::SensorInputs;
use crate::mixer::{Mixer, MixerOutput, VirtualInputs, YawPriority};
use crate::position_loop::{AttitudeSetpoint, PositionGains, PositionLoop};
use crate::rate_loop::{
    PidRateGains, PidRateLoop, RateLoopInputs, RateLoopKind, RateLoopOutput, SlidingModeGains, SlidingModeRateLoop,
};
use crate::reduced_attitude::{self, ReducedAttitudeGains};
use crate::trajectory::{Reference, Trajectory};
use crate::vehicle::VehicleModel;

/// Everything the flight code is configured with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CascadeConfig {
    /// The airframe.
    pub vehicle: VehicleModel,
    /// What to fly.
    pub trajectory: Trajectory,
    /// Which rate controller flies.
    pub rate_loop: RateLoopKind,
    /// Gains of the sliding-mode rate loop.
    pub sliding_mode: SlidingModeGains,
    /// Gains of the PID rate loop.
    pub pid: PidRateGains,
    /// Gains of the attitude loop.
    pub attitude: AttitudeGains,
    /// Gains of the thrust-direction loop flown once yaw is given up.
    pub reduced_attitude: ReducedAttitudeGains,
    /// Gains of the position loop.
    pub position: PositionGains,
    /// The fault detector.
    pub fdi: FdiConfig,
    /// The estimator.
    pub estimator: EstimatorConfig,
    /// The emergency landing logic (off by default).
    pub emergency: EmergencyConfig,
}

impl CascadeConfig {
    /// The default gains for a vehicle and a trajectory.
    pub fn new(vehicle: VehicleModel, trajectory: Trajectory) -> Self {
        CascadeConfig {
            vehicle,
            trajectory,
            rate_loop: RateLoopKind::default(),
            sliding_mode: SlidingModeGains::default(),
            pid: PidRateGains::default(),
            attitude: AttitudeGains::default(),
            reduced_attitude: ReducedAttitudeGains::default(),
            position: PositionGains::default(),
            fdi: FdiConfig::default(),
            estimator: EstimatorConfig::default(),
            emergency: EmergencyConfig::default(),
        }
    }
}

/// Why the flight code refuses a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CascadeError {
    /// A mass, inertia or coefficient is not a positive finite number, or
    /// the rotor speed range is empty.
    InvalidVehicle,
    /// The rotor table cannot produce thrust, roll, pitch and yaw torque
    /// independently, so eq. (8) has no inverse.
    RotorLayoutNotInvertible,
}

impl core::fmt::Display for CascadeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            CascadeError::InvalidVehicle => "the vehicle's figures are not all positive and finite",
            CascadeError::RotorLayoutNotInvertible => "the rotor layout cannot produce all four control inputs",
        })
    }
}

/// Everything one step computed, for the motors and for telemetry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CascadeOutput {
    /// Rotor speed commands for the motors `[rpm]`.
    pub rotor_speed_cmd_rpm: [f32; 4],
    /// The estimator's output.
    pub estimate: StateEstimate,
    /// The trajectory's reference at this instant.
    pub reference: Reference,
    /// The position loop's output.
    pub attitude_setpoint: AttitudeSetpoint,
    /// The attitude loop's output.
    pub rate_setpoint: RateSetpoint,
    /// The rate loop's output.
    pub rate_loop: RateLoopOutput,
    /// The inputs demanded of the mixer, u_z and the torques.
    pub demand: VirtualInputs,
    /// The mixer's output.
    pub mixer: MixerOutput,
    /// The detector's report.
    pub fdi: FdiStatus,
    /// The losses the mixer compensated this step.
    pub loss_estimate: [f32; 4],
    /// The motor model's rotor speeds `[rpm]`.
    pub rotor_speed_model_rpm: [f32; 4],
    /// The emergency logic's decision (its default while it is disabled).
    pub emergency: EmergencyOutput,
}

/// The flight code's state.
#[derive(Clone, Copy, Debug)]
pub struct Cascade {
    config: CascadeConfig,
    mixer: Mixer,
    estimator: Estimator,
    detector: FaultDetector,
    position_loop: PositionLoop,
    attitude_loop: AttitudeLoop,
    sliding_mode: SlidingModeRateLoop,
    pid: PidRateLoop,
    emergency: Emergency,
    /// Flight time, counted in f64 so a ten-minute flight keeps
    /// microsecond resolution `[s]`.
    elapsed_s: f64,
    /// False until the estimator has aligned and the loops were started
    /// from its attitude.
    engaged: bool,
    /// Whether the mixer saturated at the previous step (integrators freeze).
    mixer_saturated: bool,
    /// Whether it scaled roll and pitch at the previous step (the
    /// emergency logic's control monitor).
    roll_pitch_saturated: bool,
    /// The thrust demanded at the previous step (the emergency logic's
    /// land detector) `[N]`.
    previous_thrust_n: f32,
}

impl Cascade {
    /// The flight code for a configuration, or why it cannot fly it.
    pub fn new(config: CascadeConfig) -> Result<Self, CascadeError> {
        if !config.vehicle.is_valid() {
            return Err(CascadeError::InvalidVehicle);
        }
        let mixer = Mixer::new(&config.vehicle).ok_or(CascadeError::RotorLayoutNotInvertible)?;
        Ok(Cascade {
            estimator: Estimator::new(config.estimator),
            config,
            mixer,
            detector: FaultDetector::default(),
            position_loop: PositionLoop::default(),
            attitude_loop: AttitudeLoop::default(),
            sliding_mode: SlidingModeRateLoop::default(),
            pid: PidRateLoop::default(),
            emergency: Emergency::default(),
            elapsed_s: 0.0,
            engaged: false,
            mixer_saturated: false,
            roll_pitch_saturated: false,
            previous_thrust_n: 0.0,
        })
    }

    /// One control period: this instant's sensor samples in, rotor speed
    /// commands (and everything computed on the way) out.
    pub fn update(&mut self, inputs: &SensorInputs, dt_s: f32) -> CascadeOutput {
        self.update_with_report(inputs, None, dt_s)
    }

    /// How the decision maker ranks `report`'s candidates now, seen from
    /// `position_world_m`: the weighted sums it would choose a site by, with
    /// the limits of the loss identified so far. For display; the step
    /// ranks the reports it uses itself.
    pub fn rank_sites(&self, report: &LandingReport, position_world_m: Vec3) -> Ranking {
        let context = self.emergency.ranking_context(&self.config.emergency, position_world_m);
        decision::rank(report.candidates(), &context, position_world_m.z)
    }

    /// [`Cascade::update`] with the companion computer's report, when one
    /// arrived since the previous step (section 2's link from the
    /// Raspberry Pi to the autopilot).
    pub fn update_with_report(
        &mut self,
        inputs: &SensorInputs,
        report: Option<&LandingReport>,
        dt_s: f32,
    ) -> CascadeOutput {
        let config = &self.config;
        let vehicle = &config.vehicle;
        let estimate = self.estimator.update(inputs, dt_s);
        let valid = estimate.health.aligned && !estimate.health.diverged;
        let time_s = self.elapsed_s as f32;

        let fdi = self.detector.update(
            &config.fdi,
            vehicle,
            self.mixer.actuation(),
            estimate.angular_velocity_body_radps,
            valid,
            dt_s,
        );
        let loss_estimate = self.detector.applied_losses();

        let nominal = config.trajectory.reference_at(time_s);
        let mut position_gains = config.position;
        let (mut reference, emergency) = if config.emergency.enabled {
            let emergency = self.emergency.update(
                &config.emergency,
                &EmergencyInputs {
                    time_s,
                    identification: fdi.identification,
                    second_fault: fdi.second_fault,
                    estimate_valid: valid,
                    position_world_m: estimate.position_world_m,
                    velocity_world_mps: estimate.velocity_world_mps,
                    euler: estimate.euler,
                    angular_velocity_body_radps: estimate.angular_velocity_body_radps,
                    nominal,
                    roll_pitch_saturated: self.roll_pitch_saturated,
                    thrust_fraction: self.previous_thrust_n / vehicle.weight_n(),
                    report,
                },
            );
            if let Some(tilt_rad) = emergency.max_tilt_rad {
                position_gains.max_tilt_rad = position_gains.max_tilt_rad.min(tilt_rad);
            }
            (emergency.reference.unwrap_or(nominal), emergency)
        } else {
            (nominal, EmergencyOutput::default())
        };
        // Steering a safe crash with a loss the vehicle cannot trim in yaw
        // (the motors still turning): the heading is no longer a reference
        // but whatever the spin makes it, so the position loop's roll and
        // pitch are taken about the current heading, for telemetry.
        let yaw_given_up = emergency.phase == Phase::SafeCrash
            && emergency.verdict == Verdict::LossBeyondLimit
            && !emergency.motors_cut;
        if yaw_given_up {
            reference.yaw_rad = estimate.euler.yaw_rad;
            reference.yaw_rate_radps = 0.0;
        }
        if valid && !self.engaged {
            self.attitude_loop.reset_to(estimate.euler);
            self.engaged = true;
        }

        let (attitude_setpoint, rate_setpoint, rate_output, demand) = if self.engaged {
            let attitude_setpoint = self.position_loop.update(
                &position_gains,
                &reference,
                estimate.position_world_m,
                estimate.velocity_world_mps,
                vehicle,
                dt_s,
            );
            let rates = estimate.angular_velocity_body_radps;
            let rate_setpoint = if yaw_given_up {
                // The thrust direction of eq. (22), a + g·ẑ, is all that is
                // asked of the attitude.
                let lift = attitude_setpoint.acceleration_world_mps2 + Vec3::new(0.0, 0.0, vehicle.gravity_mps2);
                RateSetpoint {
                    reference_euler: EulerAngles {
                        roll_rad: attitude_setpoint.roll_rad,
                        pitch_rad: attitude_setpoint.pitch_rad,
                        yaw_rad: reference.yaw_rad,
                    },
                    ..reduced_attitude::rate_setpoint(&config.reduced_attitude, lift, estimate.attitude, rates)
                }
            } else {
                self.attitude_loop.update(&config.attitude, &attitude_setpoint, estimate.euler, rates, dt_s)
            };
            let inputs = RateLoopInputs {
                setpoint: rate_setpoint,
                angular_velocity_body_radps: rates,
                inertia_kgm2: vehicle.inertia_kgm2,
                allow_integration: !self.mixer_saturated,
            };
            let rate_output = match config.rate_loop {
                RateLoopKind::SlidingMode => self.sliding_mode.update(&config.sliding_mode, &inputs, dt_s),
                RateLoopKind::Pid => self.pid.update(&config.pid, &inputs, dt_s),
            };
            let demand =
                VirtualInputs { thrust_n: attitude_setpoint.thrust_n, torque_body_nm: rate_output.torque_body_nm };
            (attitude_setpoint, rate_setpoint, rate_output, demand)
        } else {
            // Not aligned yet: hold hover thrust level, the safest thing a
            // vehicle that does not know its attitude can ask for.
            let demand = VirtualInputs { thrust_n: vehicle.weight_n(), torque_body_nm: Vec3::ZERO };
            (AttitudeSetpoint::default(), RateSetpoint::default(), RateLoopOutput::default(), demand)
        };

        let yaw_priority = if yaw_given_up { YawPriority::TradedForThrust } else { YawPriority::Kept };
        let mut mixer = self.mixer.mix_with(&demand, &loss_estimate, yaw_priority);
        if emergency.motors_cut {
            // Landed, or the safe crash: the motors go to their minimum
            // speed (0 rpm unless the vehicle sets an idle floor).
            mixer.rotor_speed_cmd_rpm = [vehicle.rotor_speed_min_rpm; 4];
        }
        self.mixer_saturated = mixer.saturation.roll_pitch || mixer.saturation.thrust;
        self.roll_pitch_saturated = mixer.saturation.roll_pitch;
        self.previous_thrust_n = demand.thrust_n;
        self.detector.command_sent(mixer.rotor_speed_cmd_rpm, demand.torque_body_nm);
        self.elapsed_s += f64::from(dt_s);

        CascadeOutput {
            rotor_speed_cmd_rpm: mixer.rotor_speed_cmd_rpm,
            estimate,
            reference,
            attitude_setpoint,
            rate_setpoint,
            rate_loop: rate_output,
            demand,
            mixer,
            fdi,
            loss_estimate,
            rotor_speed_model_rpm: self.detector.rotor_speed_model_rpm(),
            emergency,
        }
    }
}
