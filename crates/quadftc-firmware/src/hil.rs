//! The firmware's hardware-in-the-loop mode: the flight code flies on the
//! simulator's sensors, received over MAVLink, and answers each control
//! period in lockstep (quadftc-hil's exchange), then sends the telemetry a
//! ground station sees ([`crate::link`]). Everything else on the link (arm
//! and disarm, HEARTBEATs, parameters) is the [`Autopilot`]'s, as on the
//! board, and the lockstep period's time is its clock. Plain logic over
//! parsed messages and frames to send, so that the host tests it; the
//! binaries add the byte link.

use quadftc_flight::{CascadeConfig, CascadeError};
use quadftc_hil::MavMessage;
use quadftc_hil::lockstep::Responder;
use quadftc_hil::wire::answer;

use crate::autopilot::Autopilot;
use crate::params::Params;
use crate::supervisor::{FailsafeConfig, Supervisor};

/// The flight code behind the lockstep exchange.
#[derive(Clone, Debug)]
pub struct HilFirmware {
    autopilot: Autopilot,
    dt_s: f32,
    responder: Responder,
}

impl HilFirmware {
    /// The flight code of `config` at a control period of `control_period_s`,
    /// as MAVLink system `system_id`, armed from the first period (a
    /// scenario starts in flight) with the failsafes of `failsafes`.
    pub fn new(
        config: CascadeConfig,
        control_period_s: f32,
        system_id: u8,
        failsafes: FailsafeConfig,
    ) -> Result<Self, CascadeError> {
        Ok(HilFirmware {
            autopilot: Autopilot::new(config, control_period_s, system_id, Supervisor::armed(failsafes))?,
            dt_s: control_period_s,
            responder: Responder::new(),
        })
    }

    /// Takes one received message and hands `send` the frames
    /// to send: a period's answer once its burst is complete (again,
    /// unchanged, for a burst sent again), and after each new step its
    /// telemetry; the [`Autopilot`]'s answers to a ground station.
    pub fn receive(&mut self, message: &MavMessage, mut send: impl FnMut(&[u8])) {
        if self.autopilot.receive(message, &mut send) {
            return;
        }
        let HilFirmware { autopilot, dt_s, responder } = self;
        let mut flown = None;
        let reply = responder.accept(message, |period| {
            let time_s = period.time_usec as f64 * 1e-6;
            let step = autopilot.fly(time_s, &period.inputs, period.report.as_ref(), *dt_s);
            flown = Some(step);
            answer(period.time_usec, &step.out, autopilot.motors_on())
        });
        for message in reply.into_iter().flatten() {
            autopilot.send(message, &mut send);
        }
        if let Some(flown) = flown {
            self.autopilot.report(&flown, send);
        }
    }

    /// The parameters set since the last call, for the caller to save (the
    /// board binary writes them to flash through a
    /// [`crate::params::ParamStore`]).
    pub fn take_unsaved_params(&mut self) -> Option<Params> {
        self.autopilot.take_unsaved_params()
    }

    /// The parameters the flight code flies with.
    pub fn params(&self) -> &Params {
        self.autopilot.params()
    }

    /// Control periods flown.
    pub fn steps(&self) -> u64 {
        self.responder.steps()
    }

