//! The IMUs driven by their data-ready lines: each chip's INT pin pulses
//! when a 1 kHz sample is ready, the board reads it by SPI DMA at once, and
//! the samples of one control period are averaged into the one
//! measurement the flight code takes at each step. With two IMUs (the
//! ICM-20689 and the ICM-20602), the first one that delivered the period is
//! used.
//!
//! Why average: the chips low-pass at 92 Hz (gyroscope) and 99 Hz
//! (accelerometer), below the 1 kHz output rate but far above the flight
//! code's 50 Hz Nyquist frequency. One sample per 10 ms period, as polling
//! gives, aliases vibration above 50 Hz into the estimate; the mean of the
//! period's ten samples is a boxcar filter with its first zero at 100 Hz,
//! the frame's blade-pass band (PX4 integrates the samples the same way).
//! The cost is 5 ms of delay, half a period.

use quadftc_flight::math::{AllFinite, Vec3};
use quadftc_flight::measurements::ImuMeasurement;

/// Output rate of both IMUs with SMPLRT_DIV 0 and the DLPF on `[Hz]`.
pub const SAMPLE_RATE_HZ: u32 = 1000;
/// Register writes that make INT pulse (50 µs, active high, push-pull:
/// INT_PIN_CFG 0x37 = 0) on each new sample (INT_ENABLE 0x38 bit 0
/// DATA_RDY_INT_EN): the same registers on the ICM-20689 and the ICM-20602.
pub const DATA_READY_INTERRUPT: [(u8, u8); 2] = [(0x37, 0x00), (0x38, 0x01)];

/// The samples of one control period, summed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PeriodAverage {
    angular_velocity_sum_radps: Vec3,
    specific_force_sum_mps2: Vec3,
    samples: u32,
}

impl PeriodAverage {
    /// A period without samples.
    pub const fn new() -> Self {
        PeriodAverage {
            angular_velocity_sum_radps: Vec3::new(0.0, 0.0, 0.0),
            specific_force_sum_mps2: Vec3::new(0.0, 0.0, 0.0),
            samples: 0,
        }
    }

    /// Adds one sample read at a data-ready pulse; a non-finite one (a bus
    /// error decoded) is dropped.
    pub fn push(&mut self, sample: ImuMeasurement) {
        if !(sample.angular_velocity_body_radps.is_finite() && sample.specific_force_body_mps2.is_finite()) {
            return;
        }
        self.angular_velocity_sum_radps += sample.angular_velocity_body_radps;
        self.specific_force_sum_mps2 += sample.specific_force_body_mps2;
        self.samples += 1;
    }

    /// Samples since the last [`take`](Self::take).
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// The period's mean and its sample count, and a fresh period; `None`
    /// for a period without a sample.
    pub fn take(&mut self) -> Option<(ImuMeasurement, u32)> {
        let period = core::mem::take(self);
        if period.samples == 0 {
            return None;
        }
        let scale = 1.0 / period.samples as f32;
        let mean = ImuMeasurement {
            angular_velocity_body_radps: period.angular_velocity_sum_radps * scale,
            specific_force_body_mps2: period.specific_force_sum_mps2 * scale,
        };
        Some((mean, period.samples))
    }
}

/// Samples a healthy IMU delivers in one control period.
pub fn expected_samples(control_rate_hz: u32) -> u32 {
    SAMPLE_RATE_HZ / control_rate_hz.max(1)
}

/// Which IMU a period's measurement came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImuSource {
    /// The ICM-20689.
    Primary,
    /// The ICM-20602, because the primary delivered too few samples.
    Secondary,
}

/// The measurement for one period from the two IMUs' averages: the
/// primary's if it delivered at least half the `expected` samples (a lost
/// data-ready line or a chip gone quiet shows as a short count), else the
/// secondary's on the same terms, else none (the flight code then predicts
/// without an IMU sample and reports it).
pub fn select(
    primary: Option<(ImuMeasurement, u32)>,
    secondary: Option<(ImuMeasurement, u32)>,
    expected: u32,
) -> Option<(ImuMeasurement, ImuSource)> {
    let enough = |period: Option<(ImuMeasurement, u32)>| period.filter(|&(_, n)| 2 * n >= expected).map(|(m, _)| m);
    enough(primary).map(|m| (m, ImuSource::Primary)).or_else(|| enough(secondary).map(|m| (m, ImuSource::Secondary)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(rate: f32, force: f32) -> ImuMeasurement {
        ImuMeasurement {
            angular_velocity_body_radps: Vec3::new(rate, 0.0, 0.0),
            specific_force_body_mps2: Vec3::new(0.0, 0.0, force),
        }
    }

    #[test]
    fn a_period_of_samples_averages_to_their_mean() {
        let mut period = PeriodAverage::default();
        assert_eq!(period.take(), None, "no data-ready pulse, no measurement");
        for i in 0..10 {
            period.push(sample(i as f32, 9.8));
        }
        period.push(sample(f32::NAN, 9.8));
        assert_eq!(period.samples(), 10, "the NaN sample was dropped");
        let (mean, n) = period.take().expect("ten samples");
        assert_eq!(n, 10);
        assert!((mean.angular_velocity_body_radps.x - 4.5).abs() < 1e-6);
        assert!((mean.specific_force_body_mps2.z - 9.8).abs() < 1e-5);
        assert_eq!(period.samples(), 0, "taking starts a new period");
    }

    #[test]
    fn averaging_a_period_cancels_vibration_at_the_blade_pass_frequency() {
        // 100 Hz vibration of 5 m/s² sampled at 1 kHz: one sample per 10 ms
        // sees anything from −5 to +5; the mean of the ten sees none of it.
        let mut period = PeriodAverage::default();
        let mut worst_single = 0.0f32;
        for k in 0..10 {
            let vibration = 5.0 * libm::sinf(2.0 * core::f32::consts::PI * 100.0 * k as f32 / 1000.0 + 0.3);
            worst_single = worst_single.max(vibration.abs());
            period.push(sample(0.0, 9.8 + vibration));
        }
        let (mean, _) = period.take().expect("samples");
        assert!((mean.specific_force_body_mps2.z - 9.8).abs() < 1e-5, "{mean:?}");
        assert!(worst_single > 4.0);
    }

    #[test]
    fn the_secondary_takes_over_when_the_primary_goes_quiet() {
        let expected = expected_samples(100);
        assert_eq!(expected, 10);
        let (a, b) = (sample(1.0, 9.8), sample(2.0, 9.8));
        assert_eq!(select(Some((a, 10)), Some((b, 10)), expected), Some((a, ImuSource::Primary)));
        assert_eq!(select(Some((a, 5)), Some((b, 10)), expected), Some((a, ImuSource::Primary)));
        assert_eq!(select(Some((a, 4)), Some((b, 10)), expected), Some((b, ImuSource::Secondary)));
        assert_eq!(select(None, Some((b, 9)), expected), Some((b, ImuSource::Secondary)));
        assert_eq!(select(None, Some((b, 3)), expected), None);
        assert_eq!(select(None, None, expected), None);
    }
}
