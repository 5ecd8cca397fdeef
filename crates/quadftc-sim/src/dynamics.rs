//! The rigid-body and rotor equations of motion, eqs. (1)-(7) and (9), and
//! the classical fourth-order Runge-Kutta step that integrates them, with
//! the aerodynamics of `aero.rs` and the wind through the airspeed when a
//! scenario turns them on.

use crate::aero::{AeroModel, AeroSettings};
use crate::math::{AllFinite, Attitude, Quaternion, Vec3};
use crate::vehicle::{RAD_PER_S_PER_RPM, VehicleParams};

/// The plant's continuous state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantState {
    /// Centre-of-mass position in the world frame (x east, y north, z up:
    /// z is the altitude of eq. 1) `[m]`.
    pub position_world_m: Vec3,
    /// Velocity in the world frame `[m/s]`.
    pub velocity_world_mps: Vec3,
    /// Attitude, body (x forward, y left, z up) to world.
    pub attitude: Quaternion,
    /// Body angular velocity (p, q, r) `[rad/s]`.
    pub angular_velocity_body_radps: Vec3,
    /// Rotor speeds Ω_i `[rpm]`, in the paper's rotor order.
    pub rotor_speed_rpm: [f64; 4],
}

/// Time derivative of [`PlantState`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantDerivative {
    /// ẋ `[m/s]`.
    pub velocity_world_mps: Vec3,
    /// ẍ `[m/s²]`, eq. (1).
    pub acceleration_world_mps2: Vec3,
    /// q̇, the quaternion form of eq. (4).
    pub attitude_rate: Quaternion,
    /// ṗ, q̇, ṙ `[rad/s²]`, eq. (2).
    pub angular_acceleration_body_radps2: Vec3,
    /// Ω̇_i `[rpm/s]`, eq. (5).
    pub rotor_acceleration_rpmps: [f64; 4],
}

/// Forces and torques the rotors produce at one instant, eqs. (6), (7), (9).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RotorWrench {
    /// Total thrust u_z along body z `[N]`.
    pub thrust_n: f64,
    /// Body torques (u_φ, u_θ, u_ψ) `[N·m]`.
    pub torque_body_nm: Vec3,
}

/// The vehicle as the equations of motion use it: the actuation map and spin
/// directions of its rotor table, and the reciprocals of mass, inertia and
/// motor time constant, computed once per
/// run rather than divided by at every one of the 4000 derivative
/// evaluations of a simulated second.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantModel {
    /// The actuation map of eq. (7) by column: rotor i's (u_z, u_φ, u_θ,
    /// u_ψ) per unit Ω_i², so the four rows are summed rotor by rotor.
    actuation_by_rotor: [[f64; 4]; 4],
    /// Each rotor's spin along body z (±1, +1 counter-clockwise from above)
    /// times the rpm's rad/s `[rad/s per rpm]`: ±1 times a product is
    /// exact, so this is (spin·Ω)·k bit for bit, one product less.
    spin_radps_per_rpm: [f64; 4],
    rotor_inertia_kgm2: f64,
    inverse_mass_per_kg: f64,
    gravity_mps2: f64,
    translational_drag_nspm: [f64; 3],
    /// Eq. (2)'s inertia differences (I_yy − I_zz, I_zz − I_xx, I_xx − I_yy) `[kg·m²]`.
    inertia_differences_kgm2: [f64; 3],
    inverse_inertia_per_kgm2: [f64; 3],
    rotational_drag_nmsprad2: [f64; 3],
    inverse_motor_time_constant_per_s: f64,
    /// The terms of `[aero]`; `None` when all are off.
    aero: Option<AeroModel>,
}

/// The `[aero]` wrench of one instant, as the derivative adds it.
#[derive(Clone, Copy, Debug)]
struct AirWrench {
    thrust_factor: f64,
    force_world_n: Vec3,
    torque_body_nm: Vec3,
}

