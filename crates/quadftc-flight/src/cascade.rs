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
//! area. With the relaxed-hover setting on, a loss that leaves no hover
//! keeping yaw is flown in relaxed hover (`relaxed_hover.rs`): the same
//! spin-up, then the controller of the equilibrium derived for the loss.

use crate::attitude_loop::{AttitudeGains, AttitudeLoop, RateSetpoint};
use crate::emergency::decision::{self, Ranking};
use crate::emergency::{
    Emergency, EmergencyConfig, EmergencyInputs, EmergencyOutput, LandingReport, Phase, RelaxedHoverRoom,
    RelaxedHoverStatus, Verdict,
};
use crate::estimator::{Estimator, EstimatorConfig, StateEstimate};
use crate::fdi::{FaultDetector, FdiConfig, FdiStatus};
use crate::math::{EulerAngles, Vec3};
use crate::measurements::SensorInputs;
use crate::mixer::{Mixer, MixerOutput, MixerSaturation, VirtualInputs, YawPriority};
use crate::position_loop::{AttitudeSetpoint, PositionGains, PositionLoop};
use crate::rate_loop::{
    PidRateGains, PidRateLoop, RateLoopInputs, RateLoopKind, RateLoopOutput, SlidingModeGains, SlidingModeRateLoop,
};
use crate::reduced_attitude::{self, ReducedAttitudeGains};
use crate::relaxed_hover::{self, RelaxedHoverConfig, RelaxedHoverController, Search};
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
    /// Relaxed hover beyond the yaw-keeping loss (off by default).
    pub relaxed_hover: RelaxedHoverConfig,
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
            relaxed_hover: RelaxedHoverConfig::default(),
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
    /// The relaxed-hover equilibrium being searched for the losses
    /// identified, a bounded number of balances per step.
    relaxed_search: Option<Search>,
    /// The controller of the last equilibrium found.
    relaxed_controller: Option<RelaxedHoverController>,
    /// What that equilibrium leaves for maneuvers, for the emergency logic.
    relaxed_room: Option<RelaxedHoverRoom>,
    /// Whether that controller flies (from the step the spin reached
    /// [`RELAXED_SPIN_FRACTION`] of its equilibrium's).
    relaxed_flying: bool,
    /// What the relaxed-hover search had found at the previous step, for
    /// the emergency logic.
    relaxed_status: RelaxedHoverStatus,
    /// The step's output from the touchdown on: landed, the vehicle rests
    /// (see [`Cascade::update_with_report`]).
    landed: Option<CascadeOutput>,
    /// Whether the detector's second rotor is compensated, decided by the
    /// height at which it was first reported; `None` while there is none.
    second_rotor_believed: Option<bool>,
    /// Whether the mixer left the identified rotor at its top speed at the
    /// previous step (the emergency logic's measure of the authority left).
    faulty_rotor_saturated: bool,
}

/// Share of the equilibrium's spin from which the relaxed-hover controller
/// takes over from the reduced-attitude law `[-]`.
const RELAXED_SPIN_FRACTION: f32 = 0.8;

impl Cascade {
    /// The flight code for a configuration, or why it cannot fly it.
    pub fn new(config: CascadeConfig) -> Result<Self, CascadeError> {
        if !config.vehicle.is_valid() {
            return Err(CascadeError::InvalidVehicle);
        }
        let mixer = Mixer::new(&config.vehicle).ok_or(CascadeError::RotorLayoutNotInvertible)?;
        Ok(Cascade::starting(config, mixer, Estimator::new(config.estimator)))
    }

    /// Starts a new flight on the estimate so far: the loops' integrators,
    /// the fault detector, the emergency logic, the relaxed hover and the
    /// flight time (at which the trajectory is read) are as
    /// [`Cascade::new`] leaves them; the estimator goes on, aligned. For
    /// arming on the ground after the flight code ran disarmed, so that
    /// the estimator could align: meanwhile the loops integrated, and the
    /// detector compared, commands that a vehicle with its motors stopped
    /// never answered.
    pub fn restart_flight(&mut self) {
        *self = Cascade::starting(self.config, self.mixer, self.estimator);
    }

