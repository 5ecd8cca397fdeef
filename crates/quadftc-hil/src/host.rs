//! The simulator's side of the exchange: a [`FlightComputer`] at the other
//! end of a [`Link`], for `Simulation::with_flight_computer`. Each step
//! sends the period's burst and waits for its answer, sending the burst
//! again when none came within the link's timeout.

use mavlink::dialects::common::MavMessage;
use quadftc_flight::emergency::{LandingReport, Phase};
use quadftc_flight::fdi::{Identification, SecondRotor};
use quadftc_flight::measurements::SensorInputs;
use quadftc_sim::simulation::{FlightComputer, FlightStep};
use quadftc_sim::telemetry::FlightRecord;

use crate::wire::{Answer, AnswerCollector, Framer, SensorBurst, code};

/// A byte link to the flight computer that hands back parsed messages.
pub trait Link {
    /// Why the link failed.
    type Error;
    /// Sends one frame.
    fn send(&mut self, frame: &[u8]) -> Result<(), Self::Error>;
    /// The next message received, or `None` when none came within the
    /// link's timeout.
    fn receive(&mut self) -> Result<Option<MavMessage>, Self::Error>;
    /// A STATUSTEXT the flight computer sent (a fault identified, the
    /// emergency logic's decisions, a failsafe), for the operator, with the
    /// period being exchanged when it arrived (telemetry follows its
    /// period's answer, so that is usually the next one); ignored by default.
    fn status_text(&mut self, time_usec: u64, text: &str) {
        let _ = (time_usec, text);
    }
}

/// A byte stream to the flight computer (a TCP socket, a serial device, the
/// browser's serial port), read through the mavlink crate: the link of
/// `quadftc hil` and of the playground's "Connect a board". The stream's
/// reads give up after the answer's timeout with `WouldBlock`, `TimedOut`
/// or `UnexpectedEof`, which is a period without an answer; `on_status`
/// takes the flight computer's STATUSTEXTs with the period being exchanged.
#[cfg(feature = "std")]
pub struct StreamLink<S: std::io::Read + std::io::Write, F: FnMut(u64, &str)> {
    reader: mavlink::MavlinkReader<S>,
    on_status: F,
}

#[cfg(feature = "std")]
impl<S: std::io::Read + std::io::Write, F: FnMut(u64, &str)> StreamLink<S, F> {
    /// The link over `stream`, its STATUSTEXTs handed to `on_status`.
    pub fn new(stream: S, on_status: F) -> Self {
        StreamLink { reader: mavlink::MavlinkReader::new(stream), on_status }
    }
}

#[cfg(feature = "std")]
impl<S: std::io::Read + std::io::Write, F: FnMut(u64, &str)> Link for StreamLink<S, F> {
    type Error = std::io::Error;

    fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
        std::io::Write::write_all(self.reader.get_mut(), frame)
    }

    fn receive(&mut self) -> std::io::Result<Option<MavMessage>> {
        use mavlink::error::MessageReadError;
        use std::io::ErrorKind;
        loop {
            match self.reader.read_message::<MavMessage>(mavlink::MavlinkVersion::V2) {
                Ok((_, message)) => return Ok(Some(message)),
                Err(MessageReadError::Io(e))
                    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::UnexpectedEof) =>
                {
                    return Ok(None);
                }
                Err(MessageReadError::Io(e)) => return Err(e),
                // A frame of a message this dialect does not know: not ours.
                Err(_) => continue,
            }
        }
    }

    fn status_text(&mut self, time_usec: u64, text: &str) {
        (self.on_status)(time_usec, text);
    }
}

/// Why a run through the link stopped.
#[derive(Debug, PartialEq, Eq)]
pub enum HilError<E> {
    /// The link failed.
    Link(E),
    /// The period's burst went out this many times without an answer.
    NoAnswer {
        /// The period's `time_usec`.
        time_usec: u64,
        /// Bursts sent.
        attempts: u32,
    },
    /// An answer carried a code the flight code does not have.
    BadAnswer {
        /// The period's `time_usec`.
        time_usec: u64,
    },
}

/// MAVLink system id of the simulator (PX4's simulators use the vehicle's).
pub const SIMULATOR_SYSTEM_ID: u8 = 1;
/// MAVLink component id of the simulator (MAV_COMP_ID_MISSIONPLANNER's
/// neighbour, unused by autopilots: 190 is the ground station's, 200 is free).
pub const SIMULATOR_COMPONENT_ID: u8 = 200;

