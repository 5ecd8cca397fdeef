//! The plant's f64 vector and quaternion (nalgebra's storage), its attitude
//! operations and Euler angles, with every transcendental function taken from `libm` so results
//! are bit-identical on every target (native, wasm32, Cortex-M).

pub use quadftc_flight::math::AllFinite;

/// A 3-vector of f64: nalgebra's, the twin of the flight code's f32
/// `Vec3`. Its frame and unit are given by the name of the field or
/// variable that holds it (`velocity_world_mps`, `angular_velocity_body_radps`).
pub type Vec3 = nalgebra::Vector3<f64>;

/// ZYX Euler angles `[rad]` as the paper uses them: the body frame is
/// reached from the world frame by yaw ψ about z, then pitch θ about the new
/// y, then roll φ about the new x (eqs. 1 and 4).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EulerAngles {
    /// Roll φ `[rad]`.
    pub roll_rad: f64,
    /// Pitch θ `[rad]`.
    pub pitch_rad: f64,
    /// Yaw ψ `[rad]`.
    pub yaw_rad: f64,
}

impl EulerAngles {
    /// Builds the angles from a scenario's `[roll, pitch, yaw]` array.
    pub const fn from_array(a: [f64; 3]) -> Self {
        EulerAngles { roll_rad: a[0], pitch_rad: a[1], yaw_rad: a[2] }
    }

    /// The `[roll, pitch, yaw]` array `[rad]`.
    pub const fn to_array(self) -> [f64; 3] {
        [self.roll_rad, self.pitch_rad, self.yaw_rad]
    }

    /// Euler-angle rates `[rad/s]` from body rates `[rad/s]`, eq. (4).
    ///
    /// The plant integrates a quaternion instead (eq. 4 is singular at
    /// θ = ±90°, and the flight code's invariant "never NaN" must hold for a
    /// tumbling vehicle too); this form is kept for the attitude loop and to
    /// check that the two agree.
    pub fn rates_from_body_rates(self, angular_velocity_body_radps: Vec3) -> EulerAngles {
        let (p, q, r) = (angular_velocity_body_radps.x, angular_velocity_body_radps.y, angular_velocity_body_radps.z);
        let (sin_roll, cos_roll) = (libm::sin(self.roll_rad), libm::cos(self.roll_rad));
        let (tan_pitch, cos_pitch) = (libm::tan(self.pitch_rad), libm::cos(self.pitch_rad));
        EulerAngles {
            roll_rad: p + q * sin_roll * tan_pitch + r * cos_roll * tan_pitch,
            pitch_rad: q * cos_roll - r * sin_roll,
            yaw_rad: (q * sin_roll + r * cos_roll) / cos_pitch,
        }
    }
}

/// A unit quaternion `w + i·i + j·j + k·k` rotating body-frame vectors into
/// the world frame: nalgebra's storage (`w`, `i`, `j`, `k`; `identity()`,
/// `conjugate()`, `+`, `* f64`, and [`AllFinite`]). The rotation arithmetic is [`Attitude`]'s,
/// not nalgebra's: ARCHITECTURE.md ("Our own math and nalgebra") gives the
/// bits nalgebra's rotation would change.
pub type Quaternion = nalgebra::Quaternion<f64>;

/// The plant's attitude operations on [`Quaternion`], each with the
/// floating-point operations in the order the goldens were recorded with.
pub trait Attitude: Sized {
    /// The attitude with the given ZYX Euler angles.
    fn from_euler(angles: EulerAngles) -> Self;
    /// ZYX Euler angles of this attitude; pitch is clamped to ±90° where
    /// rounding would push the arcsine argument past ±1.
    fn to_euler(self) -> EulerAngles;
    /// Rotates a body-frame vector into the world frame (R·v).
    fn rotate_body_to_world(self, v: Vec3) -> Vec3;
    /// Rotates a world-frame vector into the body frame (Rᵀ·v).
    fn rotate_world_to_body(self, v: Vec3) -> Vec3;
    /// The body z axis expressed in the world frame: the third column of R,
    /// which multiplies u_z/m in eq. (1).
    fn body_z_in_world(self) -> Vec3;
    /// Angle `[rad]` between the body z axis and the world vertical.
    fn tilt_rad(self) -> f64;
    /// Time derivative `q̇ = ½ q ⊗ (0, ω)` for a body angular velocity
    /// `[rad/s]`: the quaternion form of eq. (4).
    fn derivative(self, angular_velocity_body_radps: Vec3) -> Self;
    /// This quaternion scaled to unit length (the sum of squares in w, i, j,
    /// k order, which nalgebra's `normalize` does not keep).
    fn normalized(self) -> Self;
}

