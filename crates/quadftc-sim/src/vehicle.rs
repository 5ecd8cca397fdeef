//! The vehicle's physical parameters (Table 1 of the paper as the default
//! `s500` airframe), the rotor layout table, and the actuation map of eq. (7).

use serde::{Deserialize, Serialize};

/// Standard gravity `[m/s²]`, the paper's g = 9.81.
pub const STANDARD_GRAVITY_MPS2: f64 = 9.81;

/// Converts a rotor speed from rpm to rad/s.
pub const RAD_PER_S_PER_RPM: f64 = core::f64::consts::PI / 30.0;

/// Where the rotors sit around the body.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RotorLayout {
    /// The paper's layout (eq. 7): rotor 1 on the +x arm (front), 2 on +y
    /// (left), 3 on -x (back), 4 on -y (right).
    #[default]
    Plus,
    /// The same rotors turned 45° counter-clockwise: 1 front-left,
    /// 2 back-left, 3 back-right, 4 front-right.
    X,
}

/// One rotor: where it is and which way it spins.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotorGeometry {
    /// Hub position along body x (forward) `[m]`.
    pub x_m: f64,
    /// Hub position along body y (left) `[m]`.
    pub y_m: f64,
    /// Spin direction along body z (up): +1 counter-clockwise seen from
    /// above, -1 clockwise. The paper's rotors 1 and 3 turn clockwise.
    pub spin: f64,
}

impl RotorLayout {
    /// The rotor table for an arm length `[m]`. This table is the only place
    /// a layout is defined: the actuation map, the gyroscopic sum and the
    /// mixer are all computed from it.
    pub fn rotors(self, arm_length_m: f64) -> [RotorGeometry; 4] {
        // Arm angles counter-clockwise from body +x, in rotor order 1..4.
        let first_arm_rad = match self {
            RotorLayout::Plus => 0.0,
            RotorLayout::X => core::f64::consts::FRAC_PI_4,
        };
        let spins = [-1.0, 1.0, -1.0, 1.0];
        core::array::from_fn(|i| {
            let angle = first_arm_rad + i as f64 * core::f64::consts::FRAC_PI_2;
            RotorGeometry {
                x_m: clean(arm_length_m * libm::cos(angle)),
                y_m: clean(arm_length_m * libm::sin(angle)),
                spin: spins[i],
            }
        })
    }
}

/// Rounds values within 1e-15 of zero to exactly zero, so that cos(π/2)
/// does not leave a 1e-17 lever arm on the "+" layout's cross axis.
fn clean(value: f64) -> f64 {
    if value.abs() < 1e-15 { 0.0 } else { value }
}

