//! The Pixhawk 4 board binary (FMUv5, STM32F765IIK6, Cortex-M7 at 216 MHz):
//! clocks, the primary IMU (ICM-20689 on SPI1), the FMU PWM outputs 1-4 on
//! TIM1, a fixed-rate control loop running the flight code and a MAVLink
//! telemetry stream on TELEM1. Compile-checked only: it has never run on a
//! board (see the crate's README for what is missing before it could fly).
//!
//! Every pin and chip is PX4's description of the board, PX4-Autopilot
//! `boards/px4/fmu-v5/` (the IMU's axes are in `icm20689.rs`):
//! - `nuttx-config/include/board.h`: HSE crystal 24 MHz (STM32_BOARD_XTAL;
//!   the file's older comment still says 16 MHz, its define and its PLL
//!   divider say 24), PLL M = 24, N = 432, P = 2, Q = 9 (216 MHz SYSCLK,
//!   48 MHz USB), APB1 = HCLK / 4, APB2 = HCLK / 2; SPI1 SCK PG11, MISO
//!   PA6, MOSI PD7; USART2 (TELEM1) TX PD5, RX PD6.
//! - `src/spi.cpp`: SPI1 holds the ICM-20689 (CS PF2, DRDY PB4), and the
//!   bus's sensors are powered by PE3 (VDD_3V3_SENSORS_EN).
//! - `src/timer_config.cpp`: FMU_CH1 TIM1_CH4 PE14, FMU_CH2 TIM1_CH3 PA10,
//!   FMU_CH3 TIM1_CH2 PE11, FMU_CH4 TIM1_CH1 PE9.
//! - `src/board_config.h`: the safety switch input PE10 (pulled up, pressed
//!   low) for boards where no PX4IO owns it.
//!
//! On the Pixhawk 4 the MAIN OUT connector belongs to the PX4IO
//! co-processor; the FMU's own timers drive the FMU PWM OUT (AUX)
//! connector, which is what this binary writes. On the Pixhawk 4 Mini (the
//! same FMUv5 without an IO processor) those are the MAIN outputs.

#![no_std]
#![no_main]

use embassy_executor::Spawner;
use embassy_stm32::gpio::{Input, Level, Output, OutputType, Pull, Speed};
use embassy_stm32::mode::Blocking;
use embassy_stm32::spi::{self, Spi};
use embassy_stm32::time::Hertz;
use embassy_stm32::timer::low_level::CountingMode;
use embassy_stm32::timer::simple_pwm::{PwmPin, SimplePwm};
use embassy_stm32::usart::{self, BufferedUart};
use embassy_stm32::{Config, bind_interrupts, peripherals, rcc};
use embassy_time::{Duration, Ticker, Timer};
use embedded_io::Write;
use panic_halt as _;
use quadftc_firmware::icm20689::{self, BURST_LEN};
use quadftc_firmware::link::TelemetryLink;
use quadftc_firmware::pwm::{self, SpeedRange};
use quadftc_flight::math::Vec3;
use quadftc_flight::measurements::{ImuMeasurement, SensorInputs};
use quadftc_flight::trajectory::Trajectory;
use quadftc_flight::vehicle::S500;
use quadftc_flight::{Cascade, CascadeConfig};

bind_interrupts!(struct Irqs {
    USART2 => usart::BufferedInterruptHandler<peripherals::USART2>;
});

/// The flight code's control rate: its period is the Ts = 0.01 s the
/// estimator, the loops and the fault detector are tuned for `[Hz]`.
const CONTROL_RATE_HZ: u32 = 100;
/// ESC update rate, the 400 Hz of PX4's multicopter default `[Hz]`.
const PWM_RATE_HZ: u32 = 400;
/// One PWM period `[µs]`.
const PWM_PERIOD_US: u32 = 1_000_000 / PWM_RATE_HZ;
/// TELEM1 bit rate: 921600 so a 40-byte ATTITUDE frame takes 0.4 ms of
/// line time (a SiK radio at 57600 would need 7 ms).
const TELEMETRY_BAUD: u32 = 921_600;
/// ICM-20689 SPI clock for register access (datasheet: 1 MHz) `[Hz]`.
const IMU_SPI_CONFIG_HZ: u32 = 1_000_000;
/// ICM-20689 SPI clock for sensor reads (datasheet: 8 MHz) `[Hz]`.
const IMU_SPI_READ_HZ: u32 = 8_000_000;
/// MAVLink system id of the vehicle.
const SYSTEM_ID: u8 = 1;

