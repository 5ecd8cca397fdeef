// @ts-check
// The two runs and their simulation workers: slot 0 is the run, slot 1 the run it is compared with (a variant
// of the same scenario, or a kept run). Starts, pauses, steps, resets and stops them, and hands what the
// workers send to the page.

import { postToWorker } from './protocol.js';

/** @typedef {import('./pkg/quadftc_web.js').PlotStore} PlotStore */
/** @typedef {import('./protocol.js').Scenario} Scenario */
/** @typedef {import('./protocol.js').FromWorker} FromWorker */
/** @typedef {import('./protocol.js').RunStats} RunStats */
/** @typedef {import('./protocol.js').ToWorker} ToWorker */
/** @typedef {import('./summary.js').Summary} Summary */
/** A worker's answer to `decode-link`. @typedef {Extract<FromWorker, { type: 'link' }>} LinkAnswer */

/**
 * Variants of the edited scenario that the compared run can fly, by the value of the compare menu.
 *
 * @type {Record<string, { text: string, cascade?: (c: Scenario['controller']) => void, scenario?: (s: Scenario) => void }>}
 */
export const VARIANTS = {
  'fdi-off': { text: 'FDI off', cascade: (c) => { c.fdi = false; } },
  'fdi-on': { text: 'FDI on', cascade: (c) => { c.fdi = true; } },
  pid: { text: 'PID rate loop', cascade: (c) => { c.rate_loop = 'pid'; } },
  'sliding-mode': { text: 'sliding-mode rate loop', cascade: (c) => { c.rate_loop = 'sliding_mode'; } },
  'delay-100ms': { text: 'identification delay 0.1 s', cascade: (c) => { c.fdi_delay_s = 0.1; } },
  'no-fault': { text: 'no faults', scenario: (s) => { s.faults = []; } },
};

/**
 * The scenario a variant flies; null when it needs the cascade controller and the scenario has another.
 *
 * @param {Scenario} scenario
 * @param {(typeof VARIANTS)[string]} variant
 * @returns {Scenario | null}
 */
export function variantOf(scenario, variant) {
  const copy = structuredClone(scenario);
  if (variant.scenario) variant.scenario(copy);
  if (variant.cascade) {
    if (copy.controller.kind !== 'cascade') return null;
    variant.cascade(copy.controller);
  }
  return copy;
}

/**
 * Where a run is: `idle` (none), `running` (its worker steps it, or holds it paused), `done`, `kept` (a
 * finished run copied into slot 1, with no worker behind it) or `error`.
 *
 * @typedef {'idle' | 'running' | 'done' | 'kept' | 'error'} RunState
 */

/**
 * One run and its worker.
 *
 * @typedef {{
 *   slot: number,
 *   worker: Worker,
 *   runId: number,
 *   scenario: Scenario | null,
 *   summary: Summary | null,
 *   state: RunState,
 *   timeS: number,
 *   totalSteps: number,
 *   periodS: number,
 *   stats: RunStats | null,
 *   label: string,
 *   unshown: Array<{ rows: Float64Array, frames: Float64Array }>,
 * }} Run
 */

/**
 * What the page does when a worker reports.
 *
 * @typedef {{
 *   chunk: (run: Run) => void,
 *   finished: (run: Run) => void,
 *   error: (message: string) => void,
 * }} RunEvents
 */

export class Runs {
  /**
   * @param {PlotStore} store where the telemetry goes
   * @param {RunEvents} events
   */
  constructor(store, events) {
    this.store = store;
    this.events = events;
    this.nextRunId = 1;
    /** @type {Array<(csv: string) => void>} The CSV requests waiting for their answer, oldest first. */
    this.csvRequests = [];
    /** @type {Array<(answer: LinkAnswer) => void>} The share links being decoded, oldest first. */
    this.linkRequests = [];
    /** @type {[Run, Run]} */
    this.slots = [this.newRun(0), this.newRun(1)];
  }

  /**
   * @param {number} slot
   * @returns {Run}
   */
  newRun(slot) {
    const worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
    /** @type {Run} */
    const run = {
      slot,
      worker,
      runId: 0,
      scenario: null,
      summary: null,
      state: 'idle',
      timeS: 0,
      totalSteps: 0,
      periodS: 0.01,
      stats: null,
      label: slot === 0 ? 'this run' : '',
      unshown: [],
    };
    worker.onmessage = (event) => this.onMessage(run, /** @type {FromWorker} */ (event.data));
    worker.onerror = (event) => this.events.error(`the simulation worker failed: ${event.message || 'unknown error'}`);
    return run;
  }

