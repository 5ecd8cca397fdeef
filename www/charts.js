// @ts-check
// The charts on the page: one canvas per chart, drawn by the wasm PlotStore each in its own task (so no redraw
// blocks the page for long), the hover cursor and readout, and the PNG sheet of every chart shown.

import { element } from './editor.js';
import { $ } from './dom.js';

/** @typedef {import('./pkg/quadftc_web.js').PlotStore} PlotStore */
/** @typedef {import('./pkg/quadftc_web.js').Chart} Chart */
/** @typedef {import('./protocol.js').Scenario} Scenario */
/** @typedef {import('./summary.js').Summary} Summary */

/** Least time between two redraws while a run streams [ms]. */
const STREAM_REDRAW_MS = 150;
/**
 * No streaming redraw in a run's first moments [ms]: a run at full speed is over by then, and drawing
 * meanwhile would only take a core from the worker.
 */
const FIRST_STREAM_REDRAW_MS = 120;

/**
 * What the charts draw from: each run's slot, scenario and summary so far.
 *
 * @typedef {{ slot: number, scenario: Scenario | null, summary: Summary | null }} ChartedRun
 */

/**
 * Where a time chart put its plotting area (`PlotStore.draw`'s answer).
 *
 * @typedef {{ left_px: number, right_px: number, top_px: number, bottom_px: number, t_start_s: number,
 *   t_end_s: number }} Geometry
 */

/**
 * One value of the readout (`PlotStore.readout`'s answer).
 *
 * @typedef {{ label: string, value: number, unit: string, text?: string }} ReadoutValue
 */

/** Charts of the emergency landing, shown only for scenarios that have one, by chart id. */
const LANDING_CHARTS = { map: hasWorld, timeline: hasEmergency };

/** @param {Scenario} scenario */
function hasWorld(scenario) {
  return scenario.world !== undefined && scenario.world !== null;
}

/** @param {Scenario} scenario */
function hasEmergency(scenario) {
  return scenario.controller.kind === 'cascade' && scenario.controller.emergency != null;
}

export class Charts {
  /**
   * @param {PlotStore} store the runs' telemetry
   * @param {Chart[]} charts every chart, in page order (`PlotStore.charts()`)
   * @param {() => ChartedRun[]} runs the runs now
   * @param {() => Scenario} edited the scenario in the editor, for the axes before a run
   * @param {(message: string) => void} fail shows a failure
   */
  constructor(store, charts, runs, edited, fail) {
    this.store = store;
    this.charts = charts;
    this.runs = runs;
    this.edited = edited;
    this.fail = fail;
    /** @type {Map<string, Geometry | null>} */
    this.geometry = new Map();
    this.redrawQueued = false;
    this.redrawRunning = false;
    this.lastRedrawMs = 0;
    /** When the latest run was started [ms, page time]. */
    this.runStartedMs = 0;
  }

  /** Builds a canvas, cursor and readout for every chart in `container`. */
  build(/** @type {HTMLElement} */ container) {
    for (const chart of this.charts) {
      const id = chart.id;
      const canvas = /** @type {HTMLCanvasElement} */ (element('canvas', { id: `chart-${id}`, role: 'img', 'aria-label': `${id} chart` }));
      const cursor = element('div', { class: 'cursor', hidden: true });
      const readout = element('div', { class: 'readout', hidden: true });
      const figure = element('figure', { class: `chart${chart.wide ? ' wide' : ''}`, 'data-chart': id }, [
        canvas,
        cursor,
        readout,
      ]);
      container.append(figure);
      canvas.addEventListener('pointermove', (/** @type {PointerEvent} */ event) => this.showReadout(chart, canvas, cursor, readout, event));
      canvas.addEventListener('pointerleave', () => {
        cursor.hidden = true;
        readout.hidden = true;
      });
    }
  }

  /**
   * The canvas of a chart.
   *
   * @param {Chart} chart
   * @returns {HTMLCanvasElement}
   */
  canvas(chart) {
    return /** @type {HTMLCanvasElement} */ ($(`chart-${chart.id}`));
  }

  /** The charts not hidden. */
  shown() {
    return this.charts.filter((chart) => !this.figure(chart).hidden);
  }

