//! The attitude loop of a vehicle that has given up yaw: reduced-attitude
//! control of the thrust direction alone (Mueller and D'Andrea's relaxed
//! hover). Beyond the survivable loss the mixer trades yaw torque for
//! thrust ([`crate::mixer::YawPriority::TradedForThrust`]) and the vehicle
//! spins at up to 10-14 rad/s, where rotational drag balances the drag
//! torque left over. The Euler-angle loop of Fig. 4 cannot fly that: its
//! roll and pitch are taken about a heading that turns a radian every
//! tenth of a second. This law asks only that the body z axis point along
//! a world direction, and turns that into roll and pitch rates that hold
//! whatever the yaw angle and rate are.
//!
//! The rate loop needs nothing new at such yaw rates: its f(x) of eq. (12)
//! already cancels the rigid-body coupling, (Iyy − Izz)/Ixx·q·r = −0.28·r
//! per rad/s of q. The rotors' gyroscopic torque J_T·ΣΩ·(q, −p), which it
//! does not model, stays small: at the 60 % trim (rotors 2 and 4 at
//! 4500 rpm, 1 and 3 at 3345 rpm) ΣΩ = −242 rad/s, 0.016 N·m·s, or
//! 0.7 rad/s² per rad/s of tilt rate, which the sliding mode absorbs.

use crate::attitude_loop::RateSetpoint;
use crate::math::{AllFinite, EulerAngles, Quaternion, Vec3};

/// Gains of the reduced-attitude law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReducedAttitudeGains {
    /// Rate at which the angle between the body z axis and the desired
    /// thrust direction decays, k of eq. (RA1) below `[1/s]`.
    pub tilt_per_s: f32,
    /// Largest tilt-correction rate `[rad/s]`.
    pub max_tilt_rate_radps: f32,
    /// Smallest n_z the law divides by: the cosine of the angle between
    /// the body z axis and the desired direction, floored so a vehicle far
    /// off its direction turns at a bounded rate `[-]`.
    pub min_alignment: f32,
}

impl Default for ReducedAttitudeGains {
    /// The tilt loop's figures of [`crate::attitude_loop::AttitudeGains`]:
    /// 5 /s, a third of the rate loop's 15 rad/s bandwidth, and 3.5 rad/s;
    /// n_z floored at cos 70°, beyond the 40° at which the emergency logic
    /// cuts the motors anyway.
    fn default() -> Self {
        ReducedAttitudeGains { tilt_per_s: 5.0, max_tilt_rate_radps: 3.5, min_alignment: 0.34 }
    }
}

