//! The playground's "Connect a board": the worker's plant flies a board's
//! flight code in hardware-in-the-loop over the browser's serial port, the
//! exchange of `quadftc hil` (quadftc-hil's `HilComputer` over a
//! `StreamLink`, MAVLink read by the mavlink crate).
//!
//! Web Serial lives on the page and is asynchronous, while the worker's step
//! is one synchronous call into wasm that must wait for the board's answer.
//! So the page copies each chunk the port reads into a ring in a
//! `SharedArrayBuffer` ([`BoardInbox::push`], which wakes the worker), and
//! the worker's read waits on the ring with `Atomics.wait`, which a worker
//! may do, for at most the answer's timeout. The worker's frames go to the
//! page through a JavaScript function (a `MessagePort`'s `postMessage`),
//! which writes them to the port. A `SharedArrayBuffer` needs a
//! cross-origin-isolated page (`cargo xtask serve` sends the two headers).

use std::io::{self, Read, Write};

use js_sys::{Atomics, Function, Int32Array, SharedArrayBuffer, Uint8Array};
use quadftc_hil::host::StreamLink;
use wasm_bindgen::prelude::*;

/// Bytes the ring holds (a power of two, so that positions stay right when
/// the byte counts wrap): far more than the board sends in a period, its
/// answer and telemetry being under 1 kB.
const INBOX_BYTES: u32 = 1 << 16;
/// The ring's header: two `Int32` counts, of the bytes written (by the page)
/// and of the bytes read (by the worker), both wrapping.
const HEADER_BYTES: u32 = 8;
/// Index of the written count in the header.
const WRITTEN: u32 = 0;
/// Index of the read count in the header.
const READ: u32 = 1;
/// How long a read waits for the board before the period counts as
/// unanswered and its burst goes out again: `quadftc hil`'s answer timeout `[ms]`.
pub const ANSWER_TIMEOUT_MS: f64 = 1000.0;

/// The ring over a `SharedArrayBuffer`, as both sides see it.
struct Ring {
    buffer: SharedArrayBuffer,
    header: Int32Array,
    data: Uint8Array,
}

impl Ring {
    fn over(buffer: SharedArrayBuffer) -> Ring {
        let header = Int32Array::new_with_byte_offset_and_length(&buffer, 0, HEADER_BYTES / 4);
        let data = Uint8Array::new_with_byte_offset_and_length(&buffer, HEADER_BYTES, INBOX_BYTES);
        Ring { buffer, header, data }
    }

    /// The count at `index` of the header.
    fn count(&self, index: u32) -> u32 {
        // The header is an Int32Array over a SharedArrayBuffer, which Atomics accepts.
        Atomics::load(&self.header, index).unwrap_or(0) as u32
    }

    fn set_count(&self, index: u32, value: u32) {
        let _ = Atomics::store(&self.header, index, value as i32);
    }
}

/// The page's end of the ring: the bytes the serial port reads go in here.
#[wasm_bindgen]
pub struct BoardInbox {
    ring: Ring,
}

#[wasm_bindgen]
impl BoardInbox {
    /// An empty ring (on a cross-origin-isolated page only: elsewhere there is
    /// no `SharedArrayBuffer`).
    #[wasm_bindgen(constructor)]
    pub fn new() -> BoardInbox {
        BoardInbox { ring: Ring::over(SharedArrayBuffer::new(HEADER_BYTES + INBOX_BYTES)) }
    }

    /// The shared memory, for the worker's [`crate::SimHandle::with_board`].
    pub fn buffer(&self) -> SharedArrayBuffer {
        self.ring.buffer.clone()
    }

