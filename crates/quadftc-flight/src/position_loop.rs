//! The outer loop: the modified PID of eqs. (20)-(21) with anti-windup,
//! turned into a thrust and a roll/pitch command by eq. (22) in its
//! corrected, yaw-rotated form (docs/paper.md C6).

use crate::math::{AllFinite, Vec3, asin, sin_cos, tan};
use crate::trajectory::Reference;
use crate::vehicle::VehicleModel;

/// Gains and limits of the position loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionGains {
    /// K_p of eq. (20) per axis `[1/s²]`.
    pub proportional_per_s2: Vec3,
    /// K_d of eq. (20) per axis `[1/s]`.
    pub derivative_per_s: Vec3,
    /// K_i of eq. (20) per axis `[1/s³]`.
    pub integral_per_s3: Vec3,
    /// Largest acceleration the integral term may contribute, per axis
    /// `[m/s²]`: the anti-windup clamp.
    pub integral_limit_mps2: Vec3,
    /// Largest tilt the loop commands `[rad]`.
    pub max_tilt_rad: f32,
    /// Largest tilt the feedback may add to the trim the integral holds
    /// `[rad]`, when set: the emergency logic limits a damaged vehicle's
    /// maneuvers with it. A steady push (a wind's drag, 2.3 m/s² for the
    /// S500 in 5 m/s, a 13° lean) is trimmed by the integral and costs the
    /// rotors only 1/cos of the thrust, not the differential authority the
    /// limit keeps for moving, so it is not counted against the limit: an
    /// absolute limit below the lean the wind asks for blows the vehicle
    /// away from its site.
    pub max_maneuver_tilt_rad: Option<f32>,
    /// Whether a cut by [`PositionGains::max_maneuver_tilt_rad`] stops the
    /// integral, as a cut by the tilt or vertical limit does. Off, the
    /// integral goes on under that cut: the limit is taken about the trim,
    /// so a trim too small for the wind (or of the wrong sign) can only be
    /// corrected by the integral moving it, and frozen there it let the
    /// position run off (a 0.48 loss 20 m downwind of its site in a 5 m/s
    /// wind; the clamp still bounds it). The cascade sets it while the
    /// relaxed hover flies or spins up: there the trim holds the spin's
    /// own lean, and the two-rotor limit (4°) bounds the axis's motion, so
    /// an integral that winds up past it diverges (the sequential two-opposite
    /// losses landed in 33 of 50 worlds instead of 47).
    pub hold_integral_at_maneuver_tilt: bool,
    /// The heading the roll and pitch of eq. (22) are taken about, when
    /// not the reference's `[rad]`: the estimated one, when the vehicle may
    /// not be holding the reference's (after a fault the mixer gives up yaw
    /// torque first). The yaw command stays the reference's.
    pub lean_heading_rad: Option<f32>,
    /// Largest upward acceleration commanded `[m/s²]`.
    pub max_climb_acceleration_mps2: f32,
    /// Largest downward acceleration commanded `[m/s²]`, positive.
    pub max_sink_acceleration_mps2: f32,
}

impl PositionGains {
    /// Gains that place the three roots of the error dynamics
    /// s³ + K_d s² + K_p s + K_i of eq. (20) at −λ: K_d = 3λ, K_p = 3λ²,
    /// K_i = λ³. Routh-Hurwitz asks K_d·K_p > K_i, here 9λ³ > λ³, so any
    /// λ > 0 is stable; the margin (9 to 1) leaves room for the inner loops'
    /// lag.
    pub fn triple_root(horizontal_per_s: f32, vertical_per_s: f32) -> Self {
        let (h, v) = (horizontal_per_s, vertical_per_s);
        PositionGains {
            proportional_per_s2: Vec3::new(3.0 * h * h, 3.0 * h * h, 3.0 * v * v),
            derivative_per_s: Vec3::new(3.0 * h, 3.0 * h, 3.0 * v),
            integral_per_s3: Vec3::new(h * h * h, h * h * h, v * v * v),
            // Horizontally a 14° lean: a 5 m/s wind asks 2.3 m/s² of the S500
            // with every aerodynamic term, more than the 1.5 m/s² (8.7°) the
            // clamp was, and the feedback made up the rest from a position
            // error downwind (windy landings 195 of 200 with 1.5, 197 with
            // 2.0 and 3.0, 198 with 2.5; the still-air campaigns and the
            // golden traces never reach it).
            integral_limit_mps2: Vec3::new(2.5, 2.5, 3.0),
            max_tilt_rad: 30f32.to_radians(),
            max_maneuver_tilt_rad: None,
            hold_integral_at_maneuver_tilt: false,
            lean_heading_rad: None,
            max_climb_acceleration_mps2: 4.0,
            max_sink_acceleration_mps2: 4.0,
        }
    }
}

