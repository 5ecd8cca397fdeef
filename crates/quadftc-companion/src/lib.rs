//! quadftc-companion, the companion computer of section 2 (the paper's
//! "Raspberry Pie 3"): it takes the downward camera's image with the pose
//! the autopilot estimated when it was taken, segments obstacles and
//! people, finds the free areas with a distance transform, and sends the
//! flight code a fixed-size [`quadftc_flight::emergency::LandingReport`]:
//! candidate sites with their clearance, ground type and score, and the
//! emptiest area for a safe crash.
//!
//! `no_std` with `alloc`, f64, every transcendental function from `libm`,
//! so it could run on the Pi, in wasm or in the simulator bit for bit
//! alike. It depends on the flight code only for the message type, and on
//! nothing of the simulator.

#![cfg_attr(not(test), no_std)]
// `!(x > 0.0)` is the NaN-safe spelling of "not positive", as in the flight code.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

extern crate alloc;

pub mod camera;
pub mod detector;
pub mod distance;
pub mod image;

pub use camera::{CameraModel, CameraPose, Projector};
pub use detector::{DetectorConfig, Frame, detect};
pub use image::{ClassImage, UNKNOWN_LABEL};
