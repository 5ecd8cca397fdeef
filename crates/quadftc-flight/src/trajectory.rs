//! The reference the vehicle flies: position, velocity, acceleration and
//! heading as functions of flight time, for a hover, a waypoint path, the
//! section 5 maneuver ("position (x, y, h) and a constant heading rate") and
//! a helix. Every move is a minimum-jerk (quintic) blend, so the reference
//! has bounded first and second derivatives as eq. (20) requires.

use core::f32::consts::FRAC_PI_2;

use crate::math::{Vec3, sin_cos, wrap_angle_rad};

/// Most waypoints a path holds; the flight code allocates nothing, so the
/// path is a fixed array.
pub const MAX_WAYPOINTS: usize = 16;

/// The desired state at one instant (P_d of eq. 20 and ψ_d of eq. 22).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reference {
    /// Desired position `[m]`.
    pub position_world_m: Vec3,
    /// Its first derivative `[m/s]`.
    pub velocity_world_mps: Vec3,
    /// Its second derivative, the feed-forward of eq. (21) `[m/s²]`.
    pub acceleration_world_mps2: Vec3,
    /// Desired heading ψ_d `[rad]`, wrapped to [-π, π).
    pub yaw_rad: f32,
    /// Its rate `[rad/s]`.
    pub yaw_rate_radps: f32,
}

/// One point of a waypoint path.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Waypoint {
    /// Where to go `[m]`.
    pub position_world_m: Vec3,
    /// Heading to arrive with `[rad]`.
    pub yaw_rad: f32,
}

/// A waypoint path: minimum-jerk legs from the start through each point,
/// each leg timed so that its peak speed is the cruise speed, with a hold
/// at every point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaypointPath {
    /// The points, of which the first `count` are used.
    pub points: [Waypoint; MAX_WAYPOINTS],
    /// How many points are used (at most [`MAX_WAYPOINTS`]).
    pub count: usize,
    /// Peak speed on a leg `[m/s]`.
    pub cruise_speed_mps: f32,
    /// Time spent hovering at each point before the next leg `[s]`.
    pub hold_s: f32,
}

/// What the vehicle is asked to fly. Every variant starts at the vehicle's
/// initial position and heading, so the reference never jumps at t = 0.
#[derive(Clone, Copy, Debug, PartialEq)]
// The waypoint variant holds its fixed array inline: without an allocator
// there is nothing to box it in, and one trajectory per flight is no burden.
#[allow(clippy::large_enum_variant)]
pub enum Trajectory {
    /// Hold a point and a heading.
    Hover {
        /// The point `[m]`.
        position_world_m: Vec3,
        /// The heading `[rad]`.
        yaw_rad: f32,
    },
    /// Section 5's maneuver: from the start to a target position (x, y, h)
    /// by one minimum-jerk move, while the heading turns at a constant rate
    /// from t = 0 on.
    HeadingRate {
        /// Where the move starts `[m]`.
        start_world_m: Vec3,
        /// Where it ends `[m]`.
        target_world_m: Vec3,
        /// When the move starts `[s]`.
        move_start_s: f32,
        /// How long it takes `[s]`.
        move_duration_s: f32,
        /// Heading at t = 0 `[rad]`.
        initial_yaw_rad: f32,
        /// The constant heading rate `[rad/s]`.
        yaw_rate_radps: f32,
    },
    /// A waypoint path from a start point.
    Waypoints {
        /// Where the path starts `[m]`.
        start_world_m: Vec3,
        /// Heading at the start `[rad]`.
        start_yaw_rad: f32,
        /// The path.
        path: WaypointPath,
    },
    /// A helix about a vertical axis, entered smoothly from rest: the angular
    /// and climb rates ramp up with a minimum-jerk profile over `ramp_s`. The
    /// heading follows the direction of travel.
    Helix {
        /// Where the vehicle starts, a point on the circle `[m]`.
        start_world_m: Vec3,
        /// Centre of the circle at the start altitude `[m]`.
        center_world_m: Vec3,
        /// Angular rate about the centre, positive counter-clockwise seen from above `[rad/s]`.
        angular_rate_radps: f32,
        /// Climb rate `[m/s]`, negative to descend.
        climb_rate_mps: f32,
        /// Time to reach the full rates `[s]`.
        ramp_s: f32,
    },
}

/// Minimum-jerk blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ over `duration_s`, with its
/// first and second time derivatives; flat before and after.
fn minimum_jerk(elapsed_s: f32, duration_s: f32) -> (f32, f32, f32) {
    if !(duration_s > 0.0) || elapsed_s >= duration_s {
        return (1.0, 0.0, 0.0);
    }
    if elapsed_s <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let tau = elapsed_s / duration_s;
    let (t2, t3) = (tau * tau, tau * tau * tau);
    let s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
    let ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2) / duration_s;
    let dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (duration_s * duration_s);
    (s, ds, dds)
}

