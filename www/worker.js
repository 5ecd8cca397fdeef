// @ts-check
// The simulation's thread: a module worker that owns one SimHandle, steps it at its fixed control period
// (paced to real time, a multiple of it, or as fast as possible) and streams the telemetry, with the camera
// frames the companion processed, to the page in chunks whose buffers are transferred, not copied. It also
// decodes share links, so a long link never holds the page. The messages are protocol.js's.

import init, { SimHandle, decode_share_link, preset_scenario } from './pkg/quadftc_web.js';
import { STREAM_SEND_MS } from './pacing.js';
import { postToPage } from './protocol.js';

/** @typedef {import('./protocol.js').ToWorker} ToWorker */
/** @typedef {import('./protocol.js').WorkerNews} WorkerNews */

/** Simulated seconds flown, unseen, before the first run [s]: see `warmUp`. */
const WARM_UP_S = 60;

const wasmReady = init().then(warmUp);

/** Wall-clock budget of one burst of stepping when running as fast as possible [ms]. */
const BURST_MS = 12;
/** Interval between paced ticks [ms]: about one display frame. */
const TICK_MS = 16;

/** @type {SimHandle | null} */
let sim = null;
let runId = 0;
let paused = false;
/** Simulated seconds per wall second, or Infinity for "as fast as possible". */
let speed = Infinity;
/** @type {ReturnType<typeof setTimeout> | null} */
let timer = null;
/** A message port to ourselves: yields to pending messages without setTimeout's 4 ms clamp. */
const yieldChannel = new MessageChannel();
/** Counts scheduled yields; a yield that arrives after a newer one was scheduled is stale. */
let yieldGeneration = 0;
yieldChannel.port1.onmessage = (/** @type {MessageEvent} */ event) => {
  if (event.data === yieldGeneration) tick();
};
/** Pacing anchor: the simulated and wall time at the last (re)start of pacing. */
let anchor = { simS: 0, wallMs: 0 };
/** Control periods per millisecond measured in the last burst, to size the next. */
let stepsPerMs = 50;
/** Time spent stepping the simulation, and when the run started [ms]. */
let stats = { busyMs: 0, startedMs: 0 };
/** When the telemetry was last sent [ms]. */
let sentMs = 0;

self.onmessage = async (/** @type {MessageEvent} */ event) => {
  try {
    await wasmReady;
    handle(/** @type {ToWorker} */ (event.data));
  } catch (error) {
    post({ type: 'error', message: String(error instanceof Error ? error.message : error) });
  }
};

/**
 * Sends `message` to the page, stamped with the current run's id.
 *
 * @param {WorkerNews} message
 * @param {Transferable[]} [transfer]
 */
function post(message, transfer = []) {
  postToPage(self, { runId, ...message }, transfer);
}

/** @param {ToWorker} message */
function handle(message) {
  switch (message.type) {
    case 'start':
      start(message);
      break;
    case 'pause':
      paused = true;
      stopTimer();
      // What it streamed since the last chunk, so the paused page shows where it stopped (a finished run sent all).
      if (sim && !sim.is_finished()) flush(sim);
      post({ type: 'paused', timeS: sim ? sim.time_s() : 0 });
      break;
    case 'resume':
      if (sim && !sim.is_finished()) {
        paused = false;
        restartPacing();
        schedule(0);
        post({ type: 'resumed' });
      }
      break;
    case 'step':
      if (sim && !sim.is_finished()) {
        paused = true;
        stopTimer();
        advance(sim, 1);
      }
      break;
    case 'stop':
      stopTimer();
      if (sim) {
        sim.free();
        sim = null;
      }
      break;
    case 'reset':
      if (sim) {
        stopTimer();
        runId = message.runId;
        sim.reset();
        paused = true;
        post({ type: 'reset' });
        flush(sim);
      }
      break;
    case 'speed':
      speed = message.speed;
      restartPacing();
      break;
    case 'csv':
      post({ type: 'csv', text: sim ? sim.csv() : '' });
      break;
    case 'decode-link':
      post(decodeLink(message.link));
      break;
    default:
      post({ type: 'error', message: `worker: unknown message ${/** @type {{ type: string }} */ (message).type}` });
  }
}

/**
 * The scenario of a share link, or why it is refused.
 *
 * @param {string} link
 * @returns {WorkerNews}
 */
