//! The telemetry link: which MAVLink messages the board sends after each
//! control step (what QGroundControl needs to show the vehicle: HEARTBEAT,
//! SYS_STATUS, ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
//! STATUSTEXT; COMMAND_ACK answers commands), converted from the flight
//! code's frames (world x east, y north, z up; body x forward, y left,
//! z up) to MAVLink's (NED, FRD), framed by the mavlink crate (generated
//! from common.xml).

use core::f32::consts::FRAC_PI_2;
use core::fmt::Write;

use quadftc_flight::CascadeOutput;
use quadftc_flight::emergency::{Phase, TransitionReason};
use quadftc_flight::math::wrap_angle_rad;
use quadftc_hil::MavMessage;
use quadftc_hil::mavlink::dialects::common::{
    ATTITUDE_DATA, COMMAND_ACK_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, MavAutopilot,
    MavCmd, MavModeFlag, MavResult, MavSeverity, MavState, MavSysStatusSensor, MavType, STATUSTEXT_DATA,
    SYS_STATUS_DATA,
};
use quadftc_hil::wire::{Framer, centimetres_per_second, geodetic};

use crate::supervisor::{Mode, Sensor};

/// HEARTBEAT rate, what MAVLink expects of every system `[Hz]`.
pub const HEARTBEAT_RATE_HZ: u32 = 1;
/// ATTITUDE rate, enough for a ground station's horizon; the positions
/// (LOCAL_POSITION_NED, GLOBAL_POSITION_INT) go at the same rate `[Hz]`.
pub const ATTITUDE_RATE_HZ: u32 = 10;
/// SYS_STATUS rate, PX4's default on a telemetry link `[Hz]`.
pub const SYS_STATUS_RATE_HZ: u32 = 1;
/// MAV_COMP_ID_AUTOPILOT1.
pub const AUTOPILOT_COMPONENT_ID: u8 = 1;
/// The MAVLink version HEARTBEAT carries (3 for MAVLink 2 capable systems).
const MAVLINK_VERSION: u8 = 3;
/// Length of STATUSTEXT's `text` field `[bytes]`.
pub const STATUSTEXT_LEN: usize = 50;

/// The estimate as MAVLink's ATTITUDE: roll keeps its sign (both frames
/// have x forward); pitch and the y, z rates flip with the body's y and z;
/// the heading turns from "from east, counter-clockwise" to "from north,
/// clockwise".
pub fn attitude_ned(out: &CascadeOutput, time_boot_ms: u32) -> ATTITUDE_DATA {
    let euler = out.estimate.euler;
    let rates = out.estimate.angular_velocity_body_radps;
    ATTITUDE_DATA {
        time_boot_ms,
        roll: euler.roll_rad,
        pitch: -euler.pitch_rad,
        yaw: wrap_angle_rad(FRAC_PI_2 - euler.yaw_rad),
        rollspeed: rates.x,
        pitchspeed: -rates.y,
        yawspeed: -rates.z,
    }
}

/// The estimate's position and velocity as MAVLink's LOCAL_POSITION_NED:
/// north is the flight code's y, east its x, down minus its z.
pub fn local_position_ned(out: &CascadeOutput, time_boot_ms: u32) -> LOCAL_POSITION_NED_DATA {
    let (p, v) = (out.estimate.position_world_m, out.estimate.velocity_world_mps);
    LOCAL_POSITION_NED_DATA { time_boot_ms, x: p.y, y: p.x, z: -p.z, vx: v.y, vy: v.x, vz: -v.z }
}

/// The estimate as GLOBAL_POSITION_INT, the world frame's origin at
/// quadftc-hil's home position. Units are MAVLink's: 1e-7 °, mm, cm/s,
/// centidegrees.
pub fn global_position_int(out: &CascadeOutput, time_boot_ms: u32) -> GLOBAL_POSITION_INT_DATA {
    let (p, v) = (out.estimate.position_world_m, out.estimate.velocity_world_mps);
    let (lat, lon, alt) = geodetic(p);
    // The heading is wrapped to [-180°, 180°); MAVLink's runs from 0 to 359.99°.
    let heading_deg = attitude_ned(out, 0).yaw.to_degrees();
    let heading_deg = if heading_deg < 0.0 { heading_deg + 360.0 } else { heading_deg };
    GLOBAL_POSITION_INT_DATA {
        time_boot_ms,
        lat,
        lon,
        alt,
        relative_alt: libm::roundf(p.z * 1e3) as i32,
        vx: centimetres_per_second(v.y),
        vy: centimetres_per_second(v.x),
        vz: centimetres_per_second(-v.z),
        hdg: (libm::roundf(heading_deg * 100.0) as u32 % 36_000) as u16,
    }
}

