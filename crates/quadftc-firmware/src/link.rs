//! The telemetry link: which MAVLink messages the board sends after each
//! control step, converted from the flight code's frames (world x east,
//! y north, z up; body x forward, y left, z up) to MAVLink's (NED, FRD),
//! framed by the mavlink crate (generated from common.xml).

use core::f32::consts::FRAC_PI_2;
use core::fmt::Write;

use quadftc_flight::CascadeOutput;
use quadftc_flight::emergency::{Phase, TransitionReason};
use quadftc_flight::math::wrap_angle_rad;
use quadftc_hil::MavMessage;
use quadftc_hil::mavlink::dialects::common::{
    ATTITUDE_DATA, HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavSeverity, MavState, MavType, STATUSTEXT_DATA,
};
use quadftc_hil::wire::Framer;

/// HEARTBEAT rate, what MAVLink expects of every system `[Hz]`.
pub const HEARTBEAT_RATE_HZ: u32 = 1;
/// ATTITUDE rate, enough for a ground station's horizon `[Hz]`.
pub const ATTITUDE_RATE_HZ: u32 = 10;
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

/// HEARTBEAT of an armed quadrotor (MAV_AUTOPILOT_GENERIC: not PX4 or
/// ArduPilot, so ground stations use no autopilot-specific mode names).
pub fn heartbeat(system_status: MavState) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status,
        mavlink_version: MAVLINK_VERSION,
    })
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
        send(self.framer.frame(message).raw_bytes());
    }

    /// Frames this step's messages and hands each frame to `send`: a
    /// HEARTBEAT each second, ATTITUDE at [`ATTITUDE_RATE_HZ`]; and a
    /// STATUSTEXT once when a fault is identified (the rotor and loss),
    /// once when a second faulty rotor is confirmed, and at each of the
    /// emergency logic's transitions (the phase and why), so that the
    /// ground station's operator sees what the vehicle decided.
    pub fn after_step(&mut self, step: u32, out: &CascadeOutput, mut send: impl FnMut(&[u8])) {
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
            let status = if self.fault_reported { MavState::MAV_STATE_CRITICAL } else { MavState::MAV_STATE_ACTIVE };
            self.send(&heartbeat(status), &mut send);
        }
        if step.is_multiple_of((rate / ATTITUDE_RATE_HZ).max(1)) {
            let time_boot_ms = (u64::from(step) * 1000 / u64::from(rate)) as u32;
            self.send(&MavMessage::ATTITUDE(attitude_ned(out, time_boot_ms)), &mut send);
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
        let config = CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::ZERO, yaw_rad: 0.0 });
        Cascade::new(config).expect("S500 is valid").update(&SensorInputs::default(), 0.01)
    }

    /// The step's frames, parsed back by the mavlink crate.
    fn messages(link: &mut TelemetryLink, step: u32, out: &CascadeOutput) -> Vec<MavMessage> {
        let mut bytes = Vec::new();
        link.after_step(step, out, |frame| bytes.extend_from_slice(frame));
        messages_in(&bytes).collect()
    }

    fn text(message: &MavMessage) -> Option<String> {
        match message {
            MavMessage::STATUSTEXT(s) => Some(s.text.to_str().expect("UTF-8").to_string()),
            _ => None,
        }
    }

    #[test]
    fn heartbeat_each_second_attitude_at_ten_hertz() {
        let mut link = TelemetryLink::new(1, 100);
        let out = output();
        let (mut heartbeats, mut attitudes) = (0, 0);
        for step in 0..200 {
            for message in messages(&mut link, step, &out) {
                match message {
                    MavMessage::HEARTBEAT(h) => {
                        heartbeats += 1;
                        assert_eq!(
                            (h.mavtype, h.system_status),
                            (MavType::MAV_TYPE_QUADROTOR, MavState::MAV_STATE_ACTIVE)
                        );
                    }
                    MavMessage::ATTITUDE(_) => attitudes += 1,
                    other => panic!("unexpected {other:?}"),
                }
            }
        }
        assert_eq!((heartbeats, attitudes), (2, 20));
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
