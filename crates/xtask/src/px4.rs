//! `cargo xtask px4`: the Pixhawk 4 board binary for PX4's bootloader, which a
//! Pixhawk ships with, so that an owner flashes it over USB without a debug probe.
//! The binary is linked after the bootloader's sector (the firmware's
//! `px4-bootloader` feature), turned into a flat image from its ELF program
//! headers, and written as a `.px4` file (the JSON container of PX4's
//! `Tools/px_mkfw.py`, which `Tools/px_uploader.py` and QGroundControl read); with
//! `--upload PORT` it is also sent to the bootloader over its serial protocol
//! (`px_uploader.py`'s side of it, bootloader protocol revisions 3 to 5).

use std::fs;
use std::io::{ErrorKind, Read, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail, ensure};
use base64::Engine;

use crate::cmd::probe;
use crate::fw::{self, THUMB};
use crate::setup;

/// Where the application starts, after the bootloader's 32 KiB sector: APP_LOAD_ADDRESS
/// of TARGET_HW_PX4_FMU_V5 in the bootloader's `hw_config.h` (and the origin of
/// FLASH_AXIM in PX4-Autopilot's `boards/px4/fmu-v5/nuttx-config/scripts/script.ld`).
pub const APP_LOAD_ADDRESS: u32 = 0x0800_8000;
/// The board's identity, which the bootloader checks the file against: BOARD_TYPE of
/// TARGET_HW_PX4_FMU_V5, `board_id` of `boards/px4/fmu-v5/firmware.prototype`.
pub const FMU_V5_BOARD_ID: u32 = 50;
/// The application's flash: 2 MiB less the bootloader's 32 KiB (`image_maxsize` of
/// the prototype) `[bytes]`.
pub const FMU_V5_IMAGE_MAX_BYTES: u32 = 2_064_384;
/// Where `cargo xtask px4` writes the file.
const PX4_FILE: &str = "target/firmware/pixhawk4.px4";
/// Where it keeps the ELF file of the binary in it (the board builds share one path).
const PX4_ELF: &str = "target/firmware/pixhawk4-px4-bootloader.elf";

/// `cargo xtask px4 [--dshot] [--upload PORT]`: builds the board binary after PX4's
/// bootloader, writes [`PX4_FILE`] and, with `upload`, flashes it through the
/// bootloader on that serial port.
pub fn px4(dshot: bool, upload: Option<&Path>) -> Result<()> {
    let elf_path = fw::build_board_after_px4_bootloader(setup::cross_mode(THUMB)?, dshot)?;
    let elf = fs::read(&elf_path).with_context(|| format!("cannot read {}", elf_path.display()))?;
    fs::copy(&elf_path, PX4_ELF).with_context(|| format!("cannot copy the ELF file to {PX4_ELF}"))?;
    let image = flash_image(&elf, APP_LOAD_ADDRESS, FMU_V5_IMAGE_MAX_BYTES as usize)?;
    let git_identity = probe(Command::new("git").args(["describe", "--always", "--dirty"]))
        .map(|out| out.trim().to_string())
        .unwrap_or_default();
    let build_time = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    fs::write(PX4_FILE, px4_file(&image, &git_identity, build_time)?)
        .with_context(|| format!("cannot write {PX4_FILE}"))?;
    println!(
        "{PX4_FILE}: {} bytes from {APP_LOAD_ADDRESS:#010x} for board {FMU_V5_BOARD_ID}, CRC {:#010x} \
         over the board's {FMU_V5_IMAGE_MAX_BYTES} bytes (ELF kept as {PX4_ELF})",
        image.len(),
        bootloader_crc(&image, FMU_V5_IMAGE_MAX_BYTES as usize)
    );
    if let Some(port) = upload {
        upload_to(port, &image)?;
    }
    Ok(())
}

