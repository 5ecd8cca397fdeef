//! The plant's f64 vector (nalgebra's) and its own quaternion and Euler
//! types, with every transcendental function taken from `libm` so results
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

/// A unit quaternion `w + xi + yj + zk` rotating body-frame vectors into the
/// world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    /// Scalar part.
    pub w: f64,
    /// i component.
    pub x: f64,
    /// j component.
    pub y: f64,
    /// k component.
    pub z: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion::IDENTITY
    }
}

impl Quaternion {
    /// No rotation: body axes aligned with world axes.
    pub const IDENTITY: Quaternion = Quaternion { w: 1.0, x: 0.0, y: 0.0, z: 0.0 };

    /// The attitude with the given ZYX Euler angles.
    pub fn from_euler(angles: EulerAngles) -> Self {
        let (sr, cr) = half_angle_sin_cos(angles.roll_rad);
        let (sp, cp) = half_angle_sin_cos(angles.pitch_rad);
        let (sy, cy) = half_angle_sin_cos(angles.yaw_rad);
        Quaternion {
            w: cr * cp * cy + sr * sp * sy,
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
        }
    }

    /// ZYX Euler angles of this attitude; pitch is clamped to ±90° where
    /// rounding would push the arcsine argument past ±1.
    pub fn to_euler(self) -> EulerAngles {
        let Quaternion { w, x, y, z } = self;
        let sin_pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0);
        EulerAngles {
            roll_rad: libm::atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
            pitch_rad: libm::asin(sin_pitch),
            yaw_rad: libm::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)),
        }
    }

    /// Rotates a body-frame vector into the world frame (R·v).
    pub fn rotate_body_to_world(self, v: Vec3) -> Vec3 {
        let u = Vec3::new(self.x, self.y, self.z);
        let t = u.cross(&v) * 2.0;
        v + t * self.w + u.cross(&t)
    }

    /// Rotates a world-frame vector into the body frame (Rᵀ·v).
    pub fn rotate_world_to_body(self, v: Vec3) -> Vec3 {
        self.conjugate().rotate_body_to_world(v)
    }

    /// The body z axis expressed in the world frame: the third column of R,
    /// which multiplies u_z/m in eq. (1).
    pub fn body_z_in_world(self) -> Vec3 {
        let Quaternion { w, x, y, z } = self;
        Vec3::new(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))
    }

    /// Angle `[rad]` between the body z axis and the world vertical.
    pub fn tilt_rad(self) -> f64 {
        libm::acos(self.body_z_in_world().z.clamp(-1.0, 1.0))
    }

    /// The inverse rotation.
    pub fn conjugate(self) -> Quaternion {
        Quaternion { w: self.w, x: -self.x, y: -self.y, z: -self.z }
    }

    /// Time derivative `q̇ = ½ q ⊗ (0, ω)` for a body angular velocity
    /// `[rad/s]`: the quaternion form of eq. (4).
    pub fn derivative(self, angular_velocity_body_radps: Vec3) -> Quaternion {
        let (p, q, r) = (angular_velocity_body_radps.x, angular_velocity_body_radps.y, angular_velocity_body_radps.z);
        Quaternion {
            w: 0.5 * (-self.x * p - self.y * q - self.z * r),
            x: 0.5 * (self.w * p + self.y * r - self.z * q),
            y: 0.5 * (self.w * q + self.z * p - self.x * r),
            z: 0.5 * (self.w * r + self.x * q - self.y * p),
        }
    }

    /// `self + d·h`, the update step of the integrator (not normalised).
    pub fn add_scaled(self, d: Quaternion, h: f64) -> Quaternion {
        Quaternion { w: self.w + d.w * h, x: self.x + d.x * h, y: self.y + d.y * h, z: self.z + d.z * h }
    }

    /// This quaternion scaled to unit length.
    pub fn normalized(self) -> Quaternion {
        let n = libm::sqrt(self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z);
        Quaternion { w: self.w / n, x: self.x / n, y: self.y / n, z: self.z / n }
    }

    /// True when every component is finite.
    pub fn is_finite(self) -> bool {
        self.w.is_finite() && self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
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
        let moved = q.add_scaled(q.derivative(omega), h).normalized().to_euler();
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
