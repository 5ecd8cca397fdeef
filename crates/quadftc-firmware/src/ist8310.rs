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
//! [`Ist8310`] drives the chip over any `embedded-hal` I2C bus: reset,
//! identity, configuration, the self-test, then one measurement per call.
//! The self-test: with STR (0x0C) bit 6 set the chip reverses its sensing
//! polarity, so a measurement in self-test mode reads the field negated,
//! and a chip passes when every axis's reversed reading is the normal one
//! negated. This is how the drivers that implement it go about it (RT-Thread's
//! `ist8310` sensor package, whose comment quotes the datasheet: "if the
//! absolute values are same and polarity changed, then self-test passed",
//! and which loosens the equality to 5 of its 0.3 µT counts; DJI's
//! development board driver), not a datasheet we have read: see
//! [`SELF_TEST_TOLERANCE_UT`]. Every reading must also have the magnitude
//! of a geomagnetic field ([`plausible_field_ut`]), which a dead axis fails.

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;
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
/// Self-test register.
pub const STR: u8 = 0x0C;
/// STR's self-test bit: the next measurements read the field reversed.
pub const STR_SELF_TEST: u8 = 0x40;
/// How far a reversed reading may be from the normal one negated, per axis:
/// twice the 1.5 µT (5 counts of 0.3 µT) RT-Thread's driver allows, since
/// the two are separate measurements of a field the board may not hold
/// perfectly still, and 16-times averaging leaves about 0.1 µT of noise
/// `[µT]`.
pub const SELF_TEST_TOLERANCE_UT: f32 = 3.0;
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

/// Why the chip is not used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ist8310Error {
    /// The bus failed (no chip answers at [`I2C_ADDRESS`]).
    Bus,
    /// Another chip answers: its WHO_AM_I.
    WrongChip(u8),
    /// A measurement did not become ready in [`MEASUREMENT_TIME_MS`].
    NotReady,
    /// The self-test failed: the normal and the reversed readings
    /// (body frame) `[µT]`.
    SelfTest {
        /// The normal reading.
        normal_ut: Vec3,
        /// The reading with [`STR_SELF_TEST`] set.
        reversed_ut: Vec3,
    },
}

/// The IST8310 on `bus`.
pub struct Ist8310<B> {
    bus: B,
}

impl<B: I2c> Ist8310<B> {
    /// The chip on `bus`, not yet started.
    pub fn new(bus: B) -> Self {
        Ist8310 { bus }
    }

    fn write(&mut self, register: u8, value: u8) -> Result<(), Ist8310Error> {
        self.bus.write(I2C_ADDRESS, &[register, value]).map_err(|_| Ist8310Error::Bus)
    }

    /// Resets, identifies and configures the chip, runs the self-test and
    /// starts the first measurement for [`Ist8310::step`]; returns the
    /// self-test's normal reading `[µT]`.
    pub fn start(&mut self, delay: &mut impl DelayNs) -> Result<Vec3, Ist8310Error> {
        self.write(CNTL2, CNTL2_SOFT_RESET)?;
        delay.delay_ms(RESET_TIME_MS);
        let mut who = [0u8; 1];
        self.bus.write_read(I2C_ADDRESS, &[WHO_AM_I], &mut who).map_err(|_| Ist8310Error::Bus)?;
        if who[0] != WHO_AM_I_VALUE {
            return Err(Ist8310Error::WrongChip(who[0]));
        }
        for (register, value) in CONFIGURATION {
            self.write(register, value)?;
        }
        let normal_ut = self.self_test(delay)?;
        self.write(CNTL1, CNTL1_SINGLE_MEASUREMENT)?;
        Ok(normal_ut)
    }

    /// One measurement, normal and then reversed (STR bit 6), compared
    /// axis by axis; STR is cleared again whatever the outcome.
    fn self_test(&mut self, delay: &mut impl DelayNs) -> Result<Vec3, Ist8310Error> {
        let normal = self.measure(delay);
        self.write(STR, STR_SELF_TEST)?;
        let reversed = self.measure(delay);
        self.write(STR, 0)?;
        let (normal_ut, reversed_ut) = (normal?, reversed?);
        let sum = normal_ut + reversed_ut;
        let reversed = [sum.x, sum.y, sum.z].iter().all(|axis| libm::fabsf(*axis) <= SELF_TEST_TOLERANCE_UT);
        if reversed && plausible_field_ut(normal_ut) {
            Ok(normal_ut)
        } else {
            Err(Ist8310Error::SelfTest { normal_ut, reversed_ut })
        }
    }

    /// A single measurement, waited for.
    fn measure(&mut self, delay: &mut impl DelayNs) -> Result<Vec3, Ist8310Error> {
        self.write(CNTL1, CNTL1_SINGLE_MEASUREMENT)?;
        delay.delay_ms(MEASUREMENT_TIME_MS);
        let mut read = [0u8; READ_LEN];
        self.bus.write_read(I2C_ADDRESS, &[STAT1], &mut read).map_err(|_| Ist8310Error::Bus)?;
        decode(&read).ok_or(Ist8310Error::NotReady)
    }