/// Opens `port` as a raw serial line whose reads return after at most half a second
/// without data (`stty`), and uploads `image` through the bootloader there.
fn upload_to(port: &Path, image: &[u8]) -> Result<()> {
    let stty = Command::new("stty")
        .arg("-F")
        .arg(port)
        .args(["raw", "-echo", "min", "0", "time", "5"])
        .status()
        .with_context(|| format!("cannot run stty on {}", port.display()))?;
    ensure!(stty.success(), "stty could not set {} raw", port.display());
    let file = fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(port)
        .with_context(|| format!("cannot open {}", port.display()))?;
    let mut bootloader = Bootloader::new(file, Duration::from_millis(500));
    let board = bootloader.identify()?;
    println!(
        "{}: PX4 bootloader protocol {}, board {} revision {}, {} bytes of flash for the application",
        port.display(),
        board.protocol,
        board.board_id,
        board.board_revision,
        board.flash_bytes
    );
    bootloader.upload(&board, image)?;
    println!("{}: {} bytes programmed, CRC verified, booting", port.display(), image.len());
    Ok(())
}

/// The flat image a bootloader programs from `origin`, at most `max_bytes` long: the
/// contents of every loadable ELF segment at its load (physical) address, the gaps
/// between them and the end up to a whole word filled with erased flash's 0xFF.
pub fn flash_image(elf: &[u8], origin: u32, max_bytes: usize) -> Result<Vec<u8>> {
    const PT_LOAD: u32 = 1;
    ensure!(elf.len() >= 52 && elf[..4] == *b"\x7fELF", "not an ELF file");
    ensure!(elf[4] == 1 && elf[5] == 1, "not a 32-bit little-endian ELF file");
    let u16_at = |at: usize| elf.get(at..at + 2).map(|b| u16::from_le_bytes([b[0], b[1]]));
    let u32_at = |at: usize| elf.get(at..at + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    let truncated = || anyhow::anyhow!("truncated ELF file");
    let headers = u32_at(0x1C).ok_or_else(truncated)? as usize;
    let entry_size = usize::from(u16_at(0x2A).ok_or_else(truncated)?);
    let count = usize::from(u16_at(0x2C).ok_or_else(truncated)?);
    let mut segments = Vec::new();
    for i in 0..count {
        let at = headers + i * entry_size;
        let kind = u32_at(at).ok_or_else(truncated)?;
        let offset = u32_at(at + 4).ok_or_else(truncated)? as usize;
        let load_address = u32_at(at + 12).ok_or_else(truncated)?;
        let size = u32_at(at + 16).ok_or_else(truncated)? as usize;
        if kind != PT_LOAD || size == 0 {
            continue;
        }
        let bytes = elf.get(offset..offset + size).ok_or_else(truncated)?;
        let at = load_address.checked_sub(origin).map(|at| at as usize);
        ensure!(
            at.is_some_and(|at| at + size <= max_bytes),
            "a segment loads at {load_address:#010x}, outside the {max_bytes} bytes of flash from {origin:#010x}"
        );
        segments.push((at.unwrap_or(0), bytes));
    }
    let start = segments.iter().map(|&(at, _)| at).min().context("the ELF file loads nothing")?;
    ensure!(start == 0, "the image must start at {origin:#010x} with the vector table; it starts {start} bytes later");
    let end = segments.iter().map(|&(at, bytes)| at + bytes.len()).max().unwrap_or(0);
    let mut image = vec![0xFF; end.next_multiple_of(4)];
    for (at, bytes) in segments {
        image[at..at + bytes.len()].copy_from_slice(bytes);
    }
    Ok(image)
}

/// The `.px4` file of `image` for the FMUv5: the fields of PX4's
/// `Tools/px_mkfw.py` (the board's `firmware.prototype` filled in), the image
/// zlib-compressed at level 9 and base64-encoded.
pub fn px4_file(image: &[u8], git_identity: &str, build_time: u64) -> Result<String> {
    let mut zlib = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    zlib.write_all(image).context("compressing the image")?;
    let compressed = zlib.finish().context("compressing the image")?;
    let file = serde_json::json!({
        "magic": "PX4FWv1",
        "board_id": FMU_V5_BOARD_ID,
        "board_revision": 0,
        "version": env!("CARGO_PKG_VERSION"),
        "summary": "quadftc pixhawk4",
        "description": "quadftc's board binary for the Pixhawk 4 (FMUv5), after PX4's bootloader",
        "git_identity": git_identity,
        "build_time": build_time,
        "image": base64::engine::general_purpose::STANDARD.encode(compressed),
        "image_size": image.len(),
        "image_maxsize": FMU_V5_IMAGE_MAX_BYTES,
    });
    serde_json::to_string_pretty(&file).context("writing the .px4 file")
}

/// The CRC the bootloader reports for the application flash after `image` was
/// programmed into `flash_bytes` of erased flash: CRC-32 (IEEE, reflected) from 0
/// without the final inversion, over the image and the 0xFF words after it
/// (`crc32` in the bootloader's `bl.c`, `firmware.crc` in `px_uploader.py`).
pub fn bootloader_crc(image: &[u8], flash_bytes: usize) -> u32 {
    // crc32fast computes the standard CRC-32, which starts from and ends with an
    // inversion: continuing from !0 and inverting its result is the bare register.
    let mut crc = crc32fast::Hasher::new_with_initial(!0);
    crc.update(image);
    for _ in (image.len()..flash_bytes).step_by(4) {
        crc.update(&[0xFF; 4]);
    }
    !crc.finalize()
}

/// The bootloader protocol's bytes (`bl.c`, `px_uploader.py`).
mod proto {
    /// The reply's first byte: in sync.
    pub const INSYNC: u8 = 0x12;
    /// End of a command.
    pub const EOC: u8 = 0x20;
    /// The reply's second byte: done.
    pub const OK: u8 = 0x10;
    /// The reply's second byte: the command failed (a flash write read back wrong).
    pub const FAILED: u8 = 0x11;
    /// The reply's second byte: the command is not valid now.
    pub const INVALID: u8 = 0x13;
    /// Resynchronise.
    pub const GET_SYNC: u8 = 0x21;
    /// Read one of the `INFO_*` words.
    pub const GET_DEVICE: u8 = 0x22;
    /// Erase the application's flash.
    pub const CHIP_ERASE: u8 = 0x23;
    /// Program the next bytes (a count, then the bytes).
    pub const PROG_MULTI: u8 = 0x27;
    /// The CRC of the whole application flash.
    pub const GET_CRC: u8 = 0x29;
    /// Write the held-back first word and start the application.
    pub const BOOT: u8 = 0x30;
    /// The protocol's revision.
    pub const INFO_BL_REV: u8 = 1;
    /// The board's identity.
    pub const INFO_BOARD_ID: u8 = 2;
    /// The board's revision.
    pub const INFO_BOARD_REV: u8 = 3;
    /// The application flash's size.
    pub const INFO_FLASH_SIZE: u8 = 4;
    /// Bytes in one PROG_MULTI (a multiple of 4 that the bootloader's 256-byte buffer holds).
    pub const PROG_MULTI_MAX: usize = 252;
}

/// The protocol revisions this uploader speaks: 3 brought GET_CRC, which it verifies
/// with; 4 and 5 added commands it does not need.
const PROTOCOLS: std::ops::RangeInclusive<u32> = 3..=5;
/// How long a chip erase may take before the bootloader answers (PX4's uploader
/// allows 20 s on the slowest boards; 2 MiB of STM32F7 flash erases in under 16 s).
const ERASE_TIMEOUT: Duration = Duration::from_secs(30);

/// What the bootloader says about the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Board {
    /// The bootloader protocol's revision.
    pub protocol: u32,
    /// The board's identity (50 for the FMUv5).
    pub board_id: u32,
    /// The board's revision.
    pub board_revision: u32,
    /// The application flash's size `[bytes]`.
    pub flash_bytes: u32,
}

