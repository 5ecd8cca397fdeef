//! The autopilot: the flight code behind its arming, failsafes, parameters
//! and ground-station protocol, whatever brings its sensors: the board's
//! drivers (`src/bin/pixhawk4.rs`) or the simulator's bursts in lockstep
//! ([`crate::hil`]). Arm and disarm commands and the ground station's
//! HEARTBEATs go to the [`Supervisor`], whose failsafes land in place or
//! stop the motors; the parameter protocol reads and, disarmed, sets
//! [`Params`]. Plain logic over parsed messages and frames to send, on a
//! clock the caller gives (the flight time, at which the flight code also
//! reads its trajectory), so that the host tests it.

use core::fmt::Write;

use quadftc_flight::emergency::LandingReport;
use quadftc_flight::estimator::StateEstimate;
use quadftc_flight::measurements::SensorInputs;
use quadftc_flight::trajectory::Trajectory;
use quadftc_flight::{Cascade, CascadeConfig, CascadeError, CascadeOutput};
use quadftc_hil::MavMessage;
use quadftc_hil::mavlink::dialects::common::{
    COMMAND_LONG_DATA, MavCmd, MavResult, MavSeverity, MavType, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
};
use quadftc_hil::wire::Framer;

use crate::link::{AUTOPILOT_COMPONENT_ID, TelemetryLink, TextBuffer, VehicleStatus, command_ack};
use crate::params::{PARAM_COUNT, PARAMS, ParamError, Params};
use crate::supervisor::{FORCE_MAGIC, FailsafeAction, Supervisor, Transition};

/// One control period flown: the flight code's output (its rotor commands
/// zeroed while the motors are stopped) and the supervisor's transition.
#[derive(Clone, Copy, Debug)]
pub struct Flown {
    /// The flight code's output.
    pub out: CascadeOutput,
    /// The change of mode this period, if any.
    pub transition: Option<Transition>,
    /// The period's time `[s]`.
    pub time_s: f64,
}

/// The flight code with its supervisor, parameters and link.
#[derive(Clone, Debug)]
pub struct Autopilot {
    cascade: Cascade,
    /// What the flight code was built from, with the parameters applied.
    config: CascadeConfig,
    params: Params,
    /// Parameters set since the caller last saved them.
    unsaved: Option<Params>,
    system_id: u8,
    /// Frames answers to commands and the parameter protocol.
    framer: Framer,
    telemetry: TelemetryLink,
    supervisor: Supervisor,
    /// The vehicle's weight, to which the supervisor compares the thrust `[N]`.
    weight_n: f32,
    /// The time of the last period flown, the supervisor's clock for commands `[s]`.
    now_s: f64,
    /// Control periods flown.
    steps: u64,
    /// The estimate of the last period flown, where an arm holds the vehicle.
    estimate: StateEstimate,
    /// The time of the first period the flight code (as last built) flew:
    /// it reads its trajectory at the time since then `[s]`.
    flight_start_s: Option<f64>,
}

impl Autopilot {
    /// The flight code of `config` at a control period of `control_period_s`,
    /// as MAVLink system `system_id`, watched by `supervisor` (disarmed on a
    /// board, armed in a simulator's scenario, which starts in flight).
    pub fn new(
        config: CascadeConfig,
        control_period_s: f32,
        system_id: u8,
        supervisor: Supervisor,
    ) -> Result<Self, CascadeError> {
        let control_rate_hz = libm::roundf(1.0 / control_period_s) as u32;
        Ok(Autopilot {
            weight_n: config.vehicle.weight_n(),
            cascade: Cascade::new(config)?,
            params: Params::of(&config),
            config,
            unsaved: None,
            system_id,
            framer: Framer::new(system_id, AUTOPILOT_COMPONENT_ID),
            telemetry: TelemetryLink::new(system_id, control_rate_hz),
            supervisor,
            now_s: 0.0,
            steps: 0,
            estimate: StateEstimate::default(),
            flight_start_s: None,
        })
    }