/// What the ground station is told about the vehicle besides the flight
/// code's output: the supervisor's mode and which sensors deliver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VehicleStatus {
    /// Arming and failsafe state.
    pub mode: Mode,
    /// Whether each of [`Sensor::ALL`] is delivering.
    pub sensors_delivering: [bool; 4],
}

impl VehicleStatus {
    /// Armed, every sensor delivering.
    pub const FLYING: VehicleStatus = VehicleStatus { mode: Mode::Armed, sensors_delivering: [true; 4] };
}

/// HEARTBEAT of a quadrotor (MAV_AUTOPILOT_GENERIC: not PX4 or ArduPilot,
/// so ground stations use no autopilot-specific mode names).
pub fn heartbeat(system_status: MavState, armed: bool) -> MavMessage {
    let armed = if armed { MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED } else { MavModeFlag::empty() };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed,
        system_status,
        mavlink_version: MAVLINK_VERSION,
    })
}

/// MAV_STATE of a mode: standby on the ground, active in flight (critical
/// once a fault is identified or a landing failsafe flies), emergency once
/// a failsafe has killed the motors.
pub fn system_state(mode: Mode, fault: bool) -> MavState {
    match mode {
        Mode::Disarmed => MavState::MAV_STATE_STANDBY,
        Mode::Armed if !fault => MavState::MAV_STATE_ACTIVE,
        Mode::Armed | Mode::Landing(_) => MavState::MAV_STATE_CRITICAL,
        Mode::Killed(_) => MavState::MAV_STATE_EMERGENCY,
    }
}

/// SYS_STATUS: the sensors the estimator fuses (present and enabled, healthy
/// while delivering), the estimator (healthy when aligned and not diverged),
/// and the motor outputs (enabled while armed). No battery monitor yet: its
/// fields say "unknown" as MAVLink defines it.
pub fn sys_status(out: &CascadeOutput, status: &VehicleStatus) -> MavMessage {
    let bit = |sensor: Sensor| match sensor {
        Sensor::Imu => {
            MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        }
        Sensor::Gps => MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS,
        Sensor::Magnetometer => MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG,
        Sensor::Barometer => MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
    };
    let ahrs = MavSysStatusSensor::MAV_SYS_STATUS_AHRS;
    let motors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
    let present = Sensor::ALL.into_iter().fold(ahrs | motors, |bits, sensor| bits | bit(sensor));
    let mut health = motors;
    for (sensor, delivering) in Sensor::ALL.into_iter().zip(status.sensors_delivering) {
        if delivering {
            health |= bit(sensor);
        }
    }
    if out.estimate.health.aligned && !out.estimate.health.diverged {
        health |= ahrs;
    }
    let motors_on = matches!(status.mode, Mode::Armed | Mode::Landing(_));
    let enabled = if motors_on { present } else { present & !motors };
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: present,
        onboard_control_sensors_enabled: enabled,
        onboard_control_sensors_health: health,
        load: 0,
        voltage_battery: u16::MAX,
        current_battery: -1,
        drop_rate_comm: 0,
        errors_comm: 0,
        errors_count1: 0,
        errors_count2: 0,
        errors_count3: 0,
        errors_count4: 0,
        battery_remaining: -1,
    })
}

/// COMMAND_ACK of `command`. Its target fields are MAVLink 2 extensions,
/// which the mavlink crate builds without (see quadftc-hil's `wire`), so
/// every ground station on the link sees it, as MAVLink 1 ones did.
pub fn command_ack(command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA { command, result })
}

/// A fixed-capacity text buffer for composing a STATUSTEXT without allocating.
#[derive(Clone, Copy, Debug)]
pub struct TextBuffer {
    bytes: [u8; STATUSTEXT_LEN],
    len: usize,
}

impl TextBuffer {
    /// An empty buffer.
    pub const fn new() -> Self {
        TextBuffer { bytes: [0; STATUSTEXT_LEN], len: 0 }
    }