/// PX4's bootloader at the other end of `port`, whose reads return `Ok(0)` (or time
/// out) when nothing arrived within `poll`.
pub struct Bootloader<P> {
    port: P,
    poll: Duration,
}

impl<P: Read + Write> Bootloader<P> {
    /// The bootloader on `port`.
    pub fn new(port: P, poll: Duration) -> Self {
        Bootloader { port, poll }
    }

    /// Gets in sync and reads the protocol revision, the board and its flash size.
    pub fn identify(&mut self) -> Result<Board> {
        self.send(&[proto::GET_SYNC, proto::EOC])?;
        self.sync(self.poll * 4).context("no PX4 bootloader answers (plug the board in again and retry)")?;
        let protocol = self.info(proto::INFO_BL_REV)?;
        ensure!(PROTOCOLS.contains(&protocol), "bootloader protocol {protocol} is not one of {PROTOCOLS:?}");
        Ok(Board {
            protocol,
            board_id: self.info(proto::INFO_BOARD_ID)?,
            board_revision: self.info(proto::INFO_BOARD_REV)?,
            flash_bytes: self.info(proto::INFO_FLASH_SIZE)?,
        })
    }

    /// Erases, programs `image` (a whole number of words), checks the CRC of the
    /// whole application flash and starts it. Refuses another board, or an image
    /// larger than its flash, before erasing anything.
    pub fn upload(&mut self, board: &Board, image: &[u8]) -> Result<()> {
        ensure!(
            board.board_id == FMU_V5_BOARD_ID,
            "the board is {}, not the Pixhawk 4's FMUv5 ({FMU_V5_BOARD_ID})",
            board.board_id
        );
        ensure!(
            image.len() <= board.flash_bytes as usize,
            "the image ({} bytes) is larger than the board's application flash ({} bytes)",
            image.len(),
            board.flash_bytes
        );
        ensure!(image.len().is_multiple_of(4), "the image is not a whole number of words");
        self.send(&[proto::CHIP_ERASE, proto::EOC])?;
        self.sync(ERASE_TIMEOUT).context("erasing")?;
        for (i, chunk) in image.chunks(proto::PROG_MULTI_MAX).enumerate() {
            let mut command = Vec::with_capacity(chunk.len() + 3);
            // A chunk is at most PROG_MULTI_MAX (252) bytes, so its length fits the count byte.
            command.extend([proto::PROG_MULTI, chunk.len() as u8]);
            command.extend_from_slice(chunk);
            command.push(proto::EOC);
            self.send(&command)?;
            self.sync(self.poll * 4)
                .with_context(|| format!("programming bytes from {}", i * proto::PROG_MULTI_MAX))?;
        }
        self.send(&[proto::GET_CRC, proto::EOC])?;
        let reported = self.word()?;
        self.sync(self.poll * 4).context("reading the CRC")?;
        let expected = bootloader_crc(image, board.flash_bytes as usize);
        ensure!(reported == expected, "the board's flash has CRC {reported:#010x}, the image {expected:#010x}");
        self.send(&[proto::BOOT, proto::EOC])?;
        self.sync(self.poll * 4).context("booting")
    }

