//! The Pixhawk 4 board binary (FMUv5, STM32F765IIK6, Cortex-M7 at 216 MHz):
//! clocks; both IMUs (ICM-20689 and ICM-20602 on SPI1, each read by DMA at
//! each pulse of its own data-ready line and averaged over each control
//! period);
//! the barometer (MS5611 on SPI4), the magnetometer (IST8310 on I2C3) and
//! the GPS (u-blox on USART1, configured at start); the FMU outputs 1-4 on
//! TIM1 as PWM or DShot600; a fixed-rate control loop running the flight
//! code on every sensor the estimator fuses, behind the library's
//! [`Autopilot`] (arming and failsafes by its supervisor, the parameters);
//! MAVLink on TELEM1 both ways (telemetry out; commands, the ground
//! station's HEARTBEATs and the parameter protocol in, read by a task of
//! their own); and the parameters' record in the flash's last sector
//! (memory/pixhawk4.x). When a USB host opens the board's serial port
//! within [`HIL_WAIT_MS`] of power-up, it runs the hardware-in-the-loop
//! mode instead, the QEMU build's [`HilFirmware`], over USB CDC-ACM, and
//! never starts the motors. Compile-checked only: it has never run on a
//! board (see the crate's README for what is missing before it could fly).
//!
//! Every pin and chip is PX4's description of the board, PX4-Autopilot
//! `boards/px4/fmu-v5/` (the sensors' axes are in their modules):
//! - `nuttx-config/include/board.h`: HSE crystal 16 MHz ("X301: 16 MHz
//!   crystal", STM32_BOARD_XTAL; PX4's bootloader for the board runs on the
//!   same, OSC_FREQ 16 for TARGET_HW_PX4_FMU_V5 in its `hw_config.h`; an
//!   earlier version of board.h said 24 MHz with M = 24, N = 432, which
//!   gives the same clocks from a 24 MHz crystal only), PLL M = 8,
//!   N = 216, P = 2, Q = 9 (216 MHz SYSCLK, 48 MHz USB), APB1 = HCLK / 4,
//!   APB2 = HCLK / 2 (TIM1 at 216 MHz);
//!   SPI1 SCK PG11, MISO PA6, MOSI PD7; SPI4 SCK PE2, MISO PE13, MOSI
//!   PE6; I2C3 SCL PH7, SDA PH8; USART1 TX PB6, RX PB7; USART2 (TELEM1)
//!   TX PD5, RX PD6.
//! - `src/spi.cpp`: SPI1 holds the ICM-20689 (CS PF2, DRDY PB4) and the
//!   ICM-20602 (CS PF3, DRDY PC5), powered by PE3 (VDD_3V3_SENSORS_EN);
//!   SPI4 holds the MS5611 (CS PF10).
//! - `src/i2c.cpp` (PX4 v1.11, `PX4/Firmware`): I2C3 is the internal bus,
//!   where `init/rc.board_sensors` starts the internal IST8310 (`ist8310 -I`).
//! - `default.px4board`: GPS1 is `/dev/ttyS0`, NuttX's first serial port,
//!   USART1.
//! - `src/timer_config.cpp`: FMU_CH1 TIM1_CH4 PE14, FMU_CH2 TIM1_CH3 PA10,
//!   FMU_CH3 TIM1_CH2 PE11, FMU_CH4 TIM1_CH1 PE9 (and `board_config.h`'s
//!   BOARD_DSHOT_MOTOR_ASSIGNMENT {3, 2, 1, 0}, the same order).
//! - `nuttx-config/include/board_dma_map.h`: SPI1 RX DMA2 stream 0, TX
//!   DMA2 stream 3 (channel 3); TIM1_UP DMA2 stream 5 (channel 6, DShot).
//! - `src/board_config.h`: USB OTG FS with its VBUS sense on PA9 (its data
//!   lines are the OTG_FS peripheral's only pins, DM PA11 and DP PA12).
//!
//! On the Pixhawk 4 the MAIN OUT connector belongs to the PX4IO
//! co-processor; the FMU's own timers drive the FMU PWM OUT (AUX)
//! connector, which is what this binary writes. On the Pixhawk 4 Mini (the
//! same FMUv5 without an IO processor) those are the MAIN outputs.

#![no_std]
#![no_main]

use core::cell::RefCell;

