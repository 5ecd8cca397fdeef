//! The TDK InvenSense ICM-20689, the Pixhawk 4's primary IMU: its SPI
//! register protocol, the configuration the firmware writes, and the
//! decoding of one burst read into the flight code's body frame.
//!
//! Register addresses and scale factors are from the ICM-20689 datasheet
//! (DS-000143): WHO_AM_I 0x75 reads 0x98; ACCEL_XOUT_H 0x3B starts 14
//! big-endian bytes (accelerometer x, y, z, temperature, gyroscope x, y, z).
//! The axes are PX4's: its InvenSense drivers
//! (src/drivers/imu/invensense/icm20689/ICM20689.cpp) take the chip's frame
//! as x forward, y left, z up and flip y and z into FRD; FMUv5 then rotates
//! that by `-R 2` = ROTATION_YAW_90 (`icm20689 -s -R 2 start` in
//! boards/px4/fmu-v5/init/rc.board_sensors, PX4 v1.12). The older
//! `mpu6000 -R 8 -T 20689` line of the same file, with that driver's own
//! axis swap, gives the same mounting.

use quadftc_flight::math::Vec3;
use quadftc_flight::measurements::ImuMeasurement;

/// Set on the address byte of an SPI read.
pub const READ_FLAG: u8 = 0x80;
/// WHO_AM_I register.
pub const WHO_AM_I: u8 = 0x75;
/// What WHO_AM_I reads on an ICM-20689.
pub const WHO_AM_I_VALUE: u8 = 0x98;
/// First of the 14 data registers (ACCEL_XOUT_H).
pub const ACCEL_XOUT_H: u8 = 0x3B;
/// Bytes of one burst read of accelerometer, temperature and gyroscope.
pub const BURST_LEN: usize = 14;
/// PWR_MGMT_1 register.
pub const PWR_MGMT_1: u8 = 0x6B;
/// PWR_MGMT_1 value that resets the chip.
pub const PWR_MGMT_1_RESET: u8 = 0x80;

/// Register writes after the reset, in order: clock from the gyroscope PLL
/// (PWR_MGMT_1 = 0x01), SPI only (USER_CTRL I2C_IF_DIS), 1 kHz output
/// (SMPLRT_DIV 0), gyroscope DLPF at 92 Hz (CONFIG 2), ±2000 °/s
/// (GYRO_CONFIG FS_SEL 3), ±16 g (ACCEL_CONFIG AFS_SEL 3), accelerometer
/// DLPF at 99 Hz (ACCEL_CONFIG2 2).
pub const CONFIGURATION: [(u8, u8); 7] =
    [(0x6B, 0x01), (0x6A, 0x10), (0x19, 0x00), (0x1A, 0x02), (0x1B, 0x18), (0x1C, 0x18), (0x1D, 0x02)];

/// Gyroscope sensitivity at ±2000 °/s `[LSB per °/s]`.
pub const GYRO_LSB_PER_DEGPS: f32 = 16.4;
/// Accelerometer sensitivity at ±16 g `[LSB per g]`.
pub const ACCEL_LSB_PER_G: f32 = 2048.0;
/// Standard gravity, the datasheet's g `[m/s²]`.
pub const STANDARD_GRAVITY_MPS2: f32 = 9.806_65;

/// The chip's axes to the flight code's body frame (x forward, y left, z
/// up). PX4's driver flip gives FRD (x, −y, −z); ROTATION_YAW_90 takes a
/// vector (a, b, c) to (−b, a, c), so the board's FRD is (y, x, −z); FRD to
/// FLU negates y and z: body = (y, −x, z).
pub fn chip_to_body(chip: [f32; 3]) -> Vec3 {
    Vec3::new(chip[1], -chip[0], chip[2])
}

/// Decodes a 14-byte burst from ACCEL_XOUT_H: body rates `[rad/s]` and
/// specific force `[m/s²]` in the body frame.
///
/// The accelerometer measures specific force as the datasheet defines it
/// (+1 g along an axis pointing up at rest), which is what the flight code
/// expects: about (0, 0, 9.81) level at rest.
pub fn decode_burst(burst: &[u8; BURST_LEN]) -> ImuMeasurement {
    let word = |i: usize| f32::from(i16::from_be_bytes([burst[2 * i], burst[2 * i + 1]]));
    let accel_mps2 = [0, 1, 2].map(|i| word(i) / ACCEL_LSB_PER_G * STANDARD_GRAVITY_MPS2);
    let gyro_radps = [4, 5, 6].map(|i| (word(i) / GYRO_LSB_PER_DEGPS).to_radians());
    ImuMeasurement {
        angular_velocity_body_radps: chip_to_body(gyro_radps),
        specific_force_body_mps2: chip_to_body(accel_mps2),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn burst(accel: [i16; 3], gyro: [i16; 3]) -> [u8; BURST_LEN] {
        let mut b = [0u8; BURST_LEN];
        for (i, v) in accel.iter().chain(&[0]).chain(gyro.iter()).enumerate() {
            b[2 * i..2 * i + 2].copy_from_slice(&v.to_be_bytes());
        }
        b
    }

    #[test]
    fn a_level_board_at_rest_reads_one_g_up() {
        // Board level: the chip's z axis points up, and the specific force of
        // a body at rest points up too.
        let imu = decode_burst(&burst([0, 0, 2048], [0, 0, 0]));
        let f = imu.specific_force_body_mps2;
        assert_eq!((f.x, f.y), (0.0, 0.0));
        assert!((f.z - STANDARD_GRAVITY_MPS2).abs() < 1e-6, "{f:?}");
    }

    #[test]
    fn rates_are_scaled_and_rotated_into_the_body_frame() {
        // 164 LSB = 10 °/s about the chip's x axis, which ROTATION_YAW_90
        // makes the board's y (right): −10 °/s about the body's y (left).
        let imu = decode_burst(&burst([0, 0, 0], [164, 0, 0]));
        let w = imu.angular_velocity_body_radps;
        assert!((w.y + 10f32.to_radians()).abs() < 1e-6 && w.x == 0.0 && w.z == 0.0, "{w:?}");
        // The chip's y axis is the body's x (forward).
        let imu = decode_burst(&burst([0, 0, 0], [0, -328, 0]));
        let w = imu.angular_velocity_body_radps;
        assert!((w.x + 20f32.to_radians()).abs() < 1e-6 && w.y == 0.0, "{w:?}");
    }

    #[test]
    fn full_scale_words_decode_to_the_ranges() {
        let imu = decode_burst(&burst([i16::MAX, 0, 0], [0, 0, i16::MIN]));
        assert!((imu.specific_force_body_mps2.y + 16.0 * STANDARD_GRAVITY_MPS2).abs() < 0.01);
        assert!((imu.angular_velocity_body_radps.z + 1998.05f32.to_radians()).abs() < 1e-3);
    }
}