/// The body-rate command that turns the body z axis onto
/// `thrust_direction_world` (any length; a zero vector asks for level), at
/// the attitude `attitude` and the body rates `angular_velocity_body_radps`.
///
/// With n = Rᵀ·n_d the desired direction in the body frame, a world-fixed
/// direction moves in the body frame as ṅ = −ω × n, so
/// ṅ_x = r·n_y − q·n_z and ṅ_y = p·n_z − r·n_x. The commands
///
/// p = (r·n_x − k·n_y)/n_z,  q = (r·n_y + k·n_x)/n_z        (RA1)
///
/// give ṅ_x = −k·n_x and ṅ_y = −k·n_y: the tilt error decays at k whatever
/// r is. The r terms turn the body about n_d itself at r/n_z, so the spin
/// carries the thrust axis around the desired direction instead of away
/// from it. The yaw rate is commanded to zero: the mixer gives yaw what
/// room the thrust leaves, which then brakes the spin. Only the body-frame
/// n enters, so turning the vehicle about its own z axis turns the
/// commanded rates with it: the motion in the world does not depend on the
/// yaw angle. The derivative ẋ_c, for the rate loop's equivalent control
/// (eq. 16), is (RA1) differentiated with the same ṅ, holding r and n_z.
/// The setpoint's `reference_euler` is left level: the caller knows the
/// Euler attitude it asked for.
pub fn rate_setpoint(
    gains: &ReducedAttitudeGains,
    thrust_direction_world: Vec3,
    attitude: Quaternion,
    angular_velocity_body_radps: Vec3,
) -> RateSetpoint {
    let length = thrust_direction_world.norm();
    let desired_world = if length > 1e-6 && length.is_finite() {
        thrust_direction_world * (1.0 / length)
    } else {
        Vec3::new(0.0, 0.0, 1.0)
    };
    let n = attitude.rotate_world_to_body(desired_world);
    let (p, q, r) = (angular_velocity_body_radps.x, angular_velocity_body_radps.y, angular_velocity_body_radps.z);
    let alignment = n.z.max(gains.min_alignment);
    let k = gains.tilt_per_s;
    // The correction k·(e_z × n), capped in magnitude; the spin term is not
    // capped, because without it the spin itself turns the axis away.
    let correction = Vec3::new(-k * n.y, k * n.x, 0.0);
    let cap = gains.max_tilt_rate_radps;
    let correction = if correction.norm() > cap { correction * (cap / correction.norm()) } else { correction };
    let rate_command = Vec3::new((r * n.x + correction.x) / alignment, (r * n.y + correction.y) / alignment, 0.0);
    let n_rate = Vec3::new(r * n.y - q * n.z, p * n.z - r * n.x, 0.0);
    let rate_derivative =
        Vec3::new((r * n_rate.x - k * n_rate.y) / alignment, (r * n_rate.y + k * n_rate.x) / alignment, 0.0);
    let sanitise = |v: Vec3| if v.is_finite() { v } else { Vec3::zeros() };
    RateSetpoint {
        angular_velocity_body_radps: sanitise(rate_command),
        angular_acceleration_body_radps2: sanitise(rate_derivative),
        reference_euler: EulerAngles::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::sin_cos;

    /// Flies the law for `steps` periods of 10 ms on a body whose roll and
    /// pitch rates follow their command through a 15 rad/s first-order lag
    /// (the rate loop) while it spins at `yaw_rate_radps`, from level at
    /// heading `yaw_rad`; returns the body z axis in the world after each
    /// step.
    fn fly(yaw_rad: f32, yaw_rate_radps: f32, direction: Vec3, steps: usize) -> [Vec3; 300] {
        let gains = ReducedAttitudeGains::default();
        let mut attitude = Quaternion::from_euler(EulerAngles { roll_rad: 0.0, pitch_rad: 0.0, yaw_rad });
        let mut rates = Vec3::new(0.0, 0.0, yaw_rate_radps);
        let mut axes = [Vec3::zeros(); 300];
        for axis in axes.iter_mut().take(steps) {
            let setpoint = rate_setpoint(&gains, direction, attitude, rates);
            // Ten 1 ms sub-steps of the lag and of the attitude kinematics.
            for _ in 0..10 {
                let command = setpoint.angular_velocity_body_radps;
                rates.x += (command.x - rates.x) * 15.0 * 1e-3;
                rates.y += (command.y - rates.y) * 15.0 * 1e-3;
                attitude = attitude.multiply(Quaternion::from_rotation_vector(rates * 1e-3)).normalized();
            }
            *axis = attitude.rotate_body_to_world(Vec3::new(0.0, 0.0, 1.0));
        }
        axes
    }

    /// A 10° tilt toward the north-east.
    fn tilted() -> Vec3 {
        let (s, c) = sin_cos(10f32.to_radians());
        Vec3::new(s * 0.6, s * 0.8, c)
    }

    #[test]
    fn at_a_yaw_rate_of_10_radps_a_commanded_tilt_direction_is_tracked() {
        let direction = tilted();
        let axes = fly(0.0, 10.0, direction, 300);
        // Within a degree after 1.5 s (k = 5 /s behind the 15 rad/s lag),
        // and held there while the body spins 30 rad.
        for (step, axis) in axes.iter().enumerate().skip(150) {
            let error_rad = crate::math::asin(axis.cross(&direction).norm().min(1.0));
            assert!(error_rad < 1f32.to_radians(), "step {step}: {axis:?}, {:.2}°", error_rad.to_degrees());
        }
        // The spin term does the work: at 10 rad/s it is r·sin 10° ≈ 1.7 rad/s,
        // twice the correction k·sin 10° ≈ 0.9 rad/s.
        let gains = ReducedAttitudeGains::default();
        let attitude = Quaternion::from_euler(EulerAngles { roll_rad: 0.0, pitch_rad: 0.0, yaw_rad: 0.0 });
        let spinning = rate_setpoint(&gains, direction, attitude, Vec3::new(0.0, 0.0, 10.0));
        let still = rate_setpoint(&gains, direction, attitude, Vec3::zeros());
        let spin_term = spinning.angular_velocity_body_radps - still.angular_velocity_body_radps;
        assert!(spin_term.norm() > 1.5, "{spin_term:?}");
    }

    #[test]
    fn the_law_does_not_depend_on_the_yaw_angle() {
        let direction = tilted();
        for yaw_rate in [0.0, 10.0] {
            let reference = fly(0.0, yaw_rate, direction, 300);
            for yaw in [1.0, 2.5, -3.0] {
                let turned = fly(yaw, yaw_rate, direction, 300);
                for (a, b) in reference.iter().zip(&turned) {
                    assert!((*a - *b).norm() < 1e-4, "yaw {yaw}, yaw rate {yaw_rate}: {a:?} against {b:?}");
                }
            }
        }
        // And the commanded rates turn with the body: the same thrust axis at
        // any heading gives the same angular velocity in the world.
        let gains = ReducedAttitudeGains::default();
        // Turning the body about its own z axis by `turn_rad` leaves its
        // thrust axis where it is.
        let world_rate = |turn_rad: f32| {
            let tilted = Quaternion::from_euler(EulerAngles { roll_rad: 0.1, pitch_rad: -0.05, yaw_rad: 0.3 });
            let attitude = tilted.multiply(Quaternion::from_rotation_vector(Vec3::new(0.0, 0.0, turn_rad)));
            let body_rates = Vec3::new(0.0, 0.0, 10.0);
            let command = rate_setpoint(&gains, direction, attitude, body_rates).angular_velocity_body_radps;
            attitude.rotate_body_to_world(command)
        };
        let at_zero = world_rate(0.0);
        for turn in [0.7, 2.0, -2.9] {
            assert!((world_rate(turn) - at_zero).norm() < 1e-4, "turned by {turn}");
        }
    }

    #[test]
    fn nonsense_inputs_give_finite_commands() {
        let gains = ReducedAttitudeGains::default();
        for direction in [Vec3::zeros(), Vec3::new(f32::NAN, 0.0, 1.0), Vec3::new(0.0, 0.0, -1.0)] {
            let out = rate_setpoint(&gains, direction, Quaternion::IDENTITY, Vec3::new(0.0, 0.0, 12.0));
            assert!(out.angular_velocity_body_radps.is_finite() && out.angular_acceleration_body_radps2.is_finite());
        }
    }
}