    /// Takes a message from a ground station and hands `send` the frames
    /// of its answer: a command's COMMAND_ACK, and a STATUSTEXT saying why
    /// when it is refused or changes the mode; PARAM_VALUEs. Returns false
    /// for a message that is not the ground station's (a simulator's
    /// burst, or one for another system), which the caller may take.
    pub fn receive(&mut self, message: &MavMessage, mut send: impl FnMut(&[u8])) -> bool {
        match message {
            MavMessage::HEARTBEAT(heartbeat) if heartbeat.mavtype == MavType::MAV_TYPE_GCS => {
                self.supervisor.ground_station_heartbeat(self.now_s);
            }
            MavMessage::COMMAND_LONG(command) => self.command(command, &mut send),
            MavMessage::PARAM_REQUEST_LIST(request) if self.for_us(request.target_system) => {
                for index in 0..PARAM_COUNT {
                    self.param_value(index, &mut send);
                }
            }
            MavMessage::PARAM_REQUEST_READ(request) if self.for_us(request.target_system) => {
                if let Some(index) = requested_index(request) {
                    self.param_value(index, &mut send);
                }
            }
            MavMessage::PARAM_SET(set) if self.for_us(set.target_system) => self.param_set(set, &mut send),
            _ => return false,
        }
        true
    }

    /// One control period at `time_s` on `inputs` (and the companion's
    /// report, when one arrived): the supervisor notes which sensors
    /// delivered, the flight code steps, the supervisor engages a failsafe
    /// when something is lost (a landing in place replaces the
    /// trajectory, timed on the flight code's own clock, which restarts
    /// when a parameter set rebuilds it), the rotor commands are zeroed
    /// while the motors are stopped, and a flight that ends (landed,
    /// killed) leaves the flight code built afresh for the next.
    pub fn fly(&mut self, time_s: f64, inputs: &SensorInputs, report: Option<&LandingReport>, dt_s: f32) -> Flown {
        self.flight_start_s.get_or_insert(time_s);
        let supervisor = &mut self.supervisor;
        supervisor.sensors(time_s, inputs);
        let mut out = self.cascade.update_with_report(inputs, report, dt_s);
        let transition = supervisor.after_step(time_s, &out.estimate, out.demand.thrust_n / self.weight_n);
        if !supervisor.motors_on() {
            out.rotor_speed_cmd_rpm = [0.0; 4];
        }
        self.now_s = time_s;
        self.steps += 1;
        self.estimate = out.estimate;
        if let Some(transition) = transition {
            self.flight_code_after(transition);
        }
        Flown { out, transition, time_s }
    }

    /// What a change of mode does to the flight code. A landing in place
    /// replaces the trajectory (at the flight code's own time). Each
    /// flight starts clean: an arm restarts the loops, the detector and
    /// the flight time on the aligned estimate (disarmed on the ground
    /// they ran against motors that did not turn: their integrators wound
    /// up and the detector blamed rotors) and holds the vehicle where it
    /// is, its heading kept; when the motors stop
    /// (disarmed, landed or killed) the flight code is built again, its
    /// estimator too, which aligns afresh before an arm is accepted.
    fn flight_code_after(&mut self, transition: Transition) {
        let estimate = self.estimate;
        match transition {
            Transition::Failsafe(reason) if reason.action() == FailsafeAction::LandInPlace => {
                let flight_time_s = self.now_s - self.flight_start_s.unwrap_or(self.now_s);
                self.cascade.set_trajectory(self.supervisor.land_in_place(flight_time_s, &estimate));
            }
            Transition::Armed => {
                self.cascade.restart_flight();
                self.flight_start_s = None;
                self.cascade.set_trajectory(Trajectory::Hover {
                    position_world_m: estimate.position_world_m,
                    yaw_rad: estimate.euler.yaw_rad,
                });
            }
            Transition::Disarmed | Transition::Landed | Transition::Failsafe(_) => {
                // The configuration built the flight code before, so it builds it again.
                if let Ok(cascade) = Cascade::new(self.config) {
                    self.cascade = cascade;
                }
                self.flight_start_s = None;
            }
        }
    }

