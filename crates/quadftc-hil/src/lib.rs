//! quadftc's hardware in the loop over MAVLink, PX4's convention: each
//! control period the simulator sends the sensors (`HIL_SENSOR` last) and
//! the flight computer answers with `HIL_ACTUATOR_CONTROLS`, in lockstep.
//!
//! Every value travels as the f32 the flight code consumes or computes, so
//! a run through the link is bit for bit the native run. Where PX4's own
//! fields would round, the value travels in a float array (`wire::FloatArray`):
//! `HIL_GPS` holds integers (1e-7 ° of latitude is 1.1 cm, velocities in
//! cm/s), `DISTANCE_SENSOR` a range in whole centimetres, and no standard
//! message carries the companion computer's landing report or the flight
//! code's telemetry. One more departure: `HIL_SENSOR`'s magnetometer is in
//! µT, not gauss, since dividing by 100 rounds (an f32 between 50 and 64 µT
//! has no exact gauss twin).
//!
//! [`wire`] is what each message carries, both ways; [`lockstep`] the rules
//! that keep the exchange in step when the link drops or delays a frame;
//! with the `plant` feature, `host` is the simulator's side (not linked here:
//! a link to a module the features leave out would break `cargo doc` without them).

#![no_std]

#[cfg(feature = "std")]
extern crate std;

pub mod lockstep;
pub mod wire;

#[cfg(feature = "plant")]
pub mod host;

pub use mavlink;
pub use mavlink::dialects::common::MavMessage;
