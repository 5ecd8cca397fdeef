//! The flight computer's side of the lockstep: one flight-code step per
//! control period, however often the period's burst arrives.
//!
//! The simulator resends a period's burst until its answer arrives, so the
//! flight computer may see a burst again after its answer was lost: it
//! answers again with the same messages, without stepping the flight code
//! a second time. A delayed frame of an earlier period is dropped by the
//! [`SensorCollector`]. Either way each period is flown exactly once.

use mavlink::dialects::common::MavMessage;

use crate::wire::{SensorCollector, SensorPeriod};

/// Answers each period once.
#[derive(Clone, Debug, Default)]
pub struct Responder {
    collector: SensorCollector,
    /// The last period flown and its answer.
    last: Option<(u64, [MavMessage; 2])>,
    /// Periods flown.
    steps: u64,
    /// Answers sent again for a burst that came again.
    repeats: u64,
}

impl Responder {
    /// A responder that has flown nothing yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one received message; when it completes a period's burst,
    /// returns the answer to send: `step`'s for a new period, the cached
    /// one for a period already flown.
    pub fn accept(
        &mut self,
        message: &MavMessage,
        step: impl FnOnce(&SensorPeriod) -> [MavMessage; 2],
    ) -> Option<&[MavMessage; 2]> {
        let period = self.collector.accept(message)?;
        match self.last.as_ref().map(|(time_usec, _)| *time_usec) {
            Some(last) if last > period.time_usec => return None,
            Some(last) if last == period.time_usec => self.repeats += 1,
            _ => {
                self.last = Some((period.time_usec, step(&period)));
                self.steps += 1;
            }
        }
        self.last.as_ref().map(|(_, answer)| answer)
    }

    /// Periods flown so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Answers repeated for bursts that came again.
    pub fn repeats(&self) -> u64 {
        self.repeats
    }
}