use cortex_m::interrupt::Mutex;
use embassy_embedded_hal::flash::partition::BlockingPartition;
use embassy_executor::Spawner;
use embassy_stm32::exti::{self, ExtiInput};
use embassy_stm32::flash::{self, Flash};
use embassy_stm32::gpio::{Level, Output, OutputType, Pull, Speed};
use embassy_stm32::i2c::{self, I2c};
use embassy_stm32::mode::{Async, Blocking};
use embassy_stm32::spi::{self, Spi};
use embassy_stm32::time::Hertz;
use embassy_stm32::timer::Channel;
use embassy_stm32::timer::low_level::CountingMode;
use embassy_stm32::timer::simple_pwm::{PwmPin, SimplePwm};
use embassy_stm32::usart::{self, BufferedUart, BufferedUartRx};
use embassy_stm32::usb;
use embassy_stm32::{Config, Peri, bind_interrupts, dma, interrupt, peripherals, rcc};
use embassy_sync::blocking_mutex::Mutex as BlockingMutex;
use embassy_sync::blocking_mutex::raw::{CriticalSectionRawMutex, NoopRawMutex};
use embassy_sync::channel::Channel as MessageChannel;
use embassy_sync::mutex::Mutex as AsyncMutex;
use embassy_time::{Duration, Ticker, Timer, with_timeout};
use embassy_usb::UsbDevice;
use embassy_usb::class::cdc_acm::{self, CdcAcmClass};
use embedded_io::{Read, Write};
use embedded_io_async::ReadReady;
use quadftc_firmware::autopilot::Autopilot;
use quadftc_firmware::hil::HilFirmware;
use quadftc_firmware::imu::{self, PeriodAverage};
use quadftc_firmware::params::ParamStore;
use quadftc_firmware::pwm::{self, SpeedRange};
use quadftc_firmware::supervisor::{FailsafeConfig, Supervisor};
use quadftc_firmware::ubx::{GpsEvent, GpsReceiver, LocalFrame, StartUp};
use quadftc_firmware::{dshot, icm20602, icm20689, ist8310, ms5611};
use quadftc_flight::CascadeConfig;
use quadftc_flight::math::Vec3;
use quadftc_flight::measurements::{GpsMeasurement, ImuMeasurement, SensorInputs};
use quadftc_flight::trajectory::Trajectory;
use quadftc_flight::vehicle::S500;
use quadftc_hil::MavMessage;
use quadftc_hil::mavlink::{AsyncMavlinkReader, MavlinkVersion};
use quadftc_hil::wire::parse_used;
use {defmt_rtt as _, panic_probe as _};

bind_interrupts!(struct Irqs {
    USART1 => usart::BufferedInterruptHandler<peripherals::USART1>;
    USART2 => usart::BufferedInterruptHandler<peripherals::USART2>;
    EXTI4 => exti::InterruptHandler<interrupt::typelevel::EXTI4>;
    EXTI9_5 => exti::InterruptHandler<interrupt::typelevel::EXTI9_5>;
    DMA2_STREAM0 => dma::InterruptHandler<peripherals::DMA2_CH0>;
    DMA2_STREAM3 => dma::InterruptHandler<peripherals::DMA2_CH3>;
    DMA2_STREAM5 => dma::InterruptHandler<peripherals::DMA2_CH5>;
    OTG_FS => usb::InterruptHandler<peripherals::USB_OTG_FS>;
});

/// The flight code's control rate: its period is the Ts = 0.01 s the
/// estimator, the loops and the fault detector are tuned for `[Hz]`.
const CONTROL_RATE_HZ: u32 = 100;
/// The ESC protocol on the FMU outputs: PWM for a standard ESC (1000 to
/// 2000 µs at 400 Hz), DShot600 for a DShot ESC with the `dshot` feature.
/// Both are compiled in every build; the constant picks one.
const ESC_PROTOCOL: EscProtocol = if cfg!(feature = "dshot") { EscProtocol::Dshot600 } else { EscProtocol::Pwm };
/// PWM ESC update rate, the 400 Hz of PX4's multicopter default `[Hz]`.
const PWM_RATE_HZ: u32 = 400;
/// One PWM period `[µs]`.
const PWM_PERIOD_US: u32 = 1_000_000 / PWM_RATE_HZ;
/// TELEM1 bit rate: 921600 so a 40-byte ATTITUDE frame takes 0.4 ms of
/// line time (a SiK radio at 57600 would need 7 ms).
const TELEMETRY_BAUD: u32 = 921_600;
/// ICM-20689 and ICM-20602 SPI clock for register access (datasheets: 1 MHz) `[Hz]`.
const IMU_SPI_CONFIG_HZ: u32 = 1_000_000;
/// SPI clock for sensor reads (datasheets: 8 MHz for the ICM-20689, 10 MHz for the ICM-20602) `[Hz]`.
const IMU_SPI_READ_HZ: u32 = 8_000_000;
/// MS5611 SPI clock (datasheet: up to 20 MHz) `[Hz]`.
const BARO_SPI_HZ: u32 = 10_000_000;
/// IST8310 I2C clock (fast mode) `[Hz]`.
const MAG_I2C_HZ: u32 = 400_000;
/// An I2C transfer not done in this time is abandoned, so a stuck bus
/// costs one magnetometer sample, not the control loop `[ms]`.
const MAG_I2C_TIMEOUT_MS: u64 = 2;
/// MAVLink system id of the vehicle.
const SYSTEM_ID: u8 = 1;
/// TELEM1's receive buffer: a few of the longest frames the ground
/// station sends (PARAM_SET, COMMAND_LONG: under 50 bytes each) `[bytes]`.
const TELEMETRY_RX_BUFFER: usize = 256;
/// TELEM1's transmit buffer: several periods of frames at
/// [`TELEMETRY_BAUD`], so a write only copies `[bytes]`.
const TELEMETRY_TX_BUFFER: usize = 512;
/// Messages from the ground station waiting for the control loop, which
/// takes them all at each period.
const GROUND_STATION_QUEUE: usize = 8;
/// How long after power-up a USB host may open the serial port to select
/// the hardware-in-the-loop mode `[ms]`.
const HIL_WAIT_MS: u64 = 3_000;
/// USB full speed's largest bulk packet `[bytes]`.
const USB_PACKET: usize = 64;
/// The frames one received message may call for (a period's answer and
/// its telemetry, or the parameter list), sent once it is handled `[bytes]`.
const HIL_SEND_BUFFER: usize = 2048;
/// The board's USB identity: pid.codes' test vendor and product, until
/// quadftc has its own (a ground station sees a plain serial port).
const USB_VID_PID: (u16, u16) = (0x1209, 0x0001);

