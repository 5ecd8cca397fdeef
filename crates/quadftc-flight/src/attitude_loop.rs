//! The middle loop, the "desired dynamics" of Fig. 4: a second-order
//! reference model smooths each Euler angle command, and a PI on the error
//! to that model produces the Euler-rate command and its derivative, which
//! eq. (4) turns into the body-rate command x_c and the ẋ_c that the
//! sliding-mode rate loop's equivalent control needs (eq. 16).

use crate::math::{EulerAngles, Vec3, wrap_angle_rad};
use crate::position_loop::AttitudeSetpoint;

/// Gains of one axis of the desired dynamics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisGains {
    /// Natural frequency of the reference model `[rad/s]`.
    pub reference_frequency_radps: f32,
    /// Damping ratio of the reference model `[-]`.
    pub reference_damping: f32,
    /// Proportional gain on the angle error `[1/s]`.
    pub proportional_per_s: f32,
    /// Integral gain on the angle error `[1/s²]`.
    pub integral_per_s2: f32,
    /// Largest integral contribution `[rad/s]`.
    pub integral_limit_radps: f32,
    /// Largest Euler-rate command `[rad/s]`.
    pub max_rate_radps: f32,
}

/// Gains of the attitude loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeGains {
    /// Roll and pitch.
    pub tilt: AxisGains,
    /// Yaw.
    pub yaw: AxisGains,
}

impl Default for AttitudeGains {
    /// Roll and pitch: a 12 rad/s reference model (critically damped, about
    /// 0.15 s of lag, short next to the position loop's 1 s) and a
    /// 5 /s proportional gain, a third of the rate loop's bandwidth
    /// (≈ 15 rad/s, itself limited by the 30 ms motors). Yaw: half as fast,
    /// because yaw torque comes from rotor drag, about 12 times weaker than
    /// the arms' thrust torque (d/b = 0.0207 m against l = 0.243 m).
    fn default() -> Self {
        AttitudeGains {
            tilt: AxisGains {
                reference_frequency_radps: 12.0,
                reference_damping: 1.0,
                proportional_per_s: 5.0,
                integral_per_s2: 2.0,
                integral_limit_radps: 0.3,
                max_rate_radps: 3.5,
            },
            yaw: AxisGains {
                reference_frequency_radps: 4.0,
                reference_damping: 1.0,
                proportional_per_s: 2.5,
                integral_per_s2: 1.0,
                integral_limit_radps: 0.3,
                max_rate_radps: 1.5,
            },
        }
    }
}

/// One axis's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct AxisState {
    /// Reference-model angle `[rad]` (yaw: kept wrapped).
    angle_rad: f32,
    /// Reference-model rate `[rad/s]`.
    rate_radps: f32,
    /// Integral term `[rad/s]`.
    integral_radps: f32,
}

/// What one axis of the desired dynamics outputs.
#[derive(Clone, Copy, Debug, Default)]
struct AxisOutput {
    /// Euler-rate command `[rad/s]`.
    rate_command_radps: f32,
    /// Its time derivative `[rad/s²]`.
    rate_command_derivative_radps2: f32,
}

impl AxisState {
    /// Advances the reference model toward `command` (with its rate
    /// feed-forward) and runs the PI against the measured angle and rate.
    /// `wrap` makes angle differences take the short way (yaw).
    fn update(
        &mut self,
        gains: &AxisGains,
        (command_rad, command_rate_radps): (f32, f32),
        (angle_rad, rate_radps): (f32, f32),
        wrap: bool,
        dt_s: f32,
    ) -> AxisOutput {
        let difference = |a: f32, b: f32| if wrap { wrap_angle_rad(a - b) } else { a - b };
        let (wn, zeta) = (gains.reference_frequency_radps, gains.reference_damping);
        let acceleration = wn * wn * difference(command_rad, self.angle_rad)
            + 2.0 * zeta * wn * (command_rate_radps - self.rate_radps);
        // Semi-implicit Euler: stable for wn·dt < 2, far from the 0.06 used.
        self.rate_radps += acceleration * dt_s;
        self.angle_rad += self.rate_radps * dt_s;
        if wrap {
            self.angle_rad = wrap_angle_rad(self.angle_rad);
        }

        let error = difference(self.angle_rad, angle_rad);
        let error_rate = self.rate_radps - rate_radps;
        let limit = gains.integral_limit_radps;
        self.integral_radps = (self.integral_radps + gains.integral_per_s2 * error * dt_s).clamp(-limit, limit);
        let unlimited = self.rate_radps + gains.proportional_per_s * error + self.integral_radps;
        let rate_command = unlimited.clamp(-gains.max_rate_radps, gains.max_rate_radps);
        // The derivative of the PI output, zero once the command is limited.
        let derivative = if rate_command == unlimited {
            acceleration + gains.proportional_per_s * error_rate + gains.integral_per_s2 * error
        } else {
            0.0
        };
        AxisOutput { rate_command_radps: rate_command, rate_command_derivative_radps2: derivative }
    }
}