    /// After a period's answer (on a board, after the motors were
    /// written): the STATUSTEXT of its transition, then its telemetry.
    pub fn report(&mut self, flown: &Flown, mut send: impl FnMut(&[u8])) {
        if let Some(transition) = flown.transition {
            self.status_text(&transition, &mut send);
        }
        let step = self.steps.saturating_sub(1) as u32;
        let status = VehicleStatus {
            mode: self.supervisor.mode(),
            sensors_delivering: self.supervisor.sensors_delivering(flown.time_s),
        };
        self.telemetry.after_step_with_status(step, &flown.out, &status, send);
    }

    /// Whether the motors may turn.
    pub fn motors_on(&self) -> bool {
        self.supervisor.motors_on()
    }

    /// Whether a message for `target_system` is for this one (0 is every system).
    fn for_us(&self, target_system: u8) -> bool {
        target_system == self.system_id || target_system == 0
    }

    /// Sends PARAM_VALUE of parameter `index`.
    fn param_value(&mut self, index: usize, send: &mut impl FnMut(&[u8])) {
        if let Some(message) = self.params.value_message(index) {
            self.send(&message, send);
        }
    }

    /// Frames `message` and hands the frame to `send`; every message the
    /// firmware sends is one of quadftc-hil's `USED_MESSAGES`.
    pub fn send(&mut self, message: &MavMessage, send: &mut impl FnMut(&[u8])) {
        if let Some(raw) = self.framer.frame(message) {
            send(raw.raw_bytes());
        }
    }

    /// PARAM_SET: only with the motors stopped, since the flight code is
    /// built again from the new values (its estimator re-aligns within a
    /// few periods), or before the first period, when it has flown nothing
    /// (a simulator's scenario starts armed, in flight, and its host sets
    /// the scenario's values first). Answered, as the protocol asks, with
    /// PARAM_VALUE: the new value, or the unchanged one and a STATUSTEXT
    /// saying why.
    fn param_set(&mut self, set: &PARAM_SET_DATA, send: &mut impl FnMut(&[u8])) {
        let name = set.param_id.to_str().unwrap_or("");
        let index = Params::index_of(name);
        if self.supervisor.motors_on() && self.steps > 0 {
            self.status_text(&format_args!("{name}: not set while armed"), send);
        } else {
            let mut params = self.params;
            let mut config = self.config;
            let set = params.set(name, set.param_value);
            params.apply(&mut config);
            match (set, Cascade::new(config)) {
                (Ok(_), Ok(cascade)) => {
                    (self.params, self.config, self.cascade) = (params, config, cascade);
                    self.unsaved = Some(params);
                    self.flight_start_s = None;
                }
                (Err(ParamError::Unknown), _) => self.status_text(&format_args!("{name}: no such parameter"), send),
                (Err(ParamError::OutOfRange), _) => {
                    let spec = index.map(|i| PARAMS[i]).unwrap_or(PARAMS[0]);
                    self.status_text(&format_args!("{name}: outside {} to {}", spec.min, spec.max), send);
                }
                // The parameters change no part of the vehicle that Cascade::new checks.
                (Ok(_), Err(_)) => self.status_text(&format_args!("{name}: the flight code refused it"), send),
            }
        }
        if let Some(index) = index {
            self.param_value(index, send);
        }
    }

    /// The parameters set since the last call, for the caller to save (the
    /// board binary writes them to flash through a
    /// [`crate::params::ParamStore`]).
    pub fn take_unsaved_params(&mut self) -> Option<Params> {
        self.unsaved.take()
    }

