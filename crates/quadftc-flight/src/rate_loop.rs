//! The inner loop: body-rate command to body torque. The adaptive
//! sliding-mode controller of eqs. (14)-(19) and, as a baseline selectable
//! per scenario, a PX4-style PID rate controller, both over the same
//! nominal model of eqs. (11)-(13).

use crate::attitude_loop::RateSetpoint;
use crate::math::Vec3;

/// Which rate controller flies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RateLoopKind {
    /// The paper's adaptive sliding-mode controller, eqs. (14)-(19).
    #[default]
    SlidingMode,
    /// A PX4-style PID with derivative on the measurement, the baseline.
    Pid,
}

/// Gains of the sliding-mode controller, per axis `[p, q, r]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlidingModeGains {
    /// k of eq. (14): weight of the error integral in the sliding surface,
    /// and the rate at which the error decays once on it `[1/s]`.
    pub surface_integral_per_s: Vec3,
    /// ρ_b of eq. (16): the switching gain the adaptation starts from and
    /// returns to `[rad/s²]`.
    pub switching_gain_base_radps2: Vec3,
    /// The bound on ρ: the adaptation of eq. (16) alone would grow without
    /// limit under noise; capped, ρ still covers the angular acceleration
    /// of a 50 % rotor loss before the mixer compensates it (about
    /// 22 rad/s² on roll) `[rad/s²]`.
    pub switching_gain_max_radps2: Vec3,
    /// k_ρ of eq. (16) `[1/s²]` per `[rad/s]` of |s|.
    pub adaptation_rate: Vec3,
    /// Rate at which ρ relaxes back to ρ_b while the surface stays inside
    /// its boundary layer `[1/s]`.
    pub adaptation_leak_per_s: Vec3,
    /// λ = ρ/ε: the boundary layer of eq. (19) is ε = ρ/λ, so it widens as ρ
    /// adapts. Inside the layer the switching term is the linear λ·S whatever
    /// ρ is, and λ can be held below what the 30 ms motors follow, while ρ
    /// sets how large a disturbance the saturated term can still cancel (a
    /// fixed ε would turn a large ρ into a large linear gain) `[1/s]`.
    pub boundary_layer_gain_per_s: Vec3,
}

impl Default for SlidingModeGains {
    /// Roll and pitch: λ = 15 /s inside the boundary layer, the rate loop's
    /// bandwidth, below the 33 rad/s of the motors; ρ_b = 1.5 rad/s² (a
    /// 0.1 rad/s layer) and up to 25 rad/s². k = 4 /s, so a constant
    /// disturbance torque is integrated out in about a second. Yaw: a third
    /// of that, for the weak drag torque.
    fn default() -> Self {
        SlidingModeGains {
            surface_integral_per_s: Vec3::new(4.0, 4.0, 1.5),
            switching_gain_base_radps2: Vec3::new(1.5, 1.5, 0.5),
            switching_gain_max_radps2: Vec3::new(25.0, 25.0, 5.0),
            adaptation_rate: Vec3::new(100.0, 100.0, 20.0),
            adaptation_leak_per_s: Vec3::new(0.5, 0.5, 0.5),
            boundary_layer_gain_per_s: Vec3::new(15.0, 15.0, 5.0),
        }
    }
}

/// Gains of the PID baseline, per axis, in angular acceleration per unit
/// error (the torque is the inertia times the PID output).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidRateGains {
    /// Proportional gain `[1/s]`.
    pub proportional_per_s: Vec3,
    /// Integral gain `[1/s²]`.
    pub integral_per_s2: Vec3,
    /// Derivative gain, on the measured rate `[-]`.
    pub derivative: Vec3,
    /// Integral clamp `[rad/s²]`.
    pub integral_limit_radps2: Vec3,
    /// Cut-off of the first-order filter on the derivative `[Hz]`.
    pub derivative_cutoff_hz: f32,
}

impl Default for PidRateGains {
    /// The same 15 /s proportional bandwidth as the sliding mode's boundary
    /// layer, an integral at a third of it (PX4's usual I/P ratio), a small
    /// derivative on the measurement for damping, and feed-forward of ẋ_c.
    fn default() -> Self {
        PidRateGains {
            proportional_per_s: Vec3::new(15.0, 15.0, 5.0),
            integral_per_s2: Vec3::new(20.0, 20.0, 3.0),
            derivative: Vec3::new(0.05, 0.05, 0.0),
            integral_limit_radps2: Vec3::new(10.0, 10.0, 3.0),
            derivative_cutoff_hz: 20.0,
        }
    }
}

/// What either rate loop reads at one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RateLoopInputs {
    /// x_c and ẋ_c from the attitude loop.
    pub setpoint: RateSetpoint,
    /// Estimated body rates `[rad/s]`.
    pub angular_velocity_body_radps: Vec3,
    /// Principal moments of inertia `[kg·m²]`.
    pub inertia_kgm2: Vec3,
    /// False while the mixer is saturated: the integrators then hold, so
    /// they do not wind up on torque that cannot be had.
    pub allow_integration: bool,
}