impl Default for PositionGains {
    /// λ = 0.8 rad/s horizontally and 1.2 rad/s vertically: well below the
    /// attitude loop's 5 /s, the separation the cascade's multiple-timescale
    /// argument (section 4) relies on. Faster horizontal gains let the GPS
    /// position noise (0.3 m) shake the tilt command in a noisy hover.
    fn default() -> Self {
        PositionGains::triple_root(0.8, 1.2)
    }
}

/// What the position loop hands the attitude loop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AttitudeSetpoint {
    /// Collective thrust u_z `[N]`.
    pub thrust_n: f32,
    /// Roll command φ_c `[rad]`.
    pub roll_rad: f32,
    /// Pitch command θ_c `[rad]`.
    pub pitch_rad: f32,
    /// Heading command ψ_d, from the trajectory `[rad]`.
    pub yaw_rad: f32,
    /// Heading rate feed-forward, from the trajectory `[rad/s]`.
    pub yaw_rate_radps: f32,
    /// The acceleration eq. (21) asked for, after limits `[m/s²]`.
    pub acceleration_world_mps2: Vec3,
    /// True when a tilt or acceleration limit cut the command this step.
    pub limited: bool,
}

/// The position loop's state: the integral of eq. (20).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PositionLoop {
    /// K_i·∫P_e dt `[m/s²]`.
    integral_mps2: Vec3,
    /// The tilt limit and the maneuver tilt limit last used, each with its
    /// tangent (`[rad]`, `[-]`): they change only when a loss is identified
    /// or refined, and `tan` is a libm series (software on the M4F), so the step that
    /// identifies a loss (the flight code's worst) computes one, as before
    /// the maneuver limit. (0, 0) is a true pair.
    tilt_tangents: [(f32, f32); 2],
}

/// The tangent of `angle_rad`, from `slot` when it holds that angle.
fn cached_tan(slot: &mut (f32, f32), angle_rad: f32) -> f32 {
    if slot.0 != angle_rad {
        *slot = (angle_rad, tan(angle_rad));
    }
    slot.1
}

impl PositionLoop {
    /// Forgets the integral (on a mode change or re-initialisation).
    pub fn reset(&mut self) {
        self.integral_mps2 = Vec3::zeros();
    }

    /// The acceleration the integral holds, K_i·∫P_e dt: the trim against
    /// a steady push such as a wind's drag `[m/s²]` (world).
    pub fn trim_acceleration_world_mps2(&self) -> Vec3 {
        self.integral_mps2
    }