/// The board's USB device, on the OTG FS peripheral.
type UsbDriver = usb::Driver<'static, peripherals::USB_OTG_FS>;

/// What the ESCs on the FMU outputs speak.
#[derive(Clone, Copy, PartialEq, Eq)]
enum EscProtocol {
    /// Pulse width, [`PWM_RATE_HZ`].
    Pwm,
    /// DShot600, one frame per control period.
    Dshot600,
}

/// Each IMU's samples of the running control period, written at each
/// data-ready pulse by [`imu_task`], taken at each control step.
static IMU_PERIODS: Mutex<RefCell<[PeriodAverage; 2]>> =
    Mutex::new(RefCell::new([PeriodAverage::new(), PeriodAverage::new()]));

/// SPI1 and the IMUs' chip selects, shared by the two [`imu_task`]s once
/// the IMUs are configured.
static IMU_BUS: AsyncMutex<CriticalSectionRawMutex, Option<ImuBus>> = AsyncMutex::new(None);

/// The ground station's messages read on TELEM1 by [`telemetry_rx_task`],
/// taken by the control loop at each period.
static GROUND_STATION: MessageChannel<CriticalSectionRawMutex, MavMessage, GROUND_STATION_QUEUE> =
    MessageChannel::new();

unsafe extern "C" {
    /// The parameters' flash sector, from memory/pixhawk4.x.
    static _params_start: u8;
    /// Its end.
    static _params_end: u8;
}

/// The parameters' sector as an offset into the flash and a length, as
/// the flash driver counts them `[bytes]`.
fn params_sector() -> (u32, u32) {
    let start = (&raw const _params_start) as u32;
    let end = (&raw const _params_end) as u32;
    (start - flash::FLASH_BASE as u32, end - start)
}

/// The clock tree of board.h: HSE 16 MHz / 8 × 216 / 2 = 216 MHz.
fn clocks() -> Config {
    let mut config = Config::default();
    config.rcc.hse = Some(rcc::Hse { freq: Hertz(16_000_000), mode: rcc::HseMode::Oscillator });
    config.rcc.pll_src = rcc::PllSource::HSE;
    config.rcc.pll = Some(rcc::Pll {
        prediv: rcc::PllPreDiv::DIV8,
        mul: rcc::PllMul::MUL216,
        divp: Some(rcc::PllPDiv::DIV2),
        divq: Some(rcc::PllQDiv::DIV9),
        divr: None,
    });
    config.rcc.sys = rcc::Sysclk::PLL1_P;
    config.rcc.ahb_pre = rcc::AHBPrescaler::DIV1;
    config.rcc.apb1_pre = rcc::APBPrescaler::DIV4;
    config.rcc.apb2_pre = rcc::APBPrescaler::DIV2;
    // USB takes its 48 MHz from the PLL's Q output.
    config.rcc.mux.clk48sel = rcc::mux::Clk48sel::PLL1_Q;
    config
}

/// The two IMUs of SPI1.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Chip {
    /// The ICM-20689.
    Primary,
    /// The ICM-20602.
    Secondary,
}

/// SPI1 (DMA) with the IMUs' chip selects.
struct ImuBus {
    spi: Spi<'static, Async, spi::mode::Master>,
    cs_primary: Output<'static>,
    cs_secondary: Output<'static>,
}

