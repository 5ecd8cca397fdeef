// @ts-check
// The run's summary as metric boxes: the outcome, the landing, what fault detection found against the true
// loss, tracking, tilt, time at the rotor limits and the real-time factor; the compared run's beside each.

import { element } from './editor.js';

/** @typedef {import('./protocol.js').Scenario} Scenario */
/** @typedef {import('./protocol.js').RunStats} RunStats */

/**
 * The fields of `quadftc run --summary` that the boxes show.
 *
 * @typedef {{
 *   crashed: boolean,
 *   end_reason: string,
 *   fdi: { detected: boolean, rotor: number | null, loss: number | null, time_s: number | null },
 *   tracking: { rms_position_error_m: number, max_position_error_m: number, max_tilt_deg: number } | null,
 *   saturated_s: number[],
 *   landing: Landing | null,
 * }} Summary
 */

/**
 * @typedef {{
 *   outcome: string,
 *   touchdown_speed_mps: number | null,
 *   touchdown_tilt_deg: number | null,
 *   nearest_obstacle_m: number | null,
 * }} Landing
 */

/**
 * A run as the summary reads it: its summary so far, what the worker measured once it ended, and the true
 * loss of the detected rotor, read from the run's telemetry (`PlotStore.true_loss`).
 *
 * @typedef {{ summary: Summary, stats: RunStats | null, trueLoss: number | undefined }} SummaryInput
 */

/**
 * One metric box.
 *
 * @param {string} name
 * @param {string} value
 * @param {string} [tone] `good`, `bad` or nothing
 * @param {string} [detail] smaller text after the value
 */
function metric(name, value, tone = '', detail = '') {
  const text = element('div', { class: 'value', text: value }, [detail ? element('small', { text: ` ${detail}` }) : null]);
  return element('div', { class: `metric ${tone}` }, [element('div', { class: 'name', text: name }), text]);
}

/**
 * The texts of the boxes for one run.
 *
 * @param {SummaryInput} run
 */
function describe({ summary: s, stats, trueLoss }) {
  const outcome = s.crashed ? 'crashed' : s.end_reason === 'completed' ? 'completed' : 'running';
  const fdi = s.fdi;
  return {
    outcome,
    outcomeTone: s.crashed ? 'bad' : outcome === 'completed' ? 'good' : '',
    detection: fdi.detected ? `rotor ${fdi.rotor}` : 'none',
    detectionDetail: fdi.detected ? `at ${fixed(fdi.time_s, 2)} s` : '',
    loss: fdi.detected ? fixed(fdi.loss, 3) : '—',
    lossDetail: fdi.detected && trueLoss !== undefined ? `true ${trueLoss.toFixed(3)}` : '',
    tracking: s.tracking ? `${s.tracking.rms_position_error_m.toFixed(3)} m` : '—',
    trackingDetail: s.tracking ? `max ${s.tracking.max_position_error_m.toFixed(2)} m` : '',
    tilt: s.tracking ? `${s.tracking.max_tilt_deg.toFixed(1)}°` : '—',
    saturated: `${s.saturated_s.reduce((a, b) => a + b, 0).toFixed(2)} s`,
    speed: stats ? `${realTimeFactor(stats.simulatedS, stats.wallMs)}×` : '…',
    speedDetail: stats ? `stepping alone ${realTimeFactor(stats.simulatedS, stats.busyMs)}×` : '',
    ...describeLanding(s.landing),
  };
}

/**
 * A number with `digits` decimals; `—` for none.
 *
 * @param {number | null} value
 * @param {number} digits
 */
function fixed(value, digits) {
  return value === null ? '—' : value.toFixed(digits);
}

/**
 * The emergency landing's outcome for the summary; nothing when the logic never left nominal flight.
 *
 * @param {Landing | null} landing
 */
function describeLanding(landing) {
  if (!landing || landing.outcome === 'none') return { landing: null, landingTone: '', landingDetail: '' };
  const details = [];
  if (landing.touchdown_speed_mps !== null) {
    details.push(`touchdown ${landing.touchdown_speed_mps.toFixed(2)} m/s, tilt ${fixed(landing.touchdown_tilt_deg, 1)}°`);
  }
  if (landing.nearest_obstacle_m !== null) {
    details.push(`${landing.nearest_obstacle_m.toFixed(1)} m from the nearest obstacle`);
  }
  return {
    landing: landing.outcome.replace('_', ' '),
    landingTone: landing.outcome === 'landed' ? 'good' : 'bad',
    landingDetail: details.join('; '),
  };
}

/**
 * Simulated time over the wall time it took, rounded for reading.
 *
 * @param {number} simulatedS
 * @param {number} elapsedMs
 */
function realTimeFactor(simulatedS, elapsedMs) {
  return Math.round((simulatedS * 1000) / Math.max(elapsedMs, 1e-3)).toLocaleString('en');
}

/**
 * Shows the run's summary in `boxes` and its JSON in `json`, with the compared run's beside each figure.
 *
 * @param {HTMLElement} boxes
 * @param {HTMLElement} json
 * @param {SummaryInput} run
 * @param {SummaryInput | null} compared
 */
export function renderSummary(boxes, json, run, compared) {
  const d = describe(run);
  const b = compared ? describe(compared) : null;
  /** @param {keyof typeof d} field */
  const vs = (field) => (b ? `vs ${b[field]}` : '');
  const shown = [
    metric('Outcome', d.outcome, d.outcomeTone, vs('outcome')),
    metric('Fault detected', d.detection, run.summary.fdi.detected ? 'good' : '', b ? vs('detection') : d.detectionDetail),
    metric('Estimated loss f̂', d.loss, '', b ? vs('loss') : d.lossDetail),
    metric('RMS tracking error', d.tracking, '', b ? vs('tracking') : d.trackingDetail),
    metric('Largest tilt', d.tilt, '', vs('tilt')),
    metric('Rotor time at limits', d.saturated, '', vs('saturated')),
    metric('Real-time factor', d.speed, '', d.speedDetail),
  ];
  if (d.landing) shown.splice(1, 0, metric('Landing', d.landing, d.landingTone, b && b.landing ? vs('landing') : d.landingDetail));
  boxes.replaceChildren(...shown);
  json.textContent = JSON.stringify(run.summary, null, 2);
}