/// What the rate loop outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RateLoopOutput {
    /// Body torque `[u_φ, u_θ, u_ψ]` `[N·m]`.
    pub torque_body_nm: Vec3,
    /// The sliding surface S of eq. (14) (zero for the PID) `[rad/s]`.
    pub sliding_surface_radps: Vec3,
    /// The adaptive switching gain ρ (zero for the PID) `[rad/s²]`.
    pub switching_gain_radps2: Vec3,
}

/// f(x) of eq. (12): the gyroscopic coupling of the rigid body, per unit
/// inertia `[rad/s²]`.
pub fn rigid_body_coupling_radps2(angular_velocity_body_radps: Vec3, inertia_kgm2: Vec3) -> Vec3 {
    let (p, q, r) = (angular_velocity_body_radps.x, angular_velocity_body_radps.y, angular_velocity_body_radps.z);
    let (ixx, iyy, izz) = (inertia_kgm2.x, inertia_kgm2.y, inertia_kgm2.z);
    Vec3::new((iyy - izz) / ixx * q * r, (izz - ixx) / iyy * p * r, (ixx - iyy) / izz * p * q)
}

/// The saturation of eq. (19).
fn saturate(s: f32, epsilon: f32) -> f32 {
    (s / epsilon).clamp(-1.0, 1.0)
}

/// The adaptive sliding-mode controller's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SlidingModeRateLoop {
    /// ∫e dt of eq. (14) `[rad]`.
    error_integral_rad: Vec3,
    /// ρ of eq. (16) `[rad/s²]`; zero until the first step sets it to ρ_b.
    switching_gain_radps2: Vec3,
}

impl SlidingModeRateLoop {
    /// One step, eqs. (14), (16) and (19):
    /// δ = g⁻¹(ẋ_c − f(x) + k·e + ρ·sat(S/ε)), with g = I⁻¹ because our
    /// inputs are torques (the paper's g carries l because its U there are
    /// thrust differences).
    pub fn update(&mut self, gains: &SlidingModeGains, inputs: &RateLoopInputs, dt_s: f32) -> RateLoopOutput {
        let RateLoopInputs { setpoint, angular_velocity_body_radps, inertia_kgm2, allow_integration } = *inputs;
        if self.switching_gain_radps2 == Vec3::zeros() {
            self.switching_gain_radps2 = gains.switching_gain_base_radps2;
        }
        let error = setpoint.angular_velocity_body_radps - angular_velocity_body_radps;
        if allow_integration {
            self.error_integral_rad += error * dt_s;
        }
        let surface = error + gains.surface_integral_per_s.component_mul(&self.error_integral_rad);

        let mut switching = Vec3::zeros();
        let mut rho = self.switching_gain_radps2;
        for axis in 0..3 {
            let s = surface[axis];
            let (base, max) = (gains.switching_gain_base_radps2[axis], gains.switching_gain_max_radps2[axis]);
            let current = rho[axis];
            let epsilon = current / gains.boundary_layer_gain_per_s[axis];
            // ρ̇ = k_ρ·|s| outside the boundary layer (eq. 16); inside it the
            // surface is as small as the layer allows, so ρ leaks back to ρ_b.
            let rate = if libm::fabsf(s) > epsilon {
                gains.adaptation_rate[axis] * (libm::fabsf(s) - epsilon)
            } else {
                -gains.adaptation_leak_per_s[axis] * (current - base)
            };
            let next = (current + rate * dt_s).clamp(base, max);
            let value = if next.is_finite() { next } else { base };
            let sat = saturate(s, value / gains.boundary_layer_gain_per_s[axis]) * value;
            match axis {
                0 => {
                    rho.x = value;
                    switching.x = sat;
                }
                1 => {
                    rho.y = value;
                    switching.y = sat;
                }
                _ => {
                    rho.z = value;
                    switching.z = sat;
                }
            }
        }
        self.switching_gain_radps2 = rho;

        let equivalent = setpoint.angular_acceleration_body_radps2
            - rigid_body_coupling_radps2(angular_velocity_body_radps, inertia_kgm2)
            + gains.surface_integral_per_s.component_mul(&error);
        let torque = (equivalent + switching).component_mul(&inertia_kgm2);
        RateLoopOutput { torque_body_nm: torque, sliding_surface_radps: surface, switching_gain_radps2: rho }
    }
}

/// The PID baseline's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PidRateLoop {
    integral_radps2: Vec3,
    filtered_derivative_radps2: Vec3,
    previous_rate_radps: Option<Vec3>,
}

