//! The iSentek IST8310, the Pixhawk 4's internal magnetometer (on I2C3,
//! the FMUv5's internal bus): its registers, the configuration the
//! firmware writes, and the decoding of one read into the flight code's
//! body frame in µT.
//!
//! Registers and values are PX4's (its driver
//! `src/drivers/magnetometer/isentek/ist8310/`, `iSentek_IST8310_registers.hpp`,
//! from the datasheet): address 0x0E, WAI 0x00 reads 0x10; STAT1 0x02
//! (bit 0 data ready) is followed by the three axes, little-endian; 16-bit
//! output (CNTL3 bits 4-6) at 1320 LSB per gauss; 16-times averaging
//! (AVGCNTL 0x24), which needs 6 ms per single measurement (PX4 waits
//! 20 ms, the simulator's 50 Hz). The chip's axes are x forward, y right,
//! z up; PX4 flips z into FRD, and FMUv5 starts the internal compass with
//! no rotation (`ist8310 -I start` in `boards/px4/fmu-v5/init/rc.board_sensors`).
//!
//! Not implemented: the datasheet's self-test (STR bit 6), whose expected
//! outputs we could not check against the datasheet here; in its place a
//! reading must have the magnitude of a geomagnetic field
//! ([`plausible_field_ut`]).

use quadftc_flight::math::Vec3;

/// 7-bit I2C address (CAD0 and CAD1 low).
pub const I2C_ADDRESS: u8 = 0x0E;
/// Who-am-I register.
pub const WHO_AM_I: u8 = 0x00;
/// What [`WHO_AM_I`] reads on an IST8310.
pub const WHO_AM_I_VALUE: u8 = 0x10;
/// Status register 1, the first of the 7 bytes of one read.
pub const STAT1: u8 = 0x02;
/// STAT1's data-ready bit.
pub const STAT1_DATA_READY: u8 = 0x01;
/// Control register 1.
pub const CNTL1: u8 = 0x0A;
/// CNTL1 value that starts one measurement.
pub const CNTL1_SINGLE_MEASUREMENT: u8 = 0x01;
/// Control register 2.
pub const CNTL2: u8 = 0x0B;
/// CNTL2 value that resets the chip (cleared by the chip when done).
pub const CNTL2_SOFT_RESET: u8 = 0x01;
/// Longest power-on reset `[ms]`.
pub const RESET_TIME_MS: u32 = 50;
/// Time one averaged measurement takes, PX4's wait `[ms]`.
pub const MEASUREMENT_TIME_MS: u32 = 20;
/// Bytes of one read from [`STAT1`]: status and three 16-bit axes.
pub const READ_LEN: usize = 7;
/// Register writes after the reset: 16-bit output on every axis (CNTL3
/// 0x0D = 0x70), 16-times averaging on every axis (AVGCNTL 0x41 = 0x24),
/// the normal set/reset pulse (PDCNTL 0x42 = 0xC0).
pub const CONFIGURATION: [(u8, u8); 3] = [(0x0D, 0x70), (0x41, 0x24), (0x42, 0xC0)];
/// Sensitivity in 16-bit output `[LSB per gauss]`.
pub const LSB_PER_GAUSS: f32 = 1320.0;
/// Microtesla in a gauss.
const UT_PER_GAUSS: f32 = 100.0;
/// The geomagnetic field's magnitude at the Earth's surface lies between
/// about 22 µT (South Atlantic) and 67 µT (magnetic poles); this window
/// around it takes a reading as a field, not a fault or a magnet `[µT]`.
pub const PLAUSIBLE_FIELD_UT: (f32, f32) = (15.0, 100.0);

/// The chip's axes (x forward, y right, z up) to the flight code's body
/// frame (x forward, y left, z up).
pub fn chip_to_body(chip: [f32; 3]) -> Vec3 {
    Vec3::new(chip[0], -chip[1], chip[2])
}

/// Decodes a read of [`READ_LEN`] bytes from [`STAT1`]: the field in the
/// body frame `[µT]`, or `None` if the measurement was not ready.
pub fn decode(read: &[u8; READ_LEN]) -> Option<Vec3> {
    if read[0] & STAT1_DATA_READY == 0 {
        return None;
    }
    let axis =
        |i: usize| f32::from(i16::from_le_bytes([read[1 + 2 * i], read[2 + 2 * i]])) / LSB_PER_GAUSS * UT_PER_GAUSS;
    Some(chip_to_body([axis(0), axis(1), axis(2)]))
}

/// Whether a field has a geomagnetic magnitude (see [`PLAUSIBLE_FIELD_UT`]).
pub fn plausible_field_ut(field_body_ut: Vec3) -> bool {
    let magnitude = field_body_ut.norm();
    (PLAUSIBLE_FIELD_UT.0..=PLAUSIBLE_FIELD_UT.1).contains(&magnitude)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(ready: bool, chip: [i16; 3]) -> [u8; READ_LEN] {
        let mut out = [u8::from(ready), 0, 0, 0, 0, 0, 0];
        for (i, v) in chip.iter().enumerate() {
            out[1 + 2 * i..3 + 2 * i].copy_from_slice(&v.to_le_bytes());
        }
        out
    }

    #[test]
    fn counts_scale_at_1320_per_gauss_into_the_body_frame() {
        // 1320 LSB = 1 G = 100 µT on the chip's x (forward); its y points
        // right, so +264 LSB (20 µT right) is −20 µT along the body's y (left).
        let field = decode(&read(true, [1320, 264, -660])).expect("ready");
        assert!((field.x - 100.0).abs() < 1e-4, "{field:?}");
        assert!((field.y + 20.0).abs() < 1e-4, "{field:?}");
        assert!((field.z + 50.0).abs() < 1e-4, "{field:?}");
    }

    #[test]
    fn the_simulated_field_reads_back_as_a_board_would_measure_it() {
        // The simulator's field (0, 21, −43) µT (world x east, y north, z up)
        // seen by a level board facing north: forward 21 µT, left 0, up −43.
        let counts = [21.0f32, 0.0, -43.0].map(|ut| (ut / UT_PER_GAUSS * LSB_PER_GAUSS).round() as i16);
        let field = decode(&read(true, counts)).expect("ready");
        assert!((field - Vec3::new(21.0, 0.0, -43.0)).norm() < 0.1, "{field:?}");
        assert!(plausible_field_ut(field));
    }

    #[test]
    fn a_read_before_the_measurement_is_done_is_nothing() {
        assert_eq!(decode(&read(false, [1320, 0, 0])), None);
    }

    #[test]
    fn implausible_magnitudes_are_refused() {
        assert!(!plausible_field_ut(Vec3::zeros()), "a dead sensor");
        assert!(!plausible_field_ut(Vec3::new(0.0, 0.0, 500.0)), "a magnet or a motor nearby");
        assert!(plausible_field_ut(Vec3::new(0.0, 20.0, 15.0)));
    }
}
