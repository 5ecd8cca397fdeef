//! The flight code's tunable values as MAVLink parameters (the parameter
//! protocol: PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET, each
//! answered with PARAM_VALUE), and their record in flash, written through
//! the `embedded-storage` NOR-flash traits that embassy-stm32's flash
//! driver implements (host-tested with [`RamFlash`]).
//!
//! Every value travels as MAVLink's REAL32, switches as 0 or 1 and the
//! rate loop as its code, so that no ground station has to know how an
//! autopilot packs integers into the float.

use embedded_storage::nor_flash::{NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash};
use quadftc_flight::CascadeConfig;
use quadftc_flight::rate_loop::RateLoopKind;
use quadftc_hil::MavMessage;
use quadftc_hil::mavlink::dialects::common::{MavParamType, PARAM_VALUE_DATA};

/// Length of a parameter's name on the wire `[bytes]`.
pub const NAME_LEN: usize = 16;

/// One parameter: its MAVLink name and range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    /// Its name, at most 16 characters.
    pub name: &'static str,
    /// Smallest value accepted.
    pub min: f32,
    /// Largest value accepted.
    pub max: f32,
    /// Only whole numbers (switches, codes).
    pub whole: bool,
}

/// The parameters, in the order of their index.
pub const PARAMS: [ParamSpec; 5] = [
    // FdiConfig::enabled.
    ParamSpec { name: "FDI_ENABLE", min: 0.0, max: 1.0, whole: true },
    // FdiConfig::rate_jump_threshold_radps (both axes), in °/s as section 4.4 gives it.
    ParamSpec { name: "FDI_THRESH_DPS", min: 0.5, max: 20.0, whole: false },
    // FdiConfig::identification_hold_s: detection to the loss being used.
    ParamSpec { name: "FDI_DELAY_S", min: 0.0, max: 1.0, whole: false },
    // CascadeConfig::rate_loop: 0 the sliding mode of eqs. (14)-(19), 1 the PID.
    ParamSpec { name: "RATE_LOOP", min: 0.0, max: 1.0, whole: true },
    // EmergencyConfig::enabled: section 2's emergency landing logic.
    ParamSpec { name: "EMERG_ENABLE", min: 0.0, max: 1.0, whole: true },
];

/// How many parameters there are.
pub const PARAM_COUNT: usize = PARAMS.len();

/// Why a parameter was not set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamError {
    /// No parameter has this name.
    Unknown,
    /// The value is outside the parameter's range, not whole where it
    /// must be, or not finite.
    OutOfRange,
}

/// The values of [`PARAMS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    values: [f32; PARAM_COUNT],
}

impl Params {
    /// The values `config` flies with.
    pub fn of(config: &CascadeConfig) -> Self {
        let switch = |on: bool| if on { 1.0 } else { 0.0 };
        let rate_loop = match config.rate_loop {
            RateLoopKind::SlidingMode => 0.0,
            RateLoopKind::Pid => 1.0,
        };
        Params {
            values: [
                switch(config.fdi.enabled),
                config.fdi.rate_jump_threshold_radps[0].to_degrees(),
                config.fdi.identification_hold_s,
                rate_loop,
                switch(config.emergency.enabled),
            ],
        }
    }

    /// Writes the values into `config`.
    pub fn apply(&self, config: &mut CascadeConfig) {
        let [fdi, threshold_dps, delay_s, rate_loop, emergency] = self.values;
        config.fdi.enabled = fdi != 0.0;
        config.fdi.rate_jump_threshold_radps = [threshold_dps.to_radians(); 2];
        config.fdi.identification_hold_s = delay_s;
        config.rate_loop = if rate_loop == 0.0 { RateLoopKind::SlidingMode } else { RateLoopKind::Pid };
        config.emergency.enabled = emergency != 0.0;
    }

    /// The value of parameter `index`.
    pub fn get(&self, index: usize) -> Option<f32> {
        self.values.get(index).copied()
    }