/// Physical parameters of the vehicle. Every field can be overridden in a
/// scenario's `[vehicle]` table; missing fields take the Table 1 (`s500`)
/// value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    /// Take-off mass m `[kg]` (Table 1: 1.6).
    pub mass_kg: f64,
    /// Rotor thrust coefficient b of eq. (6) `[N/rpm²]` (Table 1: 4.068e-7).
    pub thrust_coefficient: f64,
    /// Rotor drag-torque coefficient d of eq. (6) `[N·m/rpm²]`
    /// (Table 1: 8.43e-9; d/b = 0.0207 m, the paper's k).
    pub drag_coefficient: f64,
    /// Distance from the centre of mass to each rotor hub, l `[m]` (Table 1: 0.243).
    pub arm_length_m: f64,
    /// Principal moments of inertia `[Ixx, Iyy, Izz]` `[kg·m²]`
    /// (Table 1: 0.0213, 0.0221, 0.028).
    pub inertia_kgm2: [f64; 3],
    /// Moment of inertia of one rotor (motor bell and propeller), J_T of
    /// eq. (2) `[kg·m²]` (Table 1: 6.8e-5).
    pub rotor_inertia_kgm2: f64,
    /// Translational airframe drag `[k_x, k_y, k_z]` of eq. (1) `[N/(m/s)]`
    /// (paper: 5.5e-4, 5.5e-4, 6.3e-4).
    pub translational_drag_nspm: [f64; 3],
    /// Rotational airframe drag `[k_φ, k_θ, k_ψ]` of eq. (2), applied as
    /// -k·p|p| so that it opposes the motion `[N·m/(rad/s)²]`
    /// (paper: 5.5e-4, 5.5e-4, 6.35e-4).
    pub rotational_drag_nmsprad2: [f64; 3],
    /// Time constant 1/ω0 of the first-order rotor speed response of eq. (5)
    /// `[s]`. The paper gives no value; 0.03 s is the step-response time
    /// constant class of a 650 KV, 35 mm-stator motor (EMAX MT3506) spinning
    /// an 11-inch propeller on a 4S battery (thrust-stand data for this class
    /// range 25-50 ms).
    pub motor_time_constant_s: f64,
    /// Lowest rotor speed the motors accept `[rpm]`. 0 lets a motor stop;
    /// the flight code's mixer keeps its own idle above it.
    pub rotor_speed_min_rpm: f64,
    /// Highest rotor speed `[rpm]`: 4500 rpm gives a thrust-to-weight ratio of
    /// (4500/3106)² = 2.1, the usual figure for an S500 with 11-inch props,
    /// and makes a single-rotor loss above about 52 % saturate the faulty
    /// rotor at hover (it needs 3106/sqrt(1 - f) rpm), as section 5.2 says.
    pub rotor_speed_max_rpm: f64,
    /// Rotor arrangement; the paper's "+" by default.
    pub layout: RotorLayout,
    /// Gravitational acceleration g `[m/s²]`.
    pub gravity_mps2: f64,
    /// Largest speed at touchdown that the landing gear survives `[m/s]`.
    /// 1 m/s is the class of an S500's plastic skids.
    pub safe_touchdown_speed_mps: f64,
    /// Largest tilt at touchdown before a propeller strikes the ground `[deg]`.
    pub safe_touchdown_tilt_deg: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams::s500()
    }
}

impl VehicleParams {
    /// The S500 airframe of Table 1 with EMAX MT3506 650 KV motors and
    /// 11-inch propellers.
    pub fn s500() -> Self {
        VehicleParams {
            mass_kg: 1.6,
            thrust_coefficient: 4.068e-7,
            drag_coefficient: 8.43e-9,
            arm_length_m: 0.243,
            inertia_kgm2: [0.0213, 0.0221, 0.028],
            rotor_inertia_kgm2: 6.8e-5,
            translational_drag_nspm: [5.5e-4, 5.5e-4, 6.3e-4],
            rotational_drag_nmsprad2: [5.5e-4, 5.5e-4, 6.35e-4],
            motor_time_constant_s: 0.03,
            rotor_speed_min_rpm: 0.0,
            rotor_speed_max_rpm: 4500.0,
            layout: RotorLayout::Plus,
            gravity_mps2: STANDARD_GRAVITY_MPS2,
            safe_touchdown_speed_mps: 1.0,
            safe_touchdown_tilt_deg: 15.0,
        }
    }