    /// The arming and failsafe state machine.
    pub fn supervisor(&self) -> &Supervisor {
        self.autopilot.supervisor()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_flight::math::Vec3;
    use quadftc_flight::measurements::{GpsMeasurement, ImuMeasurement, SensorInputs};
    use quadftc_flight::trajectory::Trajectory;
    use quadftc_flight::vehicle::S500;
    use quadftc_hil::mavlink::dialects::common::{
        COMMAND_ACK_DATA, COMMAND_LONG_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavModeFlag, MavResult, MavState,
        MavType, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
    };
    use quadftc_hil::wire::{AnswerCollector, Framer, SensorBurst, messages_in};

    use crate::params::PARAMS;
    use crate::supervisor::{FORCE_MAGIC, Mode};

    /// The simulator's MAVLink system and component (quadftc-hil's host side).
    const SIMULATOR: (u8, u8) = (1, 200);
    /// A ground station's (QGroundControl's: system 255, MAV_COMP_ID_MISSIONPLANNER).
    const GROUND_STATION: (u8, u8) = (255, 190);

    fn firmware() -> HilFirmware {
        let config = CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::zeros(), yaw_rad: 0.0 });
        HilFirmware::new(config, 0.01, 1, FailsafeConfig::default()).expect("S500 is valid")
    }

    /// What the firmware sends for `messages` from `sender`, parsed back.
    fn replies(firmware: &mut HilFirmware, sender: &(u8, u8), messages: &[MavMessage]) -> Vec<MavMessage> {
        let mut framer = Framer::new(sender.0, sender.1);
        let mut bytes = Vec::new();
        for message in messages {
            let raw = framer.frame(message).expect("a message quadftc uses");
            for received in messages_in(raw.raw_bytes()) {
                firmware.receive(&received, |frame| bytes.extend_from_slice(frame));
            }
        }
        messages_in(&bytes).collect()
    }

    fn burst(time_usec: u64, inputs: &SensorInputs) -> Vec<MavMessage> {
        SensorBurst::new(time_usec, inputs, None).messages().cloned().collect()
    }

    fn hover_imu() -> SensorInputs {
        let hover = ImuMeasurement {
            angular_velocity_body_radps: Vec3::zeros(),
            specific_force_body_mps2: Vec3::new(0.0, 0.0, 9.81),
        };
        SensorInputs { imu: Some(hover), ..SensorInputs::default() }
    }

    #[test]
    fn each_period_is_answered_once_and_again_unchanged() {
        let mut firmware = firmware();
        let inputs = hover_imu();
        let first = replies(&mut firmware, &SIMULATOR, &burst(0, &inputs));
        // The answer's bits (its NaNs say "no value").
        let answer = |messages: &[MavMessage]| {
            let mut collector = AnswerCollector::new(0);
            let answer = messages.iter().find_map(|m| collector.accept(m))?;
            Some((answer.rotor_speed_cmd_rpm.map(f32::to_bits), answer.values.0.map(f32::to_bits)))
        };
        let flown = answer(&first).expect("the period is answered");
        // The first step's telemetry follows the answer: a HEARTBEAT and an ATTITUDE.
        assert!(first.iter().any(|m| matches!(m, MavMessage::HEARTBEAT(_))));
        assert!(first.iter().any(|m| matches!(m, MavMessage::ATTITUDE(_))));
        // The same burst again (its answer lost): the same answer, no new step or telemetry.
        let again = replies(&mut firmware, &SIMULATOR, &burst(0, &inputs));
        assert_eq!(answer(&again), Some(flown));
        assert_eq!(again.len(), 2, "the answer's two messages only");
        assert_eq!(firmware.steps(), 1);
        // The next period is a new step.
        replies(&mut firmware, &SIMULATOR, &burst(10_000, &inputs));
        assert_eq!(firmware.steps(), 2);
    }

    fn arm_disarm(arm: bool, force: bool) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: if arm { 1.0 } else { 0.0 },
            param2: if force { FORCE_MAGIC } else { 0.0 },
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            target_system: 1,
            target_component: 1,
            ..COMMAND_LONG_DATA::default()
        })
    }

    /// The COMMAND_ACK and the STATUSTEXTs among `messages`.
    fn ack_and_texts(messages: &[MavMessage]) -> (Option<COMMAND_ACK_DATA>, Vec<String>) {
        let ack = messages.iter().find_map(|m| match m {
            MavMessage::COMMAND_ACK(ack) => Some(ack.clone()),
            _ => None,
        });
        let texts = messages
            .iter()
            .filter_map(|m| match m {
                MavMessage::STATUSTEXT(s) => Some(s.text.to_str().expect("UTF-8").to_string()),
                _ => None,
            })
            .collect();
        (ack, texts)
    }

    #[test]
    fn arming_over_mavlink_is_refused_with_a_reason_until_aligned_and_every_sensor_delivers() {
        let mut firmware = firmware();
        // The operator's kill, before anything flew: motors stop.
        let (ack, texts) = ack_and_texts(&replies(&mut firmware, &GROUND_STATION, &[arm_disarm(false, true)]));
        assert_eq!(ack.map(|a| a.result), Some(MavResult::MAV_RESULT_ACCEPTED));
        assert_eq!(texts, ["Failsafe: kill commanded: motors killed"]);
        // Arming now: the estimator has seen nothing. The ACK goes back to the sender.
        let (ack, texts) = ack_and_texts(&replies(&mut firmware, &GROUND_STATION, &[arm_disarm(true, false)]));
        let ack = ack.expect("a COMMAND_ACK");
        assert_eq!(
            (ack.result, ack.command),
            (MavResult::MAV_RESULT_TEMPORARILY_REJECTED, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM)
        );
        assert_eq!(texts, ["Arming refused: estimator not aligned"]);
        // A second of IMU and magnetometer: aligned, but no GPS or barometer yet.
        let mut inputs = hover_imu();
        inputs.magnetic_field_body_ut = Some(Vec3::new(0.0, 20.0, -43.0));
        for period in 0..100 {
            let flown = replies(&mut firmware, &SIMULATOR, &burst(period * 10_000, &inputs));
            let mut collector = AnswerCollector::new(period * 10_000);
            let answer = flown.iter().find_map(|m| collector.accept(m)).expect("answered");
            assert_eq!(answer.rotor_speed_cmd_rpm, [0.0; 4], "killed: the motors stay stopped");
        }
        let (_, texts) = ack_and_texts(&replies(&mut firmware, &GROUND_STATION, &[arm_disarm(true, false)]));
        assert_eq!(texts, ["Arming refused: no GPS data"]);
        // Every sensor: armed.
        inputs.gps = Some(GpsMeasurement::default());
        inputs.barometer_altitude_m = Some(0.0);
        replies(&mut firmware, &SIMULATOR, &burst(1_000_000, &inputs));
        let (ack, texts) = ack_and_texts(&replies(&mut firmware, &GROUND_STATION, &[arm_disarm(true, false)]));
        assert_eq!((ack.map(|a| a.result), texts), (Some(MavResult::MAV_RESULT_ACCEPTED), vec!["Armed".to_string()]));
        assert_eq!(firmware.supervisor().mode(), Mode::Armed);
        // A command for another system is not ours.
        let mut other = arm_disarm(false, true);
        if let MavMessage::COMMAND_LONG(c) = &mut other {
            c.target_system = 7;
        }
        assert!(replies(&mut firmware, &GROUND_STATION, &[other]).is_empty());
    }

    fn param_set(name: &str, value: f32) -> MavMessage {
        let mut param_id = [0u8; 16];
        param_id[..name.len()].copy_from_slice(name.as_bytes());
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: param_id.into(),
            param_type: quadftc_hil::mavlink::dialects::common::MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    }

    /// The PARAM_VALUEs among `messages`: name, value, index, count.
    fn param_values(messages: &[MavMessage]) -> Vec<(String, f32, u16, u16)> {
        messages
            .iter()
            .filter_map(|m| match m {
                MavMessage::PARAM_VALUE(v) => {
                    Some((v.param_id.to_str().expect("UTF-8").to_string(), v.param_value, v.param_index, v.param_count))
                }
                _ => None,
            })
            .collect()
    }

    #[test]
    fn parameters_are_listed_read_set_disarmed_and_saved() {
        use crate::params::{ParamStore, RamFlash};
        use quadftc_hil::mavlink::dialects::common::PARAM_REQUEST_LIST_DATA;
        let mut firmware = firmware();
        let list = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA { target_system: 1, target_component: 1 });
        let listed = param_values(&replies(&mut firmware, &GROUND_STATION, &[list]));
        let names: Vec<&str> = listed.iter().map(|(name, ..)| name.as_str()).collect();
        assert_eq!(names, PARAMS.map(|spec| spec.name));
        assert!(listed.iter().enumerate().all(|(i, (_, _, index, count))| (*index, *count) == (i as u16, 5)));
        // By name (index -1) and by index.
        let mut by_name = [0u8; 16];
        by_name[..9].copy_from_slice(b"RATE_LOOP");
        let read = |param_index: i16, param_id: [u8; 16]| {
            MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index,
                target_system: 1,
                target_component: 1,
                param_id: param_id.into(),
            })
        };
        let read = param_values(&replies(&mut firmware, &GROUND_STATION, &[read(-1, by_name), read(1, [0; 16])]));
        assert_eq!(read.iter().map(|(name, ..)| name.as_str()).collect::<Vec<_>>(), ["RATE_LOOP", "FDI_THRESH_DPS"]);
        // Armed (a scenario starts in flight): refused, the old value sent back.
        let refused = replies(&mut firmware, &GROUND_STATION, &[param_set("FDI_THRESH_DPS", 3.0)]);
        let (_, texts) = ack_and_texts(&refused);
        assert_eq!(texts, ["FDI_THRESH_DPS: not set while armed"]);
        assert!((param_values(&refused)[0].1 - 2.0).abs() < 1e-5);
        // Disarmed (killed): set, echoed, and handed out once to be saved.
        replies(&mut firmware, &GROUND_STATION, &[arm_disarm(false, true)]);
        let set = replies(&mut firmware, &GROUND_STATION, &[param_set("FDI_THRESH_DPS", 3.0)]);
        assert_eq!(param_values(&set), [("FDI_THRESH_DPS".to_string(), 3.0, 1, 5)]);
        let saved = firmware.take_unsaved_params().expect("a value was set");
        assert_eq!(firmware.take_unsaved_params(), None);
        // Out of range and unknown: a reason, the value unchanged.
        let bad = replies(&mut firmware, &GROUND_STATION, &[param_set("FDI_DELAY_S", 5.0), param_set("NOPE", 1.0)]);
        assert_eq!(ack_and_texts(&bad).1, ["FDI_DELAY_S: outside 0 to 1", "NOPE: no such parameter"]);
        assert_eq!(param_values(&bad), [("FDI_DELAY_S".to_string(), 0.0, 2, 5)]);
        // Saved to flash and loaded at the next start: the flight code flies with it.
        let mut store = ParamStore::new(RamFlash::<1024>::new());
        store.save(&saved).expect("saved");
        let mut config = CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::zeros(), yaw_rad: 0.0 });
        store.load().expect("read").expect("a record").apply(&mut config);
        let restarted = HilFirmware::new(config, 0.01, 1, FailsafeConfig::default()).expect("valid");
        assert_eq!(restarted.params().get(1), Some(3.0));
    }

    #[test]
    fn the_firmware_survives_random_and_mutated_frames_of_every_message_it_reads() {
        use quadftc_hil::mavlink::Message;
        use quadftc_hil::wire::{USED_MESSAGES, used_messages_in};
        // Knuth's MMIX LCG: a seeded stream, the same on every run.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            state >> 33
        };
        let defaults = USED_MESSAGES
            .iter()
            .filter_map(|name| MavMessage::message_id_from_name(name).and_then(MavMessage::default_message_from_id));
        let mut sensors = hover_imu();
        sensors.magnetic_field_body_ut = Some(Vec3::new(0.0, 20.0, -43.0));
        let commands = [arm_disarm(true, false), arm_disarm(false, true), param_set("FDI_DELAY_S", 0.5)];
        let messages: Vec<MavMessage> = burst(10_000, &sensors).into_iter().chain(commands).chain(defaults).collect();
        let mut framer = Framer::new(255, 190);
        let valid: Vec<Vec<u8>> =
            messages.iter().map(|m| framer.frame(m).expect("used").raw_bytes().to_vec()).collect();
        let mut firmware = firmware();
        let (mut received, mut replies) = (0u64, 0u64);
        for _ in 0..20_000 {
            let mut frame = valid[(next() % valid.len() as u64) as usize].clone();
            for _ in 0..next() % 4 {
                let at = (next() % frame.len() as u64) as usize;
                frame[at] = next() as u8;
            }
            for message in used_messages_in(&frame) {
                received += 1;
                firmware.receive(&message, |_| replies += 1);
            }
        }
        // A quarter of the frames are left whole, so thousands arrive, and are answered.
        assert!(received > 3000 && replies > 1000, "{received} received, {replies} frames sent");
    }

    /// A ground station's HEARTBEAT.
    fn ground_station_heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    mod link_death {
        //! The plant (quadftc-sim, through quadftc-hil's host side) flying
        //! the HIL firmware in lockstep while a ground station on the same
        //! link sends its HEARTBEAT each second, until the link to it dies.

        use std::collections::VecDeque;

        use quadftc_hil::host::{HilComputer, Link};
        use quadftc_sim::{Simulation, preset};

        use super::*;

        struct GroundStationLink {
            firmware: HilFirmware,
            to_host: VecDeque<MavMessage>,
            /// The ground station's last HEARTBEAT goes out at this time (none: no ground station) `[µs]`.
            dies_at_usec: Option<u64>,
            texts: Vec<(u64, String)>,
            /// Every byte the firmware sent.
            sent: Vec<u8>,
            /// Every byte the simulator sent.
            received: Vec<u8>,
        }

        impl GroundStationLink {
            fn new(firmware: HilFirmware, dies_at_usec: Option<u64>) -> Self {
                let (to_host, texts, sent, received) = (VecDeque::new(), Vec::new(), Vec::new(), Vec::new());
                GroundStationLink { firmware, to_host, dies_at_usec, texts, sent, received }
            }
        }

        impl Link for GroundStationLink {
            type Error = ();

            fn send(&mut self, frame: &[u8]) -> Result<(), ()> {
                self.received.extend_from_slice(frame);
                for message in messages_in(frame) {
                    // The ground station speaks just before each whole second's burst.
                    if let MavMessage::HIL_SENSOR(sensor) = &message
                        && sensor.time_usec.is_multiple_of(1_000_000)
                        && self.dies_at_usec.is_some_and(|dies| sensor.time_usec <= dies)
                    {
                        self.firmware.receive(&ground_station_heartbeat(), |_| {});
                        // Once, an arm command (already armed: accepted, no change) and the parameter list.
                        if sensor.time_usec == 1_000_000 {
                            let sent = &mut self.sent;
                            let list = MavMessage::PARAM_REQUEST_LIST(
                                quadftc_hil::mavlink::dialects::common::PARAM_REQUEST_LIST_DATA {
                                    target_system: 1,
                                    target_component: 1,
                                },
                            );
                            for message in [arm_disarm(true, false), list] {
                                self.firmware.receive(&message, |f| sent.extend_from_slice(f));
                            }
                        }
                    }
                    let mut out = Vec::new();
                    self.firmware.receive(&message, |f| out.extend_from_slice(f));
                    self.sent.extend_from_slice(&out);
                    self.to_host.extend(messages_in(&out));
                }
                Ok(())
            }

            fn receive(&mut self) -> Result<Option<MavMessage>, ()> {
                Ok(self.to_host.pop_front())
            }

            /// The texts as the host side hands them on, with their period.
            fn status_text(&mut self, time_usec: u64, text: &str) {
                self.texts.push((time_usec, text.to_string()));
            }
        }

        #[test]
        fn through_the_firmware_and_its_supervisor_a_run_is_the_native_run() {
            // The presets the QEMU build flies (crates/xtask/src/fw.rs): the
            // supervisor, armed throughout, changes no bit of them, not even
            // of a safe crash.
            for name in ["paper-fig6", "aela-crowded", "aela-second-fault"] {
                let scenario = preset(name).expect("preset");
                let native = quadftc_sim::run(&scenario).expect("valid");
                let quadftc_sim::scenario::ControllerConfig::Cascade(settings) = &scenario.controller else {
                    panic!("the flight code flies")
                };
                let config = settings.to_flight(&scenario.vehicle, &scenario.initial, scenario.control_period_s);
                let dt_s = scenario.control_period_s as f32;
                let firmware = HilFirmware::new(config, dt_s, 1, FailsafeConfig::default()).expect("valid");
                let link = GroundStationLink::new(firmware, None);
                let mut computer = HilComputer::new(link, scenario.control_period_s, 3);
                let mut simulation = Simulation::with_flight_computer(scenario, &mut computer).expect("valid");
                let mut records = Vec::from([simulation.record()]);
                while let Some(record) = simulation.step_with(&mut computer) {
                    records.push(record);
                }
                assert_eq!(simulation.summary(), native.summary, "{name}");
                let digest = quadftc_sim::telemetry::telemetry_digest;
                assert_eq!(digest(&records), digest(&native.records), "{name}");
                assert_eq!(computer.link().firmware.supervisor().mode(), Mode::Armed, "{name}");
            }
        }

        /// Hovering at 10 m in the hover preset, the link to the ground
        /// station dies after its HEARTBEAT at 3 s: the summary, the link
        /// (with the firmware and the texts it sent) and the true heights.
        fn fly_until_the_link_dies(
            failsafes: FailsafeConfig,
        ) -> (quadftc_sim::Summary, GroundStationLink, Vec<(f64, f64)>, u64) {
            let mut scenario = preset("hover").expect("preset");
            scenario.duration_s = 50.0;
            let quadftc_sim::scenario::ControllerConfig::Cascade(settings) = &scenario.controller else {
                panic!("the flight code flies")
            };
            let config = settings.to_flight(&scenario.vehicle, &scenario.initial, scenario.control_period_s);
            let period_usec = (scenario.control_period_s * 1e6).round() as u64;
            let firmware = HilFirmware::new(config, scenario.control_period_s as f32, 1, failsafes).expect("valid");
            let link = GroundStationLink::new(firmware, Some(3_000_000));
            let mut computer = HilComputer::new(link, scenario.control_period_s, 3);
            let mut simulation = Simulation::with_flight_computer(scenario, &mut computer).expect("valid");
            let mut heights = Vec::new();
            while let Some(record) = simulation.step_with(&mut computer) {
                heights.push((record.truth.t_s, record.truth.position_m[2]));
            }
            assert_eq!(computer.error(), None);
            let summary = simulation.summary();
            (summary, computer.into_link(), heights, period_usec)
        }

        /// Seconds from the first touchdown to the "Landed" text's period.
        fn stopped_after_contact_s(summary: &quadftc_sim::Summary, link: &GroundStationLink) -> f64 {
            let landed_usec = link.texts.iter().find(|(_, text)| text == "Landed: motors stopped").map(|(at, _)| *at);
            landed_usec.expect("landed") as f64 * 1e-6 - summary.touchdowns[0].t_s
        }

        #[test]
        fn without_the_contact_rule_the_motors_stop_seconds_after_the_contact() {
            // The same landing stopped only by pressing on the ground (low
            // thrust for 1 s): the estimate sinks on after the contact, the
            // thrust stays near the weight, and the motors run on.
            let failsafes = FailsafeConfig { touchdown_below_ground_m: f32::INFINITY, ..FailsafeConfig::default() };
            let (summary, link, _, _) = fly_until_the_link_dies(failsafes);
            let late_s = stopped_after_contact_s(&summary, &link);
            std::eprintln!("pressing on the ground alone: the motors stopped {late_s:.2} s after the contact");
            assert!(late_s > 1.0, "{late_s:.2} s");
        }

        #[test]
        fn when_the_ground_station_link_dies_the_vehicle_lands_in_place_and_stops() {
            let failsafes = FailsafeConfig::default();
            let (summary, link, heights, period_usec) = fly_until_the_link_dies(failsafes);
            let link = &link;
            // The last HEARTBEAT came with the last period flown, 2.99 s: engaged
            // one period past its timeout; then landed and stopped the motors.
            // The host reads a STATUSTEXT, which follows its period's answer,
            // while it exchanges the next period.
            let engaged_usec = 3_000_000 + (f64::from(failsafes.ground_station_timeout_s) * 1e6) as u64;
            let arrived_usec = engaged_usec + period_usec;
            assert_eq!(link.texts[0], (arrived_usec, "Failsafe: ground station lost: landing in place".into()));
            // The motors stop at the contact, by the flight code's rule (the
            // estimate through the ground): within 0.15 s of the first touch
            // (the text arrives with the next period).
            let late_s = stopped_after_contact_s(&summary, link);
            assert!((0.0..0.15).contains(&late_s), "stopped {late_s:.2} s after the contact: {:?}", link.texts);
            assert_eq!(link.firmware.supervisor().mode(), Mode::Disarmed);
            // Still at 10 m when it engaged; one gentle touchdown below where it hovered.
            let at = |t: f64| heights.iter().find(|(time, _)| *time >= t).expect("flown").1;
            assert!((at(engaged_usec as f64 * 1e-6) - 10.0).abs() < 0.2);
            assert!(!summary.crashed, "{summary:?}");
            // Touching at under 0.5 m/s, then (a hop of a few centimetres) settling, in place.
            assert!(summary.touchdowns[0].vertical_speed_mps < 0.5, "{:?}", summary.touchdowns);
            for touchdown in &summary.touchdowns {
                assert!(touchdown.safe, "{touchdown:?}");
                assert!(touchdown.position_m[0].hypot(touchdown.position_m[1]) < 0.5, "in place: {touchdown:?}");
            }
            assert!(summary.final_state.on_ground);
            let firmware_sends = [
                "HEARTBEAT",
                "SYS_STATUS",
                "ATTITUDE",
                "LOCAL_POSITION_NED",
                "GLOBAL_POSITION_INT",
                "STATUSTEXT",
                "HIL_ACTUATOR_CONTROLS",
                "V2_EXTENSION",
                "COMMAND_ACK",
                "PARAM_VALUE",
            ];
            every_message_decodes_in_pymavlink(&link.sent, &firmware_sends);
            let simulator_sends = ["HIL_SENSOR", "HIL_GPS", "DISTANCE_SENSOR", "V2_EXTENSION"];
            every_message_decodes_in_pymavlink(&link.received, &simulator_sends);
        }
    }

    /// Decodes `bytes` with pymavlink (`cargo xtask setup` installs it):
    /// prints each message type and its count, then the fields of the last
    /// message of each type; exits non-zero on a frame it cannot parse.
    const PYMAVLINK: &str = r#"