/// The integral of the minimum-jerk blend over `[0, elapsed_s]` `[s]`:
/// T·(2.5τ⁴ − 3τ⁵ + τ⁶), then growing at one per second once the blend is 1.
fn minimum_jerk_integral(elapsed_s: f32, duration_s: f32) -> f32 {
    if elapsed_s <= 0.0 {
        return 0.0;
    }
    if !(duration_s > 0.0) || elapsed_s >= duration_s {
        return (elapsed_s - 0.5 * duration_s.max(0.0)).max(0.0);
    }
    let tau = elapsed_s / duration_s;
    let t4 = tau * tau * tau * tau;
    duration_s * t4 * (2.5 - 3.0 * tau + tau * tau)
}

/// A move from `from` to `to` blended by `(s, ds, dds)`.
fn blend(from: Vec3, to: Vec3, (s, ds, dds): (f32, f32, f32)) -> (Vec3, Vec3, Vec3) {
    let delta = to - from;
    (from + delta * s, delta * ds, delta * dds)
}

impl Trajectory {
    /// The reference at `time_s` after the start of the flight.
    pub fn reference_at(&self, time_s: f32) -> Reference {
        match *self {
            Trajectory::Hover { position_world_m, yaw_rad } => {
                Reference { position_world_m, yaw_rad: wrap_angle_rad(yaw_rad), ..Reference::default() }
            }
            Trajectory::HeadingRate {
                start_world_m,
                target_world_m,
                move_start_s,
                move_duration_s,
                initial_yaw_rad,
                yaw_rate_radps,
            } => {
                let profile = minimum_jerk(time_s - move_start_s, move_duration_s);
                let (position, velocity, acceleration) = blend(start_world_m, target_world_m, profile);
                Reference {
                    position_world_m: position,
                    velocity_world_mps: velocity,
                    acceleration_world_mps2: acceleration,
                    yaw_rad: wrap_angle_rad(initial_yaw_rad + yaw_rate_radps * time_s),
                    yaw_rate_radps,
                }
            }
            Trajectory::Waypoints { start_world_m, start_yaw_rad, path } => {
                waypoint_reference(start_world_m, start_yaw_rad, &path, time_s)
            }
            Trajectory::Helix { start_world_m, center_world_m, angular_rate_radps, climb_rate_mps, ramp_s } => {
                let (blend_now, blend_rate, _) = minimum_jerk(time_s, ramp_s);
                let travelled = minimum_jerk_integral(time_s, ramp_s);
                let radius_vector =
                    Vec3::new(start_world_m.x - center_world_m.x, start_world_m.y - center_world_m.y, 0.0);
                let radius_m = radius_vector.norm();
                let phase0 = libm::atan2f(radius_vector.y, radius_vector.x);
                let phase = phase0 + angular_rate_radps * travelled;
                let (sin_phase, cos_phase) = sin_cos(phase);
                let rate = angular_rate_radps * blend_now;
                let radial = Vec3::new(cos_phase, sin_phase, 0.0);
                let tangential = Vec3::new(-sin_phase, cos_phase, 0.0);
                let position = Vec3::new(
                    center_world_m.x + radius_m * cos_phase,
                    center_world_m.y + radius_m * sin_phase,
                    start_world_m.z + climb_rate_mps * travelled,
                );
                let velocity = tangential * (radius_m * rate) + Vec3::new(0.0, 0.0, climb_rate_mps * blend_now);
                let acceleration = tangential * (radius_m * angular_rate_radps * blend_rate)
                    - radial * (radius_m * rate * rate)
                    + Vec3::new(0.0, 0.0, climb_rate_mps * blend_rate);
                // Facing the direction of travel: the tangent's heading.
                let direction = if angular_rate_radps >= 0.0 { FRAC_PI_2 } else { -FRAC_PI_2 };
                Reference {
                    position_world_m: position,
                    velocity_world_mps: velocity,
                    acceleration_world_mps2: acceleration,
                    yaw_rad: wrap_angle_rad(phase + direction),
                    yaw_rate_radps: rate,
                }
            }
        }
    }
}