    /// The text written so far (cut at 50 bytes, on a character boundary).
    pub fn as_str(&self) -> &str {
        // Only whole characters are ever copied in, so this cannot fail.
        core::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }

    /// A single-chunk STATUSTEXT of this text.
    pub fn status_text(&self, severity: MavSeverity) -> MavMessage {
        MavMessage::STATUSTEXT(STATUSTEXT_DATA { severity, text: self.bytes.into() })
    }
}

impl Default for TextBuffer {
    fn default() -> Self {
        Self::new()
    }
}

impl core::fmt::Write for TextBuffer {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for c in s.chars() {
            let mut utf8 = [0u8; 4];
            let encoded = c.encode_utf8(&mut utf8).as_bytes();
            if self.len + encoded.len() > STATUSTEXT_LEN {
                break;
            }
            self.bytes[self.len..self.len + encoded.len()].copy_from_slice(encoded);
            self.len += encoded.len();
        }
        Ok(())
    }
}

/// Decides and frames the messages of each control step.
#[derive(Clone, Copy, Debug)]
pub struct TelemetryLink {
    framer: Framer,
    control_rate_hz: u32,
    fault_reported: bool,
    second_fault_reported: bool,
    /// The emergency logic's phase and reason last reported.
    emergency_reported: (Phase, TransitionReason),
}

impl TelemetryLink {
    /// A link for a control loop at `control_rate_hz`, as MAVLink system `system_id`.
    pub fn new(system_id: u8, control_rate_hz: u32) -> Self {
        TelemetryLink {
            framer: Framer::new(system_id, AUTOPILOT_COMPONENT_ID),
            control_rate_hz,
            fault_reported: false,
            second_fault_reported: false,
            emergency_reported: (Phase::Nominal, TransitionReason::None),
        }
    }

    /// Frames `message` and hands the frame to `send`.
    pub fn send(&mut self, message: &MavMessage, send: &mut impl FnMut(&[u8])) {
        // Every message the link sends is one of quadftc-hil's `USED_MESSAGES`.
        if let Some(raw) = self.framer.frame(message) {
            send(raw.raw_bytes());
        }
    }

    /// Frames this step's messages and hands each frame to `send`: a
    /// HEARTBEAT and a SYS_STATUS each second, ATTITUDE, LOCAL_POSITION_NED
    /// and GLOBAL_POSITION_INT at [`ATTITUDE_RATE_HZ`]; and a
    /// STATUSTEXT once when a fault is identified (the rotor and loss),
    /// once when a second faulty rotor is confirmed, and at each of the
    /// emergency logic's transitions (the phase and why), so that the
    /// ground station's operator sees what the vehicle decided.
    pub fn after_step_with_status(
        &mut self,
        step: u32,
        out: &CascadeOutput,
        status: &VehicleStatus,
        mut send: impl FnMut(&[u8]),
    ) {
        let rate = self.control_rate_hz.max(1);
        let critical = MavSeverity::MAV_SEVERITY_CRITICAL;
        // A TextBuffer never fails; it cuts the text at 50 bytes.
        if let Some(identification) = out.fdi.identification.filter(|_| !self.fault_reported) {
            self.fault_reported = true;
            let mut text = TextBuffer::new();
            let _ = write!(
                text,
                "FDI: rotor {} lost {:.0}% at {:.2} s",
                identification.rotor,
                identification.loss * 100.0,
                identification.detected_at_s
            );
            self.send(&text.status_text(critical), &mut send);
        }
        if out.fdi.second_fault && !self.second_fault_reported {
            self.second_fault_reported = true;
            let mut text = TextBuffer::new();
            let _ = match out.fdi.second_rotor {
                Some(second) => write!(text, "FDI: second rotor {} lost {:.0}%", second.rotor, second.loss * 100.0),
                None => write!(text, "FDI: a second faulty rotor"),
            };
            self.send(&text.status_text(critical), &mut send);
        }
        let emergency = (out.emergency.phase, out.emergency.reason);
        if emergency != self.emergency_reported {
            self.emergency_reported = emergency;
            let mut text = TextBuffer::new();
            let _ = write!(text, "AELA: {}: {}", emergency.0.name(), emergency.1.name());
            self.send(&text.status_text(critical), &mut send);
        }
        if step.is_multiple_of((rate / HEARTBEAT_RATE_HZ).max(1)) {
            let armed = matches!(status.mode, Mode::Armed | Mode::Landing(_));
            self.send(&heartbeat(system_state(status.mode, self.fault_reported), armed), &mut send);
        }
        if step.is_multiple_of((rate / SYS_STATUS_RATE_HZ).max(1)) {
            self.send(&sys_status(out, status), &mut send);
        }
        if step.is_multiple_of((rate / ATTITUDE_RATE_HZ).max(1)) {
            let time_boot_ms = (u64::from(step) * 1000 / u64::from(rate)) as u32;
            self.send(&MavMessage::ATTITUDE(attitude_ned(out, time_boot_ms)), &mut send);
            self.send(&MavMessage::LOCAL_POSITION_NED(local_position_ned(out, time_boot_ms)), &mut send);
            self.send(&MavMessage::GLOBAL_POSITION_INT(global_position_int(out, time_boot_ms)), &mut send);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_flight::Cascade;
    use quadftc_flight::CascadeConfig;
    use quadftc_flight::fdi::Identification;
    use quadftc_flight::math::Vec3;
    use quadftc_flight::measurements::SensorInputs;
    use quadftc_flight::trajectory::Trajectory;
    use quadftc_flight::vehicle::S500;
    use quadftc_hil::wire::messages_in;

    fn output() -> CascadeOutput {
        let config = CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::zeros(), yaw_rad: 0.0 });
        Cascade::new(config).expect("S500 is valid").update(&SensorInputs::default(), 0.01)
    }