    /// Weight m·g `[N]`.
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * self.gravity_mps2
    }

    /// Rotor speed at which four healthy rotors carry the weight,
    /// sqrt(m·g / 4b) `[rpm]` (3106 rpm for Table 1).
    pub fn hover_rotor_speed_rpm(&self) -> f64 {
        libm::sqrt(self.weight_n() / (4.0 * self.thrust_coefficient))
    }

    /// The rotor table of this vehicle's layout.
    pub fn rotors(&self) -> [RotorGeometry; 4] {
        self.layout.rotors(self.arm_length_m)
    }

    /// The actuation map of eq. (7) generalised to any rotor table: row 0 is
    /// u_z `[N]`, rows 1-3 the body torques u_φ, u_θ, u_ψ `[N·m]`, each per
    /// unit Ω_i² `[rpm²]`. For the "+" layout this is exactly eq. (7):
    /// u_φ = b·l·(Ω2² - Ω4²), u_θ = b·l·(Ω3² - Ω1²), u_ψ = d·(Ω1² + Ω3² - Ω2² - Ω4²).
    pub fn actuation_matrix(&self) -> [[f64; 4]; 4] {
        let rotors = self.rotors();
        let b = self.thrust_coefficient;
        let d = self.drag_coefficient;
        let mut m = [[0.0; 4]; 4];
        for (i, rotor) in rotors.iter().enumerate() {
            m[0][i] = b;
            // A thrust T at (x, y, 0) along +z gives the torque r × F = (y·T, -x·T, 0).
            m[1][i] = b * rotor.y_m;
            m[2][i] = -b * rotor.x_m;
            // The air drags the propeller against its spin; the reaction on
            // the body is the opposite, hence -spin.
            m[3][i] = -rotor.spin * d;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hover_speed_matches_table_1() {
        // docs/paper.md, figures checked by tests: sqrt(W / 4b) = 3106 rpm with Table 1.
        let rpm = VehicleParams::s500().hover_rotor_speed_rpm();
        assert!((rpm - 3105.8).abs() < 0.1, "{rpm}");
    }

    #[test]
    fn hover_torque_and_drag_ratio_match_eq_6() {
        // With Table 1: d·Ω² = 0.0813 N·m at hover, and k = d/b = 0.0207 m as eq. (6) states.
        let v = VehicleParams::s500();
        let hover = v.hover_rotor_speed_rpm();
        assert!((v.drag_coefficient * hover * hover - 0.0813).abs() < 5e-5);
        assert!((v.drag_coefficient / v.thrust_coefficient - 0.0207).abs() < 5e-5);
        assert!((v.thrust_coefficient * hover * hover - 3.924).abs() < 1e-3, "W/4 = 3.924 N");
    }

    #[test]
    fn maximum_speed_saturates_the_faulty_rotor_just_above_fifty_percent() {
        // Section 5.2: above 50 % loss the faulty rotor saturates. At hover it
        // needs 3106/sqrt(1 - f) rpm: 4010 at 40 %, 4392 at 50 %, 4910 at 60 %.
        let v = VehicleParams::s500();
        let needed = |loss: f64| v.hover_rotor_speed_rpm() / (1.0 - loss).sqrt();
        assert!((needed(0.4) - 4010.0).abs() < 1.0 && (needed(0.5) - 4392.0).abs() < 1.0);
        assert!(needed(0.5) < v.rotor_speed_max_rpm, "50 % must still be flyable");
        assert!(needed(0.55) > v.rotor_speed_max_rpm, "55 % must saturate");
        let thrust_to_weight = 4.0 * v.thrust_coefficient * v.rotor_speed_max_rpm.powi(2) / v.weight_n();
        assert!((thrust_to_weight - 2.1).abs() < 0.05, "{thrust_to_weight}");
    }

    #[test]
    fn plus_layout_is_eq_7() {
        let v = VehicleParams::s500();
        let (b, d, l) = (v.thrust_coefficient, v.drag_coefficient, v.arm_length_m);
        let expected = [[b, b, b, b], [0.0, b * l, 0.0, -b * l], [-b * l, 0.0, b * l, 0.0], [d, -d, d, -d]];
        let m = v.actuation_matrix();
        for row in 0..4 {
            for col in 0..4 {
                assert!((m[row][col] - expected[row][col]).abs() <= 1e-22, "row {row} col {col}");
            }
        }
    }

    #[test]
    fn x_layout_has_diagonal_pairs_spinning_alike() {
        let rotors = RotorLayout::X.rotors(1.0);
        let h = core::f64::consts::FRAC_1_SQRT_2;
        assert!((rotors[0].x_m - h).abs() < 1e-12 && (rotors[0].y_m - h).abs() < 1e-12);
        assert!((rotors[2].x_m + h).abs() < 1e-12 && (rotors[2].y_m + h).abs() < 1e-12);
        assert_eq!(rotors[0].spin, rotors[2].spin);
        assert_eq!(rotors[1].spin, rotors[3].spin);
        assert_ne!(rotors[0].spin, rotors[1].spin);
    }
}