/// Plant steps over which the simulation holds the `[aero]` wrench: it is
/// evaluated at the first step's start and held over this many steps'
/// RK4 stages. It changes on the time scale of the airspeed and the rotor
/// lag (tens of ms), so a 2 ms hold moves a violent second of open-loop
/// flight (2 m) by a few mm (`cargo test -p quadftc-sim --lib
/// the_held_air_wrench -- --nocapture`), and halves the cost of the
/// aerodynamics, which evaluated every step cost more than the 25 % over
/// still air the plant may cost with them (docs/paper.md, "plant cost").
pub const AERO_HOLD_STEPS: u32 = 2;

/// The `[aero]` wrench the simulation holds (see [`AERO_HOLD_STEPS`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct HeldAir {
    air: Option<AirWrench>,
    /// Steps it has been held.
    age: u32,
}

impl PlantState {
    /// `self + d·h`, the Runge-Kutta stage update.
    pub fn add_scaled(&self, d: &PlantDerivative, h: f64) -> PlantState {
        PlantState {
            position_world_m: self.position_world_m + d.velocity_world_mps * h,
            velocity_world_mps: self.velocity_world_mps + d.acceleration_world_mps2 * h,
            attitude: self.attitude + d.attitude_rate * h,
            angular_velocity_body_radps: self.angular_velocity_body_radps + d.angular_acceleration_body_radps2 * h,
            rotor_speed_rpm: core::array::from_fn(|i| self.rotor_speed_rpm[i] + d.rotor_acceleration_rpmps[i] * h),
        }
    }

    /// True when no component is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        self.position_world_m.is_finite()
            && self.velocity_world_mps.is_finite()
            && self.attitude.is_finite()
            && self.angular_velocity_body_radps.is_finite()
            && self.rotor_speed_rpm.iter().all(|w| w.is_finite())
    }
}

impl PlantModel {
    /// The model of a vehicle.
    pub fn new(vehicle: &VehicleParams) -> Self {
        let [ixx, iyy, izz] = vehicle.inertia_kgm2;
        let actuation = vehicle.actuation_matrix();
        PlantModel {
            actuation_by_rotor: core::array::from_fn(|i| actuation.map(|row| row[i])),
            spin_radps_per_rpm: vehicle.rotors().map(|rotor| rotor.spin * RAD_PER_S_PER_RPM),
            rotor_inertia_kgm2: vehicle.rotor_inertia_kgm2,
            inverse_mass_per_kg: 1.0 / vehicle.mass_kg,
            gravity_mps2: vehicle.gravity_mps2,
            translational_drag_nspm: vehicle.translational_drag_nspm,
            inertia_differences_kgm2: [iyy - izz, izz - ixx, ixx - iyy],
            inverse_inertia_per_kgm2: [1.0 / ixx, 1.0 / iyy, 1.0 / izz],
            rotational_drag_nmsprad2: vehicle.rotational_drag_nmsprad2,
            inverse_motor_time_constant_per_s: 1.0 / vehicle.motor_time_constant_s,
            aero: None,
        }
    }

    /// This model with the aerodynamic terms of `settings`.
    pub fn with_aero(mut self, settings: &AeroSettings, vehicle: &VehicleParams) -> Self {
        self.aero = AeroModel::new(settings, vehicle);
        self
    }

    /// This model with each rotor's thrust and drag-torque coefficients
    /// scaled by its own factors (manufacturing spread, `[model_error]`):
    /// column i of eq. (7)'s map is rotor i's.
    pub fn with_rotor_factors(mut self, thrust_factors: [f64; 4], drag_factors: [f64; 4]) -> Self {
        for (i, column) in self.actuation_by_rotor.iter_mut().enumerate() {
            for thrust_row in &mut column[..3] {
                *thrust_row *= thrust_factors[i];
            }
            column[3] *= drag_factors[i];
        }
        self
    }