    /// The flight code before its first step, with `estimator`.
    fn starting(config: CascadeConfig, mixer: Mixer, estimator: Estimator) -> Self {
        Cascade {
            estimator,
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
            relaxed_search: None,
            relaxed_controller: None,
            relaxed_room: None,
            relaxed_flying: false,
            relaxed_status: RelaxedHoverStatus::Off,
            landed: None,
            second_rotor_believed: None,
            faulty_rotor_saturated: false,
        }
    }

    /// One control period: this instant's sensor samples in, rotor speed
    /// commands (and everything computed on the way) out.
    pub fn update(&mut self, inputs: &SensorInputs, dt_s: f32) -> CascadeOutput {
        self.update_with_report(inputs, None, dt_s)
    }

    /// Replaces what the vehicle is asked to fly from the next step on: a
    /// failsafe's landing in place. The trajectory is read at the flight
    /// time (seconds since the first step), like the configured one.
    pub fn set_trajectory(&mut self, trajectory: Trajectory) {
        self.config.trajectory = trajectory;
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
    ///
    /// Once the emergency logic has detected the touchdown the vehicle
    /// rests: the motors stay stopped, and nothing integrates, commands
    /// or detects (a stopped rotor's residual is no fault). Only the
    /// estimator runs on; the reference, the demand (no thrust, no
    /// torque), the detector's report and the losses stay as at the
    /// touchdown. The emergency logic has no take-off after a landing,
    /// so the state lasts to the end of the flight.
    pub fn update_with_report(
        &mut self,
        inputs: &SensorInputs,
        report: Option<&LandingReport>,
        dt_s: f32,
    ) -> CascadeOutput {
        if let Some(landed) = self.landed {
            let estimate = self.estimator.update(inputs, dt_s);
            self.elapsed_s += f64::from(dt_s);
            return CascadeOutput { estimate, ..landed };
        }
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
            inputs.imu.map_or(f32::NAN, |imu| imu.specific_force_body_mps2.z),
            valid,
            dt_s,
        );
        let mut loss_estimate = self.detector.applied_losses();
        // A second rotor first reported below the height where the emergency
        // logic no longer believes one (the touchdown's jolt, a leaning
        // vehicle held level by the ground, looks like one) is not
        // compensated either: compensating it unbalances the vehicle on the
        // ground and lifts it off again.
        match fdi.second_rotor {
            Some(second) => {
                let believed = *self.second_rotor_believed.get_or_insert(
                    !config.emergency.enabled
                        || estimate.position_world_m.z > config.emergency.second_fault_min_altitude_m,
                );
                if !believed && (1..=4).contains(&second.rotor) {
                    loss_estimate[usize::from(second.rotor) - 1] = 0.0;
                }
            }
            None => self.second_rotor_believed = None,
        }

        // The relaxed hover counts the first identified rotor's loss, and a
        // second rotor's once the detector has confirmed it (a rotor it
        // names with the first is on probation until then), and the emergency
        // logic the count.
        let first_loss: [f32; 4] = core::array::from_fn(|i| {
            let named = |rotor: u8| usize::from(rotor) == i + 1;
            let first = fdi.identification.is_some_and(|identification| named(identification.rotor));
            let second = fdi.second_fault && fdi.second_rotor.is_some_and(|second| named(second.rotor));
            if first || second { loss_estimate[i] } else { 0.0 }
        });
        let rotors_lost = first_loss.iter().map(|&loss| u8::from(loss > 0.0)).sum();
        let nominal = config.trajectory.reference_at(time_s);
        let mut position_gains = config.position;
        let (mut reference, emergency) = if config.emergency.enabled {
            let emergency = self.emergency.update(
                &config.emergency,
                &EmergencyInputs {
                    time_s,
                    identification: fdi.identification,
                    second_fault: fdi.second_fault,
                    rotors_lost,
                    estimate_valid: valid,
                    position_world_m: estimate.position_world_m,
                    velocity_world_mps: estimate.velocity_world_mps,
                    euler: estimate.euler,
                    attitude: estimate.attitude,
                    trim_acceleration_world_mps2: self.position_loop.trim_acceleration_world_mps2(),
                    angular_velocity_body_radps: estimate.angular_velocity_body_radps,
                    nominal,
                    roll_pitch_saturated: self.roll_pitch_saturated,
                    thrust_fraction: self.previous_thrust_n / vehicle.weight_n(),
                    report,
                    relaxed_hover: self.relaxed_status,
                    faulty_rotor_saturated: self.faulty_rotor_saturated,
                    relaxed_room: self.relaxed_room.filter(|_| self.relaxed_status == RelaxedHoverStatus::Flyable),
                },
            );
            // The damaged vehicle's tilt limit bounds its maneuvers, not the
            // trim against a wind (`PositionGains::max_maneuver_tilt_rad`).
            if let Some(tilt_rad) = emergency.max_tilt_rad {
                position_gains.max_maneuver_tilt_rad = Some(tilt_rad.min(position_gains.max_tilt_rad));
            }
            (emergency.reference.unwrap_or(nominal), emergency)
        } else {
            (nominal, EmergencyOutput::default())
        };
        // Steering a safe crash with a loss the vehicle cannot trim in yaw
        // (the motors still turning): the heading is no longer a reference
        // but whatever the spin makes it, so the position loop's roll and
        // pitch are taken about the current heading, for telemetry.
        // Once the emergency logic has decided to land in relaxed hover it
        // is flown to the ground, even should the loss read lower later.
        let (relaxed_engaged, relaxed_status) = relaxed_hover_step(
            config,
            &self.mixer,
            &mut self.relaxed_search,
            &mut self.relaxed_controller,
            &first_loss,
            valid && !emergency.motors_cut,
            emergency.relaxed_hover,
        );
        self.relaxed_status = relaxed_status;
        // The room of a new equilibrium, derived once for the emergency logic.
        if let Some(controller) = &self.relaxed_controller
            && self.relaxed_room.is_none_or(|room| room.margin_n != controller.equilibrium().margin_n)
        {
            self.relaxed_room = Some(relaxed_room(vehicle, &self.mixer, controller.equilibrium()));
        }
        let yaw_given_up = (emergency.phase == Phase::SafeCrash
            && emergency.verdict == Verdict::LossBeyondLimit
            && !emergency.motors_cut)
            || relaxed_engaged;
        if yaw_given_up {
            reference.yaw_rad = estimate.euler.yaw_rad;
            reference.yaw_rate_radps = 0.0;
        }
        if valid && !self.engaged {
            self.attitude_loop.reset_to(estimate.euler);
            self.engaged = true;
        }

        let (attitude_setpoint, rate_setpoint, rate_output, demand, relaxed_command) = if self.engaged {
            position_gains.hold_integral_at_maneuver_tilt = relaxed_engaged;
            // After a fault the mixer gives up yaw torque first, and a
            // faulty rotor held at its top speed (leaning into a wind) lets
            // the heading drift: roll and pitch taken about the reference's
            // heading then lean the vehicle the wrong way (130° off, a 0.45
            // loss ran away at 4 m/s from 0.3 m up). The lean is taken about
            // the heading the vehicle has; the yaw command stays the
            // reference's. Before a fault nothing changes (the golden traces).
            position_gains.lean_heading_rad = emergency.reference.map(|_| estimate.euler.yaw_rad);
            let attitude_setpoint = self.position_loop.update(
                &position_gains,
                &reference,
                estimate.position_world_m,
                estimate.velocity_world_mps,
                vehicle,
                dt_s,
            );
            let rates = estimate.angular_velocity_body_radps;
            let lift = attitude_setpoint.acceleration_world_mps2 + Vec3::new(0.0, 0.0, vehicle.gravity_mps2);
            // The controller's rate law balances roll and pitch
            // gyroscopically (RH5), which needs the spin: until the vehicle
            // spins at 80 % of ε̄ the reduced-attitude law flies the spin-up.
            let relaxed_command = match (&mut self.relaxed_controller, relaxed_engaged) {
                (Some(controller), true) => {
                    let equilibrium = *controller.equilibrium();
                    let spin = rates.dot(&equilibrium.thrust_axis_body);
                    self.relaxed_flying |= spin * equilibrium.spin_rate_radps
                        >= RELAXED_SPIN_FRACTION * equilibrium.spin_rate_radps * equilibrium.spin_rate_radps;
                    self.relaxed_flying.then(|| {
                        controller.update(vehicle, &config.relaxed_hover.gains, lift, estimate.attitude, rates, dt_s)
                    })
                }
                _ => {
                    self.relaxed_flying = false;
                    None
                }
            };
            let rate_setpoint = if let Some(command) = &relaxed_command {
                RateSetpoint {
                    angular_velocity_body_radps: command.angular_velocity_cmd_body_radps,
                    angular_acceleration_body_radps2: Vec3::zeros(),
                    reference_euler: EulerAngles {
                        roll_rad: attitude_setpoint.roll_rad,
                        pitch_rad: attitude_setpoint.pitch_rad,
                        yaw_rad: reference.yaw_rad,
                    },
                }
            } else if yaw_given_up {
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
            let demand = match &relaxed_command {
                Some(command) => VirtualInputs { thrust_n: command.thrust_n, torque_body_nm: command.torque_body_nm },
                None => {
                    VirtualInputs { thrust_n: attitude_setpoint.thrust_n, torque_body_nm: rate_output.torque_body_nm }
                }
            };
            (attitude_setpoint, rate_setpoint, rate_output, demand, relaxed_command)
        } else {
            // Not aligned yet: hold hover thrust level, the safest thing a
            // vehicle that does not know its attitude can ask for.
            let demand = VirtualInputs { thrust_n: vehicle.weight_n(), torque_body_nm: Vec3::zeros() };
            (AttitudeSetpoint::default(), RateSetpoint::default(), RateLoopOutput::default(), demand, None)
        };

        let yaw_priority = if yaw_given_up { YawPriority::TradedForThrust } else { YawPriority::Kept };
        let mut mixer = self.mixer.mix_with(&demand, &loss_estimate, yaw_priority);
        if let Some(command) = &relaxed_command {
            // The relaxed-hover controller allocates the rotors itself (RH10).
            mixer = MixerOutput {
                rotor_speed_cmd_rpm: command.rotor_speed_cmd_rpm,
                achieved: demand,
                saturation: MixerSaturation {
                    rotor_at_limit: command.rotor_at_limit,
                    yaw: true,
                    ..MixerSaturation::default()
                },
            };
        }
        if emergency.motors_cut {
            // Landed, or the safe crash: the motors go to their minimum
            // speed (0 rpm unless the vehicle sets an idle floor).
            mixer.rotor_speed_cmd_rpm = [vehicle.rotor_speed_min_rpm; 4];
        }
        self.mixer_saturated = mixer.saturation.roll_pitch || mixer.saturation.thrust;
        self.roll_pitch_saturated = mixer.saturation.roll_pitch;
        self.previous_thrust_n = demand.thrust_n;
        let top_half = 0.5 * (vehicle.rotor_speed_min_rpm + vehicle.rotor_speed_max_rpm);
        self.faulty_rotor_saturated = fdi.identification.is_some_and(|identification| {
            let i = usize::from(identification.rotor).wrapping_sub(1);
            i < 4 && mixer.saturation.rotor_at_limit[i] && mixer.rotor_speed_cmd_rpm[i] > top_half
        });
        self.detector.command_sent(mixer.rotor_speed_cmd_rpm, demand.torque_body_nm);
        self.elapsed_s += f64::from(dt_s);

        let output = CascadeOutput {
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
        };
        if emergency.phase == Phase::Landed {
            let resting = VirtualInputs { thrust_n: 0.0, torque_body_nm: Vec3::zeros() };
            let landed = CascadeOutput {
                rate_setpoint: RateSetpoint::default(),
                rate_loop: RateLoopOutput::default(),
                demand: resting,
                mixer: MixerOutput { achieved: resting, ..output.mixer },
                ..output
            };
            self.landed = Some(landed);
            return landed;
        }
        output
    }
}

/// What the relaxed hover `equilibrium` leaves for maneuvers, beside the
/// healthy vehicle's room at hover (eq. 8's split of the weight).
fn relaxed_room(vehicle: &VehicleModel, mixer: &Mixer, equilibrium: &relaxed_hover::RelaxedHover) -> RelaxedHoverRoom {
    let b = vehicle.thrust_coefficient;
    let (low_n, high_n) = (
        b * vehicle.rotor_speed_min_rpm * vehicle.rotor_speed_min_rpm,
        b * vehicle.rotor_speed_max_rpm * vehicle.rotor_speed_max_rpm,
    );
    let hover_margin_n = (0..4).fold(f32::INFINITY, |room, i| {
        let thrust_n = b * mixer.actuation().inverse[i][0] * vehicle.weight_n();
        room.min(thrust_n - low_n).min(high_n - thrust_n)
    });
    RelaxedHoverRoom {
        margin_n: equilibrium.margin_n,
        hover_margin_n,
        free_rotors: equilibrium.free.iter().filter(|&&free| free).count() as u8,
        total_thrust_n: equilibrium.total_thrust_n,
        weight_n: vehicle.weight_n(),
    }
}

/// The relaxed-hover part of a step: engaged when the losses leave no
/// hover that keeps yaw or the emergency logic decided to land in it
/// (`decided`), with the setting on and the estimate valid; the
/// equilibrium search for the losses advanced by its budget while engaged,
/// restarted when the losses move by more than 0.005; the controller of
/// the last equilibrium found flies once there is one. Returns whether
/// relaxed hover is engaged, and what the search has found.
fn relaxed_hover_step(
    config: &CascadeConfig,
    mixer: &Mixer,
    search_slot: &mut Option<Search>,
    controller_slot: &mut Option<RelaxedHoverController>,
    losses: &[f32; 4],
    flying: bool,
    decided: bool,
) -> (bool, RelaxedHoverStatus) {
    if !(config.relaxed_hover.enabled && flying) {
        return (false, RelaxedHoverStatus::Off);
    }
    if !decided && relaxed_hover::yaw_can_be_kept(&config.vehicle, mixer.actuation(), losses) {
        return (false, RelaxedHoverStatus::NotNeeded);
    }
    let stale = search_slot.is_none_or(|search| (0..4).any(|i| libm::fabsf(search.losses()[i] - losses[i]) > 0.005));
    if stale {
        *search_slot = Some(Search::new(&config.vehicle, losses));
    }
    let mut status = RelaxedHoverStatus::Searching;
    if let Some(search) = search_slot {
        if search.outcome().is_none()
            && search.advance(config.relaxed_hover.gains.evaluations_per_step).is_some()
            && let Some(controller) = search.controller()
        {
            *controller_slot = Some(controller);
        }
        status = match search.outcome() {
            None => RelaxedHoverStatus::Searching,
            Some(Ok(_)) if controller_slot.is_some() => RelaxedHoverStatus::Flyable,
            Some(_) => RelaxedHoverStatus::Infeasible,
        };
    }
    (true, status)
}
