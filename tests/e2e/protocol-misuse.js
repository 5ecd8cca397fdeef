// @ts-check
// Worker messages that protocol.js must refuse. `cargo xtask test` type-checks this file with the page
// (www/tsconfig.json): each line under `@ts-expect-error` must be a type error, so a protocol loosened until
// one of them passes fails the check ("Unused '@ts-expect-error' directive"). Never run, only checked.

import { postToPage, postToWorker } from '../../www/protocol.js';

/**
 * Posts each deliberate mistake; never called.
 *
 * @param {Worker} worker
 * @param {import('../../www/protocol.js').Scenario} scenario
 */
export function misuse(worker, scenario) {
  // @ts-expect-error: a speed is a number.
  postToWorker(worker, { type: 'speed', speed: 'fast' });
  // @ts-expect-error: no such message.
  postToWorker(worker, { type: 'rewind' });
  // @ts-expect-error: a start names its run.
  postToWorker(worker, { type: 'start', scenario, speed: 1, paused: false });
  const page = { postMessage() {} };
  // @ts-expect-error: a chunk's rows are a Float64Array, not an array.
  postToPage(page, { runId: 1, type: 'chunk', rows: [], frames: new Float64Array(), timeS: 0, summaryJson: '{}' });
  // @ts-expect-error: a page message carries the id of its run.
  postToPage(page, { type: 'resumed' });
}