    /// Thrust and torques of the four rotors, eqs. (6), (7) with the fault of
    /// eq. (9): T_i = (1 - f_i)·b·Ω_i², Q_i = (1 - f_i)·d·Ω_i², mapped to
    /// (u_z, u_φ, u_θ, u_ψ) by the actuation matrix of the rotor table.
    pub fn rotor_wrench(&self, rotor_speed_rpm: &[f64; 4], losses: &[f64; 4]) -> RotorWrench {
        let effective_speed_squared: [f64; 4] =
            core::array::from_fn(|i| (1.0 - losses[i]) * rotor_speed_rpm[i] * rotor_speed_rpm[i]);
        // All four rows at once, rotor by rotor: each row's sum in rotor
        // order, as a row-by-row sum (which starts from −0.0, the identity).
        let column = |i: usize| self.actuation_by_rotor[i].map(|a| a * effective_speed_squared[i]);
        let mut u = column(0);
        for i in 1..4 {
            for (sum, term) in u.iter_mut().zip(column(i)) {
                *sum += term;
            }
        }
        RotorWrench { thrust_n: u[0], torque_body_nm: Vec3::new(u[1], u[2], u[3]) }
    }

    /// The total rotor angular momentum along body z divided by J_T:
    /// Σ spin_i·Ω_i `[rad/s]`. The paper's Ω of eq. (3) is the negative of this
    /// sum (with the sign fixed by the spin directions, see docs/paper.md C1),
    /// so that the gyroscopic terms read +J_T·q·Ω/Ixx and -J_T·p·Ω/Iyy as in eq. (2).
    pub fn rotor_spin_sum_radps(&self, rotor_speed_rpm: &[f64; 4]) -> f64 {
        self.spin_radps_per_rpm.iter().zip(rotor_speed_rpm).map(|(spin, speed)| speed * spin).sum()
    }

    /// The state derivative under rotor speed commands `[rpm]` (already
    /// limited) and rotor losses: eq. (1) for translation, eq. (2) for
    /// rotation, the quaternion form of eq. (4) for attitude, eq. (5) for the rotors.
    pub fn derivative(&self, state: &PlantState, rotor_command_rpm: &[f64; 4], losses: &[f64; 4]) -> PlantDerivative {
        self.derivative_in_wind(state, rotor_command_rpm, losses, Vec3::zeros())
    }

    /// [`PlantModel::derivative`] in a wind `[m/s]` (world frame): the
    /// airframe drag of eq. (1) and every term of `[aero]` act on the
    /// airspeed v − w. Still air and no `[aero]` give eqs. (1)-(5) bit for
    /// bit (v − 0 is v).
    pub fn derivative_in_wind(
        &self,
        state: &PlantState,
        rotor_command_rpm: &[f64; 4],
        losses: &[f64; 4],
        wind_world_mps: Vec3,
    ) -> PlantDerivative {
        let air = self.air_wrench(state, losses, wind_world_mps);
        self.derivative_with_air(state, rotor_command_rpm, losses, wind_world_mps, air.as_ref())
    }

    /// The `[aero]` wrench at a state, its force in the world frame; `None`
    /// without `[aero]`.
    fn air_wrench(&self, state: &PlantState, losses: &[f64; 4], wind_world_mps: Vec3) -> Option<AirWrench> {
        let aero = self.aero.as_ref()?;
        let airspeed_body_mps = state.attitude.rotate_world_to_body(state.velocity_world_mps - wind_world_mps);
        let air = aero.wrench(
            airspeed_body_mps,
            state.angular_velocity_body_radps,
            &state.rotor_speed_rpm,
            losses,
            state.position_world_m.z,
        );
        Some(AirWrench {
            thrust_factor: air.thrust_factor,
            force_world_n: state.attitude.rotate_body_to_world(air.force_body_n),
            torque_body_nm: air.torque_body_nm,
        })
    }