    /// One step: eq. (21)'s acceleration from the reference and the
    /// estimated position and velocity, then eq. (22).
    pub fn update(
        &mut self,
        gains: &PositionGains,
        reference: &Reference,
        position_world_m: Vec3,
        velocity_world_mps: Vec3,
        vehicle: &VehicleModel,
        dt_s: f32,
    ) -> AttitudeSetpoint {
        let (mass_kg, gravity_mps2) = (vehicle.mass_kg, vehicle.gravity_mps2);
        let position_error = reference.position_world_m - position_world_m;
        let velocity_error = reference.velocity_world_mps - velocity_world_mps;
        let unlimited = reference.acceleration_world_mps2
            + gains.derivative_per_s.component_mul(&velocity_error)
            + gains.proportional_per_s2.component_mul(&position_error)
            + self.integral_mps2;
        let [absolute_slot, maneuver_slot] = &mut self.tilt_tangents;
        let tan_max_tilt = cached_tan(absolute_slot, gains.max_tilt_rad);
        let tan_maneuver_tilt = gains.max_maneuver_tilt_rad.map(|tilt_rad| cached_tan(maneuver_slot, tilt_rad));
        let (maneuvered, acceleration) =
            limit_acceleration(gains, unlimited, self.integral_mps2, tan_max_tilt, tan_maneuver_tilt, gravity_mps2);
        let limited = (acceleration - unlimited).norm() > 1e-6;

        // Anti-windup by conditional integration: an axis whose command the
        // tilt or vertical limit cut (and the maneuver limit, when it holds
        // the integral) does not integrate further in the direction that
        // made it saturate, and the integral never exceeds its clamp.
        let increment = gains.integral_per_s3.component_mul(&position_error) * dt_s;
        let cut =
            if gains.hold_integral_at_maneuver_tilt { unlimited - acceleration } else { maneuvered - acceleration };
        let mut integral = self.integral_mps2;
        for axis in 0..3 {
            let (inc, cut_axis) = (increment[axis], cut[axis]);
            let pushes_further = cut_axis != 0.0 && inc * cut_axis > 0.0;
            if !pushes_further {
                let limit = gains.integral_limit_mps2[axis];
                let value = (integral[axis] + inc).clamp(-limit, limit);
                match axis {
                    0 => integral.x = value,
                    1 => integral.y = value,
                    _ => integral.z = value,
                }
            }
        }
        if integral.is_finite() {
            self.integral_mps2 = integral;
        }

        let heading_rad = gains.lean_heading_rad.unwrap_or(reference.yaw_rad);
        let (roll_rad, pitch_rad, thrust_n) =
            attitude_for_acceleration(acceleration, heading_rad, mass_kg, gravity_mps2);
        AttitudeSetpoint {
            thrust_n,
            roll_rad,
            pitch_rad,
            yaw_rad: reference.yaw_rad,
            yaw_rate_radps: reference.yaw_rate_radps,
            acceleration_world_mps2: acceleration,
            limited,
        }
    }
}

/// Clamps the vertical acceleration; then the horizontal one's departure
/// from the integral's trim `trim_mps2` to what the maneuver tilt allows,
/// when one is set; then the horizontal one to what the tilt limit allows
/// at that vertical acceleration. The limits come as their tangents.
/// Returns the command after the maneuver limit alone (the vertical one
/// unclamped) and after every limit.
fn limit_acceleration(
    gains: &PositionGains,
    a: Vec3,
    trim_mps2: Vec3,
    tan_max_tilt: f32,
    tan_maneuver_tilt: Option<f32>,
    gravity_mps2: f32,
) -> (Vec3, Vec3) {
    let z = if a.z.is_finite() {
        a.z.clamp(-gains.max_sink_acceleration_mps2, gains.max_climb_acceleration_mps2)
    } else {
        0.0
    };
    let (mut x, mut y) = (a.x, a.y);
    if let Some(tan_maneuver) = tan_maneuver_tilt {
        let max_departure = (z + gravity_mps2) * tan_maneuver;
        let (dx, dy) = (x - trim_mps2.x, y - trim_mps2.y);
        let departure = libm::sqrtf(dx * dx + dy * dy);
        if departure > max_departure {
            let scale = max_departure / departure;
            x = trim_mps2.x + dx * scale;
            y = trim_mps2.y + dy * scale;
        }
    }
    let maneuvered = Vec3::new(x, y, a.z);
    let max_horizontal = (z + gravity_mps2) * tan_max_tilt;
    let horizontal = libm::sqrtf(x * x + y * y);
    if !horizontal.is_finite() {
        return (maneuvered, Vec3::new(0.0, 0.0, z));
    }
    let scale = if horizontal > max_horizontal { max_horizontal / horizontal } else { 1.0 };
    (maneuvered, Vec3::new(x * scale, y * scale, z))
}

