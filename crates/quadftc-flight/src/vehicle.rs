//! What the flight code knows of its airframe: mass, inertia, rotor
//! coefficients and positions, motor limits and lag, in f32. The simulator
//! builds it from the scenario's vehicle; the firmware from its board file.
//! The actuation matrix of eq. (7) and its inverse, the mixer of eq. (8),
//! are computed here once from the rotor table.

use crate::math::{Vec3, invert4};

/// One rotor as the flight code sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotor {
    /// Hub position along body x `[m]`.
    pub x_m: f32,
    /// Hub position along body y `[m]`.
    pub y_m: f32,
    /// Spin direction about body +z: +1 counter-clockwise seen from above
    /// (reaction torque −z), −1 clockwise.
    pub spin: f32,
}

/// The airframe description the flight code is configured with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleModel {
    /// Take-off mass `[kg]`.
    pub mass_kg: f32,
    /// Gravitational acceleration `[m/s²]`.
    pub gravity_mps2: f32,
    /// Principal moments of inertia `[Ixx, Iyy, Izz]` `[kg·m²]`.
    pub inertia_kgm2: Vec3,
    /// Thrust coefficient b: T = b·Ω² `[N/rpm²]`.
    pub thrust_coefficient: f32,
    /// Drag-torque coefficient d: Q = d·Ω² `[N·m/rpm²]`.
    pub drag_coefficient: f32,
    /// Rotor table, in the paper's numbering.
    pub rotors: [Rotor; 4],
    /// Slowest commandable rotor speed `[rpm]`.
    pub rotor_speed_min_rpm: f32,
    /// Fastest rotor speed `[rpm]`.
    pub rotor_speed_max_rpm: f32,
    /// First-order motor time constant of eq. (5) `[s]`.
    pub motor_time_constant_s: f32,
    /// Moment of inertia of one rotor, J_T of eq. (2) `[kg·m²]`: its
    /// gyroscopic torque enters the relaxed-hover balance.
    pub rotor_inertia_kgm2: f32,
    /// Rotational airframe drag `[k_φ, k_θ, k_ψ]` of eq. (2), a torque
    /// −k·ω|ω| per axis `[N·m/(rad/s)²]`: k_ψ sets the spin rate of a
    /// relaxed hover.
    pub rotational_drag_nmsprad2: Vec3,
}

/// Eq. (7) and its inverse for a rotor table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actuation {
    /// Rows `[u_z, u_φ, u_θ, u_ψ]` per column Ω_i² `[N or N·m per rpm²]`.
    pub matrix: [[f32; 4]; 4],
    /// The mixer of eq. (8): Ω_i² per `[u_z, u_φ, u_θ, u_ψ]`.
    pub inverse: [[f32; 4]; 4],
}

impl VehicleModel {
    /// Weight `[N]`.
    pub fn weight_n(&self) -> f32 {
        self.mass_kg * self.gravity_mps2
    }

    /// Thrust of one rotor at hover, W/4 `[N]`.
    pub fn hover_thrust_per_rotor_n(&self) -> f32 {
        self.weight_n() / 4.0
    }

    /// Rotor speed at hover, sqrt(W/(4b)) `[rpm]`.
    pub fn hover_rotor_speed_rpm(&self) -> f32 {
        libm::sqrtf(self.hover_thrust_per_rotor_n() / self.thrust_coefficient)
    }

    /// Body torque `[N·m]` per newton of thrust on rotor `i`: (y, −x, −spin·d/b).
    pub fn torque_per_thrust_m(&self, i: usize) -> Vec3 {
        let rotor = self.rotors[i];
        Vec3::new(rotor.y_m, -rotor.x_m, -rotor.spin * self.drag_coefficient / self.thrust_coefficient)
    }

    /// The actuation matrix of eq. (7) and the mixer of eq. (8), or `None`
    /// when the rotor table cannot produce all four inputs independently.
    pub fn actuation(&self) -> Option<Actuation> {
        let b = self.thrust_coefficient;
        let mut matrix = [[0.0f32; 4]; 4];
        for i in 0..4 {
            let torque = self.torque_per_thrust_m(i);
            matrix[0][i] = b;
            matrix[1][i] = b * torque.x;
            matrix[2][i] = b * torque.y;
            matrix[3][i] = b * torque.z;
        }
        let inverse = invert4(matrix)?;
        Some(Actuation { matrix, inverse })
    }

