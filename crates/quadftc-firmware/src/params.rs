//! The parameters' record in flash: the values of quadftc-hil's
//! [`Params`] (the flight code's tunable values, which the parameter
//! protocol reads and sets), written through the `embedded-storage`
//! NOR-flash traits that embassy-stm32's flash driver implements
//! (host-tested with [`RamFlash`]).

use embedded_storage::nor_flash::{NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash};
pub use quadftc_hil::params::{NAME_LEN, PARAM_COUNT, PARAMS, ParamError, ParamSpec, Params};

/// The flash record of `params`: a magic word, the count, the values
/// (little endian) and a CRC-32 of all of it.
pub fn to_record(params: &Params) -> [u8; RECORD_LEN] {
    let mut record = [0u8; RECORD_LEN];
    record[..4].copy_from_slice(&RECORD_MAGIC.to_le_bytes());
    record[4..8].copy_from_slice(&(PARAM_COUNT as u32).to_le_bytes());
    for (slot, value) in record[8..RECORD_LEN - 4].chunks_exact_mut(4).zip(params.values()) {
        slot.copy_from_slice(&value.to_le_bytes());
    }
    let crc = crc32(&record[..RECORD_LEN - 4]);
    record[RECORD_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
    record
}

/// The values of a record, unless it is blank, of another layout, corrupt,
/// or holds a value out of its range.
pub fn from_record(record: &[u8; RECORD_LEN]) -> Option<Params> {
    let word = |at: usize| u32::from_le_bytes([record[at], record[at + 1], record[at + 2], record[at + 3]]);
    if word(0) != RECORD_MAGIC
        || word(4) != PARAM_COUNT as u32
        || word(RECORD_LEN - 4) != crc32(&record[..RECORD_LEN - 4])
    {
        return None;
    }
    let mut values = [0.0; PARAM_COUNT];
    for (index, value) in values.iter_mut().enumerate() {
        *value = f32::from_bits(word(8 + 4 * index));
    }
    Params::from_values(values).ok()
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
        Ok(from_record(&record))
    }

    /// Erases the region's first sector and writes `params`' record.
    pub fn save(&mut self, params: &Params) -> Result<(), NorFlashErrorKind> {
        // The record padded with erased bytes to the flash's write granularity
        // (4 bytes on the STM32F7, up to 256 on other parts).
        let mut padded = [0xFF; MAX_WRITE_SIZE];
        let padded =
            padded.get_mut(..RECORD_LEN.next_multiple_of(F::WRITE_SIZE)).ok_or(NorFlashErrorKind::NotAligned)?;
        padded[..RECORD_LEN].copy_from_slice(&to_record(params));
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
    use quadftc_flight::CascadeConfig;
    use quadftc_flight::math::Vec3;
    use quadftc_flight::trajectory::Trajectory;
    use quadftc_flight::vehicle::S500;

    fn config() -> CascadeConfig {
        CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::zeros(), yaw_rad: 0.0 })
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
}