    /// Inlined into each RK4 stage: called, it cost 7 M instructions more
    /// in a 60 s paper-fig6 run (`cargo xtask bench -- --cli-only`).
    #[inline(always)]
    fn derivative_with_air(
        &self,
        state: &PlantState,
        rotor_command_rpm: &[f64; 4],
        losses: &[f64; 4],
        wind_world_mps: Vec3,
        air: Option<&AirWrench>,
    ) -> PlantDerivative {
        let mut wrench = self.rotor_wrench(&state.rotor_speed_rpm, losses);
        if let Some(air) = air {
            // Ground effect raises the thrust at a given rotor speed, and
            // with it the thrust's roll and pitch torques.
            wrench.thrust_n *= air.thrust_factor;
            wrench.torque_body_nm.x *= air.thrust_factor;
            wrench.torque_body_nm.y *= air.thrust_factor;
        }
        let airspeed_world_mps = state.velocity_world_mps - wind_world_mps;

        // Eq. (1): thrust along the body z axis, gravity, and linear airframe drag.
        let v = airspeed_world_mps;
        let [kx, ky, kz] = self.translational_drag_nspm;
        let drag_n = Vec3::new(kx * v.x, ky * v.y, kz * v.z);
        let mut force_world_n = state.attitude.body_z_in_world() * wrench.thrust_n - drag_n;
        if let Some(air) = air {
            force_world_n += air.force_world_n;
        }
        let acceleration_world_mps2 = force_world_n * self.inverse_mass_per_kg - Vec3::new(0.0, 0.0, self.gravity_mps2);

        // Eq. (2): Euler's equations with diagonal inertia, the rotor gyroscopic
        // torque -ω × (0, 0, J_T·Σ spin·Ω) and quadratic drag opposing the motion.
        let (p, q, r) = (
            state.angular_velocity_body_radps.x,
            state.angular_velocity_body_radps.y,
            state.angular_velocity_body_radps.z,
        );
        let [iyy_izz, izz_ixx, ixx_iyy] = self.inertia_differences_kgm2;
        let [inv_ixx, inv_iyy, inv_izz] = self.inverse_inertia_per_kgm2;
        let [k_roll, k_pitch, k_yaw] = self.rotational_drag_nmsprad2;
        let rotor_momentum = self.rotor_inertia_kgm2 * self.rotor_spin_sum_radps(&state.rotor_speed_rpm);
        let mut tau = wrench.torque_body_nm;
        if let Some(air) = air {
            tau += air.torque_body_nm;
        }
        let angular_acceleration_body_radps2 = Vec3::new(
            (iyy_izz * q * r + tau.x - q * rotor_momentum - k_roll * p * libm::fabs(p)) * inv_ixx,
            (izz_ixx * p * r + tau.y + p * rotor_momentum - k_pitch * q * libm::fabs(q)) * inv_iyy,
            (ixx_iyy * p * q + tau.z - k_yaw * r * libm::fabs(r)) * inv_izz,
        );

        // Eq. (5) with K = 1: the command is a rotor speed, so the motor gain
        // is one by the choice of unit, and the speed follows it with time
        // constant 1/ω0.
        let rotor_acceleration_rpmps = core::array::from_fn(|i| {
            (rotor_command_rpm[i] - state.rotor_speed_rpm[i]) * self.inverse_motor_time_constant_per_s
        });

        PlantDerivative {
            velocity_world_mps: state.velocity_world_mps,
            acceleration_world_mps2,
            attitude_rate: state.attitude.derivative(state.angular_velocity_body_radps),
            angular_acceleration_body_radps2,
            rotor_acceleration_rpmps,
        }
    }

