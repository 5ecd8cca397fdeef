//! The flight code's f32 vector, quaternion and Euler types, its matrices
//! (nalgebra's), and the f32 trigonometry they use. Every operation is plain
//! IEEE f32 arithmetic or `libm`, so a step gives the same bits natively, in
//! wasm32 and on a Cortex-M. Where nalgebra's own version of an operation
//! would round differently from the one kept here, the test
//! `nalgebra_rounds_as_ours_where_it_is_used` prints how often (ARCHITECTURE.md,
//! "Our own math and nalgebra").

/// A 3-vector of f32: nalgebra's. Its frame and unit are given by the name
/// of the field or variable that holds it (`velocity_world_mps`,
/// `angular_velocity_body_radps`). Its sums, products, `dot`, `cross` and
/// `norm` round as the flight code's own vector did, bit for bit (the test
/// `nalgebra_rounds_as_ours_where_it_is_used`).
pub type Vec3 = nalgebra::Vector3<f32>;

/// `is_finite` for a vector, which nalgebra's matrices lack (its scalars
/// have it): the flight code checks every estimate and command with it.
/// Both twins use it (the simulator's f64 vector and quaternion too).
pub trait AllFinite {
    /// True when every component is finite (not NaN, not infinite).
    fn is_finite(&self) -> bool;
}

impl<T: nalgebra::RealField + Copy> AllFinite for nalgebra::Vector3<T> {
    // Component by component: through `iter().all` each check cost the
    // Cortex-M4F's step dozens of instructions more.
    fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
}

/// The plant's f64 attitude is nalgebra's quaternion storage.
impl<T: nalgebra::RealField + Copy> AllFinite for nalgebra::Quaternion<T> {
    fn is_finite(&self) -> bool {
        self.w.is_finite() && self.i.is_finite() && self.j.is_finite() && self.k.is_finite()
    }
}

/// ZYX Euler angles (yaw about world z, then pitch about the new y, then
/// roll about the body x) `[rad]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EulerAngles {
    /// Roll φ `[rad]`.
    pub roll_rad: f32,
    /// Pitch θ `[rad]`.
    pub pitch_rad: f32,
    /// Yaw ψ `[rad]`.
    pub yaw_rad: f32,
}

impl EulerAngles {
    /// The `[roll, pitch, yaw]` array.
    pub const fn to_array(self) -> [f32; 3] {
        [self.roll_rad, self.pitch_rad, self.yaw_rad]
    }

    /// Euler angle rates from body rates, eq. (4) `[rad/s]`. Singular at
    /// ±90° pitch, which the position loop's tilt limit keeps far away.
    pub fn rates_from_body_rates(self, body_rates_radps: Vec3) -> Vec3 {
        self.trig().rates_from_body_rates(body_rates_radps)
    }

    /// Body rates from Euler angle rates, the inverse of eq. (4) `[rad/s]`.
    pub fn body_rates_from_rates(self, euler_rates_radps: Vec3) -> Vec3 {
        self.trig().body_rates_from_rates(euler_rates_radps)
    }

    /// The sines and cosines eq. (4) needs, for several conversions at one
    /// attitude (the attitude loop makes three a step: each [`sin_cos`]
    /// saved is about 80 instructions on x86 and more on the M4F).
    pub fn trig(self) -> EulerTrig {
        let (sin_roll, cos_roll) = sin_cos(self.roll_rad);
        let (sin_pitch, cos_pitch) = sin_cos(self.pitch_rad);
        EulerTrig { sin_roll, cos_roll, sin_pitch, cos_pitch }
    }
}

/// Sines and cosines of an attitude's roll and pitch, eq. (4)'s map between
/// body rates and Euler rates. [`sin_cos`] is a pure function, so computing
/// them once gives the bits of computing them at each use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EulerTrig {
    sin_roll: f32,
    cos_roll: f32,
    sin_pitch: f32,
    cos_pitch: f32,
}

impl EulerTrig {
    /// Euler angle rates from body rates, eq. (4) `[rad/s]`; tan θ is
    /// sin θ / cos θ, as [`tan`] computes it.
    pub fn rates_from_body_rates(self, body_rates_radps: Vec3) -> Vec3 {
        let EulerTrig { sin_roll, cos_roll, sin_pitch, cos_pitch } = self;
        let tan_pitch = sin_pitch / cos_pitch;
        let (p, q, r) = (body_rates_radps.x, body_rates_radps.y, body_rates_radps.z);
        Vec3::new(
            p + (q * sin_roll + r * cos_roll) * tan_pitch,
            q * cos_roll - r * sin_roll,
            (q * sin_roll + r * cos_roll) / cos_pitch,
        )
    }