impl PidRateLoop {
    /// One step: I·(ẋ_c + K_p·e + K_i∫e − K_d·dω/dt − f(x)) with the
    /// integral clamped, frozen while the mixer saturates, and the derivative
    /// taken on the measurement through a first-order filter, as PX4 does.
    pub fn update(&mut self, gains: &PidRateGains, inputs: &RateLoopInputs, dt_s: f32) -> RateLoopOutput {
        let RateLoopInputs { setpoint, angular_velocity_body_radps, inertia_kgm2, allow_integration } = *inputs;
        let error = setpoint.angular_velocity_body_radps - angular_velocity_body_radps;
        if allow_integration {
            let next = self.integral_radps2 + gains.integral_per_s2.component_mul(&error) * dt_s;
            let limit = gains.integral_limit_radps2;
            self.integral_radps2 = Vec3::new(
                next.x.clamp(-limit.x, limit.x),
                next.y.clamp(-limit.y, limit.y),
                next.z.clamp(-limit.z, limit.z),
            );
        }
        let raw_derivative = match self.previous_rate_radps {
            Some(previous) if dt_s > 0.0 => (angular_velocity_body_radps - previous) * (1.0 / dt_s),
            _ => Vec3::zeros(),
        };
        self.previous_rate_radps = Some(angular_velocity_body_radps);
        let alpha = {
            let rc = 1.0 / (core::f32::consts::TAU * gains.derivative_cutoff_hz);
            dt_s / (rc + dt_s)
        };
        self.filtered_derivative_radps2 += (raw_derivative - self.filtered_derivative_radps2) * alpha;
        let angular_acceleration = setpoint.angular_acceleration_body_radps2
            + gains.proportional_per_s.component_mul(&error)
            + self.integral_radps2
            - gains.derivative.component_mul(&self.filtered_derivative_radps2)
            - rigid_body_coupling_radps2(angular_velocity_body_radps, inertia_kgm2);
        RateLoopOutput {
            torque_body_nm: angular_acceleration.component_mul(&inertia_kgm2),
            ..RateLoopOutput::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mixer::{Mixer, VirtualInputs};
    use crate::test_support::RateBench;
    use crate::vehicle::S500;

    /// The shared rate bench (the S500's rotors with their 30 ms lag,
    /// through the mixer at hover thrust) with a constant disturbance
    /// torque: both controllers must hold the rate command; the sliding
    /// mode's ρ must rise during the disturbance and stay within its bound.
    fn fly(kind: RateLoopKind, disturbance_nm: Vec3) -> (Vec3, Vec3) {
        let inertia = S500.inertia_kgm2;
        let mixer = Mixer::new(&S500).expect("invertible");
        let mut bench = RateBench::hover(S500);
        let (mut smc, mut pid) = (SlidingModeRateLoop::default(), PidRateLoop::default());
        let (sm_gains, pid_gains) = (SlidingModeGains::default(), PidRateGains::default());
        let setpoint =
            RateSetpoint { angular_velocity_body_radps: Vec3::new(0.2, -0.1, 0.05), ..RateSetpoint::default() };
        let mut max_rho = Vec3::zeros();
        for _ in 0..600 {
            let inputs = RateLoopInputs {
                setpoint,
                angular_velocity_body_radps: bench.rates_radps,
                inertia_kgm2: inertia,
                allow_integration: true,
            };
            let out = match kind {
                RateLoopKind::SlidingMode => smc.update(&sm_gains, &inputs, 0.01),
                RateLoopKind::Pid => pid.update(&pid_gains, &inputs, 0.01),
            };
            max_rho =
                Vec3::new(max_rho.x.max(out.switching_gain_radps2.x), max_rho.y.max(out.switching_gain_radps2.y), 0.0);
            let demand = VirtualInputs { thrust_n: S500.weight_n(), torque_body_nm: out.torque_body_nm };
            let command = mixer.mix(&demand, &[0.0; 4]).rotor_speed_cmd_rpm;
            bench.step(command, [0.0; 4], disturbance_nm.component_div(&inertia), 0.01);
        }
        (bench.rates_radps - setpoint.angular_velocity_body_radps, max_rho)
    }

    #[test]
    fn both_rate_loops_reject_a_constant_disturbance_torque() {
        let disturbance = Vec3::new(-0.1, 0.05, 0.01);
        for kind in [RateLoopKind::SlidingMode, RateLoopKind::Pid] {
            let (error, _) = fly(kind, disturbance);
            assert!(error.norm() < 3e-3, "{kind:?} after 6 s: error {error:?}");
        }
        let (_, max_rho) = fly(RateLoopKind::SlidingMode, disturbance);
        let gains = SlidingModeGains::default();
        assert!(max_rho.x > gains.switching_gain_base_radps2.x, "ρ did not adapt: {max_rho:?}");
        assert!(max_rho.x <= gains.switching_gain_max_radps2.x, "ρ passed its bound: {max_rho:?}");
    }
}