    /// One classical Runge-Kutta (RK4) step of length `h` `[s]` from time
    /// `t_s`, in still air. `losses_at` gives the rotor losses at a stage
    /// time, so that a ramped fault is integrated smoothly and a sudden one
    /// takes effect at its stage. The quaternion is renormalised afterwards
    /// (a projection whose error is of the same order as the step's own).
    pub fn rk4_step(
        &self,
        state: &PlantState,
        rotor_command_rpm: &[f64; 4],
        t_s: f64,
        h: f64,
        losses_at: impl Fn(f64) -> [f64; 4],
    ) -> PlantState {
        // A fresh hold evaluates the `[aero]` wrench at this step's start.
        let mut held = HeldAir::default();
        self.rk4_step_held(state, rotor_command_rpm, t_s, h, losses_at, Vec3::zeros(), &mut held)
    }

    /// [`PlantModel::rk4_step`] in a wind `[m/s]` held over the step (the
    /// wind field is sampled once per plant step, see `wind.rs`), with the
    /// `[aero]` wrench held in `held`: evaluated at the start of a step when
    /// the hold is fresh, then kept over [`AERO_HOLD_STEPS`] steps' RK4
    /// stages. At four evaluations a step it would cost more than the rest
    /// of the plant, and it changes on the time scale of the airspeed and
    /// the rotor lag (tens of ms): held over one 1 ms step (a fresh
    /// [`HeldAir`] each step), it moves a violent second of open-loop flight
    /// (2 m) by 1.3e-3 m (`cargo test -p quadftc-sim --lib
    /// the_held_air_wrench -- --nocapture`). The simulation's plant step.
    #[allow(clippy::too_many_arguments)]
    pub fn rk4_step_held(
        &self,
        state: &PlantState,
        rotor_command_rpm: &[f64; 4],
        t_s: f64,
        h: f64,
        losses_at: impl Fn(f64) -> [f64; 4],
        wind_world_mps: Vec3,
        held: &mut HeldAir,
    ) -> PlantState {
        if held.age == 0 {
            held.air = self.air_wrench(state, &losses_at(t_s), wind_world_mps);
        }
        held.age = if held.age + 1 >= AERO_HOLD_STEPS { 0 } else { held.age + 1 };
        self.rk4_step_with_air(state, rotor_command_rpm, t_s, h, losses_at, wind_world_mps, held.air.as_ref())
    }