    /// Body rates from Euler angle rates, the inverse of eq. (4) `[rad/s]`.
    pub fn body_rates_from_rates(self, euler_rates_radps: Vec3) -> Vec3 {
        let EulerTrig { sin_roll, cos_roll, sin_pitch, cos_pitch } = self;
        let (roll_rate, pitch_rate, yaw_rate) = (euler_rates_radps.x, euler_rates_radps.y, euler_rates_radps.z);
        Vec3::new(
            roll_rate - sin_pitch * yaw_rate,
            cos_roll * pitch_rate + sin_roll * cos_pitch * yaw_rate,
            -sin_roll * pitch_rate + cos_roll * cos_pitch * yaw_rate,
        )
    }
}

/// Wraps an angle to `[-π, π)` `[rad]`, so that a heading error across the
/// ±180° seam is the short way round.
pub fn wrap_angle_rad(angle_rad: f32) -> f32 {
    use core::f32::consts::{PI, TAU};
    let wrapped = angle_rad - TAU * libm::floorf((angle_rad + PI) / TAU);
    // Rounding can land exactly on +π; keep the half-open interval.
    if wrapped >= PI { wrapped - TAU } else { wrapped }
}

/// Largest |angle| `[rad]` that [`sin_cos`] reduces itself; beyond it (never
/// reached by an attitude or heading) it hands over to `libm`.
const SIN_COS_REDUCTION_LIMIT_RAD: f32 = 8192.0;

/// `(sin x, cos x)` in f32 arithmetic only, within 1.5 ulp of the true values.
///
/// `libm`'s `sincosf` is correctly rounded because it works in f64 inside; a
/// Cortex-M4F has no f64 hardware, so each call there costs hundreds of
/// soft-float instructions (measured under QEMU: the M4F's flight step took
/// twice the M7's). This is the Cephes `sinf`/`cosf` scheme instead: a
/// Cody-Waite reduction by π/2 split in three parts (each product exact for
/// |x| < 8192) and minimax polynomials on [-π/4, π/4]. It is still plain IEEE
/// f32 arithmetic, so the bits are the same on every target.
pub fn sin_cos(x: f32) -> (f32, f32) {
    if !(libm::fabsf(x) <= SIN_COS_REDUCTION_LIMIT_RAD) {
        // Huge or NaN: the slow exact path (NaN stays NaN).
        return libm::sincosf(x);
    }
    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    // π/2 = PIO2_1 + PIO2_2 + PIO2_3, the first two with few significant bits.
    const PIO2_1: f32 = 1.570_312_5;
    const PIO2_2: f32 = 4.837_513e-4;
    const PIO2_3: f32 = 7.549_79e-8;
    let quadrant = libm::roundf(x * FRAC_2_PI);
    let r = ((x - quadrant * PIO2_1) - quadrant * PIO2_2) - quadrant * PIO2_3;
    let z = r * r;
    let sin_r = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
    let cos_r = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    match (quadrant as i32) & 3 {
        0 => (sin_r, cos_r),
        1 => (cos_r, -sin_r),
        2 => (-sin_r, -cos_r),
        _ => (-cos_r, sin_r),
    }
}

/// `tan x` from [`sin_cos`], within 3 ulp.
pub fn tan(x: f32) -> f32 {
    let (sin_x, cos_x) = sin_cos(x);
    sin_x / cos_x
}

/// `asin x` for x in [-1, 1] `[rad]`, through `atan2f` (f32 inside) rather
/// than `libm`'s `asinf` (f64 inside); see [`sin_cos`] for why.
pub fn asin(x: f32) -> f32 {
    libm::atan2f(x, libm::sqrtf((1.0 - x) * (1.0 + x)))
}

/// `√(x² + y²)` in f32. The flight code's arguments (accelerations,
/// magnetic fields) are far from f32's overflow, so the scaling that
/// `hypotf` does in f64 buys nothing here.
pub fn hypot(x: f32, y: f32) -> f32 {
    libm::sqrtf(x * x + y * y)
}

/// A unit quaternion rotating body-frame vectors into the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    /// Scalar part.
    pub w: f32,
    /// Vector part, x.
    pub x: f32,
    /// Vector part, y.
    pub y: f32,
    /// Vector part, z.
    pub z: f32,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion::IDENTITY
    }
}

impl Quaternion {
    /// No rotation: body axes along the world axes.
    pub const IDENTITY: Quaternion = Quaternion { w: 1.0, x: 0.0, y: 0.0, z: 0.0 };