    /// The index of the parameter named `name`.
    pub fn index_of(name: &str) -> Option<usize> {
        PARAMS.iter().position(|spec| spec.name == name)
    }

    /// Sets parameter `name` to `value`; returns its index.
    pub fn set(&mut self, name: &str, value: f32) -> Result<usize, ParamError> {
        let index = Self::index_of(name).ok_or(ParamError::Unknown)?;
        let spec = &PARAMS[index];
        let whole = !spec.whole || libm::roundf(value) == value;
        if !(spec.min..=spec.max).contains(&value) || !whole {
            return Err(ParamError::OutOfRange);
        }
        self.values[index] = value;
        Ok(index)
    }

    /// PARAM_VALUE of parameter `index`.
    pub fn value_message(&self, index: usize) -> Option<MavMessage> {
        let spec = PARAMS.get(index)?;
        let mut param_id = [0u8; NAME_LEN];
        param_id[..spec.name.len()].copy_from_slice(spec.name.as_bytes());
        Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: self.values[index],
            param_count: PARAM_COUNT as u16,
            param_index: index as u16,
            param_id: param_id.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }))
    }

    /// The flash record: a magic word, the count, the values (little
    /// endian) and a CRC-32 of all of it.
    pub fn to_record(&self) -> [u8; RECORD_LEN] {
        let mut record = [0u8; RECORD_LEN];
        record[..4].copy_from_slice(&RECORD_MAGIC.to_le_bytes());
        record[4..8].copy_from_slice(&(PARAM_COUNT as u32).to_le_bytes());
        for (slot, value) in record[8..RECORD_LEN - 4].chunks_exact_mut(4).zip(self.values) {
            slot.copy_from_slice(&value.to_le_bytes());
        }
        let crc = crc32(&record[..RECORD_LEN - 4]);
        record[RECORD_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
        record
    }

    /// The values of a record, unless it is blank, of another layout,
    /// corrupt, or holds a value out of its range.
    pub fn from_record(record: &[u8; RECORD_LEN]) -> Option<Self> {
        let word = |at: usize| u32::from_le_bytes([record[at], record[at + 1], record[at + 2], record[at + 3]]);
        if word(0) != RECORD_MAGIC
            || word(4) != PARAM_COUNT as u32
            || word(RECORD_LEN - 4) != crc32(&record[..RECORD_LEN - 4])
        {
            return None;
        }
        let mut params = Params { values: [0.0; PARAM_COUNT] };
        for (index, spec) in PARAMS.iter().enumerate() {
            params.set(spec.name, f32::from_bits(word(8 + 4 * index))).ok()?;
        }
        Some(params)
    }
}

/// "QFTP", the first word of a parameter record.
const RECORD_MAGIC: u32 = u32::from_le_bytes(*b"QFTP");
/// A record's length: magic, count, values, CRC `[bytes]`.
pub const RECORD_LEN: usize = 12 + 4 * PARAM_COUNT;
/// The largest write granularity [`ParamStore`] pads a record to `[bytes]`.
const MAX_WRITE_SIZE: usize = 256;

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = crc_any::CRCu32::crc32();
    crc.digest(bytes);
    crc.get_crc()
}

/// The parameters' record at the start of a flash region (the board binary
/// gives it a sector of its own).
#[derive(Debug)]
pub struct ParamStore<F> {
    flash: F,
}

impl<F: NorFlash> ParamStore<F> {
    /// The store on `flash`.
    pub fn new(flash: F) -> Self {
        ParamStore { flash }
    }

    /// The saved values, or `None` when the region holds no valid record
    /// (blank, never saved, or corrupt): the caller keeps its defaults.
    pub fn load(&mut self) -> Result<Option<Params>, NorFlashErrorKind> {
        let mut record = [0u8; RECORD_LEN];
        self.flash.read(0, &mut record).map_err(|e| e.kind())?;
        Ok(Params::from_record(&record))
    }