  /** @param {Chart} chart */
  figure(chart) {
    return /** @type {HTMLElement} */ (this.canvas(chart).parentElement);
  }

  drawOptions() {
    const runs = this.runs();
    const scenarios = runs.flatMap((r) => (r.scenario ? [r.scenario] : []));
    const a = runs[0].scenario || this.edited();
    /** @type {Array<{ t_s: number, label: string, kind: 'fault' | 'detection', slot: number }>} */
    const markers = [];
    for (const run of runs) {
      if (!run.scenario) continue;
      const suffix = run.slot === 1 ? ' (faded)' : '';
      for (const fault of run.scenario.faults) {
        markers.push({ t_s: fault.at_s, label: `fault r${fault.rotor}${suffix}`, kind: 'fault', slot: run.slot });
      }
      const fdi = run.summary && run.summary.fdi;
      if (fdi && fdi.detected && fdi.time_s !== null) {
        markers.push({ t_s: fdi.time_s, label: `detected r${fdi.rotor}${suffix}`, kind: 'detection', slot: run.slot });
      }
    }
    return {
      t_end_s: Math.max(...scenarios.map((s) => s.duration_s), a.duration_s),
      scale: window.devicePixelRatio || 1,
      markers,
      rotor_speed_min_rpm: a.vehicle.rotor_speed_min_rpm,
      rotor_speed_max_rpm: a.vehicle.rotor_speed_max_rpm,
      fdi_threshold_degps: a.controller.kind === 'cascade' ? a.controller.fdi_threshold_degps : 2,
    };
  }

  /**
   * @param {Chart} chart
   * @param {ReturnType<Charts['drawOptions']>} options
   */
  draw(chart, options) {
    const canvas = this.canvas(chart);
    const rect = canvas.getBoundingClientRect();
    const scale = options.scale;
    const width = Math.max(1, Math.round(rect.width * scale));
    const height = Math.max(1, Math.round(rect.height * scale));
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    this.geometry.set(chart.id, this.store.draw(canvas, chart, options));
  }

  /** A run was started: streaming redraws wait for its first moments. */
  runStarted() {
    this.runStartedMs = performance.now();
  }

  /**
   * Queues a redraw of every chart, each in its own task; streaming redraws are spaced out.
   *
   * @param {boolean} now false while a run streams
   */
  scheduleRedraw(now) {
    if (this.redrawQueued) return;
    this.redrawQueued = true;
    const due = Math.max(this.lastRedrawMs + STREAM_REDRAW_MS, this.runStartedMs + FIRST_STREAM_REDRAW_MS);
    const wait = now ? 0 : Math.max(0, due - performance.now());
    setTimeout(() => requestAnimationFrame(() => this.redrawAll()), wait);
  }

  redrawAll() {
    if (this.redrawRunning) {
      setTimeout(() => this.redrawAll(), 20);
      return;
    }
    this.redrawQueued = false;
    this.redrawRunning = true;
    this.lastRedrawMs = performance.now();
    const options = this.drawOptions();
    this.showLandingCharts();
    const queue = this.shown();
    const next = () => {
      const chart = queue.shift();
      if (chart === undefined) {
        this.redrawRunning = false;
        return;
      }
      try {
        this.draw(chart, options);
      } catch (error) {
        this.redrawRunning = false;
        this.fail(`drawing the ${chart.id} chart failed: ${error instanceof Error ? error.message : error}`);
        return;
      }
      setTimeout(next, 0);
    };
    next();
  }

  /** Shows the map and timeline only when the run (or the compared run) has a world or emergency logic. */
  showLandingCharts() {
    const scenarios = this.runs().flatMap((r) => (r.scenario ? [r.scenario] : []));
    for (const chart of this.charts) {
      const wanted = LANDING_CHARTS[/** @type {keyof typeof LANDING_CHARTS} */ (chart.id)];
      if (wanted) this.figure(chart).hidden = !scenarios.some(wanted);
    }
  }

  /** Draws every shown chart in one go and returns how long it took [ms] (for the benchmark). */
  timeRedraw() {
    const options = this.drawOptions();
    this.showLandingCharts();
    const begin = performance.now();
    for (const chart of this.shown()) this.draw(chart, options);
    return performance.now() - begin;
  }