    /// GET_DEVICE of `param`: a little-endian word, then the sync.
    fn info(&mut self, param: u8) -> Result<u32> {
        self.send(&[proto::GET_DEVICE, param, proto::EOC])?;
        let word = self.word()?;
        self.sync(self.poll * 4).with_context(|| format!("reading device information {param}"))?;
        Ok(word)
    }

    /// Sends a command.
    fn send(&mut self, bytes: &[u8]) -> Result<()> {
        self.port.write_all(bytes).context("writing to the bootloader")?;
        self.port.flush().context("writing to the bootloader")
    }

    /// A little-endian word of a reply.
    fn word(&mut self) -> Result<u32> {
        let mut word = [0; 4];
        self.read_exact(&mut word, self.poll * 4)?;
        Ok(u32::from_le_bytes(word))
    }

    /// The end of a reply, INSYNC then OK, within `timeout`.
    fn sync(&mut self, timeout: Duration) -> Result<()> {
        let mut reply = [0; 2];
        self.read_exact(&mut reply, timeout)?;
        match reply {
            [proto::INSYNC, proto::OK] => Ok(()),
            [proto::INSYNC, proto::FAILED] => bail!("the bootloader reports the operation failed"),
            [proto::INSYNC, proto::INVALID] => bail!("the bootloader reports an invalid operation"),
            [first, second] => bail!("unexpected reply {first:#04x} {second:#04x}"),
        }
    }

    /// Fills `buffer` within `timeout`.
    fn read_exact(&mut self, buffer: &mut [u8], timeout: Duration) -> Result<()> {
        let deadline = Instant::now() + timeout;
        let mut filled = 0;
        while filled < buffer.len() {
            match self.port.read(&mut buffer[filled..]) {
                Ok(n) => filled += n,
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted) => {}
                Err(e) => return Err(e).context("reading from the bootloader"),
            }
            if filled < buffer.len() && Instant::now() >= deadline {
                bail!("no answer from the bootloader within {timeout:?}");
            }
        }
        Ok(())
    }
}