    /// Answers a COMMAND_LONG addressed to this system (or to all). An
    /// accepted arm starts a new flight holding the vehicle where it is: a
    /// trajectory flown before (a failsafe's landing, or the configured
    /// one, which began at the flight code's start) is not resumed.
    fn command(&mut self, command: &COMMAND_LONG_DATA, send: &mut impl FnMut(&[u8])) {
        if !self.for_us(command.target_system) {
            return;
        }
        let result = match command.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let (arm, force) = (command.param1 == 1.0, command.param2 == FORCE_MAGIC);
                match self.supervisor.arm_disarm(self.now_s, arm, force) {
                    Ok(transition) => {
                        if let Some(transition) = transition {
                            self.flight_code_after(transition);
                            self.status_text(&transition, send);
                        }
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    Err(refusal) => {
                        self.status_text(&refusal, send);
                        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                    }
                }
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        let ack = command_ack(command.command, result);
        self.send(&ack, send);
    }

    /// A STATUSTEXT of `text`, as critical as the operator must see it.
    fn status_text(&mut self, text: &impl core::fmt::Display, send: &mut impl FnMut(&[u8])) {
        let mut buffer = TextBuffer::new();
        // A TextBuffer never fails; it cuts the text at 50 bytes.
        let _ = write!(buffer, "{text}");
        let message = buffer.status_text(MavSeverity::MAV_SEVERITY_CRITICAL);
        self.send(&message, send);
    }

    /// The parameters the flight code flies with.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Control periods flown.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The arming and failsafe state machine.
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }
}