  /**
   * @param {Chart} chart
   * @param {HTMLCanvasElement} canvas
   * @param {HTMLElement} cursor
   * @param {HTMLElement} readout
   * @param {PointerEvent} event
   */
  showReadout(chart, canvas, cursor, readout, event) {
    const g = this.geometry.get(chart.id);
    const scale = window.devicePixelRatio || 1;
    if (!g) return;
    const x = event.offsetX * scale;
    if (x < g.left_px || x > g.right_px || this.store.rows(0) === 0) {
      cursor.hidden = true;
      readout.hidden = true;
      return;
    }
    const t = g.t_start_s + ((x - g.left_px) / (g.right_px - g.left_px)) * (g.t_end_s - g.t_start_s);
    cursor.style.left = `${event.offsetX}px`;
    cursor.hidden = false;
    /** @type {ReadoutValue[]} */
    const values = this.store.readout(chart, 0, t);
    /** @type {ReadoutValue[] | null} */
    const compared = this.store.rows(1) > 0 ? this.store.readout(chart, 1, t) : null;
    const table = document.createElement('table');
    for (const [i, entry] of values.entries()) {
      const row = table.insertRow();
      const head = document.createElement('th');
      head.textContent = entry.label;
      row.append(head);
      row.insertCell().textContent = entry.text ?? formatValue(entry.value);
      row.cells[1].className = 'num';
      if (compared && compared[i]) {
        row.insertCell().textContent = compared[i].text ?? formatValue(compared[i].value);
        row.cells[2].className = 'num faded';
      }
      row.insertCell().textContent = entry.unit;
    }
    readout.replaceChildren(table);
    readout.hidden = false;
    // Inside the plotting area, clear of the title and legend.
    readout.style.top = `${g.top_px / scale + 4}px`;
    const box = canvas.getBoundingClientRect();
    const left = event.offsetX + 12;
    readout.style.left = left + 190 > box.width ? '' : `${left}px`;
    readout.style.right = left + 190 > box.width ? `${box.width - event.offsetX + 12}px` : '';
  }

  /**
   * Draws every shown chart onto one sheet, two columns wide, and encodes it as PNG.
   *
   * @param {(blob: Blob | null) => void} done
   */
  composePng(done) {
    const shown = this.shown();
    const gap = 8;
    const columnWidth = Math.max(...shown.filter((c) => !c.wide).map((c) => this.canvas(c).width));
    const width = 2 * columnWidth + gap;
    let y = 0;
    const placements = [];
    let column = 0;
    let rowHeight = 0;
    for (const chart of shown) {
      const canvas = this.canvas(chart);
      const wide = chart.wide;
      if (wide || column === 2) {
        y += rowHeight + (rowHeight ? gap : 0);
        column = 0;
        rowHeight = 0;
      }
      placements.push({ canvas, x: wide ? 0 : column * (columnWidth + gap), y, w: wide ? width : columnWidth });
      rowHeight = Math.max(rowHeight, canvas.height);
      column = wide ? 2 : column + 1;
    }
    const sheet = document.createElement('canvas');
    sheet.width = width;
    sheet.height = y + rowHeight;
    const context = /** @type {CanvasRenderingContext2D} */ (sheet.getContext('2d'));
    context.fillStyle = '#ffffff';
    context.fillRect(0, 0, sheet.width, sheet.height);
    for (const p of placements) context.drawImage(p.canvas, p.x, p.y, p.w, (p.canvas.height * p.w) / p.canvas.width);
    sheet.toBlob(done, 'image/png');
  }
}

/**
 * A readout value as a reader writes it.
 *
 * @param {number} value
 */
function formatValue(value) {
  if (!Number.isFinite(value)) return '—';
  const magnitude = Math.abs(value);
  if (magnitude !== 0 && (magnitude < 1e-3 || magnitude >= 1e5)) return value.toExponential(3);
  // Four significant digits, never fewer integer digits (9000 stays 9000).
  const text = magnitude >= 1e4 ? value.toFixed(0) : value.toPrecision(4);
  return text.includes('.') ? text.replace(/0+$/, '').replace(/\.$/, '') : text;
}