impl ImuBus {
    fn cs(&mut self, chip: Chip) -> &mut Output<'static> {
        match chip {
            Chip::Primary => &mut self.cs_primary,
            Chip::Secondary => &mut self.cs_secondary,
        }
    }

    /// One register write.
    async fn write(&mut self, chip: Chip, register: u8, value: u8) -> Result<(), spi::Error> {
        self.cs(chip).set_low();
        let result = self.spi.write(&[register, value]).await;
        self.cs(chip).set_high();
        result
    }

    /// Reads `out.len() - 1` bytes from `register` into `out[1..]`.
    async fn read(&mut self, chip: Chip, register: u8, out: &mut [u8]) -> Result<(), spi::Error> {
        out.fill(0);
        out[0] = register | icm20689::READ_FLAG;
        self.cs(chip).set_low();
        let result = self.spi.transfer_in_place(out).await;
        self.cs(chip).set_high();
        result
    }

    /// Resets and configures one chip, its data-ready pulse on; false if
    /// the chip does not answer with its WHO_AM_I.
    async fn start(&mut self, chip: Chip) -> Result<bool, spi::Error> {
        let (who_am_i, configuration) = match chip {
            Chip::Primary => (icm20689::WHO_AM_I_VALUE, &icm20689::CONFIGURATION),
            Chip::Secondary => (icm20602::WHO_AM_I_VALUE, &icm20602::CONFIGURATION),
        };
        self.write(chip, icm20689::PWR_MGMT_1, icm20689::PWR_MGMT_1_RESET).await?;
        // The datasheets' start-up time after a reset is 100 ms at most.
        Timer::after(Duration::from_millis(100)).await;
        let mut who = [0u8; 2];
        self.read(chip, icm20689::WHO_AM_I, &mut who).await?;
        if who[1] != who_am_i {
            return Ok(false);
        }
        for &(register, value) in configuration.iter().chain(imu::DATA_READY_INTERRUPT.iter()) {
            self.write(chip, register, value).await?;
        }
        Ok(true)
    }

    /// One burst of accelerometer, temperature and gyroscope.
    async fn sample(&mut self, chip: Chip) -> Option<ImuMeasurement> {
        let mut buffer = [0u8; icm20689::BURST_LEN + 1];
        self.read(chip, icm20689::ACCEL_XOUT_H, &mut buffer).await.ok()?;
        let mut burst = [0u8; icm20689::BURST_LEN];
        burst.copy_from_slice(&buffer[1..]);
        Some(icm20689::decode_burst(&burst))
    }
}

/// Reads one IMU at each of its own data-ready pulses (1 kHz, from the
/// chip's own clock) into its slot of [`IMU_PERIODS`], the SPI bus shared
/// with the other IMU's task through [`IMU_BUS`] (a read holds it for about
/// 20 µs of the millisecond). Each chip's samples are its own: none read
/// twice or missed because the other chip's clock drifts. A pulse that does
/// not come is a sample missing, so a lost line or a chip gone quiet shows
/// as a short count, which [`imu::select`] falls over on.
#[embassy_executor::task(pool_size = 2)]
async fn imu_task(chip: Chip, mut data_ready: ExtiInput<'static, Async>) {
    let slot = match chip {
        Chip::Primary => 0,
        Chip::Secondary => 1,
    };
    loop {
        data_ready.wait_for_rising_edge().await;
        let sample = match IMU_BUS.lock().await.as_mut() {
            Some(bus) => bus.sample(chip).await,
            None => None,
        };
        if let Some(sample) = sample {
            cortex_m::interrupt::free(|cs| IMU_PERIODS.borrow(cs).borrow_mut()[slot].push(sample));
        }
    }
}

/// Reads TELEM1: each checksummed frame of a message quadftc uses goes to
/// [`GROUND_STATION`]; other frames are skipped. When the queue is full
/// (a flood, or the loop stalled by a flash erase) the message is
/// dropped: a ground station repeats what goes unanswered.
#[embassy_executor::task]
async fn telemetry_rx_task(rx: BufferedUartRx<'static>) {
    let mut reader = AsyncMavlinkReader::new(rx);
    loop {
        // A line error costs the frame it hit.
        if let Ok(raw) = reader.read_raw_message::<MavMessage>(MavlinkVersion::V2).await
            && let Some(message) = parse_used(raw.message_id(), raw.payload())
        {
            let _ = GROUND_STATION.try_send(message);
        }
    }
}

/// Runs the USB device: enumeration, the control requests.
#[embassy_executor::task]
async fn usb_task(mut device: UsbDevice<'static, UsbDriver>) -> ! {
    device.run().await
}

/// The USB serial port, or `None` when a buffer was already taken.
fn usb_serial(
    otg: Peri<'static, peripherals::USB_OTG_FS>,
    dp: Peri<'static, peripherals::PA12>,
    dm: Peri<'static, peripherals::PA11>,
    spawner: Spawner,
) -> Option<CdcAcmClass<'static, UsbDriver>> {
    let ep_out = cortex_m::singleton!(: [u8; 256] = [0; 256])?;
    let config_descriptor = cortex_m::singleton!(: [u8; 256] = [0; 256])?;
    let bos_descriptor = cortex_m::singleton!(: [u8; 256] = [0; 256])?;
    let msos_descriptor = cortex_m::singleton!(: [u8; 0] = [])?;
    let control = cortex_m::singleton!(: [u8; 64] = [0; 64])?;
    let state = cortex_m::singleton!(: cdc_acm::State<'static> = cdc_acm::State::new())?;
    let mut otg_config = usb::Config::default();
    // The board is powered by its power module as well as by USB.
    otg_config.vbus_detection = true;
    let driver = usb::Driver::new_fs(otg, Irqs, dp, dm, ep_out, otg_config);
    let mut config = embassy_usb::Config::new(USB_VID_PID.0, USB_VID_PID.1);
    config.manufacturer = Some("quadftc");
    config.product = Some("quadftc Pixhawk 4");
    let mut builder =
        embassy_usb::Builder::new(driver, config, config_descriptor, bos_descriptor, msos_descriptor, control);
    let class = CdcAcmClass::new(&mut builder, state, USB_PACKET as u16);
    if let Ok(task) = usb_task(builder.build()) {
        spawner.spawn(task);
    }
    Some(class)
}