/// The index PARAM_REQUEST_READ asks for: by index, or by name when the index is -1.
fn requested_index(request: &PARAM_REQUEST_READ_DATA) -> Option<usize> {
    match usize::try_from(request.param_index) {
        Ok(index) => (index < PARAM_COUNT).then_some(index),
        Err(_) => Params::index_of(request.param_id.to_str().ok()?),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_flight::math::Vec3;
    use quadftc_flight::measurements::{GpsMeasurement, ImuMeasurement};
    use quadftc_flight::vehicle::S500;
    use quadftc_hil::wire::messages_in;

    use crate::supervisor::{FailsafeConfig, FailsafeReason, Mode};

    const DT_S: f32 = 0.01;

    /// Every sensor the estimator fuses, at rest on the ground at the origin.
    fn at_rest() -> SensorInputs {
        SensorInputs {
            imu: Some(ImuMeasurement {
                angular_velocity_body_radps: Vec3::zeros(),
                specific_force_body_mps2: Vec3::new(0.0, 0.0, 9.81),
            }),
            gps: Some(GpsMeasurement::default()),
            magnetic_field_body_ut: Some(Vec3::new(0.0, 20.0, -43.0)),
            barometer_altitude_m: Some(0.0),
            sonar_range_m: None,
        }
    }

    /// A board's autopilot: disarmed at start.
    fn board() -> Autopilot {
        let config = CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::zeros(), yaw_rad: 0.0 });
        Autopilot::new(config, DT_S, 1, Supervisor::new(FailsafeConfig::default())).expect("S500 is valid")
    }

    /// Flies `periods` from period `from` on `inputs`; returns the frames sent.
    fn fly(autopilot: &mut Autopilot, from: u64, periods: u64, inputs: &SensorInputs) -> Vec<u8> {
        let mut bytes = Vec::new();
        for period in from..from + periods {
            let flown = autopilot.fly(period as f64 * f64::from(DT_S), inputs, None, DT_S);
            if !autopilot.motors_on() {
                assert_eq!(flown.out.rotor_speed_cmd_rpm, [0.0; 4], "period {period}: stopped");
            }
            autopilot.report(&flown, |frame| bytes.extend_from_slice(frame));
        }
        bytes
    }

    fn arm(autopilot: &mut Autopilot) -> Vec<MavMessage> {
        let command = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: 1.0,
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            target_system: 1,
            target_component: 1,
            ..COMMAND_LONG_DATA::default()
        });
        let mut bytes = Vec::new();
        assert!(autopilot.receive(&command, |frame| bytes.extend_from_slice(frame)));
        messages_in(&bytes).collect()
    }

    fn texts(messages: &[MavMessage]) -> Vec<String> {
        messages
            .iter()
            .filter_map(|m| match m {
                MavMessage::STATUSTEXT(s) => Some(s.text.to_str().expect("UTF-8").to_string()),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_board_starts_disarmed_and_arms_once_aligned_to_hold_where_it_is() {
        let mut autopilot = board();
        // Nothing flown yet: the estimator has not aligned.
        assert_eq!(texts(&arm(&mut autopilot)), ["Arming refused: estimator not aligned"]);
        // Disarmed: the HEARTBEATs say standby, not armed.
        let sent: Vec<MavMessage> = messages_in(&fly(&mut autopilot, 0, 1, &at_rest())).collect();
        assert!(sent.iter().any(|m| matches!(m, MavMessage::HEARTBEAT(h)
            if h.system_status == quadftc_hil::mavlink::dialects::common::MavState::MAV_STATE_STANDBY)));
        // Two seconds at rest: the estimator aligned on every sensor; armed.
        fly(&mut autopilot, 1, 200, &at_rest());
        assert_eq!(texts(&arm(&mut autopilot)), ["Armed"]);
        assert_eq!(autopilot.supervisor().mode(), Mode::Armed);
        // It holds where it armed, not the configured trajectory's start.
        let flown = autopilot.fly(2.01, &at_rest(), None, DT_S);
        let estimate = flown.out.estimate.position_world_m;
        let reference = flown.out.reference.position_world_m;
        assert!((reference - estimate).norm() < 0.05, "reference {reference:?}, estimate {estimate:?}");
        assert!(flown.out.rotor_speed_cmd_rpm.iter().all(|&rpm| rpm > 0.0), "motors turn");
    }

    /// What a board sees disarmed on uneven ground at `period`: tilted
    /// 3°, the gyro's noise, every sensor delivering.
    fn on_uneven_ground(period: u64) -> SensorInputs {
        let noise_radps = ((period * 7919) % 13) as f32 * 0.002 - 0.012;
        let mut inputs = at_rest();
        inputs.imu = Some(ImuMeasurement {
            angular_velocity_body_radps: Vec3::new(noise_radps, -noise_radps, 0.5 * noise_radps),
            specific_force_body_mps2: Vec3::new(0.0, 0.5, 9.8),
        });
        inputs
    }

    /// Flies `periods` from period `from` on uneven ground; returns the last period flown.
    fn fly_on_uneven_ground(autopilot: &mut Autopilot, from: u64, periods: u64) -> Flown {
        (from..from + periods)
            .map(|period| autopilot.fly(period as f64 * f64::from(DT_S), &on_uneven_ground(period), None, DT_S))
            .last()
            .expect("at least one period")
    }

    #[test]
    fn each_flight_starts_from_a_clean_flight_code() {
        // Configured to hover 5 m up and a quarter turn away: disarmed, the
        // loops command a climb and a turn that the stopped motors never make.
        let trajectory = Trajectory::Hover { position_world_m: Vec3::new(0.0, 0.0, 5.0), yaw_rad: 1.5 };
        let config = CascadeConfig::new(S500, trajectory);
        let base_gain = config.sliding_mode.switching_gain_base_radps2;
        let mut autopilot =
            Autopilot::new(config, DT_S, 1, Supervisor::new(FailsafeConfig::default())).expect("S500 is valid");
        let disarmed = fly_on_uneven_ground(&mut autopilot, 0, 2000).out;
        // What a first flight would start from without the restart: a rotor
        // blamed, the sliding mode's switching gain wound up.
        assert!(disarmed.fdi.identification.is_some(), "the detector blamed no rotor on the ground");
        assert!(disarmed.rate_loop.switching_gain_radps2.x > 2.0 * base_gain.x, "{:?}", disarmed.rate_loop);
        assert_eq!(texts(&arm(&mut autopilot)), ["Armed"]);
        let first = autopilot.fly(20.0, &on_uneven_ground(2000), None, DT_S).out;
        assert_eq!(first.fdi.identification, None);
        assert_eq!(first.loss_estimate, [0.0; 4]);
        let hover_rpm = first.rotor_speed_cmd_rpm.iter().sum::<f32>() / 4.0;
        assert!(
            first.rotor_speed_cmd_rpm.iter().all(|&rpm| (rpm - hover_rpm).abs() < 0.2 * hover_rpm),
            "rotors {:?}",
            first.rotor_speed_cmd_rpm
        );
        // A kill ends the flight: the flight code is built again, the
        // estimator too, so the next period is a fresh flight code's first.
        let kill = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: 0.0,
            param2: FORCE_MAGIC,
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            target_system: 1,
            target_component: 1,
            ..COMMAND_LONG_DATA::default()
        });
        let mut bytes = Vec::new();
        autopilot.receive(&kill, |frame| bytes.extend_from_slice(frame));
        let killed: Vec<MavMessage> = messages_in(&bytes).collect();
        assert_eq!(texts(&killed), ["Failsafe: kill commanded: motors killed"]);
        let after_kill = autopilot.fly(20.02, &on_uneven_ground(2002), None, DT_S).out;
        let mut fresh =
            Autopilot::new(config, DT_S, 1, Supervisor::new(FailsafeConfig::default())).expect("S500 is valid");
        assert_eq!(after_kill, fresh.fly(0.0, &on_uneven_ground(2002), None, DT_S).out);
        fly_on_uneven_ground(&mut autopilot, 2003, 200);
        assert_eq!(texts(&arm(&mut autopilot)), ["Armed"]);
        let second = autopilot.fly(22.04, &on_uneven_ground(2204), None, DT_S).out;
        assert_eq!(second.fdi.identification, None);
    }

    #[test]
    fn an_armed_board_that_loses_the_gps_lands_in_place() {
        let mut autopilot = board();
        fly(&mut autopilot, 0, 200, &at_rest());
        arm(&mut autopilot);
        let no_gps = SensorInputs { gps: None, ..at_rest() };
        let sent: Vec<MavMessage> = messages_in(&fly(&mut autopilot, 200, 250, &no_gps)).collect();
        assert_eq!(texts(&sent), ["Failsafe: GPS lost: landing in place"]);
        assert_eq!(
            autopilot.supervisor().mode(),
            Mode::Landing(FailsafeReason::SensorLost(crate::supervisor::Sensor::Gps))
        );
    }

    #[test]
    fn a_landing_after_a_parameter_set_starts_at_once() {
        // A parameter set rebuilds the flight code two seconds in, so its
        // clock runs two seconds behind the board's from then on.
        let mut autopilot = board();
        fly(&mut autopilot, 0, 200, &at_rest());
        let mut param_id = [0u8; 16];
        param_id[..11].copy_from_slice(b"FDI_DELAY_S");
        let set = MavMessage::PARAM_SET(quadftc_hil::mavlink::dialects::common::PARAM_SET_DATA {
            param_value: 0.05,
            target_system: 1,
            target_component: 1,
            param_id: param_id.into(),
            param_type: quadftc_hil::mavlink::dialects::common::MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        assert!(autopilot.receive(&set, |_| {}));
        assert!(autopilot.take_unsaved_params().is_some());
        fly(&mut autopilot, 200, 200, &at_rest());
        assert_eq!(texts(&arm(&mut autopilot)), ["Armed"]);
        let no_gps = SensorInputs { gps: None, ..at_rest() };
        let engaged = (400..700)
            .find(|&period| {
                let flown = autopilot.fly(period as f64 * f64::from(DT_S), &no_gps, None, DT_S);
                flown.transition.is_some()
            })
            .expect("the GPS failsafe engages");
        let start_z = autopilot.estimate.position_world_m.z;
        // One second into the landing (a minimum-jerk descent of a metre
        // and more over 2.7 s or longer) the reference has come down by a
        // fifth of a metre or more; held at the start, it would not have.
        let after = (engaged + 1..engaged + 101)
            .map(|period| autopilot.fly(period as f64 * f64::from(DT_S), &no_gps, None, DT_S))
            .last()
            .expect("flown");
        let drop_m = start_z - after.out.reference.position_world_m.z;
        assert!(drop_m > 0.2, "the reference came down {drop_m} m in a second");
    }

    #[test]
    fn a_simulators_burst_is_not_the_ground_stations() {
        let mut autopilot = board();
        let burst = quadftc_hil::wire::SensorBurst::new(0, &at_rest(), None);
        for message in burst.messages() {
            assert!(!autopilot.receive(message, |_| panic!("nothing to send")));
        }
    }
}