    /// The measurement started one call before (a geomagnetic one only),
    /// and the next one started: call it every [`MEASUREMENT_TIME_MS`] `[µT]`.
    pub fn step(&mut self) -> Option<Vec3> {
        let mut read = [0u8; READ_LEN];
        let field = self.bus.write_read(I2C_ADDRESS, &[STAT1], &mut read).ok();
        let _ = self.write(CNTL1, CNTL1_SINGLE_MEASUREMENT);
        field.and_then(|()| decode(&read)).filter(|&field| plausible_field_ut(field))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal::i2c::{ErrorKind, ErrorType, Operation};

    /// The chip's registers as the bus sees them: a write of CNTL1 = 1
    /// measures `field_chip_counts` (reversed while STR bit 6 is set, unless
    /// the chip is broken that way), which STAT1's read returns once.
    struct FakeChip {
        registers: [u8; 0x43],
        field_chip_counts: [i16; 3],
        /// Ignores STR: its self-test reads the field unreversed.
        ignores_self_test: bool,
        /// Nothing answers.
        absent: bool,
        measurements: u32,
    }

    impl FakeChip {
        fn new(field_chip_ut: [f32; 3]) -> Self {
            let mut registers = [0u8; 0x43];
            registers[usize::from(WHO_AM_I)] = WHO_AM_I_VALUE;
            FakeChip {
                registers,
                field_chip_counts: field_chip_ut.map(|ut| (ut / UT_PER_GAUSS * LSB_PER_GAUSS).round() as i16),
                ignores_self_test: false,
                absent: false,
                measurements: 0,
            }
        }
    }

    impl ErrorType for FakeChip {
        type Error = ErrorKind;
    }

    impl I2c for FakeChip {
        fn transaction(&mut self, address: u8, operations: &mut [Operation<'_>]) -> Result<(), ErrorKind> {
            if self.absent || address != I2C_ADDRESS {
                return Err(ErrorKind::NoAcknowledge(embedded_hal::i2c::NoAcknowledgeSource::Address));
            }
            let mut pointer = 0usize;
            for operation in operations {
                match operation {
                    Operation::Write(bytes) => {
                        pointer = usize::from(bytes[0]);
                        if let [register, value] = **bytes {
                            self.registers[usize::from(register)] = value;
                            if register == CNTL1 && value == CNTL1_SINGLE_MEASUREMENT {
                                let reversed = self.registers[usize::from(STR)] & STR_SELF_TEST != 0;
                                let sign = if reversed && !self.ignores_self_test { -1 } else { 1 };
                                for (i, counts) in self.field_chip_counts.iter().enumerate() {
                                    let at = usize::from(STAT1) + 1 + 2 * i;
                                    self.registers[at..at + 2].copy_from_slice(&(sign * counts).to_le_bytes());
                                }
                                self.registers[usize::from(STAT1)] |= STAT1_DATA_READY;
                                self.measurements += 1;
                            }
                        }
                    }
                    Operation::Read(buffer) => {
                        buffer.copy_from_slice(&self.registers[pointer..pointer + buffer.len()]);
                        if pointer == usize::from(STAT1) {
                            self.registers[usize::from(STAT1)] &= !STAT1_DATA_READY;
                        }
                    }
                }
            }
            Ok(())
        }
    }

    /// A delay that only counts.
    struct Waited(u32);

    impl DelayNs for Waited {
        fn delay_ns(&mut self, ns: u32) {
            self.0 += ns / 1_000_000;
        }
    }

    /// The simulator's field (0, 21, −43) µT (world x east, y north, z up)
    /// seen by a level board facing north, in the chip's axes (x forward,
    /// y right, z up).
    const LEVEL_NORTH_CHIP_UT: [f32; 3] = [21.0, 0.0, -43.0];

    #[test]
    fn a_healthy_chip_passes_its_self_test_and_then_measures() {
        let mut chip = Ist8310::new(FakeChip::new(LEVEL_NORTH_CHIP_UT));
        let mut waited = Waited(0);
        let normal = chip.start(&mut waited).expect("a healthy chip");
        assert!((normal - Vec3::new(21.0, 0.0, -43.0)).norm() < 0.1, "{normal:?}");
        // Reset, then the self-test's two measurements.
        assert_eq!(waited.0, RESET_TIME_MS + 2 * MEASUREMENT_TIME_MS);
        assert_eq!(chip.bus.registers[usize::from(STR)], 0, "self-test mode left");
        assert_eq!(chip.bus.measurements, 3, "the first flight measurement started");
        let field = chip.step().expect("a field");
        assert!((field - normal).norm() < 1e-6, "measured unreversed: {field:?}");
        for (register, value) in CONFIGURATION {
            assert_eq!(chip.bus.registers[usize::from(register)], value);
        }
    }

    #[test]
    fn a_chip_that_fails_its_self_test_or_is_absent_is_not_used() {
        let mut stuck = FakeChip::new(LEVEL_NORTH_CHIP_UT);
        stuck.ignores_self_test = true;
        let mut chip = Ist8310::new(stuck);
        assert!(matches!(chip.start(&mut Waited(0)), Err(Ist8310Error::SelfTest { .. })));
        assert_eq!(chip.bus.registers[usize::from(STR)], 0, "self-test mode left after a failure");
        // A dead chip (every axis zero) reverses to zero too: its magnitude fails it.
        let dead = Ist8310::new(FakeChip::new([0.0; 3])).start(&mut Waited(0));
        assert!(matches!(dead, Err(Ist8310Error::SelfTest { .. })), "{dead:?}");
        let mut absent = FakeChip::new(LEVEL_NORTH_CHIP_UT);
        absent.absent = true;
        assert_eq!(Ist8310::new(absent).start(&mut Waited(0)), Err(Ist8310Error::Bus));
        let mut other = FakeChip::new(LEVEL_NORTH_CHIP_UT);
        other.registers[usize::from(WHO_AM_I)] = 0x12;
        assert_eq!(Ist8310::new(other).start(&mut Waited(0)), Err(Ist8310Error::WrongChip(0x12)));
    }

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