    /// The step's frames, parsed back by the mavlink crate.
    fn messages(link: &mut TelemetryLink, step: u32, out: &CascadeOutput) -> Vec<MavMessage> {
        let mut bytes = Vec::new();
        link.after_step_with_status(step, out, &VehicleStatus::FLYING, |frame| bytes.extend_from_slice(frame));
        messages_in(&bytes).collect()
    }

    fn text(message: &MavMessage) -> Option<String> {
        match message {
            MavMessage::STATUSTEXT(s) => Some(s.text.to_str().expect("UTF-8").to_string()),
            _ => None,
        }
    }

    #[test]
    fn heartbeat_and_status_each_second_attitude_and_position_at_ten_hertz() {
        let mut link = TelemetryLink::new(1, 100);
        let out = output();
        let mut counts = [0; 5];
        for step in 0..200 {
            for message in messages(&mut link, step, &out) {
                let kind = match message {
                    MavMessage::HEARTBEAT(h) => {
                        assert_eq!(
                            (h.mavtype, h.system_status),
                            (MavType::MAV_TYPE_QUADROTOR, MavState::MAV_STATE_ACTIVE)
                        );
                        assert!(h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
                        0
                    }
                    MavMessage::SYS_STATUS(_) => 1,
                    MavMessage::ATTITUDE(_) => 2,
                    MavMessage::LOCAL_POSITION_NED(_) => 3,
                    MavMessage::GLOBAL_POSITION_INT(_) => 4,
                    other => panic!("unexpected {other:?}"),
                };
                counts[kind] += 1;
            }
        }
        assert_eq!(counts, [2, 2, 20, 20, 20]);
    }

    #[test]
    fn the_status_says_what_is_armed_and_healthy() {
        use crate::supervisor::FailsafeReason;
        let mut out = output();
        out.estimate.health.aligned = true;
        let status = VehicleStatus { mode: Mode::Disarmed, sensors_delivering: [true, false, true, true] };
        let MavMessage::SYS_STATUS(s) = sys_status(&out, &status) else { panic!("a SYS_STATUS") };
        let gps = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS;
        let motors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
        assert!(s.onboard_control_sensors_present.contains(gps) && !s.onboard_control_sensors_health.contains(gps));
        assert!(s.onboard_control_sensors_health.contains(MavSysStatusSensor::MAV_SYS_STATUS_AHRS));
        assert!(!s.onboard_control_sensors_enabled.contains(motors), "disarmed: the outputs are off");
        // Each mode's MAV_STATE, and the armed flag.
        let landing = Mode::Landing(FailsafeReason::GroundStationLost);
        let killed = Mode::Killed(FailsafeReason::EstimatorDiverged);
        let states = [Mode::Disarmed, Mode::Armed, landing, killed].map(|mode| system_state(mode, false));
        use MavState::*;
        assert_eq!(states, [MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY]);
        assert_eq!(system_state(Mode::Armed, true), MAV_STATE_CRITICAL, "a fault identified");
        let MavMessage::HEARTBEAT(h) = heartbeat(MAV_STATE_STANDBY, false) else { panic!("a HEARTBEAT") };
        assert!(!h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    }

    #[test]
    fn positions_are_converted_to_ned_and_to_the_home_origin() {
        let mut out = output();
        out.estimate.position_world_m = Vec3::new(100.0, 200.0, 10.0);
        out.estimate.velocity_world_mps = Vec3::new(1.0, 2.0, -0.5);
        out.estimate.euler.yaw_rad = 0.0;
        let local = local_position_ned(&out, 7);
        assert_eq!((local.x, local.y, local.z, local.vx, local.vy, local.vz), (200.0, 100.0, -10.0, 2.0, 1.0, 0.5));
        let global = global_position_int(&out, 7);
        // 200 m north is 200 / 6378137 rad = 0.0017966°; 100 m east at 47.4° is 0.0013284°.
        assert_eq!((global.lat, global.lon), (473_995_386, 85_469_211));
        assert_eq!((global.alt, global.relative_alt), (498_000, 10_000));
        assert_eq!((global.vx, global.vy, global.vz), (200, 100, 50));
        assert_eq!(global.hdg, 9000, "facing east");
    }

    #[test]
    fn a_fault_is_reported_once_and_marks_the_system_critical() {
        let mut link = TelemetryLink::new(1, 100);
        let mut out = output();
        out.fdi.identification =
            Some(Identification { rotor: 2, loss: 0.4, loss_at_detection: 0.38, samples: 1, detected_at_s: 10.01 });
        let first = messages(&mut link, 0, &out);
        assert_eq!(text(&first[0]).as_deref(), Some("FDI: rotor 2 lost 40% at 10.01 s"));
        assert!(matches!(&first[1], MavMessage::HEARTBEAT(h) if h.system_status == MavState::MAV_STATE_CRITICAL));
        let later = messages(&mut link, 100, &out);
        assert!(later.iter().all(|m| text(m).is_none()), "no second STATUSTEXT");
    }

    #[test]
    fn a_second_fault_and_each_emergency_transition_are_reported_once() {
        use quadftc_flight::fdi::SecondRotor;
        let mut link = TelemetryLink::new(1, 100);
        let mut out = output();
        out.fdi.second_fault = true;
        out.fdi.second_rotor = Some(SecondRotor { rotor: 4, loss: 0.4 });
        out.emergency.phase = Phase::SafeCrash;
        out.emergency.reason = TransitionReason::SecondFault;
        let texts: Vec<String> =
            (1..3).flat_map(|step| messages(&mut link, step, &out)).filter_map(|m| text(&m)).collect();
        assert_eq!(texts, ["FDI: second rotor 4 lost 40%", "AELA: safe crash: second fault"]);
        out.emergency.reason = TransitionReason::MotorsCut;
        let texts: Vec<String> = messages(&mut link, 3, &out).iter().filter_map(text).collect();
        assert_eq!(texts, ["AELA: safe crash: motors cut"], "the cut is a new transition");
    }

    #[test]
    fn attitude_is_converted_to_ned() {
        let mut out = output();
        out.estimate.euler.roll_rad = 0.1;
        out.estimate.euler.pitch_rad = 0.2;
        out.estimate.euler.yaw_rad = 0.0;
        out.estimate.angular_velocity_body_radps = Vec3::new(1.0, 2.0, 3.0);
        let a = attitude_ned(&out, 5);
        assert_eq!((a.roll, a.pitch), (0.1, -0.2));
        // Facing east is a heading of 90° clockwise from north.
        assert!((a.yaw - FRAC_PI_2).abs() < 1e-6);
        assert_eq!((a.rollspeed, a.pitchspeed, a.yawspeed), (1.0, -2.0, -3.0));
    }

    #[test]
    fn status_text_is_cut_at_fifty_bytes_on_a_character_boundary() {
        let mut text = TextBuffer::new();
        write!(text, "{}", "é".repeat(30)).unwrap();
        assert_eq!(text.as_str().len(), 50);
        assert_eq!(text.as_str().chars().count(), 25);
    }
}
