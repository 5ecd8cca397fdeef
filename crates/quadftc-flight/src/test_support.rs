//! What the flight code's unit tests share: one seeded noise source and one
//! bench of the rate dynamics the inner loops and the fault detector act
//! on. Test-only (the flight code itself has no randomness and no plant).

use crate::math::Vec3;
use crate::rate_loop::rigid_body_coupling_radps2;
use crate::vehicle::VehicleModel;

/// A seeded Gaussian source: xorshift64* (Vigna 2016) for the uniforms and
/// Box-Muller for the normal samples. The same seed gives the same samples
/// on every target (libm, no platform math).
pub struct Noise {
    state: u64,
}

impl Noise {
    /// A source for `seed`; any seed, zero included, gives a valid state.
    pub fn new(seed: u64) -> Self {
        Noise { state: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1 }
    }

    /// A uniform sample in the open interval (0, 1).
    fn uniform_open(&mut self) -> f64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        let bits = self.state.wrapping_mul(0x2545_F491_4F6C_DD1D);
        ((bits >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A normal sample of standard deviation `sigma`.
    pub fn normal(&mut self, sigma: f32) -> f32 {
        let radius = libm::sqrt(-2.0 * libm::log(self.uniform_open()));
        let angle = core::f64::consts::TAU * self.uniform_open();
        (radius * libm::cos(angle)) as f32 * sigma
    }

    /// Three independent normal samples of standard deviation `sigma`.
    pub fn vec(&mut self, sigma: f32) -> Vec3 {
        Vec3::new(self.normal(sigma), self.normal(sigma), self.normal(sigma))
    }
}

/// The rate dynamics alone, as the simulator feeds the inner loops: rotors
/// that follow their commands through the motor lag of eq. (5) and lose a
/// share of their thrust (eqs. 9-10), driving the rigid body of eq. (2).
/// Over a period the motor lag is integrated exactly (the thrust follows
/// the mean rotor speed) and the body rates by one Euler step.
pub struct RateBench {
    /// The vehicle flown.
    pub vehicle: VehicleModel,
    /// Body rates `[p, q, r]` `[rad/s]`.
    pub rates_radps: Vec3,
    /// Rotor speeds `[rpm]`.
    motor_rpm: [f32; 4],
    /// Each rotor's loss now, for the specific force `[-]`.
    losses_now: [f32; 4],
}

impl RateBench {
    /// At rest, the rotors at hover speed.
    pub fn hover(vehicle: VehicleModel) -> Self {
        let hover_rpm = vehicle.hover_rotor_speed_rpm();
        RateBench { vehicle, rates_radps: Vec3::zeros(), motor_rpm: [hover_rpm; 4], losses_now: [0.0; 4] }
    }

    /// One period of `period_s` with the rotors commanded to `command_rpm`,
    /// each losing `losses[i]` of its thrust, and an external angular
    /// acceleration `disturbance_radps2`.
    pub fn step(&mut self, command_rpm: [f32; 4], losses: [f32; 4], disturbance_radps2: Vec3, period_s: f32) {
        let vehicle = &self.vehicle;
        let tau = vehicle.motor_time_constant_s;
        let decay = libm::expf(-period_s / tau);
        let mean_weight = tau / period_s * (1.0 - decay);
        let mut torque = Vec3::zeros();
        for i in 0..4 {
            let mean = command_rpm[i] + (self.motor_rpm[i] - command_rpm[i]) * mean_weight;
            self.motor_rpm[i] = command_rpm[i] + (self.motor_rpm[i] - command_rpm[i]) * decay;
            let thrust_n = vehicle.thrust_coefficient * (1.0 - losses[i]) * mean * mean;
            torque += vehicle.torque_per_thrust_m(i) * thrust_n;
        }
        let acceleration = torque.component_div(&vehicle.inertia_kgm2)
            + rigid_body_coupling_radps2(self.rates_radps, vehicle.inertia_kgm2)
            + disturbance_radps2;
        self.rates_radps += acceleration * period_s;
    }

    /// Sets each rotor's loss at this instant (after [`RateBench::step`],
    /// whose losses are the period's mean).
    pub fn set_losses_now(&mut self, losses: [f32; 4]) {
        self.losses_now = losses;
    }

    /// The body-z specific force now, the rotors' thrust over the mass
    /// (eq. 1 along body z) `[m/s²]`.
    pub fn specific_force_z_mps2(&self) -> f32 {
        let thrust_n: f32 = (0..4)
            .map(|i| {
                self.vehicle.thrust_coefficient * (1.0 - self.losses_now[i]) * self.motor_rpm[i] * self.motor_rpm[i]
            })
            .sum();
        thrust_n / self.vehicle.mass_kg
    }
}