function decodeLink(link) {
  try {
    return { type: 'link', scenario: decode_share_link(link) };
  } catch (error) {
    return { type: 'link', error: error instanceof Error ? error.message : String(error) };
  }
}

/** @param {Extract<ToWorker, { type: 'start' }>} message */
function start({ scenario, speed: requestedSpeed, runId: id, paused: startPaused, board }) {
  stopTimer();
  if (sim) {
    sim.free();
    sim = null;
  }
  runId = id;
  speed = requestedSpeed;
  paused = Boolean(startPaused);
  stats = { busyMs: 0, startedMs: performance.now() };
  // A board's run waits for the board at each period (web/src/board.rs): it steps one period at a time
  // until it has measured its pace.
  const started = board
    ? SimHandle.with_board(scenario, board.inbox, (/** @type {Uint8Array} */ frame) => board.outbox.postMessage(frame, [frame.buffer]))
    : new SimHandle(scenario);
  if (board) stepsPerMs = 0;
  sim = started;
  post({
    type: 'started',
    periodS: started.control_period_s(),
    totalSteps: started.control_steps_total(),
    groundMap: started.ground_map(),
  });
  flush(started);
  restartPacing();
  if (!paused) schedule(0);
}

/**
 * Flies a faulty scenario once, unseen. Browsers first run wasm from a quick
 * baseline compilation and optimise the hot functions only after they have
 * run a while; without this, the first run would go at a third of the speed
 * of every later one.
 */
function warmUp() {
  const scenario = preset_scenario('paper-fig6');
  scenario.duration_s = WARM_UP_S;
  const warm = new SimHandle(scenario);
  while (!warm.is_finished()) warm.step(500);
  warm.take_telemetry();
  warm.free();
}

function stopTimer() {
  if (timer !== null) {
    clearTimeout(timer);
    timer = null;
  }
  yieldGeneration += 1;
}

/** @param {number} delayMs */
function schedule(delayMs) {
  stopTimer();
  if (delayMs === 0) {
    yieldChannel.port2.postMessage(yieldGeneration);
  } else {
    timer = setTimeout(tick, delayMs);
  }
}

function restartPacing() {
  anchor = { simS: sim ? sim.time_s() : 0, wallMs: performance.now() };
}

function tick() {
  timer = null;
  if (!sim || paused || sim.is_finished()) return;
  if (speed === Infinity) {
    advance(sim, Math.max(1, Math.round(stepsPerMs * BURST_MS)));
    schedule(0);
  } else {
    const targetS = anchor.simS + (speed * (performance.now() - anchor.wallMs)) / 1000;
    const due = Math.floor((targetS - sim.time_s()) / sim.control_period_s() + 1e-9);
    if (due > 0) advance(sim, Math.min(due, Math.max(1, Math.round(stepsPerMs * BURST_MS))));
    schedule(TICK_MS);
  }
}

/**
 * Steps up to `periods` control periods; sends what they produced once the run ends or pauses, or
 * STREAM_SEND_MS after the last chunk sent.
 *
 * @param {SimHandle} run
 * @param {number} periods
 */
function advance(run, periods) {
  const begin = performance.now();
  const done = run.step(periods);
  const elapsed = performance.now() - begin;
  stats.busyMs += elapsed;
  if (done > 0 && elapsed > 0.5) stepsPerMs = done / elapsed;
  if (paused || run.is_finished() || performance.now() - sentMs >= STREAM_SEND_MS) flush(run);
}

/**
 * Sends the telemetry and camera frames not yet sent, the summary so far, and the end of the run.
 *
 * @param {SimHandle} run
 */
function flush(run) {
  sentMs = performance.now();
  const rows = run.take_telemetry();
  const frames = run.take_frames();
  const summaryJson = run.summary_json();
  post({ type: 'chunk', rows, frames, timeS: run.time_s(), summaryJson }, [rows.buffer, frames.buffer]);
  if (run.is_finished()) {
    stopTimer();
    const boardError = run.board_error();
    if (boardError) {
      post({ type: 'error', message: boardError });
      return;
    }
    post({
      type: 'done',
      summaryJson,
      stats: {
        simulatedS: run.time_s(),
        busyMs: stats.busyMs,
        wallMs: performance.now() - stats.startedMs,
      },
    });
  }
}
