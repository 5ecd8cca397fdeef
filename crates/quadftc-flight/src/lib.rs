//! quadftc-flight, the code that flies on the vehicle: the state estimator
//! (EKF, eqs. 23-24), the three-loop fault-tolerant cascade (position PID,
//! attitude "desired dynamics", adaptive sliding-mode or PID rate loop,
//! eqs. 14-22), the fault-aware mixer (eqs. 8 and 25) and fault detection
//! and identification (section 4.4, eqs. 26-27), and the onboard half of
//! section 2's emergency landing architecture (decision maker, landing
//! trajectory, emergency state machine).
//!
//! `no_std`, no allocation, f32 (as on a flight controller's FPU), every
//! transcendental function from `libm`. Each part is a step function that
//! takes its inputs and `dt` and returns its outputs plus health flags: it
//! reads no clock, does no I/O and never panics. It knows nothing of the
//! simulator: the simulator and the firmware both hand it
//! [`measurements::SensorInputs`] and read rotor speed commands back.
//!
//! Frames as in the simulator: world x east, y north, z up; body x forward,
//! y left, z up (thrust along +z).

#![no_std]
// `!(x > 0.0)` is the NaN-safe spelling of "not positive": it is true for NaN,
// which `x <= 0.0` is not, and the flight code must treat NaN as invalid.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Loops over the four rotors index several parallel arrays at once, the way
// eqs. (7), (8) and (25) are written.
#![allow(clippy::needless_range_loop)]

pub mod attitude_loop;
pub mod cascade;
pub mod emergency;
pub mod estimator;
pub mod fdi;
pub mod math;
pub mod measurements;
pub mod mixer;
pub mod position_loop;
pub mod rate_loop;
pub mod reduced_attitude;
#[cfg(test)]
mod test_support;
pub mod trajectory;
pub mod vehicle;

pub use cascade::{Cascade, CascadeConfig, CascadeError, CascadeOutput};