/// Eq. (22), corrected: the thrust u_z = m·|a + g·ẑ| (the paper drops the
/// squares) and the roll and pitch that point the body's z axis along
/// a + g·ẑ at heading ψ, exact for any yaw rather than the paper's
/// small-yaw arcsin form. Returns (roll, pitch, thrust).
pub fn attitude_for_acceleration(
    acceleration_world_mps2: Vec3,
    yaw_rad: f32,
    mass_kg: f32,
    gravity_mps2: f32,
) -> (f32, f32, f32) {
    let lift = acceleration_world_mps2 + Vec3::new(0.0, 0.0, gravity_mps2);
    let magnitude = lift.norm();
    if !(magnitude > 1e-3) {
        return (0.0, 0.0, 0.0);
    }
    // The lift vector in the heading frame (x along the heading).
    let (sin_yaw, cos_yaw) = sin_cos(yaw_rad);
    let forward = cos_yaw * lift.x + sin_yaw * lift.y;
    let left = -sin_yaw * lift.x + cos_yaw * lift.y;
    // The body z axis of R = Rz(ψ)Ry(θ)Rx(φ) is (cosφ sinθ, −sinφ, cosφ cosθ)
    // in the heading frame.
    let roll = asin((-left / magnitude).clamp(-1.0, 1.0));
    let pitch = libm::atan2f(forward, lift.z);
    (roll, pitch, mass_kg * magnitude)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{EulerAngles, Quaternion};
    use crate::vehicle::S500;

    #[test]
    fn the_commanded_attitude_points_thrust_along_the_demanded_acceleration() {
        for (a, yaw) in
            [(Vec3::new(1.0, 0.0, 0.0), 0.0), (Vec3::new(0.5, -1.2, 0.3), 2.0), (Vec3::new(-2.0, 1.0, -1.0), -2.5)]
        {
            let (roll, pitch, thrust) = attitude_for_acceleration(a, yaw, 1.6, 9.81);
            let q = Quaternion::from_euler(EulerAngles { roll_rad: roll, pitch_rad: pitch, yaw_rad: yaw });
            let thrust_world = q.rotate_body_to_world(Vec3::new(0.0, 0.0, thrust));
            let produced = thrust_world * (1.0 / 1.6) - Vec3::new(0.0, 0.0, 9.81);
            assert!((produced - a).norm() < 1e-4, "{a:?} at yaw {yaw}: {produced:?}");
        }
    }

    #[test]
    fn the_default_gains_satisfy_routh_hurwitz_and_the_integral_is_clamped() {
        let gains = PositionGains::default();
        for axis in 0..3 {
            let (kp, kd, ki) =
                (gains.proportional_per_s2[axis], gains.derivative_per_s[axis], gains.integral_per_s3[axis]);
            assert!(kp > 0.0 && kd > 0.0 && ki > 0.0 && kd * kp > ki, "axis {axis}");
        }
        // A reference 100 m away for a minute: the tilt limit holds and the
        // integral stops at its clamp instead of winding up.
        let mut position_loop = PositionLoop::default();
        let reference = Reference { position_world_m: Vec3::new(100.0, 0.0, 0.0), ..Reference::default() };
        let mut setpoint = AttitudeSetpoint::default();
        for _ in 0..6000 {
            setpoint = position_loop.update(&gains, &reference, Vec3::zeros(), Vec3::zeros(), &S500, 0.01);
        }
        assert!(setpoint.limited);
        assert!((setpoint.pitch_rad - gains.max_tilt_rad).abs() < 1e-4, "{setpoint:?}");
        assert_eq!(position_loop.integral_mps2, Vec3::zeros(), "the integral wound up while saturated");
    }

    /// Under the maneuver limit alone the integral goes on to its clamp, so
    /// the trim can grow to what a steady push asks; held there (as in
    /// relaxed hover) it stays where it was.
    #[test]
    fn the_maneuver_limit_lets_the_trim_grow_unless_it_holds_the_integral() {
        let reference = Reference { position_world_m: Vec3::new(1.0, 0.0, 0.0), ..Reference::default() };
        let clamp_mps2 = PositionGains::default().integral_limit_mps2.x;
        for (hold, expected_mps2) in [(false, clamp_mps2), (true, 0.0)] {
            let gains = PositionGains {
                max_maneuver_tilt_rad: Some(2f32.to_radians()),
                hold_integral_at_maneuver_tilt: hold,
                ..PositionGains::default()
            };
            let mut position_loop = PositionLoop::default();
            for _ in 0..1000 {
                let setpoint = position_loop.update(&gains, &reference, Vec3::zeros(), Vec3::zeros(), &S500, 0.01);
                assert!(setpoint.limited);
            }
            assert_eq!(position_loop.integral_mps2.x, expected_mps2, "held: {hold}");
        }
    }

    /// The lean is taken about the heading given, the yaw command is the
    /// reference's: a vehicle turned 90° from its reference heading still
    /// leans toward the reference's position.
    #[test]
    fn the_lean_is_taken_about_the_heading_given() {
        let reference = Reference { position_world_m: Vec3::new(1.0, 0.0, 0.0), ..Reference::default() };
        let heading_rad = core::f32::consts::FRAC_PI_2;
        let mut position_loop = PositionLoop::default();
        let gains = PositionGains { lean_heading_rad: Some(heading_rad), ..PositionGains::default() };
        let setpoint = position_loop.update(&gains, &reference, Vec3::zeros(), Vec3::zeros(), &S500, 0.01);
        assert_eq!(setpoint.yaw_rad, 0.0);
        let euler = EulerAngles { roll_rad: setpoint.roll_rad, pitch_rad: setpoint.pitch_rad, yaw_rad: heading_rad };
        let body_z = Quaternion::from_euler(euler).rotate_body_to_world(Vec3::new(0.0, 0.0, 1.0));
        let lift = setpoint.acceleration_world_mps2 + Vec3::new(0.0, 0.0, S500.gravity_mps2);
        assert!(setpoint.acceleration_world_mps2.x > 1.0, "{setpoint:?}");
        assert!((body_z - lift * (1.0 / lift.norm())).norm() < 1e-5, "{body_z:?} against {lift:?}");
    }

    /// A wind's drag trimmed by the integral (13° for 5 m/s) is held past a
    /// damaged vehicle's maneuver tilt (11° at a 0.45 loss), and only the
    /// feedback beyond the trim is cut to it.
    #[test]
    fn the_maneuver_tilt_limits_the_feedback_around_the_trim_and_not_the_trim() {
        let maneuver_rad = 11f32.to_radians();
        let gains = PositionGains { max_maneuver_tilt_rad: Some(maneuver_rad), ..PositionGains::default() };
        let trim = Vec3::new(-2.3, 0.0, 0.0);
        let g = S500.gravity_mps2;
        for (target_x_m, expected_x_mps2) in [(0.0, trim.x), (100.0, trim.x + g * tan(maneuver_rad))] {
            let mut position_loop = PositionLoop { integral_mps2: trim, ..PositionLoop::default() };
            let reference = Reference { position_world_m: Vec3::new(target_x_m, 0.0, 0.0), ..Reference::default() };
            let setpoint = position_loop.update(&gains, &reference, Vec3::zeros(), Vec3::zeros(), &S500, 0.01);
            let a = setpoint.acceleration_world_mps2;
            assert!((a.x - expected_x_mps2).abs() < 1e-4 && a.y == 0.0, "{target_x_m} m: {a:?}");
            // The same push with the maneuver tilt as an absolute limit is cut to it.
            let absolute = PositionGains { max_tilt_rad: maneuver_rad, ..PositionGains::default() };
            let mut plain = PositionLoop { integral_mps2: trim, ..PositionLoop::default() };
            let cut = plain.update(&absolute, &reference, Vec3::zeros(), Vec3::zeros(), &S500, 0.01);
            assert!(cut.acceleration_world_mps2.x.abs() <= g * tan(maneuver_rad) + 1e-4, "{cut:?}");
        }
    }
}