/// Whether a USB host opens the serial port (sets DTR) within [`HIL_WAIT_MS`].
async fn host_opened(class: &mut CdcAcmClass<'static, UsbDriver>) -> bool {
    let opened = async {
        class.wait_connection().await;
        while !class.dtr() {
            Timer::after(Duration::from_millis(10)).await;
        }
    };
    with_timeout(Duration::from_millis(HIL_WAIT_MS), opened).await.is_ok()
}

/// The hardware-in-the-loop mode: the flight code of `config` answers the
/// host's simulator over USB, as the QEMU build does over its UART. A
/// frame with a bad checksum, or of a message quadftc does not use, is
/// skipped; a disconnection waits for the host to come back.
async fn fly_in_the_loop(class: CdcAcmClass<'static, UsbDriver>, config: CascadeConfig) -> ! {
    let dt_s = 1.0 / CONTROL_RATE_HZ as f32;
    let Ok(mut firmware) = HilFirmware::new(config, dt_s, SYSTEM_ID, FailsafeConfig::default()) else {
        // S500 is a valid airframe, so this cannot happen.
        loop {
            Timer::after(Duration::from_secs(1)).await;
        }
    };
    let (mut sender, receiver) = class.split();
    let Some(buffer) = cortex_m::singleton!(: [u8; USB_PACKET] = [0; USB_PACKET]) else {
        loop {
            Timer::after(Duration::from_secs(1)).await;
        }
    };
    let mut reader = AsyncMavlinkReader::new(receiver.into_buffered(buffer));
    let mut out = [0u8; HIL_SEND_BUFFER];
    loop {
        let raw = match reader.read_raw_message::<MavMessage>(MavlinkVersion::V2).await {
            Ok(raw) => raw,
            Err(_) => {
                reader.get_mut().wait_connection().await;
                continue;
            }
        };
        let Some(message) = parse_used(raw.message_id(), raw.payload()) else { continue };
        let mut len = 0;
        // A frame that does not fit is dropped; the simulator sends the period again.
        firmware.receive(&message, |frame| {
            if let Some(slot) = out.get_mut(len..len + frame.len()) {
                slot.copy_from_slice(frame);
                len += frame.len();
            }
        });
        let sent = embedded_io_async::Write::write_all(&mut sender, &out[..len]).await;
        if sent.is_ok() && len > 0 && len % USB_PACKET == 0 {
            // A short packet ends the transfer for the host.
            let _ = sender.write_packet(&[]).await;
        }
    }
}

/// The MS5611 on SPI4.
struct Barometer {
    spi: Spi<'static, Blocking, spi::mode::Master>,
    cs: Output<'static>,
    calibration: Option<ms5611::Calibration>,
    conversions: ms5611::Alternation,
    zero: Option<ms5611::BarometricAltitude>,
}

impl Barometer {
    /// One command, and the bytes that answer it into `answer`.
    fn command(&mut self, command: u8, answer: &mut [u8]) -> Result<(), spi::Error> {
        self.cs.set_low();
        let mut result = self.spi.blocking_write(&[command]);
        if result.is_ok() && !answer.is_empty() {
            answer.fill(0);
            result = self.spi.blocking_transfer_in_place(answer);
        }
        self.cs.set_high();
        result
    }

    /// Resets the chip and reads its calibration; none if the PROM fails
    /// its CRC or no chip answers.
    async fn start(&mut self) {
        if self.command(ms5611::RESET, &mut []).is_err() {
            return;
        }
        Timer::after(Duration::from_micros(u64::from(ms5611::RESET_TIME_US))).await;
        let mut prom = [0u16; 8];
        for (i, word) in prom.iter_mut().enumerate() {
            let mut bytes = [0u8; 2];
            if self.command(ms5611::PROM_READ + 2 * i as u8, &mut bytes).is_err() {
                return;
            }
            *word = u16::from_be_bytes(bytes);
        }
        self.calibration = ms5611::Calibration::from_prom(prom).ok();
        if self.calibration.is_some() {
            let command = self.conversions.start();
            let _ = self.command(command, &mut []);
        }
    }

