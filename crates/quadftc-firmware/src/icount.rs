//! Instruction counts from SysTick under QEMU's `-icount`: with it, QEMU's
//! virtual clock advances by a fixed time per executed instruction, so the
//! SysTick counter (clocked from the CPU clock) counts a fixed number of
//! ticks per instruction. That ratio is calibrated on the spot against a
//! block of a known number of instructions, so the result does not depend
//! on the machine's clock or on the `shift` chosen.

/// SysTick's counter is 24 bits wide.
pub const SYSTICK_MASK: u32 = 0x00FF_FFFF;

/// Ticks elapsed between two readings of the down-counting SysTick, across
/// one wrap at most.
pub const fn elapsed_ticks(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & SYSTICK_MASK
}

/// The measurement's own cost and the ticks per instruction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// Ticks an empty measurement reads.
    pub overhead_ticks: f64,
    /// Ticks per instruction executed.
    pub ticks_per_instruction: f64,
}

impl Calibration {
    /// From an empty measurement and two blocks of known instructions, the long one
    /// `extra_instructions` longer than the short one. The ratio comes from the
    /// difference of the two blocks, so whatever else a block costs (its call, its
    /// return, a frame) cancels out. `None` if the long block did not read more than
    /// the short one (no `-icount`, or a counter that does not run).
    pub fn new(
        empty_ticks: u32,
        short_block_ticks: u32,
        long_block_ticks: u32,
        extra_instructions: u32,
    ) -> Option<Self> {
        if long_block_ticks <= short_block_ticks || extra_instructions == 0 {
            return None;
        }
        let ticks_per_instruction = f64::from(long_block_ticks - short_block_ticks) / f64::from(extra_instructions);
        Some(Calibration { overhead_ticks: f64::from(empty_ticks), ticks_per_instruction })
    }

    /// Instructions in a measurement that read `ticks`, rounded.
    pub fn instructions(&self, ticks: u32) -> u64 {
        let net = (f64::from(ticks) - self.overhead_ticks).max(0.0);
        (net / self.ticks_per_instruction + 0.5) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elapsed_ticks_survive_a_wrap() {
        assert_eq!(elapsed_ticks(1000, 400), 600);
        assert_eq!(elapsed_ticks(100, SYSTICK_MASK - 99), 200);
    }

    #[test]
    fn a_calibration_turns_ticks_into_instructions() {
        // 1.6 ticks per instruction (64 ns per instruction at 25 MHz), 8 ticks of
        // overhead, and blocks that cost 4 instructions beyond their NOPs.
        let per = |instructions: u32| (f64::from(instructions) * 1.6) as u32;
        let c = Calibration::new(8, 8 + per(1004), 8 + per(2004), 1000).expect("the long block took longer");
        assert!((c.ticks_per_instruction - 1.6).abs() < 0.002, "{c:?}");
        assert_eq!(c.instructions(8 + 16_000), 10_000);
        assert_eq!(c.instructions(3), 0);
        assert_eq!(Calibration::new(8, 100, 100, 1000), None, "a stopped counter is refused");
    }
}