    /// Copies a chunk the port read into the ring and wakes the worker;
    /// returns how many bytes did not fit and were dropped (a worker that
    /// stopped reading: the lockstep sends a period whose answer was lost
    /// again).
    pub fn push(&self, bytes: &Uint8Array) -> u32 {
        let ring = &self.ring;
        let written = ring.count(WRITTEN);
        let free = INBOX_BYTES - written.wrapping_sub(ring.count(READ)).min(INBOX_BYTES);
        let kept = bytes.length().min(free);
        let (first, second) = split(written, kept);
        ring.data.set(&bytes.subarray(0, first.1 - first.0), first.0);
        ring.data.set(&bytes.subarray(first.1 - first.0, kept), second.0);
        ring.set_count(WRITTEN, written.wrapping_add(kept));
        let _ = Atomics::notify(&ring.header, WRITTEN);
        bytes.length() - kept
    }
}

impl Default for BoardInbox {
    fn default() -> Self {
        BoardInbox::new()
    }
}

/// The two spans of the ring's data, `(start, end)`, that `len` bytes from
/// the wrapping count `at` occupy: up to the end, then from the start.
fn split(at: u32, len: u32) -> ((u32, u32), (u32, u32)) {
    let start = at % INBOX_BYTES;
    let first = len.min(INBOX_BYTES - start);
    ((start, start + first), (0, len - first))
}

/// The worker's end: reads wait on the ring, writes go to the page.
pub struct BoardPort {
    ring: Ring,
    /// Takes a `Uint8Array` of one frame and sends it to the page's port.
    send: Function,
}

impl BoardPort {
    /// The port over the ring in `inbox` (a [`BoardInbox::buffer`]), sending through `send`.
    pub fn new(inbox: SharedArrayBuffer, send: Function) -> BoardPort {
        BoardPort { ring: Ring::over(inbox), send }
    }
}

impl Read for BoardPort {
    /// Waits up to [`ANSWER_TIMEOUT_MS`] for bytes; `TimedOut` if none came.
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let ring = &self.ring;
        loop {
            let (written, read) = (ring.count(WRITTEN), ring.count(READ));
            let available = written.wrapping_sub(read);
            if available > 0 && !buf.is_empty() {
                let len = available.min(buf.len().min(INBOX_BYTES as usize) as u32);
                let (first, second) = split(read, len);
                let cut = (first.1 - first.0) as usize;
                ring.data.subarray(first.0, first.1).copy_to(&mut buf[..cut]);
                ring.data.subarray(second.0, second.1).copy_to(&mut buf[cut..len as usize]);
                ring.set_count(READ, read.wrapping_add(len));
                return Ok(len as usize);
            }
            let waited = Atomics::wait_with_timeout(&ring.header, WRITTEN, written as i32, ANSWER_TIMEOUT_MS)
                .map_err(|e| io::Error::other(format!("Atomics.wait failed: {e:?}")))?;
            if waited == "timed-out" {
                return Err(io::ErrorKind::TimedOut.into());
            }
        }
    }
}

impl Write for BoardPort {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let frame = Uint8Array::from(buf);
        self.send
            .call1(&JsValue::NULL, &frame)
            .map_err(|e| io::Error::other(format!("the page did not take the frame: {e:?}")))?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// The board's STATUSTEXTs (a fault identified, a failsafe) go to the
/// worker's console, with the period they arrived in.
pub fn log_status_text(time_usec: u64, text: &str) {
    web_sys::console::info_1(&format!("board at {:.2} s: {text}", time_usec as f64 * 1e-6).into());
}

/// The link the worker's plant flies the board through.
pub type BoardLink = StreamLink<BoardPort, fn(u64, &str)>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_span_that_passes_the_end_continues_at_the_start() {
        assert_eq!(split(10, 5), ((10, 15), (0, 0)));
        assert_eq!(split(INBOX_BYTES - 2, 5), ((INBOX_BYTES - 2, INBOX_BYTES), (0, 3)));
        // Counts wrap at 2^32, a multiple of the ring's size.
        assert_eq!(split(u32::MAX, 2), ((INBOX_BYTES - 1, INBOX_BYTES), (0, 1)));
        assert_eq!(split(3 * INBOX_BYTES, INBOX_BYTES), ((0, INBOX_BYTES), (0, 0)));
    }
}
