//! The telemetry link: which MAVLink messages the board sends after each
//! control step, converted from the flight code's frames (world x east,
//! y north, z up; body x forward, y left, z up) to MAVLink's (NED, FRD).

use core::f32::consts::FRAC_PI_2;
use core::fmt::Write;

use quadftc_flight::CascadeOutput;
use quadftc_flight::emergency::{Phase, TransitionReason};
use quadftc_flight::math::wrap_angle_rad;

use crate::mavlink::{
    ATTITUDE, Attitude, HEARTBEAT, MAV_SEVERITY_CRITICAL, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL, MAX_FRAME_LEN,
    STATUSTEXT, Sender, TextBuffer, attitude_payload, heartbeat_payload, statustext_payload,
};

/// HEARTBEAT rate, what MAVLink expects of every system `[Hz]`.
pub const HEARTBEAT_RATE_HZ: u32 = 1;
/// ATTITUDE rate, enough for a ground station's horizon `[Hz]`.
pub const ATTITUDE_RATE_HZ: u32 = 10;

/// The estimate as MAVLink's ATTITUDE: roll keeps its sign (both frames
/// have x forward); pitch and the y, z rates flip with the body's y and z;
/// the heading turns from "from east, counter-clockwise" to "from north,
/// clockwise".
pub fn attitude_ned(out: &CascadeOutput, time_boot_ms: u32) -> Attitude {
    let euler = out.estimate.euler;
    let rates = out.estimate.angular_velocity_body_radps;
    Attitude {
        time_boot_ms,
        roll_rad: euler.roll_rad,
        pitch_rad: -euler.pitch_rad,
        yaw_rad: wrap_angle_rad(FRAC_PI_2 - euler.yaw_rad),
        roll_rate_radps: rates.x,
        pitch_rate_radps: -rates.y,
        yaw_rate_radps: -rates.z,
    }
}

/// Decides and frames the messages of each control step.
#[derive(Clone, Copy, Debug)]
pub struct TelemetryLink {
    sender: Sender,
    control_rate_hz: u32,
    fault_reported: bool,
    second_fault_reported: bool,
    /// The emergency logic's phase and reason last reported.
    emergency_reported: (Phase, TransitionReason),
}

impl TelemetryLink {
    /// A link for a control loop at `control_rate_hz`, as MAVLink system `system_id`.
    pub const fn new(system_id: u8, control_rate_hz: u32) -> Self {
        TelemetryLink {
            sender: Sender::new(system_id),
            control_rate_hz,
            fault_reported: false,
            second_fault_reported: false,
            emergency_reported: (Phase::Nominal, TransitionReason::None),
        }
    }

    /// Frames a STATUSTEXT of severity CRITICAL and hands it to `send`.
    fn status_text(&mut self, text: &TextBuffer, send: &mut impl FnMut(&[u8])) {
        let mut frame = [0u8; MAX_FRAME_LEN];
        let n = self.sender.frame(STATUSTEXT, &statustext_payload(MAV_SEVERITY_CRITICAL, text.as_str()), &mut frame);
        send(&frame[..n]);
    }