    /// Erases the region's first sector and writes `params`' record.
    pub fn save(&mut self, params: &Params) -> Result<(), NorFlashErrorKind> {
        // The record padded with erased bytes to the flash's write granularity
        // (4 bytes on the STM32F7, up to 256 on other parts).
        let mut padded = [0xFF; MAX_WRITE_SIZE];
        let padded =
            padded.get_mut(..RECORD_LEN.next_multiple_of(F::WRITE_SIZE)).ok_or(NorFlashErrorKind::NotAligned)?;
        padded[..RECORD_LEN].copy_from_slice(&params.to_record());
        self.flash.erase(0, F::ERASE_SIZE as u32).map_err(|e| e.kind())?;
        self.flash.write(0, padded).map_err(|e| e.kind())
    }

    /// The flash.
    pub fn flash(&self) -> &F {
        &self.flash
    }
}

/// NOR flash in RAM, for the host: erasing sets bytes to 0xFF, writing can
/// only clear bits (as on the STM32F7's flash, a write without an erase
/// ANDs into what is there), and both check alignment and bounds.
#[derive(Clone, Debug)]
pub struct RamFlash<const SIZE: usize> {
    /// The bytes.
    pub bytes: [u8; SIZE],
}

impl<const SIZE: usize> RamFlash<SIZE> {
    /// Erased flash.
    pub fn new() -> Self {
        RamFlash { bytes: [0xFF; SIZE] }
    }
}

impl<const SIZE: usize> Default for RamFlash<SIZE> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const SIZE: usize> embedded_storage::nor_flash::ErrorType for RamFlash<SIZE> {
    type Error = NorFlashErrorKind;
}

impl<const SIZE: usize> ReadNorFlash for RamFlash<SIZE> {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), Self::Error> {
        let at = offset as usize;
        let source = self.bytes.get(at..at + bytes.len()).ok_or(NorFlashErrorKind::OutOfBounds)?;
        bytes.copy_from_slice(source);
        Ok(())
    }

    fn capacity(&self) -> usize {
        SIZE
    }
}

impl<const SIZE: usize> NorFlash for RamFlash<SIZE> {
    /// The STM32F7's flash programmed 32 bits at a time (3.3 V, x32 parallelism).
    const WRITE_SIZE: usize = 4;
    /// A small sector, so the host tests stay small.
    const ERASE_SIZE: usize = 256;

    fn erase(&mut self, from: u32, to: u32) -> Result<(), Self::Error> {
        let (from, to) = (from as usize, to as usize);
        if !from.is_multiple_of(Self::ERASE_SIZE) || !to.is_multiple_of(Self::ERASE_SIZE) {
            return Err(NorFlashErrorKind::NotAligned);
        }
        self.bytes.get_mut(from..to).ok_or(NorFlashErrorKind::OutOfBounds)?.fill(0xFF);
        Ok(())
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), Self::Error> {
        let at = offset as usize;
        if !at.is_multiple_of(Self::WRITE_SIZE) || !bytes.len().is_multiple_of(Self::WRITE_SIZE) {
            return Err(NorFlashErrorKind::NotAligned);
        }
        let target = self.bytes.get_mut(at..at + bytes.len()).ok_or(NorFlashErrorKind::OutOfBounds)?;
        for (old, new) in target.iter_mut().zip(bytes) {
            *old &= new;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_flight::math::Vec3;
    use quadftc_flight::trajectory::Trajectory;
    use quadftc_flight::vehicle::S500;

    fn config() -> CascadeConfig {
        CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::zeros(), yaw_rad: 0.0 })
    }