impl Attitude for Quaternion {
    fn from_euler(angles: EulerAngles) -> Self {
        let (sr, cr) = half_angle_sin_cos(angles.roll_rad);
        let (sp, cp) = half_angle_sin_cos(angles.pitch_rad);
        let (sy, cy) = half_angle_sin_cos(angles.yaw_rad);
        Quaternion::new(
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        )
    }

    fn to_euler(self) -> EulerAngles {
        let (w, x, y, z) = (self.w, self.i, self.j, self.k);
        let sin_pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0);
        EulerAngles {
            roll_rad: libm::atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
            pitch_rad: libm::asin(sin_pitch),
            yaw_rad: libm::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)),
        }
    }

    fn rotate_body_to_world(self, v: Vec3) -> Vec3 {
        let u = self.imag();
        let t = u.cross(&v) * 2.0;
        v + t * self.w + u.cross(&t)
    }

    fn rotate_world_to_body(self, v: Vec3) -> Vec3 {
        self.conjugate().rotate_body_to_world(v)
    }

    fn body_z_in_world(self) -> Vec3 {
        let (w, x, y, z) = (self.w, self.i, self.j, self.k);
        Vec3::new(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))
    }

    fn tilt_rad(self) -> f64 {
        libm::acos(self.body_z_in_world().z.clamp(-1.0, 1.0))
    }

    fn derivative(self, angular_velocity_body_radps: Vec3) -> Self {
        let (p, q, r) = (angular_velocity_body_radps.x, angular_velocity_body_radps.y, angular_velocity_body_radps.z);
        Quaternion::new(
            0.5 * (-self.i * p - self.j * q - self.k * r),
            0.5 * (self.w * p + self.j * r - self.k * q),
            0.5 * (self.w * q + self.k * p - self.i * r),
            0.5 * (self.w * r + self.i * q - self.j * p),
        )
    }

    fn normalized(self) -> Self {
        let n = libm::sqrt(self.w * self.w + self.i * self.i + self.j * self.j + self.k * self.k);
        Quaternion::new(self.w / n, self.i / n, self.j / n, self.k / n)
    }
}

fn half_angle_sin_cos(angle_rad: f64) -> (f64, f64) {
    (libm::sin(0.5 * angle_rad), libm::cos(0.5 * angle_rad))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn euler_round_trip() {
        for angles in [[0.1, -0.2, 0.3], [-1.0, 0.5, 3.0], [0.0, 1.2, -2.5]] {
            let e = EulerAngles::from_array(angles);
            let back = Quaternion::from_euler(e).to_euler().to_array();
            for (a, b) in angles.iter().zip(back) {
                assert!(close(*a, b, 1e-12), "{angles:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn body_z_is_the_third_column_of_eq_1() {
        // Eq. (1): the thrust direction in the world frame is
        // (sψ sφ + cψ sθ cφ, -cψ sφ + sψ sθ cφ, cθ cφ).
        let (phi, theta, psi) = (0.3_f64, -0.4_f64, 1.1_f64);
        let q = Quaternion::from_euler(EulerAngles { roll_rad: phi, pitch_rad: theta, yaw_rad: psi });
        let z = q.body_z_in_world();
        let expected = Vec3::new(
            psi.sin() * phi.sin() + psi.cos() * theta.sin() * phi.cos(),
            -psi.cos() * phi.sin() + psi.sin() * theta.sin() * phi.cos(),
            theta.cos() * phi.cos(),
        );
        assert!((z - expected).norm() < 1e-12);
        assert!((q.rotate_body_to_world(Vec3::new(0.0, 0.0, 1.0)) - expected).norm() < 1e-12);
    }

    #[test]
    fn quaternion_kinematics_agree_with_eq_4() {
        // Move the attitude a tiny step with q̇ and compare the Euler change
        // with the Euler rates of eq. (4).
        let e = EulerAngles { roll_rad: 0.2, pitch_rad: -0.3, yaw_rad: 0.7 };
        let omega = Vec3::new(0.5, -0.8, 1.3);
        let h = 1e-7;
        let q = Quaternion::from_euler(e);
        let moved = (q + q.derivative(omega) * h).normalized().to_euler();
        let rates = e.rates_from_body_rates(omega);
        assert!(close((moved.roll_rad - e.roll_rad) / h, rates.roll_rad, 1e-5));
        assert!(close((moved.pitch_rad - e.pitch_rad) / h, rates.pitch_rad, 1e-5));
        assert!(close((moved.yaw_rad - e.yaw_rad) / h, rates.yaw_rad, 1e-5));
    }

    #[test]
    fn world_to_body_inverts_body_to_world() {
        let q = Quaternion::from_euler(EulerAngles { roll_rad: 0.4, pitch_rad: 0.1, yaw_rad: -2.0 });
        let v = Vec3::new(1.0, -2.0, 3.0);
        assert!((q.rotate_world_to_body(q.rotate_body_to_world(v)) - v).norm() < 1e-12);
    }
}