/// The clock tree of board.h: HSE 24 MHz / 24 × 432 / 2 = 216 MHz.
fn clocks() -> Config {
    let mut config = Config::default();
    config.rcc.hse = Some(rcc::Hse { freq: Hertz(24_000_000), mode: rcc::HseMode::Oscillator });
    config.rcc.pll_src = rcc::PllSource::HSE;
    config.rcc.pll = Some(rcc::Pll {
        prediv: rcc::PllPreDiv::DIV24,
        mul: rcc::PllMul::MUL432,
        divp: Some(rcc::PllPDiv::DIV2),
        divq: Some(rcc::PllQDiv::DIV9),
        divr: None,
    });
    config.rcc.sys = rcc::Sysclk::PLL1_P;
    config.rcc.ahb_pre = rcc::AHBPrescaler::DIV1;
    config.rcc.apb1_pre = rcc::APBPrescaler::DIV4;
    config.rcc.apb2_pre = rcc::APBPrescaler::DIV2;
    config
}

/// The ICM-20689 on SPI1 with its chip select.
struct Imu<'d> {
    spi: Spi<'d, Blocking, spi::mode::Master>,
    cs: Output<'d>,
}

impl Imu<'_> {
    /// One register write.
    fn write(&mut self, register: u8, value: u8) -> Result<(), spi::Error> {
        self.cs.set_low();
        let result = self.spi.blocking_write(&[register, value]);
        self.cs.set_high();
        result
    }

    /// Reads `out.len() - 1` bytes from `register` into `out[1..]`.
    fn read(&mut self, register: u8, out: &mut [u8]) -> Result<(), spi::Error> {
        out.fill(0);
        out[0] = register | icm20689::READ_FLAG;
        self.cs.set_low();
        let result = self.spi.blocking_transfer_in_place(out);
        self.cs.set_high();
        result
    }

    /// Resets and configures the chip; false if it is not an ICM-20689.
    async fn start(&mut self) -> Result<bool, spi::Error> {
        self.write(icm20689::PWR_MGMT_1, icm20689::PWR_MGMT_1_RESET)?;
        // The datasheet's start-up time after a reset is 100 ms at most.
        Timer::after(Duration::from_millis(100)).await;
        let mut who = [0u8; 2];
        self.read(icm20689::WHO_AM_I, &mut who)?;
        if who[1] != icm20689::WHO_AM_I_VALUE {
            return Ok(false);
        }
        for (register, value) in icm20689::CONFIGURATION {
            self.write(register, value)?;
        }
        let mut fast = spi::Config::default();
        fast.mode = spi::MODE_3;
        fast.frequency = Hertz(IMU_SPI_READ_HZ);
        // The configuration is valid for SPI1, so this cannot fail.
        let _ = self.spi.set_config(&fast);
        Ok(true)
    }

    /// One burst of accelerometer, temperature and gyroscope.
    fn sample(&mut self) -> Option<ImuMeasurement> {
        let mut buffer = [0u8; BURST_LEN + 1];
        self.read(icm20689::ACCEL_XOUT_H, &mut buffer).ok()?;
        let mut burst = [0u8; BURST_LEN];
        burst.copy_from_slice(&buffer[1..]);
        Some(icm20689::decode_burst(&burst))
    }
}