/// Messages taken while waiting for one answer before the burst goes out
/// again: far more than the flight computer sends per period (its answer
/// and a few telemetry messages), so that a stream of other messages
/// cannot hold the exchange forever.
const MESSAGES_PER_ATTEMPT: u32 = 64;

/// The flight code on a flight computer at the other end of `link`.
#[derive(Debug)]
pub struct HilComputer<L: Link> {
    link: L,
    framer: Framer,
    control_period_us: u64,
    /// Periods flown.
    steps: u64,
    max_attempts: u32,
    resends: u64,
    error: Option<HilError<L::Error>>,
}

impl<L: Link> HilComputer<L> {
    /// Flies through `link` at a control period of `control_period_s`;
    /// gives up on a period after `max_attempts` bursts without an answer.
    pub fn new(link: L, control_period_s: f64, max_attempts: u32) -> Self {
        HilComputer {
            link,
            framer: Framer::new(SIMULATOR_SYSTEM_ID, SIMULATOR_COMPONENT_ID),
            control_period_us: libm::round(control_period_s * 1e6) as u64,
            steps: 0,
            max_attempts: max_attempts.max(1),
            resends: 0,
            error: None,
        }
    }

    /// Why the exchange stopped, once it has.
    pub fn error(&self) -> Option<&HilError<L::Error>> {
        self.error.as_ref()
    }

    /// Bursts sent again for want of an answer.
    pub fn resends(&self) -> u64 {
        self.resends
    }

    /// The link.
    pub fn link(&self) -> &L {
        &self.link
    }

    /// The link, once the run is over.
    pub fn into_link(self) -> L {
        self.link
    }

    /// One period's exchange.
    fn exchange(&mut self, time_usec: u64, burst: &SensorBurst) -> Result<Answer, HilError<L::Error>> {
        for attempt in 0..self.max_attempts {
            if attempt > 0 {
                self.resends += 1;
            }
            for message in burst.messages() {
                // A burst holds only messages of the exchange, which all frame.
                if let Some(raw) = self.framer.frame(message) {
                    self.link.send(raw.raw_bytes()).map_err(HilError::Link)?;
                }
            }
            let mut answer = AnswerCollector::new(time_usec);
            for _ in 0..MESSAGES_PER_ATTEMPT {
                let Some(message) = self.link.receive().map_err(HilError::Link)? else { break };
                if let Some(answer) = answer.accept(&message) {
                    return Ok(answer);
                }
                if let MavMessage::STATUSTEXT(status) = &message {
                    self.link.status_text(time_usec, status.text.to_str().unwrap_or("(not UTF-8)"));
                }
            }
        }
        Err(HilError::NoAnswer { time_usec, attempts: self.max_attempts })
    }
}

/// What the simulation keeps of an answer; `None` if a code is not the flight code's.
pub fn flight_step(answer: &Answer) -> Option<FlightStep> {
    let v = answer.values.0.map(f64::from);
    let f = &answer.values.0;
    let three = |at: usize| [v[at], v[at + 1], v[at + 2]];
    let four = |at: usize| [v[at], v[at + 1], v[at + 2], v[at + 3]];
    let record = FlightRecord {
        est_position_m: three(0),
        est_velocity_mps: three(3),
        est_euler_rad: three(6),
        est_body_rates_radps: three(9),
        est_rotor_speeds_rpm: four(12),
        virtual_inputs: four(16),
        rotor_cmd_rpm: answer.rotor_speed_cmd_rpm.map(f64::from),
        ref_position_m: three(20),
        ref_euler_rad: three(23),
        ref_body_rates_radps: three(26),
        loss_estimate: four(29),
        fdi_jump_degps: [v[33], v[34]],
        emergency_phase: v[35],
        emergency_reason: v[36],
        site_m: [v[37], v[38]],
        site_report: v[52],
    };
    let identification = match f[40].is_nan() {
        true => None,
        false => Some(Identification {
            rotor: code(f[40])?,
            loss: f[41],
            loss_at_detection: f[42],
            samples: f[43] as u32,
            detected_at_s: f[44],
        }),
    };
    let second_rotor = match f[46].is_nan() {
        true => None,
        false => Some(SecondRotor { rotor: code(f[46])?, loss: f[47] }),
    };
    Some(FlightStep {
        record,
        rotor_at_limit: [f[48], f[49], f[50], f[51]].map(|x| x != 0.0),
        identification,
        second_fault: f[45] != 0.0,
        second_rotor,
        emergency_phase: Phase::from_code(code(f[35])?)?,
        site_world_m: (!f[37].is_nan()).then_some([f[37], f[38]]),
        site_clearance_m: (!f[39].is_nan()).then_some(f[39]),
    })
}

