//! Rotor speed commands to ESC pulses: the flight code commands rotor
//! speeds `[rpm]`; a standard PWM ESC takes a pulse of 1000 µs (stopped) to
//! 2000 µs (full speed), repeated at the output rate, and the timer takes a
//! compare value in its own ticks.
//!
//! The mapping is linear in speed, which holds for an ESC with closed-loop
//! speed governing (or after thrust linearisation); an open-loop ESC needs
//! the calibration curve of its motor and propeller instead.

/// Pulse that stops the motor `[µs]`.
pub const PULSE_MIN_US: u16 = 1000;
/// Pulse for the top of the speed range `[µs]`.
pub const PULSE_MAX_US: u16 = 2000;

/// The speed range the pulse range spans.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedRange {
    /// Speed at [`PULSE_MIN_US`] `[rpm]`.
    pub min_rpm: f32,
    /// Speed at [`PULSE_MAX_US`] `[rpm]`.
    pub max_rpm: f32,
}

/// The pulse for a rotor speed command `[µs]`: clamped to the pulse range,
/// and a NaN command (a flight code bug) stops the motor, as in the
/// simulator.
pub fn pulse_width_us(rotor_speed_rpm: f32, range: SpeedRange) -> u16 {
    let span = range.max_rpm - range.min_rpm;
    if rotor_speed_rpm.is_nan() || span.is_nan() || span <= 0.0 {
        return PULSE_MIN_US;
    }
    let fraction = ((rotor_speed_rpm - range.min_rpm) / span).clamp(0.0, 1.0);
    let pulse = f32::from(PULSE_MIN_US) + fraction * f32::from(PULSE_MAX_US - PULSE_MIN_US);
    // Rounded to the nearest microsecond; always within the pulse range.
    (pulse + 0.5) as u16
}

/// The timer compare value that gives `pulse_us` when one period of
/// `period_us` is `max_duty` ticks; saturates at `max_duty`.
pub fn compare_value(pulse_us: u16, period_us: u32, max_duty: u32) -> u32 {
    if period_us == 0 {
        return 0;
    }
    let ticks = u64::from(pulse_us) * u64::from(max_duty) / u64::from(period_us);
    ticks.min(u64::from(max_duty)) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    const S500: SpeedRange = SpeedRange { min_rpm: 0.0, max_rpm: 4500.0 };

    #[test]
    fn the_speed_range_maps_onto_the_pulse_range() {
        assert_eq!(pulse_width_us(0.0, S500), 1000);
        assert_eq!(pulse_width_us(4500.0, S500), 2000);
        assert_eq!(pulse_width_us(2250.0, S500), 1500);
        assert_eq!(pulse_width_us(3105.8, S500), 1690);
    }

    #[test]
    fn out_of_range_and_nan_commands_are_safe() {
        assert_eq!(pulse_width_us(-100.0, S500), 1000);
        assert_eq!(pulse_width_us(9000.0, S500), 2000);
        assert_eq!(pulse_width_us(f32::NAN, S500), 1000);
        assert_eq!(pulse_width_us(f32::INFINITY, S500), 2000);
        assert_eq!(pulse_width_us(1000.0, SpeedRange { min_rpm: 10.0, max_rpm: 10.0 }), 1000);
    }

    #[test]
    fn compare_values_scale_with_the_period() {
        // 400 Hz: 2500 µs per period.
        assert_eq!(compare_value(1000, 2500, 10_000), 4000);
        assert_eq!(compare_value(2000, 2500, 10_000), 8000);
        assert_eq!(compare_value(3000, 2500, 10_000), 10_000);
        assert_eq!(compare_value(1500, 0, 10_000), 0);
    }
}