import json, sys
from pymavlink.dialects.v20 import common as mavlink
parser = mavlink.MAVLink(None)
parser.robust_parsing = True
counts, last = {}, {}
for message in parser.parse_buffer(open(sys.argv[1], "rb").read()) or []:
    kind = message.get_type()
    assert kind != "BAD_DATA", message
    counts[kind] = counts.get(kind, 0) + 1
    last[kind] = {k: v for k, v in message.to_dict().items() if isinstance(v, (int, float, str))}
print(json.dumps({"counts": counts, "last": last}))
"#;

    /// What pymavlink makes of `bytes`, checked against the mavlink crate's
    /// reading: the same messages (exactly `kinds`), and the same values in
    /// a few fields.
    fn every_message_decodes_in_pymavlink(bytes: &[u8], kinds: &[&str]) {
        let path = std::env::temp_dir().join(format!("quadftc-firmware-{}.mavlink", std::process::id()));
        std::fs::write(&path, bytes).expect("scratch file");
        let run = std::process::Command::new("python3").args(["-c", PYMAVLINK]).arg(&path).output();
        let _ = std::fs::remove_file(&path);
        let run = run.expect("python3 runs");
        assert!(
            run.status.success(),
            "pymavlink (cargo xtask setup installs it): {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let decoded: serde_json::Value = serde_json::from_slice(&run.stdout).expect("JSON");
        let mut ours = std::collections::BTreeMap::<String, u64>::new();
        let mut last = std::collections::BTreeMap::new();
        for message in messages_in(bytes) {
            let name = quadftc_hil::mavlink::Message::message_name(&message).to_string();
            *ours.entry(name.clone()).or_default() += 1;
            last.insert(name, message);
        }
        let counts: std::collections::BTreeMap<String, u64> =
            serde_json::from_value(decoded["counts"].clone()).expect("counts");
        assert_eq!(counts, ours);
        let kinds: std::collections::BTreeSet<&str> = kinds.iter().copied().collect();
        assert_eq!(counts.keys().map(String::as_str).collect::<std::collections::BTreeSet<_>>(), kinds);
        let theirs = &decoded["last"];
        if let Some(MavMessage::HIL_GPS(gps)) = last.get("HIL_GPS") {
            let MavMessage::DISTANCE_SENSOR(sonar) = &last["DISTANCE_SENSOR"] else { panic!() };
            assert_eq!((&theirs["HIL_GPS"]["lat"], &theirs["HIL_GPS"]["vd"]), (&gps.lat.into(), &gps.vd.into()));
            assert_eq!(theirs["DISTANCE_SENSOR"]["current_distance"], sonar.current_distance);
            return;
        }
        let MavMessage::GLOBAL_POSITION_INT(global) = &last["GLOBAL_POSITION_INT"] else { panic!() };
        assert_eq!(theirs["GLOBAL_POSITION_INT"]["lat"], global.lat);
        assert_eq!(theirs["GLOBAL_POSITION_INT"]["relative_alt"], global.relative_alt);
        let MavMessage::ATTITUDE(attitude) = &last["ATTITUDE"] else { panic!() };
        assert_eq!(theirs["ATTITUDE"]["roll"].as_f64(), Some(f64::from(attitude.roll)));
        let MavMessage::HEARTBEAT(heartbeat) = &last["HEARTBEAT"] else { panic!() };
        assert_eq!(theirs["HEARTBEAT"]["base_mode"], heartbeat.base_mode.bits());
        assert_eq!(theirs["HEARTBEAT"]["system_status"], heartbeat.system_status as u8);
        let MavMessage::PARAM_VALUE(param) = &last["PARAM_VALUE"] else { panic!() };
        assert_eq!(theirs["PARAM_VALUE"]["param_id"].as_str(), param.param_id.to_str().ok());
        assert_eq!(theirs["PARAM_VALUE"]["param_value"].as_f64(), Some(f64::from(param.param_value)));
        let MavMessage::STATUSTEXT(text) = &last["STATUSTEXT"] else { panic!() };
        assert_eq!(theirs["STATUSTEXT"]["text"].as_str(), text.text.to_str().ok());
    }
}
