//! The downward camera's geometry, shared by whoever renders its images
//! (the simulator) and whoever reads them (the detector): a pinhole camera
//! fixed to the body looking along −z, image up along body +x (forward),
//! image right along body −y. A pixel's ray is rotated by the vehicle's
//! attitude and intersected with the flat ground z = 0.

/// The camera: a square field of view over a pixel grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Full field of view, edge to edge, both axes `[rad]`.
    pub field_of_view_rad: f64,
    /// Image width `[px]`.
    pub width_px: usize,
    /// Image height `[px]`.
    pub height_px: usize,
}

/// Where the camera was when it took a frame: the vehicle's position and
/// ZYX Euler angles.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CameraPose {
    /// Position in the world frame (x east, y north, z up) `[m]`.
    pub position_world_m: [f64; 3],
    /// `[roll, pitch, yaw]` `[rad]`.
    pub euler_rad: [f64; 3],
}

/// The body-to-world rotation of ZYX Euler angles, R = Rz(ψ)·Ry(θ)·Rx(φ).
fn rotation(euler_rad: [f64; 3]) -> [[f64; 3]; 3] {
    let (sr, cr) = libm::sincos(euler_rad[0]);
    let (sp, cp) = libm::sincos(euler_rad[1]);
    let (sy, cy) = libm::sincos(euler_rad[2]);
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

impl CameraModel {
    /// The ground point `[x, y]` seen at image coordinates (`col`, `row`)
    /// in pixels (0.5 is the centre of the first pixel), or `None` when the
    /// ray does not point down at the ground `[m]`.
    pub fn ground_point(&self, pose: &CameraPose, col: f64, row: f64) -> Option<[f64; 2]> {
        self.projector(pose).ground_point(col, row)
    }

    /// The projection of one frame, its rotation computed once for all of
    /// its pixels.
    pub fn projector(&self, pose: &CameraPose) -> Projector {
        Projector {
            half_tan: libm::tan(0.5 * self.field_of_view_rad),
            width_px: self.width_px as f64,
            height_px: self.height_px as f64,
            rotation: rotation(pose.euler_rad),
            position_world_m: pose.position_world_m,
        }
    }
}

/// Pixels to ground points for one camera pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projector {
    half_tan: f64,
    width_px: f64,
    height_px: f64,
    rotation: [[f64; 3]; 3],
    position_world_m: [f64; 3],
}

impl Projector {
    /// See [`CameraModel::ground_point`].
    pub fn ground_point(&self, col: f64, row: f64) -> Option<[f64; 2]> {
        let right = self.half_tan * (2.0 * col / self.width_px - 1.0);
        let up = self.half_tan * (1.0 - 2.0 * row / self.height_px);
        let ray_body = [up, -right, -1.0];
        let r = &self.rotation;
        let ray: [f64; 3] =
            core::array::from_fn(|i| r[i][0] * ray_body[0] + r[i][1] * ray_body[1] + r[i][2] * ray_body[2]);
        let [x, y, z] = self.position_world_m;
        // Rays within a few degrees of the horizon would land kilometres away.
        if !(ray[2] < -0.05) || !(z > 0.0) {
            return None;
        }
        let t = z / -ray[2];
        Some([x + t * ray[0], y + t * ray[1]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CAMERA: CameraModel =
        CameraModel { field_of_view_rad: core::f64::consts::FRAC_PI_2, width_px: 64, height_px: 64 };

    fn pose(position: [f64; 3], euler: [f64; 3]) -> CameraPose {
        CameraPose { position_world_m: position, euler_rad: euler }
    }

    fn close(a: Option<[f64; 2]>, b: [f64; 2]) -> bool {
        a.is_some_and(|a| (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9)
    }

    #[test]
    fn a_level_camera_sees_a_square_below_it_forward_up_and_right_right() {
        // 90° at 10 m: the footprint is 20 m wide, centred below.
        let level = pose([3.0, 4.0, 10.0], [0.0; 3]);
        assert!(close(CAMERA.ground_point(&level, 32.0, 32.0), [3.0, 4.0]));
        // Top edge, middle: 10 m forward (+x at zero yaw).
        assert!(close(CAMERA.ground_point(&level, 32.0, 0.0), [13.0, 4.0]));
        // Right edge, middle: 10 m to the right (−y).
        assert!(close(CAMERA.ground_point(&level, 64.0, 32.0), [3.0, -6.0]));
        // Facing north (yaw 90°), forward is +y.
        let north = pose([0.0, 0.0, 10.0], [0.0, 0.0, core::f64::consts::FRAC_PI_2]);
        assert!(close(CAMERA.ground_point(&north, 32.0, 0.0), [0.0, 10.0]));
    }

    #[test]
    fn tilting_moves_the_footprint() {
        // Pitched nose down by θ (a positive pitch about body y tips +x down):
        // the image centre looks back by h·tan θ.
        let theta = 0.2f64;
        let pitched = pose([0.0, 0.0, 10.0], [0.0, theta, 0.0]);
        let centre = CAMERA.ground_point(&pitched, 32.0, 32.0).expect("ground");
        assert!((centre[0] + 10.0 * libm::tan(theta)).abs() < 1e-9 && centre[1].abs() < 1e-9, "{centre:?}");
        // Rolled far enough, part of the image sees the sky.
        let rolled = pose([0.0, 0.0, 10.0], [1.2, 0.0, 0.0]);
        assert_eq!(CAMERA.ground_point(&rolled, 0.5, 32.0), None);
        assert_eq!(CAMERA.ground_point(&pose([0.0, 0.0, 0.0], [0.0; 3]), 32.0, 32.0), None);
    }
}
