// End-to-end test of "Connect a board": the page's plant flies the flight code of the firmware's QEMU build
// (`pil hil`, the MAVLink exchange on its UART, which QEMU serves on a TCP port) in hardware-in-the-loop, and
// the run is the native run. Headless Chromium has no serial port, so a stand-in `navigator.serial` (installed
// before the page's scripts) carries the port's bytes over a WebSocket, which the test bridges to QEMU's TCP
// port. Run by `cargo xtask test` (QUADFTC_PIL_ELF names the Cortex-M4F build, QUADFTC_CLI the quadftc binary).

import assert from 'node:assert/strict';
import { execFileSync, spawn } from 'node:child_process';
import { mkdtemp, rm, writeFile } from 'node:fs/promises';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { test } from 'node:test';

import { pickPreset, setField, sharedBrowser, waitForRun } from './browser.mjs';

const CLI = process.env.QUADFTC_CLI || 'target/debug/quadftc';
const PIL_ELF = process.env.QUADFTC_PIL_ELF || 'target/firmware/m4/thumbv7em-none-eabihf/release/pil';
/**
 * The scenario the guest reads for its flight code's configuration: the preset's file, by a path relative to
 * the repository without spaces or commas (QEMU's semihosting arguments split on commas). The page flies the
 * same flight code, shortened, the fault earlier.
 */
const GUEST_SCENARIO = 'crates/quadftc-sim/presets/paper-fig6.toml';
/** paper-fig6 cut to 3 s, its fault at 1.5 s: identified at 1.51 s. A period through QEMU's UART takes tens of ms. */
const EDITS = { duration_s: 3, 'faults[0].at_s': 1.5 };
/** The WebSocket address the stand-in port opens; the test answers it (nothing listens there). */
const BRIDGE_URL = 'ws://127.0.0.1:9/quadftc-board';
/** How long QEMU may take to listen, and the board's run to finish, on a loaded machine [ms]. */
const QEMU_LISTEN_MS = 60_000;
const BOARD_RUN_MS = 240_000;

const shared = sharedBrowser();

/**
 * The stand-in Web Serial, run in the page before its scripts: `requestPort()` gives a port whose streams are a
 * WebSocket to `url`.
 *
 * @param {string} url
 */
function serialOverWebSocket(url) {
  class WebSocketPort {
    async open() {
      const socket = new WebSocket(url);
      socket.binaryType = 'arraybuffer';
      await new Promise((resolve, reject) => {
        socket.onopen = resolve;
        socket.onerror = () => reject(new Error(`the bridge at ${url} refused`));
      });
      this.socket = socket;
      this.readable = new ReadableStream({
        start(controller) {
          socket.onmessage = (event) => controller.enqueue(new Uint8Array(event.data));
          socket.onclose = () => controller.close();
        },
        cancel: () => socket.close(),
      });
      this.writable = new WritableStream({ write: (chunk) => socket.send(chunk) });
    }

    async close() {
      this.socket?.close();
    }
  }
  Object.defineProperty(Navigator.prototype, 'serial', { configurable: true, value: { requestPort: async () => new WebSocketPort() } });
}

/** A free loopback port, as the system picks one. */
async function freePort() {
  const server = net.createServer();
  await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
  const { port } = /** @type {net.AddressInfo} */ (server.address());
  await new Promise((resolve) => server.close(resolve));
  return port;
}

/** Connects to QEMU's UART socket, trying again until QEMU listens. */
async function connectToGuest(port) {
  const deadline = Date.now() + QEMU_LISTEN_MS;
  for (;;) {
    try {
      return await new Promise((resolve, reject) => {
        const socket = net.connect(port, '127.0.0.1', () => resolve(socket));
        socket.once('error', reject);
      });
    } catch (error) {
      if (Date.now() > deadline) throw error;
      await new Promise((resolve) => setTimeout(resolve, 100));
    }
  }
}

test('a board in the loop (the QEMU build, over a serial port bridged to its UART) flies the native run', async (t) => {
  const port = await freePort();
  const guest = spawn(
    'qemu-system-arm',
    [
      ...['-machine', 'mps2-an386', '-nographic', '-monitor', 'none'],
      ...['-serial', `tcp:127.0.0.1:${port},server=on,wait=off`],
      ...['-semihosting-config', `enable=on,target=native,arg=pil,arg=hil,arg=${GUEST_SCENARIO}`],
      ...['-kernel', PIL_ELF],
    ],
    { stdio: ['ignore', 'ignore', 'inherit'] },
  );
  // The guest serves until it is stopped: this is the process started above.
  t.after(() => guest.kill());
  const uart = await connectToGuest(port);
  t.after(() => uart.destroy());

  const { page } = await shared.withPage(t, { initScript: { content: `(${serialOverWebSocket})(${JSON.stringify(BRIDGE_URL)})` } });
  // The bridge: the stand-in port's WebSocket to the guest's UART, both ways.
  let frames = 0;
  await page.routeWebSocket(BRIDGE_URL, (socket) => {
    socket.onMessage((message) => {
      frames += 1;
      uart.write(typeof message === 'string' ? Buffer.from(message) : message);
    });
    uart.on('data', (data) => socket.send(data));
  });
  assert.equal(await page.isVisible('#connect-board'), true, 'the page offers to connect a board (Web Serial, cross-origin isolated)');

  await pickPreset(page, 'paper-fig6');
  for (const [field, value] of Object.entries(EDITS)) await setField(page, field, value);
  await page.click('#connect-board');
  await page.waitForFunction(() => document.body.dataset.runState === 'running');
  await page.waitForFunction(() => ['done', 'error'].includes(document.body.dataset.runState ?? ''), null, { timeout: BOARD_RUN_MS, polling: 100 });
  const error = await page.evaluate(() => document.getElementById('run-error')?.hidden === false && document.getElementById('run-error')?.textContent);
  assert.equal(error, false, 'the board run failed');
  await waitForRun(page);
  const [flown, scenario] = await page.evaluate(() => [window.quadftcSummary, window.quadftc.runs[0].scenario]);
  assert.ok(frames > 300, `${frames} frames went to the board: every period's burst crossed the bridge`);

  // The same scenario run natively by the CLI.
  const dir = await mkdtemp(path.join(os.tmpdir(), 'quadftc-hil-'));
  t.after(() => rm(dir, { recursive: true, force: true }));
  const file = path.join(dir, 'scenario.json');
  await writeFile(file, JSON.stringify(scenario));
  const native = JSON.parse(execFileSync(CLI, ['run', file, '--summary'], { encoding: 'utf8' }));
  assert.deepEqual(flown, native, 'the board in the loop flies the native run');
  assert.equal(flown.fdi.detected && flown.fdi.rotor, 2, 'the fault was identified on the board');
});