    /// One RK4 step with this `[aero]` wrench held over its stages.
    #[allow(clippy::too_many_arguments)]
    fn rk4_step_with_air(
        &self,
        state: &PlantState,
        rotor_command_rpm: &[f64; 4],
        t_s: f64,
        h: f64,
        losses_at: impl Fn(f64) -> [f64; 4],
        wind_world_mps: Vec3,
        air: Option<&AirWrench>,
    ) -> PlantState {
        let w = wind_world_mps;
        let losses_start = losses_at(t_s);
        let losses_mid = losses_at(t_s + 0.5 * h);
        let command = rotor_command_rpm;
        let k1 = self.derivative_with_air(state, command, &losses_start, w, air);
        let k2 = self.derivative_with_air(&state.add_scaled(&k1, 0.5 * h), command, &losses_mid, w, air);
        let k3 = self.derivative_with_air(&state.add_scaled(&k2, 0.5 * h), command, &losses_mid, w, air);
        let k4 = self.derivative_with_air(&state.add_scaled(&k3, h), command, &losses_at(t_s + h), w, air);
        let mut next =
            state.add_scaled(&k1, h / 6.0).add_scaled(&k2, h / 3.0).add_scaled(&k3, h / 3.0).add_scaled(&k4, h / 6.0);
        next.attitude = next.attitude.normalized();
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_state(v: &VehicleParams) -> PlantState {
        PlantState {
            position_world_m: Vec3::new(0.0, 0.0, 10.0),
            velocity_world_mps: Vec3::zeros(),
            attitude: Quaternion::identity(),
            angular_velocity_body_radps: Vec3::zeros(),
            rotor_speed_rpm: [v.hover_rotor_speed_rpm(); 4],
        }
    }

    #[test]
    fn hover_is_an_equilibrium_of_the_derivative() {
        let v = VehicleParams::s500();
        let state = hover_state(&v);
        let d = PlantModel::new(&v).derivative(&state, &state.rotor_speed_rpm, &[0.0; 4]);
        assert!(d.acceleration_world_mps2.norm() < 1e-12, "{:?}", d.acceleration_world_mps2);
        assert!(d.angular_acceleration_body_radps2.norm() < 1e-12);
    }

    #[test]
    fn gyroscopic_terms_have_the_signs_of_eq_2() {
        // Spin rotors 1 and 3 faster than 2 and 4: the paper's Ω = Ω1 - Ω2 + Ω3 - Ω4 > 0.
        // With q > 0 alone, eq. (2) gives ṗ = +J_T·q·Ω/Ixx > 0.
        let v = VehicleParams::s500();
        let model = PlantModel::new(&v);
        let mut state = hover_state(&v);
        state.rotor_speed_rpm = [3200.0, 3000.0, 3200.0, 3000.0];
        state.angular_velocity_body_radps = Vec3::new(0.0, 1.0, 0.0);
        let d = model.derivative(&state, &state.rotor_speed_rpm, &[0.0; 4]);
        let paper_omega_radps = (3200.0 - 3000.0 + 3200.0 - 3000.0) * RAD_PER_S_PER_RPM;
        let expected = v.rotor_inertia_kgm2 * 1.0 * paper_omega_radps / v.inertia_kgm2[0];
        assert!((d.angular_acceleration_body_radps2.x - expected).abs() < 1e-12, "{d:?}");

        // With p > 0 alone, q̇ = -J_T·p·Ω/Iyy (plus the drag of -k·q|q| = 0).
        state.angular_velocity_body_radps = Vec3::new(1.0, 0.0, 0.0);
        let d = model.derivative(&state, &state.rotor_speed_rpm, &[0.0; 4]);
        let u_theta = 0.0; // rotors 1 and 3 are equal, so u_θ = b·l·(Ω3² - Ω1²) = 0
        let expected = (u_theta - v.rotor_inertia_kgm2 * paper_omega_radps) / v.inertia_kgm2[1];
        assert!((d.angular_acceleration_body_radps2.y - expected).abs() < 1e-12, "{d:?}");
    }

    #[test]
    fn a_wind_pushes_the_hovering_vehicle_downwind_through_every_drag_term() {
        // At hover in a 5 m/s wind along x: a = (4·k_d·Ω + c_Dx·5 + k_x)·5/m,
        // plus nothing vertical (the airspeed is in the rotor plane).
        let v = VehicleParams::s500();
        let aero = AeroSettings { ground_effect: false, ..AeroSettings::all_on() };
        let model = PlantModel::new(&v).with_aero(&aero, &v);
        let state = hover_state(&v);
        let wind = Vec3::new(5.0, 0.0, 0.0);
        let d = model.derivative_in_wind(&state, &state.rotor_speed_rpm, &[0.0; 4], wind);
        let omega = v.hover_rotor_speed_rpm() * RAD_PER_S_PER_RPM;
        let drag_per_mps =
            4.0 * aero.rotor_drag_kgprad * omega + aero.parasitic_drag_kgpm[0] * 5.0 + v.translational_drag_nspm[0];
        let expected = drag_per_mps * 5.0 / v.mass_kg;
        assert!((d.acceleration_world_mps2.x - expected).abs() < 1e-12, "{d:?} vs {expected}");
        assert!(d.acceleration_world_mps2.z.abs() < 1e-12 && d.acceleration_world_mps2.y.abs() < 1e-12);
        // The flapping moment pitches it away from the wind: the relative
        // air comes from +x, as in backward flight, so the nose goes down (+q̇).
        assert!(d.angular_acceleration_body_radps2.y > 0.0, "{d:?}");
        // Still air and no `[aero]`: eqs. (1)-(5) bit for bit.
        let plain = PlantModel::new(&v);
        assert_eq!(
            plain.derivative_in_wind(&state, &state.rotor_speed_rpm, &[0.0; 4], Vec3::zeros()),
            plain.derivative(&state, &state.rotor_speed_rpm, &[0.0; 4])
        );
    }

    #[test]
    fn the_held_air_wrench_costs_little_accuracy() {
        // One second of open-loop flight with unequal rotors in a 5 m/s
        // wind, every term on: the step holding the wrench against a
        // reference RK4 evaluating it at every stage, at 1 ms.
        let v = VehicleParams::s500();
        let model = PlantModel::new(&v).with_aero(&AeroSettings::all_on(), &v);
        let command = [3200.0, 3050.0, 3150.0, 3100.0];
        let wind = Vec3::new(5.0, -2.0, 0.5);
        let (h, losses) = (0.001, [0.0, 0.2, 0.0, 0.0]);
        let mut held = hover_state(&v);
        let mut reference = held;
        let mut held_two = held;
        let mut hold = HeldAir::default();
        for k in 0..1000 {
            held = model.rk4_step_held(&held, &command, k as f64 * h, h, |_| losses, wind, &mut HeldAir::default());
            held_two = model.rk4_step_held(&held_two, &command, k as f64 * h, h, |_| losses, wind, &mut hold);
            let s = reference;
            let k1 = model.derivative_in_wind(&s, &command, &losses, wind);
            let k2 = model.derivative_in_wind(&s.add_scaled(&k1, 0.5 * h), &command, &losses, wind);
            let k3 = model.derivative_in_wind(&s.add_scaled(&k2, 0.5 * h), &command, &losses, wind);
            let k4 = model.derivative_in_wind(&s.add_scaled(&k3, h), &command, &losses, wind);
            reference =
                s.add_scaled(&k1, h / 6.0).add_scaled(&k2, h / 3.0).add_scaled(&k3, h / 3.0).add_scaled(&k4, h / 6.0);
            reference.attitude = reference.attitude.normalized();
        }
        let moved = held.position_world_m - PlantState { ..hover_state(&v) }.position_world_m;
        let difference = (held.position_world_m - reference.position_world_m).norm();
        let difference_two = (held_two.position_world_m - reference.position_world_m).norm();
        std::println!(
            "held against per-stage aero after 1 s: {difference:.2e} m over one step, {difference_two:.2e} m over \
             {AERO_HOLD_STEPS} (moved {:.2} m)",
            moved.norm()
        );
        assert!(moved.norm() > 0.5 && difference < 5e-3 && difference_two < 5e-3, "{difference} {difference_two}");
    }

    #[test]
    fn ground_effect_raises_the_thrust_near_the_ground() {
        let v = VehicleParams::s500();
        let aero = AeroSettings { ground_effect: true, ..AeroSettings::default() };
        let model = PlantModel::new(&v).with_aero(&aero, &v);
        let mut state = hover_state(&v);
        state.position_world_m.z = 0.0;
        let d = model.derivative(&state, &state.rotor_speed_rpm, &[0.0; 4]);
        let factor = crate::aero::ground_effect_factor(aero.rotor_radius_m, aero.rotor_height_m);
        assert!((d.acceleration_world_mps2.z - (factor - 1.0) * v.gravity_mps2).abs() < 1e-12, "{d:?}");
    }

    #[test]
    fn rotational_drag_opposes_motion() {
        let v = VehicleParams::s500();
        let model = PlantModel::new(&v);
        let mut state = hover_state(&v);
        state.rotor_speed_rpm = [0.0; 4];
        for sign in [1.0, -1.0] {
            state.angular_velocity_body_radps = Vec3::new(0.0, 0.0, 5.0 * sign);
            let d = model.derivative(&state, &[0.0; 4], &[0.0; 4]);
            assert!(d.angular_acceleration_body_radps2.z * sign < 0.0);
        }
    }
}
