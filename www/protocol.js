// @ts-check
/**
 * The messages between the page and a simulation worker, defined once: the page posts a `ToWorker`, the
 * worker answers with a `FromWorker`. Both sides post through the functions below, so `tsc --checkJs`
 * (run by `cargo xtask test`) refuses a message that is not one of these, on either side.
 *
 * @module
 */

/**
 * A scenario object: the JSON shape of quadftc-sim's `Scenario`, checked by the wasm validator. The page
 * reads the fields named here; the rest it passes on untouched.
 *
 * @typedef {{
 *   description?: string,
 *   duration_s: number,
 *   faults: Array<{ rotor: number, loss: number, at_s: number, ramp_s?: number }>,
 *   vehicle: { rotor_speed_min_rpm: number, rotor_speed_max_rpm: number, [field: string]: unknown },
 *   controller: { kind: string, fdi?: boolean, rate_loop?: string, fdi_delay_s?: number,
 *     fdi_threshold_degps?: number, emergency?: object | null, [field: string]: unknown },
 *   world?: object | null,
 *   [field: string]: unknown,
 * }} Scenario
 */

/**
 * The worker's end of a connected board (serial.js, web/src/board.rs): the ring the page fills with the bytes
 * the serial port reads, and the port the worker posts its frames for the board to.
 *
 * @typedef {{ inbox: SharedArrayBuffer, outbox: MessagePort }} BoardChannel
 */

/** How fast a worker steps: simulated seconds per wall second, `Infinity` for as fast as it can. @typedef {number} Speed */

/**
 * What the page asks a worker.
 *
 * - `start`: fly `scenario` from t = 0 as run `runId` (answers `started`, then `chunk`s and `done`); `paused`
 *   leaves it at t = 0 until `resume` or `step`; with `board`, the flight code is the connected board's.
 * - `pause`, `resume`, `step` (one control period, then paused), `stop` (forget the run).
 * - `reset`: fly the same scenario again from t = 0, paused, as run `runId`.
 * - `speed`: the pace from now on.
 * - `csv`: the telemetry so far as CSV (answers `csv`).
 * - `decode-link`: read the scenario of a share link (answers `link`), so that a long link is decoded off
 *   the page's thread.
 *
 * @typedef {{ type: 'start', scenario: Scenario, speed: Speed, runId: number, paused: boolean, board?: BoardChannel }
 *   | { type: 'pause' } | { type: 'resume' } | { type: 'step' } | { type: 'stop' }
 *   | { type: 'reset', runId: number }
 *   | { type: 'speed', speed: Speed }
 *   | { type: 'csv' }
 *   | { type: 'decode-link', link: string }
 * } ToWorker
 */

/** What a worker measured of a finished run. @typedef {{ simulatedS: number, busyMs: number, wallMs: number }} RunStats */

/**
 * What a worker tells the page, before the worker stamps it with the `runId` of the run it is about (the
 * page drops a message of an older run).
 *
 * - `started`: the run's control period `periodS` [s], its length in periods and its ground map.
 * - `chunk`: telemetry rows and camera frames not sent before (their buffers transferred), the time
 *   reached `timeS` [s] and the summary so far as JSON text.
 * - `done`: the run has ended; its summary and how fast it went.
 * - `reset`, `paused` (at `timeS`), `resumed`: a control message took effect.
 * - `csv`: the CSV asked for.
 * - `link`: the scenario of the link asked for, or why it was refused.
 * - `error`: something failed; `message` says what.
 *
 * @typedef {{ type: 'started', periodS: number, totalSteps: number, groundMap: object[] | null }
 *   | { type: 'chunk', rows: Float64Array, frames: Float64Array, timeS: number, summaryJson: string }
 *   | { type: 'done', summaryJson: string, stats: RunStats }
 *   | { type: 'reset' } | { type: 'paused', timeS: number } | { type: 'resumed' }
 *   | { type: 'csv', text: string }
 *   | { type: 'link', scenario: Scenario } | { type: 'link', error: string }
 *   | { type: 'error', message: string }
 * } WorkerNews
 */

/** A worker's message as the page receives it. @typedef {{ runId: number } & WorkerNews} FromWorker */

/**
 * Posts `message` to `worker`, transferring the objects in `transfer`.
 *
 * @param {Worker} worker
 * @param {ToWorker} message
 * @param {Transferable[]} [transfer]
 */
export function postToWorker(worker, message, transfer = []) {
  worker.postMessage(message, transfer);
}

/**
 * Posts `message` from a worker to the page that started it, transferring the buffers in `transfer`.
 *
 * @param {{ postMessage(message: unknown, transfer: Transferable[]): void }} scope the worker's global scope
 * @param {FromWorker} message
 * @param {Transferable[]} [transfer]
 */
export function postToPage(scope, message, transfer = []) {
  scope.postMessage(message, transfer);
}

/**
 * What the page asks a campaign worker (`campaign-worker.js`, one per core).
 *
 * - `campaign-plan`: hold campaign `campaignId`, the campaign file as JSON text over the base scenario.
 * - `campaign-case`: run case `k` of it (answers `campaign-row`).
 *
 * @typedef {{ type: 'campaign-plan', campaignId: number, campaignJson: string, base: Scenario }
 *   | { type: 'campaign-case', campaignId: number, k: number }
 * } ToCampaignWorker
 */

/**
 * What a campaign worker tells the page: case `k`'s row as one CSV line (the line `quadftc sweep` writes),
 * the worker's time on it [ms] and the plant steps it integrated; or why the campaign or a case failed.
 *
 * @typedef {{ type: 'campaign-row', campaignId: number, k: number, line: string, busyMs: number, plantSteps: number }
 *   | { type: 'campaign-error', campaignId: number, message: string }
 * } FromCampaignWorker
 */

/**
 * Posts `message` to a campaign worker.
 *
 * @param {Worker} worker
 * @param {ToCampaignWorker} message
 */
export function postToCampaignWorker(worker, message) {
  worker.postMessage(message);
}

/**
 * Posts `message` from a campaign worker to the page.
 *
 * @param {{ postMessage(message: unknown): void }} scope the worker's global scope
 * @param {FromCampaignWorker} message
 */
export function postCampaignNews(scope, message) {
  scope.postMessage(message);
}