fn waypoint_reference(start_world_m: Vec3, start_yaw_rad: f32, path: &WaypointPath, time_s: f32) -> Reference {
    let mut from = Waypoint { position_world_m: start_world_m, yaw_rad: start_yaw_rad };
    let mut leg_start_s = 0.0;
    for to in path.points.iter().take(path.count.min(MAX_WAYPOINTS)) {
        let distance_m = (to.position_world_m - from.position_world_m).norm();
        // A minimum-jerk move peaks at 1.875 times its mean speed.
        let duration_s = (1.875 * distance_m / path.cruise_speed_mps.max(0.1)).max(1.0);
        if time_s < leg_start_s + duration_s {
            let profile = minimum_jerk(time_s - leg_start_s, duration_s);
            let (position, velocity, acceleration) = blend(from.position_world_m, to.position_world_m, profile);
            let turn = wrap_angle_rad(to.yaw_rad - from.yaw_rad);
            return Reference {
                position_world_m: position,
                velocity_world_mps: velocity,
                acceleration_world_mps2: acceleration,
                yaw_rad: wrap_angle_rad(from.yaw_rad + turn * profile.0),
                yaw_rate_radps: turn * profile.1,
            };
        }
        leg_start_s += duration_s + path.hold_s.max(0.0);
        from = *to;
    }
    Reference { position_world_m: from.position_world_m, yaw_rad: wrap_angle_rad(from.yaw_rad), ..Reference::default() }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks by finite differences that velocity and acceleration are the
    /// derivatives of position (and yaw rate of yaw) along a trajectory.
    fn assert_derivatives_consistent(trajectory: &Trajectory, until_s: f32) {
        let h = 1e-3f32;
        let mut t = 0.05f32;
        while t < until_s {
            let (before, now, after) =
                (trajectory.reference_at(t - h), trajectory.reference_at(t), trajectory.reference_at(t + h));
            let velocity = (after.position_world_m - before.position_world_m) * (0.5 / h);
            let acceleration = (after.velocity_world_mps - before.velocity_world_mps) * (0.5 / h);
            assert!((velocity - now.velocity_world_mps).norm() < 2e-2, "t = {t}: velocity {velocity:?} vs {now:?}");
            assert!((acceleration - now.acceleration_world_mps2).norm() < 5e-2, "t = {t}: acceleration");
            let yaw_rate = wrap_angle_rad(after.yaw_rad - before.yaw_rad) * (0.5 / h);
            assert!((yaw_rate - now.yaw_rate_radps).abs() < 2e-2, "t = {t}: yaw rate {yaw_rate} vs {now:?}");
            t += 0.37;
        }
    }

    fn path(points: &[[f32; 4]]) -> WaypointPath {
        let mut path = WaypointPath {
            points: [Waypoint::default(); MAX_WAYPOINTS],
            count: points.len(),
            cruise_speed_mps: 1.0,
            hold_s: 2.0,
        };
        for (slot, p) in path.points.iter_mut().zip(points) {
            *slot = Waypoint { position_world_m: Vec3::new(p[0], p[1], p[2]), yaw_rad: p[3] };
        }
        path
    }

    #[test]
    fn every_trajectory_starts_at_its_start_at_rest_and_is_smooth() {
        let start = Vec3::new(1.0, -2.0, 10.0);
        let cases = [
            Trajectory::HeadingRate {
                start_world_m: start,
                target_world_m: Vec3::new(4.0, 2.0, 12.0),
                move_start_s: 1.0,
                move_duration_s: 6.0,
                initial_yaw_rad: 0.3,
                yaw_rate_radps: 0.1,
            },
            Trajectory::Waypoints {
                start_world_m: start,
                start_yaw_rad: 0.0,
                path: path(&[[3.0, -2.0, 11.0, 1.0], [3.0, 2.0, 11.0, 3.0]]),
            },
            Trajectory::Helix {
                start_world_m: start,
                center_world_m: Vec3::new(-2.0, -2.0, 10.0),
                angular_rate_radps: 0.3,
                climb_rate_mps: 0.2,
                ramp_s: 4.0,
            },
        ];
        for trajectory in &cases {
            let at_start = trajectory.reference_at(0.0);
            assert!((at_start.position_world_m - start).norm() < 1e-5, "{trajectory:?}");
            assert!(at_start.velocity_world_mps.norm() < 1e-6, "{trajectory:?}");
            assert_derivatives_consistent(trajectory, 30.0);
        }
    }

    #[test]
    fn a_waypoint_path_reaches_each_point_and_holds_the_last() {
        let trajectory = Trajectory::Waypoints {
            start_world_m: Vec3::zeros(),
            start_yaw_rad: 0.0,
            path: path(&[[3.0, 0.0, 0.0, 1.0]]),
        };
        // 3 m at a 1 m/s peak: 5.625 s.
        let arrived = trajectory.reference_at(5.625);
        assert!((arrived.position_world_m - Vec3::new(3.0, 0.0, 0.0)).norm() < 1e-4);
        assert!((arrived.yaw_rad - 1.0).abs() < 1e-5);
        let mid = trajectory.reference_at(5.625 / 2.0);
        assert!((mid.velocity_world_mps.x - 1.0).abs() < 1e-3, "peak speed {:?}", mid.velocity_world_mps);
        assert_eq!(trajectory.reference_at(100.0).position_world_m, Vec3::new(3.0, 0.0, 0.0));
    }

    #[test]
    fn the_helix_circles_its_centre_at_its_radius_and_climbs() {
        let trajectory = Trajectory::Helix {
            start_world_m: Vec3::new(3.0, 0.0, 5.0),
            center_world_m: Vec3::new(0.0, 0.0, 5.0),
            angular_rate_radps: 0.5,
            climb_rate_mps: 0.1,
            ramp_s: 2.0,
        };
        let r = trajectory.reference_at(20.0);
        let radius = Vec3::new(r.position_world_m.x, r.position_world_m.y, 0.0).norm();
        assert!((radius - 3.0).abs() < 1e-4);
        assert!((r.position_world_m.z - (5.0 + 0.1 * 19.0)).abs() < 1e-4, "{r:?}");
        assert!((r.velocity_world_mps.norm() - libm::sqrtf(1.5 * 1.5 + 0.01)).abs() < 1e-4);
    }
}