/// The body-rate command for the rate loop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RateSetpoint {
    /// x_c, the body-rate command `[p, q, r]` `[rad/s]`.
    pub angular_velocity_body_radps: Vec3,
    /// ẋ_c, its time derivative `[rad/s²]`.
    pub angular_acceleration_body_radps2: Vec3,
    /// The reference model's attitude, what the vehicle is asked to hold now.
    pub reference_euler: EulerAngles,
}

/// The attitude loop: three axes of desired dynamics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AttitudeLoop {
    roll: AxisState,
    pitch: AxisState,
    yaw: AxisState,
}

impl AttitudeLoop {
    /// Starts the reference models at the vehicle's current attitude, so the
    /// first command does not jump.
    pub fn reset_to(&mut self, euler: EulerAngles) {
        *self = AttitudeLoop::default();
        self.roll.angle_rad = euler.roll_rad;
        self.pitch.angle_rad = euler.pitch_rad;
        self.yaw.angle_rad = euler.yaw_rad;
    }

    /// One step from the setpoint and the estimated attitude and body rates.
    pub fn update(
        &mut self,
        gains: &AttitudeGains,
        setpoint: &AttitudeSetpoint,
        euler: EulerAngles,
        angular_velocity_body_radps: Vec3,
        dt_s: f32,
    ) -> RateSetpoint {
        let trig = euler.trig();
        let euler_rates = trig.rates_from_body_rates(angular_velocity_body_radps);
        let roll =
            self.roll.update(&gains.tilt, (setpoint.roll_rad, 0.0), (euler.roll_rad, euler_rates.x), false, dt_s);
        let pitch =
            self.pitch.update(&gains.tilt, (setpoint.pitch_rad, 0.0), (euler.pitch_rad, euler_rates.y), false, dt_s);
        let yaw = self.yaw.update(
            &gains.yaw,
            (setpoint.yaw_rad, setpoint.yaw_rate_radps),
            (euler.yaw_rad, euler_rates.z),
            true,
            dt_s,
        );
        let rate_command = Vec3::new(roll.rate_command_radps, pitch.rate_command_radps, yaw.rate_command_radps);
        let rate_derivative = Vec3::new(
            roll.rate_command_derivative_radps2,
            pitch.rate_command_derivative_radps2,
            yaw.rate_command_derivative_radps2,
        );
        // Eq. (4) inverted; the derivative neglects the change of the map
        // itself, a product of two small rates near hover.
        RateSetpoint {
            angular_velocity_body_radps: trig.body_rates_from_rates(rate_command),
            angular_acceleration_body_radps2: trig.body_rates_from_rates(rate_derivative),
            reference_euler: EulerAngles {
                roll_rad: self.roll.angle_rad,
                pitch_rad: self.pitch.angle_rad,
                yaw_rad: self.yaw.angle_rad,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A crude closed loop in which the Euler rates follow their command
    /// exactly: the attitude must converge to the command without overshoot
    /// beyond a few percent, also across the yaw seam.
    #[test]
    fn a_perfect_rate_loop_brings_the_attitude_to_the_command() {
        let gains = AttitudeGains::default();
        let mut attitude_loop = AttitudeLoop::default();
        let start = EulerAngles { roll_rad: 0.0, pitch_rad: 0.0, yaw_rad: 3.0 };
        attitude_loop.reset_to(start);
        let setpoint =
            AttitudeSetpoint { roll_rad: 0.2, pitch_rad: -0.1, yaw_rad: -3.0, ..AttitudeSetpoint::default() };
        let mut euler = start;
        let mut body_rates = Vec3::zeros();
        let mut peak_roll = 0.0f32;
        for _ in 0..500 {
            let out = attitude_loop.update(&gains, &setpoint, euler, body_rates, 0.01);
            body_rates = out.angular_velocity_body_radps;
            let rates = euler.rates_from_body_rates(body_rates);
            euler.roll_rad += rates.x * 0.01;
            euler.pitch_rad += rates.y * 0.01;
            euler.yaw_rad = wrap_angle_rad(euler.yaw_rad + rates.z * 0.01);
            peak_roll = peak_roll.max(euler.roll_rad);
        }
        assert!((euler.roll_rad - 0.2).abs() < 2e-3 && (euler.pitch_rad + 0.1).abs() < 2e-3, "{euler:?}");
        // The short way from 3.0 to −3.0 rad crosses ±π: 0.28 rad, not 6 rad.
        assert!(wrap_angle_rad(euler.yaw_rad + 3.0).abs() < 5e-3, "{euler:?}");
        assert!(peak_roll < 0.2 * 1.05, "overshoot to {peak_roll}");
    }
}