#[embassy_executor::main]
async fn main(_spawner: Spawner) {
    let p = embassy_stm32::init(clocks());

    // The sensor rail first: without it the IMU does not answer.
    let _sensor_power = Output::new(p.PE3, Level::High, Speed::Low);
    Timer::after(Duration::from_millis(10)).await;

    let mut spi_config = spi::Config::default();
    spi_config.mode = spi::MODE_3;
    spi_config.frequency = Hertz(IMU_SPI_CONFIG_HZ);
    let spi = Spi::new_blocking(p.SPI1, p.PG11, p.PD7, p.PA6, spi_config);
    let mut imu = Imu { spi, cs: Output::new(p.PF2, Level::High, Speed::VeryHigh) };
    let imu_ok = imu.start().await.unwrap_or(false);

    // FMU_CH1..4 = motors 1..4: TIM1 channels 4, 3, 2, 1.
    let motors = SimplePwm::new(
        p.TIM1,
        Some(PwmPin::new(p.PE9, OutputType::PushPull)),
        Some(PwmPin::new(p.PE11, OutputType::PushPull)),
        Some(PwmPin::new(p.PA10, OutputType::PushPull)),
        Some(PwmPin::new(p.PE14, OutputType::PushPull)),
        Hertz(PWM_RATE_HZ),
        CountingMode::EdgeAlignedUp,
    );
    let max_duty = motors.max_duty_cycle();
    let stop = pwm::compare_value(pwm::PULSE_MIN_US, PWM_PERIOD_US, max_duty);
    let mut channels = motors.split();
    let mut outputs = [&mut channels.ch4, &mut channels.ch3, &mut channels.ch2, &mut channels.ch1];
    for output in outputs.iter_mut() {
        output.set_duty_cycle(stop);
        output.enable();
    }

    let safety_switch = Input::new(p.PE10, Pull::Up);

    let mut telemetry_config = usart::Config::default();
    telemetry_config.baudrate = TELEMETRY_BAUD;
    let mut tx_buffer = [0u8; 512];
    let mut rx_buffer = [0u8; 16];
    let mut telemetry =
        BufferedUart::new(p.USART2, p.PD6, p.PD5, &mut tx_buffer, &mut rx_buffer, Irqs, telemetry_config).ok();

    let config = CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::ZERO, yaw_rad: 0.0 });
    let Ok(mut cascade) = Cascade::new(config) else {
        // S500 is a valid airframe, so this cannot happen; stay disarmed if it did.
        loop {
            Timer::after(Duration::from_secs(1)).await;
        }
    };
    let range = SpeedRange { min_rpm: S500.rotor_speed_min_rpm, max_rpm: S500.rotor_speed_max_rpm };
    let mut link = TelemetryLink::new(SYSTEM_ID, CONTROL_RATE_HZ);
    let dt_s = 1.0 / CONTROL_RATE_HZ as f32;
    let mut armed = false;
    let mut step: u32 = 0;
    let mut ticker = Ticker::every(Duration::from_hz(u64::from(CONTROL_RATE_HZ)));
    loop {
        ticker.next().await;
        let inputs = SensorInputs { imu: if imu_ok { imu.sample() } else { None }, ..SensorInputs::default() };
        let out = cascade.update(&inputs, dt_s);
        // The motors stay stopped until the estimator has aligned and the
        // safety switch has been pressed; a missing IMU never arms.
        armed |= imu_ok && out.estimate.health.aligned && safety_switch.is_low();
        for (output, rotor_speed_rpm) in outputs.iter_mut().zip(out.rotor_speed_cmd_rpm) {
            let pulse_us = if armed { pwm::pulse_width_us(rotor_speed_rpm, range) } else { pwm::PULSE_MIN_US };
            output.set_duty_cycle(pwm::compare_value(pulse_us, PWM_PERIOD_US, max_duty));
        }
        if let Some(uart) = telemetry.as_mut() {
            // The 512-byte buffer holds several periods of frames at this
            // bit rate, so the write only copies; a line error drops a frame.
            link.after_step(step, &out, |frame| {
                let _ = uart.write(frame);
            });
        }
        step = step.wrapping_add(1);
    }
}