/// The arguments of `cargo xtask px4`: `--dshot`, `--upload PORT`.
pub fn parse_args(rest: &[String]) -> Result<(bool, Option<PathBuf>)> {
    let (mut dshot, mut upload) = (false, None);
    let mut args = rest.iter();
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--dshot" => dshot = true,
            "--upload" => upload = Some(PathBuf::from(args.next().context("`--upload` needs a serial PORT")?)),
            other => bail!("unexpected argument `{other}` for `px4`; the options are `--dshot` and `--upload PORT`"),
        }
    }
    Ok((dshot, upload))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;

    /// PX4's bootloader as `bl.c` answers the uploader, over an in-memory flash.
    struct FakeBootloader {
        protocol: u32,
        board_id: u32,
        flash: Vec<u8>,
        /// Bytes received and not yet taken as a whole command.
        input: Vec<u8>,
        output: VecDeque<u8>,
        /// The next PROG_MULTI's offset into the flash.
        address: usize,
        /// The image's first word, held back until BOOT (so that an interrupted
        /// upload never starts).
        first_word: Option<[u8; 4]>,
        booted: bool,
        /// A programmed byte that reads back flipped (a worn flash cell).
        flips_byte: Option<usize>,
    }

    impl FakeBootloader {
        fn new(flash_bytes: usize) -> Self {
            FakeBootloader {
                protocol: 5,
                board_id: FMU_V5_BOARD_ID,
                flash: vec![0xFF; flash_bytes],
                input: Vec::new(),
                output: VecDeque::new(),
                address: 0,
                first_word: None,
                booted: false,
                flips_byte: None,
            }
        }

        /// Takes every whole command at the front of the input.
        fn serve(&mut self) {
            while let Some(taken) = self.command() {
                self.input.drain(..taken);
            }
        }

        /// Answers the command at the front of the input; returns how many bytes it
        /// took, or None while it is incomplete.
        fn command(&mut self) -> Option<usize> {
            let input = &self.input;
            let (&command, rest) = input.split_first()?;
            let (taken, reply): (usize, Result<Vec<u8>, u8>) = match command {
                proto::GET_SYNC | proto::CHIP_ERASE | proto::GET_CRC | proto::BOOT => {
                    if *rest.first()? != proto::EOC {
                        (1, Err(proto::INVALID))
                    } else {
                        (2, Ok(self.simple(command)))
                    }
                }
                proto::GET_DEVICE => {
                    let (&param, &eoc) = (rest.first()?, rest.get(1)?);
                    let value = match param {
                        proto::INFO_BL_REV => Some(self.protocol),
                        proto::INFO_BOARD_ID => Some(self.board_id),
                        proto::INFO_BOARD_REV => Some(0),
                        proto::INFO_FLASH_SIZE => Some(self.flash.len() as u32),
                        _ => None,
                    };
                    match (value, eoc) {
                        (Some(value), proto::EOC) => (3, Ok(value.to_le_bytes().to_vec())),
                        _ => (3, Err(proto::INVALID)),
                    }
                }
                proto::PROG_MULTI => {
                    let count = usize::from(*rest.first()?);
                    let eoc = *rest.get(1 + count)?;
                    let data = rest[1..1 + count].to_vec();
                    (2 + count + 1, if eoc == proto::EOC { self.program(&data) } else { Err(proto::INVALID) })
                }
                // Anything else is a NOP, dropped.
                _ => return Some(1),
            };
            match reply {
                Ok(bytes) => self.output.extend(bytes.into_iter().chain([proto::INSYNC, proto::OK])),
                Err(code) => self.output.extend([proto::INSYNC, code]),
            }
            Some(taken)
        }

        /// The replies of the commands without arguments (before the sync).
        fn simple(&mut self, command: u8) -> Vec<u8> {
            match command {
                proto::CHIP_ERASE => {
                    self.flash.fill(0xFF);
                    (self.address, self.first_word) = (0, None);
                    Vec::new()
                }
                proto::GET_CRC => {
                    let mut flash = self.flash.clone();
                    if let Some(word) = self.first_word {
                        flash[..4].copy_from_slice(&word);
                    }
                    // The bootloader's own loop: the table-free bitwise CRC-32 from 0.
                    let mut crc = 0u32;
                    for &byte in &flash {
                        crc ^= u32::from(byte);
                        for _ in 0..8 {
                            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
                        }
                    }
                    crc.to_le_bytes().to_vec()
                }
                proto::BOOT => {
                    if let Some(word) = self.first_word.take() {
                        self.flash[..4].copy_from_slice(&word);
                    }
                    self.booted = true;
                    Vec::new()
                }
                _ => Vec::new(),
            }
        }

        fn program(&mut self, data: &[u8]) -> Result<Vec<u8>, u8> {
            if !data.len().is_multiple_of(4) || self.address + data.len() > self.flash.len() {
                return Err(proto::INVALID);
            }
            let mut data = data.to_vec();
            if self.address == 0 {
                self.first_word = Some([data[0], data[1], data[2], data[3]]);
                data[..4].fill(0xFF);
            }
            self.flash[self.address..self.address + data.len()].copy_from_slice(&data);
            if let Some(at) = self.flips_byte.filter(|at| (self.address..self.address + data.len()).contains(at)) {
                self.flash[at] ^= 0x01;
            }
            self.address += data.len();
            Ok(Vec::new())
        }
    }

    impl Write for FakeBootloader {
        fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
            self.input.extend_from_slice(bytes);
            self.serve();
            Ok(bytes.len())
        }

        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Read for FakeBootloader {
        /// What the bootloader has said, or nothing (a serial read's timeout).
        fn read(&mut self, buffer: &mut [u8]) -> std::io::Result<usize> {
            let n = buffer.len().min(self.output.len());
            for (slot, byte) in buffer.iter_mut().zip(self.output.drain(..n)) {
                *slot = byte;
            }
            Ok(n)
        }
    }

    /// A seeded image of `words` words.
    fn image(words: usize) -> Vec<u8> {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        (0..words * 4)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state as u8
            })
            .collect()
    }

    fn upload(fake: &mut FakeBootloader, image: &[u8]) -> Result<()> {
        let mut bootloader = Bootloader::new(fake, Duration::from_millis(1));
        let board = bootloader.identify()?;
        bootloader.upload(&board, image)
    }

    #[test]
    fn an_upload_programs_the_image_word_for_word_checks_its_crc_and_boots_it() {
        // Not a whole number of PROG_MULTI chunks, so the last one is short.
        for words in [1, 63, 64, 2501] {
            let image = image(words);
            let mut fake = FakeBootloader::new(64 * 1024);
            upload(&mut fake, &image).expect("uploaded");
            assert!(fake.booted);
            assert_eq!(&fake.flash[..image.len()], &image[..], "{words} words");
            assert!(fake.flash[image.len()..].iter().all(|&b| b == 0xFF));
        }
    }

    #[test]
    fn another_board_a_too_large_image_and_a_bad_flash_are_refused() {
        let image = image(1000);
        let mut other_board = FakeBootloader::new(64 * 1024);
        other_board.board_id = 51;
        other_board.flash.fill(0);
        let error = upload(&mut other_board, &image).expect_err("FMUv5X refused");
        assert!(format!("{error:#}").contains("the board is 51"), "{error:#}");
        assert_eq!(other_board.flash, vec![0; 64 * 1024], "nothing erased or written");
        let mut small = FakeBootloader::new(2048);
        assert!(format!("{:#}", upload(&mut small, &image).expect_err("too large")).contains("larger than"));
        let mut worn = FakeBootloader::new(64 * 1024);
        worn.flips_byte = Some(1234);
        let error = upload(&mut worn, &image).expect_err("CRC mismatch");
        assert!(format!("{error:#}").contains("CRC"), "{error:#}");
        assert!(!worn.booted, "a bad upload is not started");
        let mut old = FakeBootloader::new(64 * 1024);
        old.protocol = 2;
        assert!(format!("{:#}", upload(&mut old, &image).expect_err("protocol 2")).contains("protocol 2"));
    }

    #[test]
    fn the_crc_is_the_bootloaders_over_the_padded_flash() {
        // The fake's bitwise loop is the bootloader's definition; crc32fast's table
        // must agree with it over an image and the erased flash after it.
        for words in [0, 1, 7, 300] {
            let image = image(words);
            let mut fake = FakeBootloader::new(4096);
            fake.flash[..image.len()].copy_from_slice(&image);
            let reported = u32::from_le_bytes(fake.simple(proto::GET_CRC).try_into().expect("a word"));
            assert_eq!(bootloader_crc(&image, 4096), reported, "{words} words");
        }
    }

    /// A minimal ELF file: a header and one program header per `(load address,
    /// contents)` segment, the contents after them.
    fn elf_with_segments(segments: &[(u32, &[u8])]) -> Vec<u8> {
        let headers = 52u32;
        let mut elf = vec![0u8; 52];
        elf[..6].copy_from_slice(b"\x7fELF\x01\x01");
        elf[0x1C..0x20].copy_from_slice(&headers.to_le_bytes());
        elf[0x2A..0x2C].copy_from_slice(&32u16.to_le_bytes());
        elf[0x2C..0x2E].copy_from_slice(&(segments.len() as u16).to_le_bytes());
        let mut offset = headers + 32 * segments.len() as u32;
        for &(address, contents) in segments {
            let mut header = [0u8; 32];
            header[..4].copy_from_slice(&1u32.to_le_bytes());
            header[4..8].copy_from_slice(&offset.to_le_bytes());
            header[12..16].copy_from_slice(&address.to_le_bytes());
            header[16..20].copy_from_slice(&(contents.len() as u32).to_le_bytes());
            elf.extend_from_slice(&header);
            offset += contents.len() as u32;
        }
        for &(_, contents) in segments {
            elf.extend_from_slice(contents);
        }
        elf
    }

    #[test]
    fn the_image_places_each_segment_at_its_load_address_and_fills_gaps_with_0xff() {
        // The vector table and code, then .data's initial values loaded after a gap.
        let elf = elf_with_segments(&[(APP_LOAD_ADDRESS, &[1, 2, 3, 4, 5, 6]), (APP_LOAD_ADDRESS + 10, &[7, 8, 9])]);
        let image = flash_image(&elf, APP_LOAD_ADDRESS, 64).expect("an image");
        assert_eq!(image, [1, 2, 3, 4, 5, 6, 0xFF, 0xFF, 0xFF, 0xFF, 7, 8, 9, 0xFF, 0xFF, 0xFF]);
        // Linked at the start of flash (over the bootloader), or not at the origin: refused.
        let over_bootloader = elf_with_segments(&[(0x0800_0000, &[1, 2, 3, 4])]);
        assert!(flash_image(&over_bootloader, APP_LOAD_ADDRESS, 64).is_err());
        let late = elf_with_segments(&[(APP_LOAD_ADDRESS + 4, &[1, 2, 3, 4])]);
        assert!(flash_image(&late, APP_LOAD_ADDRESS, 64).is_err());
        // Contents placed in RAM (not loaded from flash), or past the flash: refused.
        let in_ram = elf_with_segments(&[(APP_LOAD_ADDRESS, &[1, 2, 3, 4]), (0x2000_0000, &[5, 6, 7, 8])]);
        assert!(flash_image(&in_ram, APP_LOAD_ADDRESS, 64).is_err());
        let too_long = elf_with_segments(&[(APP_LOAD_ADDRESS, &[0; 68])]);
        assert!(flash_image(&too_long, APP_LOAD_ADDRESS, 64).is_err());
    }

    #[test]
    fn px4_files_read_back_in_python_as_px_uploader_reads_them() {
        let image = image(5000);
        let file = px4_file(&image, "v0-test", 1_766_000_000).expect("a .px4 file");
        let path = std::env::temp_dir().join(format!("quadftc-xtask-{}.px4", std::process::id()));
        fs::write(&path, &file).expect("scratch file");
        // px_uploader.py's firmware class: json.load, base64 then zlib, and the
        // fields its upload checks.
        let script = "import base64, json, sys, zlib\n\
            d = json.load(open(sys.argv[1]))\n\
            image = zlib.decompress(base64.b64decode(d['image']))\n\
            print(d['magic'], d['board_id'], d['image_size'], d['image_maxsize'], len(image), image.hex()[:16])";
        let out = Command::new("python3").args(["-c", script]).arg(&path).output();
        let _ = fs::remove_file(&path);
        let out = out.expect("python3 runs");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let hex: String = image[..8].iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            format!("PX4FWv1 50 20000 {FMU_V5_IMAGE_MAX_BYTES} 20000 {hex}")
        );
    }

    #[test]
    fn arguments_parse() {
        let args = |a: &[&str]| parse_args(&a.iter().map(ToString::to_string).collect::<Vec<_>>());
        assert_eq!(args(&[]).unwrap(), (false, None));
        assert_eq!(
            args(&["--dshot", "--upload", "/dev/ttyACM0"]).unwrap(),
            (true, Some(PathBuf::from("/dev/ttyACM0")))
        );
        assert!(args(&["--upload"]).is_err());
        assert!(args(&["--flash"]).is_err());
    }
}
