// @ts-check
// Downloads: the run's telemetry as CSV, its scenario as TOML or JSON (what `quadftc run` reads), the charts as
// one PNG.

import { scenario_text } from './pkg/quadftc_web.js';

/** @typedef {import('./protocol.js').Scenario} Scenario */

/**
 * Saves `blob` as the file `name`.
 *
 * @param {string} name
 * @param {Blob} blob
 */
export function download(name, blob) {
  const url = URL.createObjectURL(blob);
  const anchor = document.createElement('a');
  anchor.href = url;
  anchor.download = name;
  document.body.append(anchor);
  anchor.click();
  anchor.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

/**
 * Saves the telemetry CSV the worker writes.
 *
 * @param {string} base the file name without its extension
 * @param {Promise<string>} csv
 */
export async function downloadCsv(base, csv) {
  download(`${base}.csv`, new Blob([await csv], { type: 'text/csv' }));
}

/**
 * Saves the scenario as text that `quadftc run` reads unchanged.
 *
 * @param {string} base
 * @param {Scenario} scenario
 * @param {'toml' | 'json'} format
 */
export function downloadScenario(base, scenario, format) {
  const type = format === 'json' ? 'application/json' : 'application/toml';
  download(`${base}.${format}`, new Blob([scenario_text(scenario, format)], { type }));
}

/**
 * Saves the charts as one PNG, saying so on the button while the sheet is made.
 *
 * @param {string} base
 * @param {HTMLButtonElement} button
 * @param {(done: (blob: Blob | null) => void) => void} compose draws the sheet and encodes it
 */
export function downloadPng(base, button, compose) {
  button.disabled = true;
  button.textContent = 'Preparing PNG…';
  // Let the label show before the page is busy composing and encoding.
  setTimeout(() => {
    compose((blob) => {
      if (blob) download(`${base}.png`, blob);
      button.textContent = 'Plots PNG';
      button.disabled = false;
    });
  }, 30);
}
