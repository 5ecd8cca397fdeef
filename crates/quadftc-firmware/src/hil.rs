//! The firmware's hardware-in-the-loop mode: the flight code flies on the
//! simulator's sensors, received over MAVLink, and answers each control
//! period in lockstep (quadftc-hil's exchange), then sends the telemetry a
//! ground station sees (HEARTBEAT, ATTITUDE, STATUSTEXT). Plain logic over
//! parsed messages and frames to send, so that the host tests it; the
//! binaries add the byte link.

use quadftc_flight::{Cascade, CascadeConfig, CascadeError, CascadeOutput};
use quadftc_hil::MavMessage;
use quadftc_hil::lockstep::Responder;
use quadftc_hil::wire::{Framer, answer};

use crate::link::{AUTOPILOT_COMPONENT_ID, TelemetryLink};

/// The flight code behind the lockstep exchange.
#[derive(Clone, Debug)]
pub struct HilFirmware {
    cascade: Cascade,
    dt_s: f32,
    responder: Responder,
    framer: Framer,
    telemetry: TelemetryLink,
}

impl HilFirmware {
    /// The flight code of `config` at a control period of `control_period_s`,
    /// as MAVLink system `system_id`.
    pub fn new(config: CascadeConfig, control_period_s: f32, system_id: u8) -> Result<Self, CascadeError> {
        let control_rate_hz = libm::roundf(1.0 / control_period_s) as u32;
        Ok(HilFirmware {
            cascade: Cascade::new(config)?,
            dt_s: control_period_s,
            responder: Responder::new(),
            framer: Framer::new(system_id, AUTOPILOT_COMPONENT_ID),
            telemetry: TelemetryLink::new(system_id, control_rate_hz),
        })
    }

    /// Takes one received message and hands `send` the frames to send: a
    /// period's answer once its burst is complete (again, unchanged, for a
    /// burst sent again), and after each new step its telemetry.
    pub fn receive(&mut self, message: &MavMessage, mut send: impl FnMut(&[u8])) {
        let (cascade, dt_s) = (&mut self.cascade, self.dt_s);
        let mut flown: Option<CascadeOutput> = None;
        let reply = self.responder.accept(message, |period| {
            let out = cascade.update_with_report(&period.inputs, period.report.as_ref(), dt_s);
            flown = Some(out);
            answer(period.time_usec, &out, true)
        });
        for message in reply.into_iter().flatten() {
            send(self.framer.frame(message).raw_bytes());
        }
        if let Some(out) = flown {
            let step = self.responder.steps().saturating_sub(1) as u32;
            self.telemetry.after_step(step, &out, send);
        }
    }

    /// Control periods flown.
    pub fn steps(&self) -> u64 {
        self.responder.steps()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_flight::math::Vec3;
    use quadftc_flight::measurements::{ImuMeasurement, SensorInputs};
    use quadftc_flight::trajectory::Trajectory;
    use quadftc_flight::vehicle::S500;
    use quadftc_hil::wire::{AnswerCollector, SensorBurst, messages_in};

    fn firmware() -> HilFirmware {
        let config = CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::ZERO, yaw_rad: 0.0 });
        HilFirmware::new(config, 0.01, 1).expect("S500 is valid")
    }

    /// What the firmware sends for `burst`, parsed back.
    fn replies(firmware: &mut HilFirmware, burst: &SensorBurst) -> Vec<MavMessage> {
        let mut framer = Framer::new(1, 200);
        let mut bytes = Vec::new();
        for message in burst.messages() {
            let raw = framer.frame(message);
            for received in messages_in(raw.raw_bytes()) {
                firmware.receive(&received, |frame| bytes.extend_from_slice(frame));
            }
        }
        messages_in(&bytes).collect()
    }

    #[test]
    fn each_period_is_answered_once_and_again_unchanged() {
        let mut firmware = firmware();
        let hover = ImuMeasurement {
            angular_velocity_body_radps: Vec3::ZERO,
            specific_force_body_mps2: Vec3::new(0.0, 0.0, 9.81),
        };
        let inputs = SensorInputs { imu: Some(hover), ..SensorInputs::default() };
        let burst = SensorBurst::new(0, &inputs, None);
        let first = replies(&mut firmware, &burst);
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
        let again = replies(&mut firmware, &burst);
        assert_eq!(answer(&again), Some(flown));
        assert_eq!(again.len(), 2, "the answer's two messages only");
        assert_eq!(firmware.steps(), 1);
        // The next period is a new step.
        replies(&mut firmware, &SensorBurst::new(10_000, &inputs, None));
        assert_eq!(firmware.steps(), 2);
    }
}