    /// The attitude with these ZYX Euler angles.
    pub fn from_euler(euler: EulerAngles) -> Self {
        let (sr, cr) = sin_cos(euler.roll_rad * 0.5);
        let (sp, cp) = sin_cos(euler.pitch_rad * 0.5);
        let (sy, cy) = sin_cos(euler.yaw_rad * 0.5);
        Quaternion {
            w: cr * cp * cy + sr * sp * sy,
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
        }
    }

    /// The ZYX Euler angles of this attitude; pitch is clamped to ±90° so
    /// rounding never produces NaN.
    pub fn to_euler(self) -> EulerAngles {
        let Quaternion { w, x, y, z } = self;
        let sin_pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0);
        EulerAngles {
            roll_rad: libm::atan2f(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
            pitch_rad: asin(sin_pitch),
            yaw_rad: libm::atan2f(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)),
        }
    }

    /// Hamilton product `self ⊗ other`: rotate by `other`, then by `self`.
    pub fn multiply(self, o: Quaternion) -> Quaternion {
        Quaternion {
            w: self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            x: self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            y: self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            z: self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        }
    }

    /// The rotation by the rotation vector `angle_axis_rad` (axis times
    /// angle), the exponential map used by the attitude filter.
    pub fn from_rotation_vector(angle_axis_rad: Vec3) -> Quaternion {
        let angle = angle_axis_rad.norm();
        if angle < 1e-6 {
            // Second-order series: exact to f32 precision at such small angles.
            return Quaternion {
                w: 1.0,
                x: 0.5 * angle_axis_rad.x,
                y: 0.5 * angle_axis_rad.y,
                z: 0.5 * angle_axis_rad.z,
            }
            .normalized();
        }
        let (s, c) = sin_cos(0.5 * angle);
        let k = s / angle;
        Quaternion { w: c, x: angle_axis_rad.x * k, y: angle_axis_rad.y * k, z: angle_axis_rad.z * k }
    }

    /// This quaternion scaled to unit length (identity if it has none).
    pub fn normalized(self) -> Quaternion {
        let n = libm::sqrtf(self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z);
        if !(n > 0.0) || !n.is_finite() {
            return Quaternion::IDENTITY;
        }
        Quaternion { w: self.w / n, x: self.x / n, y: self.y / n, z: self.z / n }
    }

    /// A body-frame vector expressed in the world frame.
    pub fn rotate_body_to_world(self, v: Vec3) -> Vec3 {
        let u = Vec3::new(self.x, self.y, self.z);
        let t = u.cross(&v) * 2.0;
        v + t * self.w + u.cross(&t)
    }

    /// A world-frame vector expressed in the body frame.
    pub fn rotate_world_to_body(self, v: Vec3) -> Vec3 {
        let u = Vec3::new(-self.x, -self.y, -self.z);
        let t = u.cross(&v) * 2.0;
        v + t * self.w + u.cross(&t)
    }

    /// True when every component is finite.
    pub fn is_finite(self) -> bool {
        self.w.is_finite() && self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }

    /// The rotation matrix of this attitude (body to world), written as
    /// 1 − 2(y² + z²) and so on rather than through nalgebra's
    /// `UnitQuaternion::to_rotation_matrix` (w² + x² − y² − z²), whose
    /// entries round differently for most attitudes.
    pub fn rotation_matrix(self) -> Mat3 {
        let Quaternion { w, x, y, z } = self;
        Mat3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        )
    }
}

/// A 3×3 matrix of f32: nalgebra's (column-major; `m[(row, column)]`).
/// Its products with a vector sum each row in the order written out by
/// hand before, so they give the same bits.
pub type Mat3 = nalgebra::Matrix3<f32>;