    /// Once per control period: the finished conversion's result, then the
    /// next conversion started. The barometric altitude when the finished
    /// one was a pressure, zeroed at the first `[m]`.
    fn step(&mut self) -> Option<f32> {
        let calibration = self.calibration?;
        let mut adc = [0u8; 3];
        let read = self.command(ms5611::ADC_READ, &mut adc);
        let reading = read.ok().and_then(|()| self.conversions.finish(&calibration, ms5611::adc_value(adc)));
        let command = self.conversions.start();
        let _ = self.command(command, &mut []);
        let pressure_pa = reading?.pressure_pa as f32;
        let zero = *self.zero.get_or_insert(ms5611::BarometricAltitude::zeroed_at(pressure_pa));
        Some(zero.altitude_m(pressure_pa))
    }
}

/// The u-blox receiver on USART1.
struct Gps<'d> {
    uart: BufferedUart<'d>,
    receiver: GpsReceiver,
    frame: Option<LocalFrame>,
}

impl Gps<'_> {
    /// The start-up configuration: the port at each rate a receiver may
    /// start at (and at the new rate, for one already moved), then the rest.
    async fn configure(&mut self) {
        let start = StartUp::new();
        let [port, rest @ ..] = start.frames();
        for baud in ms_rates() {
            if self.uart.set_baudrate(baud).is_ok() {
                let _ = self.uart.write_all(port);
                let _ = self.uart.flush();
                // The receiver applies the new rate after its acknowledgement.
                Timer::after(Duration::from_millis(100)).await;
            }
        }
        let _ = self.uart.set_baudrate(quadftc_firmware::ubx::BAUD_RATE);
        for frame in rest {
            let _ = self.uart.write_all(frame);
        }
        let _ = self.uart.flush();
    }

    /// The newest usable fix among the bytes received since the last call,
    /// in the local frame (its origin the first usable fix).
    fn step(&mut self) -> Option<GpsMeasurement> {
        let mut newest = None;
        let mut chunk = [0u8; 64];
        while matches!(self.uart.read_ready(), Ok(true)) {
            let Ok(n) = self.uart.read(&mut chunk) else { break };
            self.receiver.feed(&chunk[..n], |event| match event {
                GpsEvent::Solution(fix) if fix.usable() => newest = Some(fix),
                GpsEvent::Solution(_) => {}
                GpsEvent::Acknowledged(class, id) => defmt::info!("u-blox accepted {=u8:x} {=u8:x}", class, id),
                GpsEvent::Refused(class, id) => defmt::warn!("u-blox refused {=u8:x} {=u8:x}", class, id),
            });
        }
        let fix = newest?;
        let frame = *self.frame.get_or_insert(LocalFrame::at(fix));
        Some(frame.measurement(&fix))
    }
}

/// The rates the port configuration is sent at: each start rate, then
/// the new rate.
fn ms_rates() -> [u32; 3] {
    let [a, b] = quadftc_firmware::ubx::START_BAUD_RATES;
    [a, b, quadftc_firmware::ubx::BAUD_RATE]
}

/// The four ESC outputs on TIM1 (motor i on FMU_CH(i+1)).
struct Motors<'d> {
    timer: SimplePwm<'d, peripherals::TIM1>,
    dma: Peri<'d, peripherals::DMA2_CH5>,
    range: SpeedRange,
}

/// TIM1's channel of each motor: FMU_CH1..4 are TIM1 channels 4, 3, 2, 1.
const MOTOR_CHANNELS: [Channel; 4] = [Channel::Ch4, Channel::Ch3, Channel::Ch2, Channel::Ch1];

impl Motors<'_> {
    /// Writes the rotor speed commands, or stops every motor (`None`).
    async fn write(&mut self, rotor_speed_cmd_rpm: Option<[f32; 4]>) {
        match ESC_PROTOCOL {
            EscProtocol::Pwm => {
                let max_duty = self.timer.max_duty_cycle();
                for (motor, &channel) in MOTOR_CHANNELS.iter().enumerate() {
                    let pulse_us = rotor_speed_cmd_rpm
                        .map_or(pwm::PULSE_MIN_US, |speeds| pwm::pulse_width_us(speeds[motor], self.range));
                    self.timer.channel(channel).set_duty_cycle(pwm::compare_value(pulse_us, PWM_PERIOD_US, max_duty));
                }
            }
            EscProtocol::Dshot600 => {
                // Frames indexed by compare register, CCR1 first.
                let mut frames = [dshot::frame(None, self.range); dshot::CHANNELS];
                for (motor, &channel) in MOTOR_CHANNELS.iter().enumerate() {
                    frames[channel.index()] = dshot::frame(rotor_speed_cmd_rpm.map(|speeds| speeds[motor]), self.range);
                }
                let ticks_per_bit = self.timer.max_duty_cycle().min(u32::from(u16::MAX)) as u16;
                let burst = dshot::burst(frames, ticks_per_bit);
                self.timer
                    .waveform_up_multi_channel(self.dma.reborrow(), Irqs, Channel::Ch1, Channel::Ch4, &burst)
                    .await;
            }
        }
    }
}