    /// Frames this step's messages and hands each frame to `send`: a
    /// HEARTBEAT each second, ATTITUDE at [`ATTITUDE_RATE_HZ`]; and a
    /// STATUSTEXT once when a fault is identified (the rotor and loss),
    /// once when a second faulty rotor is confirmed, and at each of the
    /// emergency logic's transitions (the phase and why), so that the
    /// ground station's operator sees what the vehicle decided.
    pub fn after_step(&mut self, step: u32, out: &CascadeOutput, mut send: impl FnMut(&[u8])) {
        let mut frame = [0u8; MAX_FRAME_LEN];
        let rate = self.control_rate_hz.max(1);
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
            self.status_text(&text, &mut send);
        }
        if out.fdi.second_fault && !self.second_fault_reported {
            self.second_fault_reported = true;
            let mut text = TextBuffer::new();
            let _ = match out.fdi.second_rotor {
                Some(second) => write!(text, "FDI: second rotor {} lost {:.0}%", second.rotor, second.loss * 100.0),
                None => write!(text, "FDI: a second faulty rotor"),
            };
            self.status_text(&text, &mut send);
        }
        let emergency = (out.emergency.phase, out.emergency.reason);
        if emergency != self.emergency_reported {
            self.emergency_reported = emergency;
            let mut text = TextBuffer::new();
            let _ = write!(text, "AELA: {}: {}", emergency.0.name(), emergency.1.name());
            self.status_text(&text, &mut send);
        }
        if step.is_multiple_of((rate / HEARTBEAT_RATE_HZ).max(1)) {
            let status = if self.fault_reported { MAV_STATE_CRITICAL } else { MAV_STATE_ACTIVE };
            let n = self.sender.frame(HEARTBEAT, &heartbeat_payload(status), &mut frame);
            send(&frame[..n]);
        }
        if step.is_multiple_of((rate / ATTITUDE_RATE_HZ).max(1)) {
            let time_boot_ms = (u64::from(step) * 1000 / u64::from(rate)) as u32;
            let n = self.sender.frame(ATTITUDE, &attitude_payload(&attitude_ned(out, time_boot_ms)), &mut frame);
            send(&frame[..n]);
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

    fn output() -> CascadeOutput {
        let config = CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::ZERO, yaw_rad: 0.0 });
        Cascade::new(config).expect("S500 is valid").update(&SensorInputs::default(), 0.01)
    }

    fn message_ids(link: &mut TelemetryLink, step: u32, out: &CascadeOutput) -> Vec<u32> {
        let mut ids = Vec::new();
        link.after_step(step, out, |frame| ids.push(u32::from_le_bytes([frame[7], frame[8], frame[9], 0])));
        ids
    }

    #[test]
    fn heartbeat_each_second_attitude_at_ten_hertz() {
        let mut link = TelemetryLink::new(1, 100);
        let out = output();
        let counts = (0..200).fold([0; 2], |mut counts, step| {
            for id in message_ids(&mut link, step, &out) {
                counts[usize::from(id == 30)] += 1;
            }
            counts
        });
        assert_eq!(counts, [2, 20]);
    }

    #[test]
    fn a_fault_is_reported_once_and_marks_the_system_critical() {
        let mut link = TelemetryLink::new(1, 100);
        let mut out = output();
        out.fdi.identification =
            Some(Identification { rotor: 2, loss: 0.4, loss_at_detection: 0.38, samples: 1, detected_at_s: 10.01 });
        let mut frames = Vec::new();
        link.after_step(0, &out, |frame| frames.push(frame.to_vec()));
        assert_eq!(frames[0][7], 253, "STATUSTEXT first");
        let text = core::str::from_utf8(&frames[0][11..frames[0].len() - 2]).unwrap();
        assert_eq!(text, "FDI: rotor 2 lost 40% at 10.01 s");
        assert_eq!(frames[1][7], 0);
        assert_eq!(frames[1][10 + 7], MAV_STATE_CRITICAL);
        assert_eq!(message_ids(&mut link, 100, &out), [0, 30], "no second STATUSTEXT");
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
        let mut texts = Vec::new();
        for step in 1..3 {
            link.after_step(step, &out, |frame| {
                if frame[7] == 253 {
                    texts.push(String::from_utf8_lossy(&frame[11..frame.len() - 2]).trim_end_matches('\0').to_string());
                }
            });
        }
        assert_eq!(texts, ["FDI: second rotor 4 lost 40%", "AELA: safe crash: second fault"]);
        out.emergency.reason = TransitionReason::MotorsCut;
        let ids = message_ids(&mut link, 3, &out);
        assert_eq!(ids, [253], "the cut is a new transition");
    }

    #[test]
    fn attitude_is_converted_to_ned() {
        let mut out = output();
        out.estimate.euler.roll_rad = 0.1;
        out.estimate.euler.pitch_rad = 0.2;
        out.estimate.euler.yaw_rad = 0.0;
        out.estimate.angular_velocity_body_radps = Vec3::new(1.0, 2.0, 3.0);
        let a = attitude_ned(&out, 5);
        assert_eq!((a.roll_rad, a.pitch_rad), (0.1, -0.2));
        // Facing east is a heading of 90° clockwise from north.
        assert!((a.yaw_rad - FRAC_PI_2).abs() < 1e-6);
        assert_eq!((a.roll_rate_radps, a.pitch_rate_radps, a.yaw_rate_radps), (1.0, -2.0, -3.0));
    }
}
