// @ts-check
// "Connect a board": the page's end of hardware in the loop in the browser (web/src/board.rs says how it
// works). Opens a serial port through Web Serial, copies every chunk the port reads into the worker's ring
// (a BoardInbox, whose push wakes the worker) and writes to the port each frame the worker posts. The
// exchange itself (MAVLink, the lockstep, the resends) is Rust's, in the worker.

import { BoardInbox } from './pkg/quadftc_web.js';

/** @typedef {import('./protocol.js').BoardChannel} BoardChannel */

/** The serial line's rate; a board's USB serial port (CDC-ACM) ignores it [bit/s]. */
const BAUD_RATE = 921_600;

/**
 * The part of Web Serial used here (TypeScript's DOM library does not declare it).
 *
 * @typedef {{
 *   open(options: { baudRate: number }): Promise<void>,
 *   close(): Promise<void>,
 *   readable: ReadableStream<Uint8Array>,
 *   writable: WritableStream<Uint8Array>,
 * }} SerialPortLike
 * @typedef {{ requestPort(): Promise<SerialPortLike> }} SerialLike
 */

/** Web Serial, where the browser has it (Chromium-based browsers). */
function webSerial() {
  return /** @type {SerialLike | undefined} */ (Reflect.get(navigator, 'serial'));
}

/** Whether a board can be connected: Web Serial, and a cross-origin-isolated page for the shared ring. */
export function boardSupported() {
  return webSerial() !== undefined && globalThis.crossOriginIsolated === true;
}

/**
 * Asks for a port (call it from a click: Web Serial needs a user gesture) and opens it. Returns the
 * worker's end of the link, and `close`, which ends the connection.
 *
 * @returns {Promise<{ channel: BoardChannel, close: () => Promise<void> }>}
 */
export async function connectBoard() {
  const serial = webSerial();
  if (!serial) throw new Error('this browser has no Web Serial');
  const port = await serial.requestPort();
  await port.open({ baudRate: BAUD_RATE });
  const inbox = new BoardInbox();
  const { port1, port2 } = new MessageChannel();
  const writer = port.writable.getWriter();
  // Each write waits for the one before, so frames keep their order.
  let writing = Promise.resolve();
  port1.onmessage = (/** @type {MessageEvent<Uint8Array>} */ event) => {
    writing = writing.then(() => writer.write(event.data)).catch(() => {});
  };
  const reader = port.readable.getReader();
  // A port that fails (a board unplugged) stops the reading; the worker's exchange then times out and says so.
  const reading = (async () => {
    for (;;) {
      const { value, done } = await reader.read();
      if (done) return;
      if (value) inbox.push(value);
    }
  })().catch(() => {});
  const close = async () => {
    port1.close();
    await reader.cancel().catch(() => {});
    await reading;
    reader.releaseLock();
    await writing;
    writer.releaseLock();
    await port.close().catch(() => {});
    inbox.free();
  };
  return { channel: { inbox: inbox.buffer(), outbox: port2 }, close };
}