#[embassy_executor::main]
async fn main(spawner: Spawner) {
    let p = embassy_stm32::init(clocks());

    // The parameters saved in the flash's last sector, or the defaults:
    // the HIL mode flies them too.
    let mut config = CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::zeros(), yaw_rad: 0.0 });
    let flash = BlockingMutex::<NoopRawMutex, _>::new(RefCell::new(Flash::new_blocking(p.FLASH)));
    let (params_offset, params_len) = params_sector();
    let mut params = ParamStore::new(BlockingPartition::new(&flash, params_offset, params_len));
    match params.load() {
        Ok(Some(saved)) => {
            saved.apply(&mut config);
            defmt::info!("parameters loaded from flash");
        }
        Ok(None) => defmt::info!("no saved parameters: the defaults"),
        Err(_) => defmt::warn!("the parameters' sector cannot be read: the defaults"),
    }

    // A USB host that opens the serial port at power-up selects the
    // hardware-in-the-loop mode; the motors' timer is then never started.
    if let Some(mut class) = usb_serial(p.USB_OTG_FS, p.PA12, p.PA11, spawner)
        && host_opened(&mut class).await
    {
        defmt::info!("USB host: hardware in the loop");
        fly_in_the_loop(class, config).await;
    }

    // The sensor rail first: without it the IMUs do not answer.
    let _sensor_power = Output::new(p.PE3, Level::High, Speed::Low);
    Timer::after(Duration::from_millis(10)).await;

    let mut spi_config = spi::Config::default();
    spi_config.mode = spi::MODE_3;
    spi_config.frequency = Hertz(IMU_SPI_CONFIG_HZ);
    let spi = Spi::new(p.SPI1, p.PG11, p.PD7, p.PA6, p.DMA2_CH3, p.DMA2_CH0, Irqs, spi_config);
    let mut imus = ImuBus {
        spi,
        cs_primary: Output::new(p.PF2, Level::High, Speed::VeryHigh),
        cs_secondary: Output::new(p.PF3, Level::High, Speed::VeryHigh),
    };
    let chips_ok =
        [imus.start(Chip::Primary).await.unwrap_or(false), imus.start(Chip::Secondary).await.unwrap_or(false)];
    defmt::info!("ICM-20689 {}, ICM-20602 {}", chips_ok[0], chips_ok[1]);
    let mut fast = spi_config;
    fast.frequency = Hertz(IMU_SPI_READ_HZ);
    // The configuration is valid for SPI1, so this cannot fail.
    let _ = imus.spi.set_config(&fast);
    *IMU_BUS.lock().await = Some(imus);
    // Each chip at its own data-ready line: the ICM-20689's PB4, the ICM-20602's PC5.
    if chips_ok[0]
        && let Ok(task) = imu_task(Chip::Primary, ExtiInput::new(p.PB4, p.EXTI4, Pull::None, Irqs))
    {
        spawner.spawn(task);
    }
    if chips_ok[1]
        && let Ok(task) = imu_task(Chip::Secondary, ExtiInput::new(p.PC5, p.EXTI5, Pull::None, Irqs))
    {
        spawner.spawn(task);
    }

    let mut baro_config = spi::Config::default();
    baro_config.mode = spi::MODE_0;
    baro_config.frequency = Hertz(BARO_SPI_HZ);
    let mut barometer = Barometer {
        spi: Spi::new_blocking(p.SPI4, p.PE2, p.PE6, p.PE13, baro_config),
        cs: Output::new(p.PF10, Level::High, Speed::VeryHigh),
        calibration: None,
        conversions: ms5611::Alternation::new(),
        zero: None,
    };
    barometer.start().await;
    defmt::info!("MS5611 calibration {}", barometer.calibration.is_some());

    let mut mag_config = i2c::Config::default();
    mag_config.frequency = Hertz(MAG_I2C_HZ);
    mag_config.timeout = Duration::from_millis(MAG_I2C_TIMEOUT_MS);
    // Reset, configuration and self-test, blocking for about 90 ms before the control loop starts.
    let mut chip = ist8310::Ist8310::new(I2c::new_blocking(p.I2C3, p.PH7, p.PH8, mag_config));
    let mut magnetometer = match chip.start(&mut embassy_time::Delay) {
        Ok(field) => {
            defmt::info!("IST8310 true, self-test passed, field {} {} {} uT", field.x, field.y, field.z);
            Some(chip)
        }
        Err(error) => {
            defmt::warn!("IST8310 false: {}", defmt::Debug2Format(&error));
            None
        }
    };

    let mut gps_config = usart::Config::default();
    gps_config.baudrate = quadftc_firmware::ubx::BAUD_RATE;
    let (mut gps_tx, mut gps_rx) = ([0u8; 128], [0u8; 512]);
    let gps_uart = BufferedUart::new(p.USART1, p.PB7, p.PB6, &mut gps_tx, &mut gps_rx, Irqs, gps_config).ok();
    let mut gps = gps_uart.map(|uart| Gps { uart, receiver: GpsReceiver::new(), frame: None });
    if let Some(gps) = gps.as_mut() {
        gps.configure().await;
    }

    // FMU_CH1..4 = motors 1..4: TIM1 channels 4, 3, 2, 1.
    let output_rate = match ESC_PROTOCOL {
        EscProtocol::Pwm => Hertz(PWM_RATE_HZ),
        EscProtocol::Dshot600 => Hertz(dshot::BIT_RATE_HZ),
    };
    let mut timer = SimplePwm::new(
        p.TIM1,
        Some(PwmPin::new(p.PE9, OutputType::PushPull)),
        Some(PwmPin::new(p.PE11, OutputType::PushPull)),
        Some(PwmPin::new(p.PA10, OutputType::PushPull)),
        Some(PwmPin::new(p.PE14, OutputType::PushPull)),
        output_rate,
        CountingMode::EdgeAlignedUp,
    );
    for channel in MOTOR_CHANNELS {
        timer.channel(channel).set_duty_cycle(0);
        timer.channel(channel).enable();
    }
    let range = SpeedRange { min_rpm: S500.rotor_speed_min_rpm, max_rpm: S500.rotor_speed_max_rpm };
    let mut motors = Motors { timer, dma: p.DMA2_CH5, range };
    motors.write(None).await;

    let mut telemetry_config = usart::Config::default();
    telemetry_config.baudrate = TELEMETRY_BAUD;
    // The receive half goes to a task of its own, so its buffers live as long as the program.
    let tx_buffer = cortex_m::singleton!(: [u8; TELEMETRY_TX_BUFFER] = [0; TELEMETRY_TX_BUFFER]);
    let rx_buffer = cortex_m::singleton!(: [u8; TELEMETRY_RX_BUFFER] = [0; TELEMETRY_RX_BUFFER]);
    let mut telemetry_tx = None;
    if let (Some(tx_buffer), Some(rx_buffer)) = (tx_buffer, rx_buffer)
        && let Ok(uart) = BufferedUart::new(p.USART2, p.PD6, p.PD5, tx_buffer, rx_buffer, Irqs, telemetry_config)
    {
        let (tx, rx) = uart.split();
        telemetry_tx = Some(tx);
        if let Ok(task) = telemetry_rx_task(rx) {
            spawner.spawn(task);
        }
    }

    let dt_s = 1.0 / CONTROL_RATE_HZ as f32;
    let supervisor = Supervisor::new(FailsafeConfig::default());
    let Ok(mut autopilot) = Autopilot::new(config, dt_s, SYSTEM_ID, supervisor) else {
        // S500 is a valid airframe, so this cannot happen; stay disarmed if it did.
        loop {
            Timer::after(Duration::from_secs(1)).await;
        }
    };
    let expected_samples = imu::expected_samples(CONTROL_RATE_HZ);
    let mag_every = ist8310::MEASUREMENT_TIME_MS * CONTROL_RATE_HZ / 1000;
    let mut periods: u64 = 0;
    let mut ticker = Ticker::every(Duration::from_hz(u64::from(CONTROL_RATE_HZ)));
    loop {
        ticker.next().await;
        // A line error drops the rest of a frame (the buffer holds several
        // periods of frames, so a write only copies).
        let mut send = |frame: &[u8]| {
            if let Some(uart) = telemetry_tx.as_mut() {
                let _ = uart.write(frame);
            }
        };
        while let Ok(message) = GROUND_STATION.try_receive() {
            autopilot.receive(&message, &mut send);
        }
        // Parameters are set only with the motors stopped, so the sector's
        // erase (seconds, the flash stalled) never happens in flight.
        if let Some(set) = autopilot.take_unsaved_params()
            && params.save(&set).is_err()
        {
            defmt::warn!("the parameters could not be saved");
        }
        let [primary, secondary] =
            cortex_m::interrupt::free(|cs| IMU_PERIODS.borrow(cs).borrow_mut().each_mut().map(PeriodAverage::take));
        let imu = imu::select(primary, secondary, expected_samples).map(|(sample, _)| sample);
        let inputs = SensorInputs {
            imu,
            magnetic_field_body_ut: if periods % u64::from(mag_every.max(1)) == 0 {
                magnetometer.as_mut().and_then(ist8310::Ist8310::step)
            } else {
                None
            },
            gps: gps.as_mut().and_then(Gps::step),
            sonar_range_m: None,
            barometer_altitude_m: barometer.step(),
        };
        // The flight time, the supervisor's clock: each sensor's sample
        // belongs to the period it was read in.
        let time_s = periods as f64 / f64::from(CONTROL_RATE_HZ);
        let flown = autopilot.fly(time_s, &inputs, None, dt_s);
        motors.write(autopilot.motors_on().then_some(flown.out.rotor_speed_cmd_rpm)).await;
        autopilot.report(&flown, &mut send);
        periods += 1;
    }
}