impl<L: Link> FlightComputer for HilComputer<L> {
    /// One period through the link. Once the exchange has failed (see
    /// [`HilComputer::error`]) the step has no values (NaN), which ends the
    /// run as a numerical failure at its last record; the caller reports
    /// the link's error instead.
    fn update(&mut self, inputs: &SensorInputs, report: Option<&LandingReport>, _dt_s: f32) -> FlightStep {
        let stopped = FlightStep {
            record: FlightRecord::default(),
            rotor_at_limit: [false; 4],
            identification: None,
            second_fault: false,
            second_rotor: None,
            emergency_phase: Phase::Nominal,
            site_world_m: None,
            site_clearance_m: None,
        };
        if self.error.is_some() {
            return stopped;
        }
        let time_usec = self.steps * self.control_period_us;
        self.steps += 1;
        let burst = SensorBurst::new(time_usec, inputs, report);
        match self.exchange(time_usec, &burst) {
            Ok(answer) => match flight_step(&answer) {
                Some(step) => step,
                None => {
                    self.error = Some(HilError::BadAnswer { time_usec });
                    stopped
                }
            },
            Err(error) => {
                self.error = Some(error);
                stopped
            }
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate alloc;
    extern crate std;
    use alloc::collections::VecDeque;
    use alloc::vec::Vec;

    use quadftc_flight::Cascade;
    use quadftc_sim::scenario::ControllerConfig;
    use quadftc_sim::telemetry::telemetry_digest;
    use quadftc_sim::{Scenario, Simulation, preset};

    use super::*;
    use crate::lockstep::Responder;
    use crate::wire::{answer, messages_in};

    /// What the link does to the frames that cross it, both ways.
    #[derive(Clone, Copy, Debug)]
    struct Faults {
        /// Every n-th frame is lost (0: none).
        drop_every: u64,
        /// Every n-th frame is held back (0: none)…
        delay_every: u64,
        /// …until this many more frames have crossed.
        delay_by: usize,
    }

    /// A flight computer (the flight code behind a [`Responder`]) at the
    /// other end of a link that loses and delays frames, each frame
    /// parsed by the mavlink crate on arrival.
    struct LossyLink {
        cascade: Cascade,
        dt_s: f32,
        responder: Responder,
        framer: Framer,
        faults: Faults,
        frames: u64,
        held: Vec<(usize, Vec<u8>, bool)>,
        to_host: VecDeque<MavMessage>,
        lost: u64,
        delayed: u64,
    }

    impl LossyLink {
        fn new(scenario: &Scenario, faults: Faults) -> Self {
            let ControllerConfig::Cascade(settings) = &scenario.controller else { panic!("the flight code flies") };
            let config = settings.to_flight(&scenario.believed_vehicle(), &scenario.initial, scenario.control_period_s);
            LossyLink {
                cascade: Cascade::new(config).expect("valid"),
                dt_s: scenario.control_period_s as f32,
                responder: Responder::new(),
                framer: Framer::new(1, 1),
                faults,
                frames: 0,
                held: Vec::new(),
                to_host: VecDeque::new(),
                lost: 0,
                delayed: 0,
            }
        }

        /// A frame crossing the link, towards the flight computer or back.
        fn cross(&mut self, frame: Vec<u8>, to_computer: bool) {
            self.frames += 1;
            let f = self.faults;
            if f.drop_every > 0 && self.frames.is_multiple_of(f.drop_every) {
                self.lost += 1;
            } else if f.delay_every > 0 && self.frames.is_multiple_of(f.delay_every) {
                self.delayed += 1;
                self.held.push((f.delay_by, frame, to_computer));
            } else {
                self.arrive(&frame, to_computer);
            }
            for held in &mut self.held {
                held.0 = held.0.saturating_sub(1);
            }
            let (due, kept): (Vec<_>, Vec<_>) = self.held.drain(..).partition(|held| held.0 == 0);
            self.held = kept;
            for (_, frame, to_computer) in due {
                self.arrive(&frame, to_computer);
            }
        }

        fn arrive(&mut self, frame: &[u8], to_computer: bool) {
            for message in messages_in(frame) {
                if !to_computer {
                    self.to_host.push_back(message);
                    continue;
                }
                let (cascade, dt_s) = (&mut self.cascade, self.dt_s);
                let reply = self.responder.accept(&message, |period| {
                    answer(
                        period.time_usec,
                        &cascade.update_with_report(&period.inputs, period.report.as_ref(), dt_s),
                        true,
                    )
                });
                let frames: Vec<Vec<u8>> = reply
                    .into_iter()
                    .flatten()
                    .filter_map(|m| self.framer.frame(m))
                    .map(|raw| raw.raw_bytes().to_vec())
                    .collect();
                for frame in frames {
                    self.cross(frame, false);
                }
            }
        }
    }

    impl Link for LossyLink {
        type Error = ();

        fn send(&mut self, frame: &[u8]) -> Result<(), ()> {
            self.cross(frame.to_vec(), true);
            Ok(())
        }

        /// An empty queue is a timeout: nothing more will come until the next send.
        fn receive(&mut self) -> Result<Option<MavMessage>, ()> {
            Ok(self.to_host.pop_front())
        }
    }

    /// Runs `name` through a link with `faults`; returns the summary line,
    /// the telemetry digest and the link.
    fn hil_run(name: &str, faults: Faults) -> (std::string::String, u64, HilComputer<LossyLink>) {
        let scenario = preset(name).expect("preset");
        let link = LossyLink::new(&scenario, faults);
        let mut computer = HilComputer::new(link, scenario.control_period_s, 20);
        let mut simulation = Simulation::with_flight_computer(scenario, &mut computer).expect("valid");
        let mut records = Vec::from([simulation.record()]);
        while let Some(record) = simulation.step_with(&mut computer) {
            records.push(record);
        }
        assert_eq!(computer.error(), None, "{name}");
        let summary = serde_json::to_string(&simulation.summary()).expect("serialisable");
        (summary, telemetry_digest(&records), computer)
    }

    fn native(name: &str) -> (std::string::String, u64) {
        let run = quadftc_sim::run(&preset(name).expect("preset")).expect("valid");
        (serde_json::to_string(&run.summary).expect("serialisable"), telemetry_digest(&run.records))
    }

    const CLEAN: Faults = Faults { drop_every: 0, delay_every: 0, delay_by: 0 };

    #[test]
    fn through_mavlink_a_run_is_the_native_run() {
        // A fault identified and flown through; an emergency landing with the
        // companion's reports; a second rotor lost and the safe crash.
        for name in ["paper-fig6", "aela-crowded", "aela-second-fault"] {
            let (summary, digest, computer) = hil_run(name, CLEAN);
            assert_eq!((summary, digest), native(name), "{name}");
            assert_eq!(computer.resends(), 0);
            assert_eq!(computer.link().responder.repeats(), 0);
        }
    }

    #[test]
    fn lockstep_holds_when_frames_are_lost_or_late() {
        // Every 7th frame lost, every 11th held back behind the next 3: bursts
        // are sent again, answers repeated from the cache, late frames of
        // earlier periods dropped; each period is flown once.
        let faults = Faults { drop_every: 7, delay_every: 11, delay_by: 3 };
        let (summary, digest, computer) = hil_run("paper-fig6", faults);
        assert_eq!((summary, digest), native("paper-fig6"));
        let link = computer.link();
        assert!(link.lost > 500 && link.delayed > 300, "lost {}, delayed {}", link.lost, link.delayed);
        assert!(computer.resends() > 300, "{} resends", computer.resends());
        assert!(link.responder.repeats() > 100, "{} repeats", link.responder.repeats());
        assert_eq!(link.responder.steps(), 2001, "one flight-code step per period");
    }

    #[test]
    fn a_dead_link_stops_the_run_with_a_reason() {
        let faults = Faults { drop_every: 1, delay_every: 0, delay_by: 0 };
        let scenario = preset("hover").expect("preset");
        let link = LossyLink::new(&scenario, faults);
        let mut computer = HilComputer::new(link, scenario.control_period_s, 5);
        // Nothing comes back: the first instant has no flight-code values.
        assert!(Simulation::with_flight_computer(scenario, &mut computer).is_err());
        assert_eq!(computer.error(), Some(&HilError::NoAnswer { time_usec: 0, attempts: 5 }));
    }
}