/// Inverts a 4×4 matrix by Gauss-Jordan elimination with partial pivoting;
/// `None` when it is singular. Used once, at construction, for the mixer.
pub fn invert4(matrix: [[f32; 4]; 4]) -> Option<[[f32; 4]; 4]> {
    let mut a = matrix;
    let mut inverse = [[0.0f32; 4]; 4];
    for (i, row) in inverse.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for col in 0..4 {
        let pivot = (col..4).max_by(|&i, &j| libm::fabsf(a[i][col]).total_cmp(&libm::fabsf(a[j][col])))?;
        if !(libm::fabsf(a[pivot][col]) > 1e-30) {
            return None;
        }
        a.swap(col, pivot);
        inverse.swap(col, pivot);
        let scale = 1.0 / a[col][col];
        for k in 0..4 {
            a[col][k] *= scale;
            inverse[col][k] *= scale;
        }
        for row in 0..4 {
            if row != col {
                let factor = a[row][col];
                for k in 0..4 {
                    a[row][k] -= factor * a[col][k];
                    inverse[row][k] -= factor * inverse[col][k];
                }
            }
        }
    }
    Some(inverse)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip_and_rate_maps_invert() {
        let euler = EulerAngles { roll_rad: 0.3, pitch_rad: -0.2, yaw_rad: 2.5 };
        let back = Quaternion::from_euler(euler).to_euler();
        assert!((back.roll_rad - 0.3).abs() < 1e-6 && (back.pitch_rad + 0.2).abs() < 1e-6);
        assert!((back.yaw_rad - 2.5).abs() < 1e-6);
        let rates = Vec3::new(0.4, -0.7, 1.1);
        let again = euler.rates_from_body_rates(euler.body_rates_from_rates(rates));
        assert!((again - rates).norm() < 1e-5, "{again:?}");
    }

    #[test]
    fn wrapping_takes_the_short_way() {
        for (angle, wrapped) in
            [(3.5f32, 3.5 - core::f32::consts::TAU), (-3.5, -3.5 + core::f32::consts::TAU), (0.5, 0.5)]
        {
            assert!((wrap_angle_rad(angle) - wrapped).abs() < 1e-6, "{angle}");
        }
    }

    /// Error of an f32 result in units in the last place of the true value
    /// (whose magnitude is floored at 0.01, so values near a zero are judged
    /// by their absolute error).
    fn ulp_error(result: f32, exact: f64) -> f64 {
        let magnitude = (exact as f32).abs().max(0.01);
        let ulp = f64::from(f32::from_bits(magnitude.to_bits() + 1) - magnitude);
        (f64::from(result) - exact).abs() / ulp
    }

    #[test]
    fn f32_trigonometry_is_within_a_few_ulp_of_the_true_values() {
        let mut worst = [0.0f64; 4];
        for i in -40_000..=40_000 {
            // Every hundredth of a radian out to ±400 rad, some with an odd offset.
            let x = i as f32 * 0.01 + if i % 7 == 0 { 3.3e-4 } else { 0.0 };
            let (s, c) = sin_cos(x);
            let x_f64 = f64::from(x);
            worst[0] = worst[0].max(ulp_error(s, libm::sin(x_f64)));
            worst[1] = worst[1].max(ulp_error(c, libm::cos(x_f64)));
            if x_f64.abs() < 1.4 {
                worst[2] = worst[2].max(ulp_error(tan(x), libm::tan(x_f64)));
            }
        }
        for i in -1000..=1000 {
            let x = i as f32 / 1000.0;
            worst[3] = worst[3].max(ulp_error(asin(x), libm::asin(f64::from(x))));
        }
        // One rounding of each polynomial, and a division for tan.
        let bounds = [1.5, 1.5, 3.0, 1.5];
        assert!(worst.iter().zip(bounds).all(|(e, b)| *e <= b), "worst errors in ulp (sin, cos, tan, asin): {worst:?}");
        assert!(sin_cos(f32::NAN).0.is_nan());
        assert_eq!(sin_cos(1.0e6), libm::sincosf(1.0e6));
        assert_eq!(hypot(3.0, 4.0), 5.0);
    }

    #[test]
    fn rotation_matrix_agrees_with_quaternion_rotation() {
        let q = Quaternion::from_euler(EulerAngles { roll_rad: 0.1, pitch_rad: 0.4, yaw_rad: -1.0 });
        let v = Vec3::new(1.0, -2.0, 0.5);
        let m = q.rotation_matrix();
        assert!((m * v - q.rotate_body_to_world(v)).norm() < 1e-6);
        assert!((m.tr_mul(&v) - q.rotate_world_to_body(v)).norm() < 1e-6);
    }

    #[test]
    fn a_4x4_inverse_is_an_inverse_and_singular_matrices_are_refused() {
        let m = [[1.0, 2.0, 0.0, 1.0], [0.0, 1.0, 3.0, 0.0], [2.0, 0.0, 1.0, 1.0], [1.0, 1.0, 1.0, 0.0]];
        let inv = invert4(m).expect("invertible");
        for i in 0..4 {
            for j in 0..4 {
                let product: f32 = (0..4).map(|k| m[i][k] * inv[k][j]).sum();
                assert!((product - if i == j { 1.0 } else { 0.0 }).abs() < 1e-5);
            }
        }
        assert_eq!(
            invert4([[1.0, 2.0, 0.0, 0.0], [2.0, 4.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]),
            None
        );
    }

    /// Counts, over many seeded cases, the results of nalgebra's own
    /// operations whose bits differ from the ones this module keeps: zero
    /// where nalgebra is used, and the reason for each kept in ours
    /// (ARCHITECTURE.md prints these figures from
    /// `cargo test -p quadftc-flight --lib nalgebra -- --nocapture`).
    #[test]
    fn nalgebra_rounds_as_ours_where_it_is_used() {
        extern crate std;
        use nalgebra::{Quaternion as NaQuaternion, UnitQuaternion};
        let mut noise = crate::test_support::Noise::new(0x5EED);
        let cases = 20_000;
        let bits = |v: Vec3| v.map(f32::to_bits);
        // (operation, where it is used, whether it rounds as ours, cases whose bits differ)
        let mut counts = [
            ("Vector3 dot, cross and norm", "nalgebra's Vec3", true, 0),
            ("Matrix3 · v and Matrix3ᵀ · v", "nalgebra's Mat3", true, 0),
            ("Quaternion · Quaternion", "ours, one expression of a kept type", true, 0),
            ("UnitQuaternion · v (body to world)", "ours", false, 0),
            ("UnitQuaternion::to_rotation_matrix", "ours", false, 0),
            ("UnitQuaternion::from_euler_angles (libm sincosf)", "ours", false, 0),
        ];
        for _ in 0..cases {
            let mut vector = || Vec3::new(noise.normal(3.0), noise.normal(3.0), noise.normal(3.0));
            let (a, b) = (vector(), vector());
            let mut angles = || EulerAngles {
                roll_rad: noise.normal(0.5),
                pitch_rad: noise.normal(0.5),
                yaw_rad: noise.normal(2.0),
            };
            let (e1, e2) = (angles(), angles());
            let (q1, q2) = (Quaternion::from_euler(e1), Quaternion::from_euler(e2));
            let unit = UnitQuaternion::new_unchecked(NaQuaternion::new(q1.w, q1.x, q1.y, q1.z));
            let m = q1.rotation_matrix();
            let differ = [
                dot_by_hand(a, b).to_bits() != a.dot(&b).to_bits()
                    || bits(cross_by_hand(a, b)) != bits(a.cross(&b))
                    || libm::sqrtf(dot_by_hand(a, a)).to_bits() != a.norm().to_bits(),
                bits(rows_times(&m, a, false)) != bits(m * a) || bits(rows_times(&m, a, true)) != bits(m.tr_mul(&a)),
                {
                    let (ours, theirs) =
                        (q1.multiply(q2), *unit.quaternion() * NaQuaternion::new(q2.w, q2.x, q2.y, q2.z));
                    [ours.w, ours.x, ours.y, ours.z].map(f32::to_bits)
                        != [theirs.w, theirs.i, theirs.j, theirs.k].map(f32::to_bits)
                },
                bits(q1.rotate_body_to_world(a)) != bits(unit * a),
                {
                    let theirs = unit.to_rotation_matrix().into_inner();
                    (0..9).any(|k| m[(k / 3, k % 3)].to_bits() != theirs[(k / 3, k % 3)].to_bits())
                },
                {
                    let theirs = UnitQuaternion::from_euler_angles(e1.roll_rad, e1.pitch_rad, e1.yaw_rad);
                    [q1.w, q1.x, q1.y, q1.z].map(f32::to_bits)
                        != [theirs.w, theirs.i, theirs.j, theirs.k].map(f32::to_bits)
                },
            ];
            for (count, differs) in counts.iter_mut().zip(differ) {
                count.3 += usize::from(differs);
            }
        }
        std::println!("of {cases} seeded cases, nalgebra's results whose bits differ from this module's:");
        for (operation, used, agrees, differing) in counts {
            std::println!("  {operation}: {differing} (in the flight code: {used})");
            assert_eq!(agrees, differing == 0, "{operation}: {differing} of {cases} differ");
        }
    }

    /// a · b as the flight code's own vector wrote it before nalgebra.
    fn dot_by_hand(a: Vec3, b: Vec3) -> f32 {
        a.x * b.x + a.y * b.y + a.z * b.z
    }

    /// a × b as the flight code's own vector wrote it before nalgebra.
    fn cross_by_hand(a: Vec3, b: Vec3) -> Vec3 {
        Vec3::new(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x)
    }

    /// R · v (or Rᵀ · v) summed row by row as the flight code wrote it before nalgebra.
    fn rows_times(m: &Mat3, v: Vec3, transposed: bool) -> Vec3 {
        let at = |i: usize, j: usize| if transposed { m[(j, i)] } else { m[(i, j)] };
        let row = |i: usize| at(i, 0) * v.x + at(i, 1) * v.y + at(i, 2) * v.z;
        Vec3::new(row(0), row(1), row(2))
    }
}