  /**
   * Starts a run in its worker; `paused` leaves it at t = 0 until Resume or Step; `board` flies its flight
   * code on a connected board.
   *
   * @param {Run} run
   * @param {Scenario} scenario
   * @param {number} speed
   * @param {boolean} [paused]
   * @param {import('./protocol.js').BoardChannel} [board]
   */
  start(run, scenario, speed, paused = false, board = undefined) {
    run.runId = this.nextRunId++;
    run.scenario = scenario;
    run.summary = null;
    run.state = 'running';
    run.timeS = 0;
    run.stats = null;
    this.clear(run);
    if (board) postToWorker(run.worker, { type: 'start', scenario, speed, runId: run.runId, paused, board }, [board.outbox]);
    else postToWorker(run.worker, { type: 'start', scenario, speed, runId: run.runId, paused });
  }

  /**
   * Forgets a run, and has its worker stop stepping it.
   *
   * @param {Run} run
   */
  stop(run) {
    run.runId = this.nextRunId++;
    run.state = 'idle';
    run.scenario = null;
    run.summary = null;
    postToWorker(run.worker, { type: 'stop' });
    this.clear(run);
  }

  /**
   * Empties a run's telemetry, the store's and what is waiting for it.
   *
   * @param {Run} run
   */
  clear(run) {
    this.store.clear(run.slot);
    run.unshown = [];
  }

  /**
   * Puts the telemetry streamed since the last call into the store. Only what the page shows needs it there:
   * a run at full speed is taken in once, after its worker is done, not chunk by chunk while the worker
   * shares the cores with the page (pacing.js).
   */
  takeIn() {
    for (const run of this.slots) {
      for (const { rows, frames } of run.unshown) {
        this.store.append(run.slot, rows);
        this.store.append_frames(run.slot, frames);
      }
      run.unshown = [];
    }
  }

  /**
   * Sends `message` to every run a worker is (or could be) stepping.
   *
   * @param {ToWorker} message
   */
  tellActive(message) {
    for (const run of this.active()) postToWorker(run.worker, message);
  }

  /**
   * Sends `message` to both workers.
   *
   * @param {ToWorker} message
   */
  tellAll(message) {
    for (const run of this.slots) postToWorker(run.worker, message);
  }

  /** Flies every run (but a kept one) again from t = 0, paused. */
  reset() {
    for (const run of this.slots) {
      if (run.scenario && run.state !== 'kept') {
        // A new id: whatever the worker sent before the reset (a `done` on
        // its way, say) no longer counts.
        run.runId = this.nextRunId++;
        run.state = 'running';
        run.stats = null;
        run.summary = null;
        this.clear(run);
        postToWorker(run.worker, { type: 'reset', runId: run.runId });
      }
    }
  }

  /** Runs that a worker is (or could be) stepping. */
  active() {
    return this.slots.filter((run) => run.scenario && run.state !== 'kept' && run.state !== 'error');
  }

  /**
   * Keeps the finished run in slot 1, to compare the next run with.
   *
   * @param {string} label
   */
  keep(label) {
    const [run, kept] = this.slots;
    if (kept.scenario && kept.state !== 'kept') postToWorker(kept.worker, { type: 'stop' });
    kept.runId = this.nextRunId++;
    this.store.copy_run(0, 1);
    Object.assign(kept, { scenario: structuredClone(run.scenario), summary: run.summary, state: 'kept', label });
  }

  /** The run's telemetry as CSV, from its worker. */
  csv() {
    /** @type {Promise<string>} */
    const text = new Promise((resolve) => this.csvRequests.push(resolve));
    postToWorker(this.slots[0].worker, { type: 'csv' });
    return text;
  }

  /**
   * The scenario of a share link, decoded in the run's worker: a long link is read off the page's thread.
   *
   * @param {string} link
   * @returns {Promise<LinkAnswer>}
   */
  decodeLink(link) {
    /** @type {Promise<LinkAnswer>} */
    const answer = new Promise((resolve) => this.linkRequests.push(resolve));
    postToWorker(this.slots[0].worker, { type: 'decode-link', link });
    return answer;
  }

  /**
   * @param {Run} run
   * @param {FromWorker} message
   */
  onMessage(run, message) {
    // A CSV or a link answers the request that asked for it, whichever run is current.
    if (message.type === 'csv') {
      this.csvRequests.shift()?.(message.text);
      return;
    }
    if (message.type === 'link') {
      this.linkRequests.shift()?.(message);
      return;
    }
    if (message.runId !== run.runId) return;
    switch (message.type) {
      case 'started':
        run.totalSteps = message.totalSteps;
        run.periodS = message.periodS;
        this.store.set_ground_map(run.slot, message.groundMap);
        break;
      case 'chunk':
        run.unshown.push({ rows: message.rows, frames: message.frames });
        run.timeS = message.timeS;
        run.summary = JSON.parse(message.summaryJson);
        this.events.chunk(run);
        break;
      case 'reset':
        this.clear(run);
        run.summary = null;
        break;
      case 'done':
        run.summary = JSON.parse(message.summaryJson);
        run.stats = message.stats;
        run.state = 'done';
        this.takeIn();
        this.events.finished(run);
        break;
      case 'error':
        run.state = 'error';
        this.events.error(message.message);
        break;
      default:
        break;
    }
  }
}