    /// True when every figure is finite and physical: the flight code
    /// refuses to start on anything else rather than divide by zero later.
    pub fn is_valid(&self) -> bool {
        let positive = [
            self.mass_kg,
            self.gravity_mps2,
            self.inertia_kgm2.x,
            self.inertia_kgm2.y,
            self.inertia_kgm2.z,
            self.thrust_coefficient,
            self.drag_coefficient,
            self.rotor_speed_max_rpm,
            self.motor_time_constant_s,
        ];
        let non_negative = [
            self.rotor_inertia_kgm2,
            self.rotational_drag_nmsprad2.x,
            self.rotational_drag_nmsprad2.y,
            self.rotational_drag_nmsprad2.z,
        ];
        positive.iter().all(|v| v.is_finite() && *v > 0.0)
            && non_negative.iter().all(|v| v.is_finite() && *v >= 0.0)
            && self.rotor_speed_min_rpm >= 0.0
            && self.rotor_speed_min_rpm < self.rotor_speed_max_rpm
            && self.rotors.iter().all(|r| r.x_m.is_finite() && r.y_m.is_finite() && (r.spin == 1.0 || r.spin == -1.0))
            && self.actuation().is_some()
    }
}

/// The paper's S500 of Table 1 in the "+" layout, for tests and examples.
pub const S500: VehicleModel = VehicleModel {
    mass_kg: 1.6,
    gravity_mps2: 9.81,
    inertia_kgm2: Vec3::new(0.0213, 0.0221, 0.028),
    thrust_coefficient: 4.068e-7,
    drag_coefficient: 8.43e-9,
    rotors: [
        Rotor { x_m: 0.243, y_m: 0.0, spin: -1.0 },
        Rotor { x_m: 0.0, y_m: 0.243, spin: 1.0 },
        Rotor { x_m: -0.243, y_m: 0.0, spin: -1.0 },
        Rotor { x_m: 0.0, y_m: -0.243, spin: 1.0 },
    ],
    rotor_speed_min_rpm: 0.0,
    rotor_speed_max_rpm: 4500.0,
    motor_time_constant_s: 0.03,
    rotor_inertia_kgm2: 6.8e-5,
    rotational_drag_nmsprad2: Vec3::new(5.5e-4, 5.5e-4, 6.35e-4),
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_s500_actuation_matrix_is_eq7_and_its_inverse_eq8() {
        let a = S500.actuation().expect("invertible");
        let (b, l, d) = (4.068e-7f32, 0.243f32, 8.43e-9f32);
        let eq7 = [[b, b, b, b], [0.0, b * l, 0.0, -b * l], [-b * l, 0.0, b * l, 0.0], [d, -d, d, -d]];
        let eq8 = [
            [1.0 / (4.0 * b), 0.0, -1.0 / (2.0 * l * b), 1.0 / (4.0 * d)],
            [1.0 / (4.0 * b), 1.0 / (2.0 * l * b), 0.0, -1.0 / (4.0 * d)],
            [1.0 / (4.0 * b), 0.0, 1.0 / (2.0 * l * b), 1.0 / (4.0 * d)],
            [1.0 / (4.0 * b), -1.0 / (2.0 * l * b), 0.0, -1.0 / (4.0 * d)],
        ];
        for i in 0..4 {
            for j in 0..4 {
                assert!((a.matrix[i][j] - eq7[i][j]).abs() <= 1e-6 * eq7[i][j].abs().max(1e-12), "eq7[{i}][{j}]");
                // f32 elimination leaves the zeros of eq. (8) at a few parts in a
                // million of the row's largest entry, 1/(4d).
                let scale = 1.0 / (4.0 * d);
                assert!((a.inverse[i][j] - eq8[i][j]).abs() <= 1e-5 * scale, "eq8[{i}][{j}]: {}", a.inverse[i][j]);
            }
        }
        assert!((S500.hover_rotor_speed_rpm() - 3105.8).abs() < 0.1);
        assert!(S500.is_valid());
    }
}