    #[test]
    fn the_parameters_are_the_configs_values_and_write_them_back() {
        let mut config = config();
        let mut params = Params::of(&config);
        assert_eq!(params.get(1).map(|dps| (dps - 2.0).abs() < 1e-5), Some(true), "the paper's 2 °/s");
        assert_eq!(params.set("RATE_LOOP", 1.0), Ok(3));
        assert_eq!(params.set("FDI_THRESH_DPS", 3.5), Ok(1));
        assert_eq!(params.set("EMERG_ENABLE", 0.0), Ok(4));
        params.apply(&mut config);
        assert_eq!(config.rate_loop, RateLoopKind::Pid);
        assert_eq!(config.fdi.rate_jump_threshold_radps, [3.5f32.to_radians(); 2]);
        assert!(!config.emergency.enabled);
        assert_eq!(Params::of(&config), params);
    }

    #[test]
    fn a_value_outside_its_range_or_an_unknown_name_is_refused() {
        let mut params = Params::of(&config());
        let before = params;
        let cases = [
            ("FDI_THRESH_DPS", 0.1, ParamError::OutOfRange),
            ("FDI_DELAY_S", f32::NAN, ParamError::OutOfRange),
            ("RATE_LOOP", 0.5, ParamError::OutOfRange),
            ("FDI_ENABLE", 2.0, ParamError::OutOfRange),
            ("NO_SUCH_PARAM", 1.0, ParamError::Unknown),
        ];
        for (name, value, error) in cases {
            assert_eq!(params.set(name, value), Err(error), "{name} = {value}");
        }
        assert_eq!(params, before);
        assert!(PARAMS.iter().all(|spec| spec.name.len() <= NAME_LEN));
    }

    #[test]
    fn parameters_survive_a_save_and_a_load_and_a_corrupt_record_is_ignored() {
        let mut store = ParamStore::new(RamFlash::<1024>::new());
        assert_eq!(store.load(), Ok(None), "blank flash: the defaults stay");
        let mut params = Params::of(&config());
        params.set("FDI_DELAY_S", 0.04).expect("in range");
        store.save(&params).expect("saved");
        assert_eq!(store.load(), Ok(Some(params)));
        // Saving again over the old record (erase first: NOR writes only clear bits).
        params.set("FDI_ENABLE", 0.0).expect("in range");
        store.save(&params).expect("saved");
        assert_eq!(store.load(), Ok(Some(params)));
        // One bit flipped anywhere in the record: refused.
        for byte in 0..RECORD_LEN {
            let mut flash = store.flash().clone();
            flash.bytes[byte] ^= 0x10;
            assert_eq!(ParamStore::new(flash).load(), Ok(None), "byte {byte}");
        }
    }

    #[test]
    fn the_ram_flash_behaves_like_nor_flash() {
        let mut flash = RamFlash::<512>::new();
        flash.write(0, &[0x0F, 0xF0, 0xFF, 0x00]).expect("aligned");
        flash.write(0, &[0xF0, 0xFF, 0x0F, 0xFF]).expect("aligned");
        assert_eq!(flash.bytes[..4], [0x00, 0xF0, 0x0F, 0x00], "a write only clears bits");
        assert_eq!(flash.write(2, &[0; 4]), Err(NorFlashErrorKind::NotAligned));
        assert_eq!(flash.erase(0, 100), Err(NorFlashErrorKind::NotAligned));
        assert_eq!(flash.erase(0, 1024), Err(NorFlashErrorKind::OutOfBounds));
        flash.erase(0, 256).expect("one sector");
        assert!(flash.bytes[..256].iter().all(|&b| b == 0xFF));
    }

    #[test]
    fn param_value_names_and_counts_each_parameter() {
        let params = Params::of(&config());
        let Some(MavMessage::PARAM_VALUE(value)) = params.value_message(2) else { panic!("a PARAM_VALUE") };
        assert_eq!(value.param_id.to_str().ok(), Some("FDI_DELAY_S"));
        assert_eq!((value.param_index, value.param_count), (2, 5));
        assert_eq!(value.param_type, MavParamType::MAV_PARAM_TYPE_REAL32);
        assert!(params.value_message(PARAM_COUNT).is_none());
    }
}
