// @ts-check
// The charts on the page: one figure per chart, its canvas drawn by the wasm PlotStore each in its own task (so no
// redraw blocks the page for long), the cursor and readout moved by mouse, touch or arrow keys, the text
// alternative and data table of each chart (both written by the PlotStore), and the PNG sheet of every chart
// shown.

import { element } from './editor.js';
import { $ } from './dom.js';

/** @typedef {import('./pkg/quadftc_web.js').PlotStore} PlotStore */
/** @typedef {import('./pkg/quadftc_web.js').Chart} Chart */
/** @typedef {import('./protocol.js').Scenario} Scenario */
/** @typedef {import('./summary.js').Summary} Summary */

/**
 * What the charts draw from: each run's slot, scenario and summary so far.
 *
 * @typedef {{ slot: number, scenario: Scenario | null, summary: Summary | null }} ChartedRun
 */

/** @typedef {import('./pkg/quadftc_web.js').ChartGeometry} ChartGeometry */
/** @typedef {import('./pkg/quadftc_web.js').DrawOptions} DrawOptions */

/** How far an arrow key moves a chart's cursor, as a share of the time axis; Page Up/Down move ten times as far. */
const KEY_STEP = 0.01;

/**
 * The parts of a chart's figure the cursor moves.
 *
 * @typedef {{ canvas: HTMLCanvasElement, cursor: HTMLElement, readout: HTMLElement, table: HTMLTableElement,
 *   tableView: HTMLDetailsElement, text: HTMLElement, live: HTMLElement }} ChartParts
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
    /** @type {Map<string, ChartGeometry | null>} */
    this.geometry = new Map();
    this.redrawQueued = false;
    this.redrawRunning = false;
    /** @type {Map<string, ChartParts>} */
    this.parts = new Map();
    /** Where each chart's cursor is [s]; none until a pointer or key puts it somewhere. @type {Map<string, number>} */
    this.cursorS = new Map();
    /**
     * The header of the PNG sheet composed last, for the automation hooks: its lines as printed, and the sheet
     * rows it takes [px]. @type {{ lines: string[], heightPx: number } | null}
     */
    this.pngHeader = null;
  }

  /**
   * Builds a figure for every chart in `container`: its canvas (focusable, named by the chart's title and
   * described by its text alternative), cursor, readout and data table.
   */
  build(/** @type {HTMLElement} */ container) {
    for (const chart of this.charts) {
      const id = chart.id;
      const text = element('p', { id: `chart-${id}-text`, class: 'visually-hidden' });
      const canvas = /** @type {HTMLCanvasElement} */ (element('canvas', {
        id: `chart-${id}`,
        role: 'img',
        tabindex: 0,
        'aria-label': chart.title,
        'aria-describedby': text.id,
      }));
      const cursor = element('div', { class: 'cursor', hidden: true });
      const readout = element('div', { class: 'readout', hidden: true, 'aria-hidden': 'true' });
      const table = /** @type {HTMLTableElement} */ (element('table', { class: 'chart-table' }));
      const tableView = /** @type {HTMLDetailsElement} */ (element('details', { class: 'chart-data' }, [
        element('summary', { text: 'Data table (tap the chart or use its arrow keys to move the cursor)' }),
        table,
      ]));
      const live = element('p', { class: 'visually-hidden', 'aria-live': 'polite' });
      const figure = element('figure', { class: `chart${chart.wide ? ' wide' : ''}`, 'data-chart': id }, [
        canvas,
        cursor,
        readout,
        text,
        live,
        tableView,
      ]);
      container.append(figure);
      /** @type {ChartParts} */
      const parts = { canvas, cursor, readout, table, tableView, text, live };
      this.parts.set(id, parts);
      const atPointer = (/** @type {PointerEvent} */ event) => this.moveCursor(chart, this.timeAt(chart, event.offsetX));
      canvas.addEventListener('pointermove', (event) => {
        if (event.pointerType === 'mouse') atPointer(event);
      });
      // A tap (or a click) puts the cursor where it lands; it stays there after the finger lifts.
      canvas.addEventListener('pointerdown', atPointer);
      // The readout goes when the pointer or the focus leaves; the data table keeps reading where it was.
      canvas.addEventListener('pointerleave', (event) => {
        if (event.pointerType === 'mouse') this.hideReadout(chart);
      });
      canvas.addEventListener('keydown', (event) => this.onKey(chart, event));
      canvas.addEventListener('blur', () => this.hideReadout(chart));
      tableView.addEventListener('toggle', () => this.fillTable(chart));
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

  /** @returns {DrawOptions} */
  drawOptions() {
    const runs = this.runs();
    const scenarios = runs.flatMap((r) => (r.scenario ? [r.scenario] : []));
    const a = runs[0].scenario || this.edited();
    /** @type {import('./pkg/quadftc_web.js').ChartMarker[]} */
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
      fdi_threshold_degps: (a.controller.kind === 'cascade' ? a.controller.fdi_threshold_degps : undefined) ?? 2,
    };
  }

  /**
   * @param {Chart} chart
   * @param {DrawOptions} options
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
    const parts = /** @type {ChartParts} */ (this.parts.get(chart.id));
    parts.text.textContent = this.store.describe(chart, options);
    const t = this.cursorS.get(chart.id);
    if (t !== undefined && !parts.readout.hidden) this.moveCursor(chart, t);
    else this.fillTable(chart);
  }

  /** Queues a redraw of every chart, each in its own task (a streaming run's are paced by pacing.js). */
  scheduleRedraw() {
    if (this.redrawQueued) return;
    this.redrawQueued = true;
    setTimeout(() => requestAnimationFrame(() => this.redrawAll()), 0);
  }

  redrawAll() {
    if (this.redrawRunning) {
      setTimeout(() => this.redrawAll(), 20);
      return;
    }
    this.redrawQueued = false;
    this.redrawRunning = true;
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

  /** True when no redraw is running or waiting (for the e2e tests). */
  idle() {
    return !this.redrawQueued && !this.redrawRunning;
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
   * The time axis of a chart in canvas pixels: the plotting area of a chart against time, the whole width for
   * the trajectory and the map (whose cursor walks through the run without a line of its own).
   *
   * @param {Chart} chart
   * @returns {ChartGeometry | null}
   */
  timeAxis(chart) {
    const g = this.geometry.get(chart.id);
    if (g) return g;
    if (!this.geometry.has(chart.id)) return null;
    const canvas = this.canvas(chart);
    const t_end_s = Math.max(...this.runs().map((r) => r.scenario?.duration_s ?? 0));
    return { left_px: 0, right_px: canvas.width, top_px: 0, bottom_px: canvas.height, t_start_s: 0, t_end_s };
  }

  /**
   * The time under a point of the chart, `offsetX` CSS pixels from its left edge; NaN outside the time axis.
   *
   * @param {Chart} chart
   * @param {number} offsetX
   */
  timeAt(chart, offsetX) {
    const g = this.timeAxis(chart);
    const x = offsetX * (window.devicePixelRatio || 1);
    if (!g || x < g.left_px || x > g.right_px) return NaN;
    return g.t_start_s + ((x - g.left_px) / (g.right_px - g.left_px)) * (g.t_end_s - g.t_start_s);
  }

  /**
   * Arrow keys move the cursor by a hundredth of the time axis (Page Up/Down by a tenth), Home and End to the
   * ends; Escape hides it.
   *
   * @param {Chart} chart
   * @param {KeyboardEvent} event
   */
  onKey(chart, event) {
    const g = this.timeAxis(chart);
    if (!g) return;
    const span = g.t_end_s - g.t_start_s;
    const now = this.cursorS.get(chart.id) ?? g.t_start_s;
    /** @type {Record<string, number>} */
    const moves = {
      ArrowRight: now + KEY_STEP * span,
      ArrowUp: now + KEY_STEP * span,
      ArrowLeft: now - KEY_STEP * span,
      ArrowDown: now - KEY_STEP * span,
      PageUp: now + 10 * KEY_STEP * span,
      PageDown: now - 10 * KEY_STEP * span,
      Home: g.t_start_s,
      End: g.t_end_s,
    };
    if (event.key === 'Escape') {
      this.cursorS.delete(chart.id);
      this.hideReadout(chart);
      return;
    }
    if (!(event.key in moves)) return;
    event.preventDefault();
    const t = Math.min(g.t_end_s, Math.max(g.t_start_s, moves[event.key]));
    this.moveCursor(chart, t);
    const parts = /** @type {ChartParts} */ (this.parts.get(chart.id));
    parts.live.textContent = this.readoutText(chart, t);
  }

  /** @param {Chart} chart */
  hideReadout(chart) {
    const parts = /** @type {ChartParts} */ (this.parts.get(chart.id));
    parts.cursor.hidden = true;
    parts.readout.hidden = true;
  }

  /**
   * Puts a chart's cursor at `t` [s] and shows the values there in its readout (and its data table); hides
   * them for a time off the axis or before the run has a record.
   *
   * @param {Chart} chart
   * @param {number} t
   */
  moveCursor(chart, t) {
    const parts = /** @type {ChartParts} */ (this.parts.get(chart.id));
    const g = this.timeAxis(chart);
    const values = g && Number.isFinite(t) && this.store.rows(0) > 0 ? this.store.readout(chart, 0, t) : null;
    if (!g || !values) {
      this.hideReadout(chart);
      return;
    }
    this.cursorS.set(chart.id, t);
    const scale = window.devicePixelRatio || 1;
    const x = (g.left_px + ((t - g.t_start_s) / (g.t_end_s - g.t_start_s)) * (g.right_px - g.left_px)) / scale;
    parts.cursor.style.left = `${x}px`;
    // The trajectory and the map have no time axis to draw the cursor on.
    parts.cursor.hidden = !this.geometry.get(chart.id);
    parts.readout.replaceChildren(this.valueTable(chart, t));
    parts.readout.hidden = false;
    // Inside the plotting area, clear of the title and legend, on the side of the cursor with room.
    parts.readout.style.top = `${g.top_px / scale + 4}px`;
    const width = parts.canvas.getBoundingClientRect().width;
    const right = x + 12 + parts.readout.offsetWidth > width;
    parts.readout.style.left = right ? '' : `${x + 12}px`;
    parts.readout.style.right = right ? `${width - x + 12}px` : '';
    if (parts.tableView.open) this.fillTable(chart);
  }

  /**
   * The values of a chart at `t` [s], the run's and the compared run's, as table rows: label, value(s), unit.
   *
   * @param {Chart} chart
   * @param {number} t
   */
  valueTable(chart, t) {
    const values = this.store.readout(chart, 0, t) ?? [];
    const compared = this.store.rows(1) > 0 ? this.store.readout(chart, 1, t) : null;
    const table = document.createElement('table');
    for (const [i, entry] of values.entries()) {
      const row = table.insertRow();
      const head = document.createElement('th');
      head.scope = 'row';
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
    return table;
  }

  /**
   * The readout at `t` as one line of text, for the keyboard's live region.
   *
   * @param {Chart} chart
   * @param {number} t
   */
  readoutText(chart, t) {
    const values = this.store.readout(chart, 0, t) ?? [];
    // A unitless value's unit is `-`, which is not read out.
    const unit = (/** @type {string} */ u) => (u === '-' ? '' : ` ${u}`);
    return values.map((v) => `${v.label} ${v.text ?? formatValue(v.value)}${unit(v.unit)}`).join(', ');
  }

  /**
   * The data table view: what the cursor reads, or the run's latest record while no cursor is placed.
   *
   * @param {Chart} chart
   */
  fillTable(chart) {
    const parts = /** @type {ChartParts} */ (this.parts.get(chart.id));
    if (!parts.tableView.open || this.store.rows(0) === 0) return;
    const t = this.cursorS.get(chart.id) ?? Infinity;
    const shown = this.valueTable(chart, t);
    const head = parts.table.createTHead();
    const caption = this.store.rows(1) > 0 ? 'value, then the compared run' : 'value';
    head.replaceChildren();
    const row = head.insertRow();
    for (const text of ['', caption, ...(this.store.rows(1) > 0 ? [''] : []), 'unit']) {
      const cell = document.createElement('th');
      cell.scope = 'col';
      cell.textContent = text;
      row.append(cell);
    }
    parts.table.replaceChildren(head, ...shown.tBodies);
  }

  /**
   * Draws every shown chart again at twice the size of a desktop layout onto one sheet, two columns wide, below
   * a header with the title, the scenario's description and its share link, and encodes it as PNG.
   *
   * @param {{ title: string, description: string, link: string }} header
   * @param {(blob: Blob | null) => void} done
   */
  composePng(header, done) {
    const { scale, columnPx, gapPx, heightPx } = PNG_SHEET;
    const width = (2 * columnPx + gapPx) * scale;
    const options = { ...this.drawOptions(), scale };
    const sheet = document.createElement('canvas');
    const context = /** @type {CanvasRenderingContext2D} */ (sheet.getContext('2d'));
    const margin = gapPx * scale;
    const lines = PNG_HEADER.map(({ part, font, breakAnywhere }) => ({
      font,
      lines: wrapLines(context, font, header[part], width - 2 * margin, breakAnywhere),
    }));
    const lineHeight = (/** @type {string} */ font) => Math.round(Number(font.match(/(\d+)px/)?.[1] ?? 12) * 1.35);
    const headerHeight = margin + lines.reduce((h, block) => h + block.lines.length * lineHeight(block.font), 0) + margin;
    this.pngHeader = { lines: lines.flatMap((block) => block.lines), heightPx: headerHeight };
    // Each chart on its own canvas, placed in rows of two (a wide chart takes a row).
    const placements = [];
    let y = headerHeight;
    let column = 0;
    let rowHeight = 0;
    for (const chart of this.shown()) {
      const wide = chart.wide;
      if (wide || column === 2) {
        y += rowHeight + (rowHeight ? gapPx * scale : 0);
        column = 0;
        rowHeight = 0;
      }
      const canvas = document.createElement('canvas');
      canvas.width = (wide ? 2 * columnPx + gapPx : columnPx) * scale;
      canvas.height = (heightPx[/** @type {keyof typeof heightPx} */ (chart.id)] ?? heightPx[wide ? 'wide' : 'narrow']) * scale;
      this.store.draw(canvas, chart, options);
      placements.push({ canvas, x: wide ? 0 : column * (columnPx + gapPx) * scale, y });
      rowHeight = Math.max(rowHeight, canvas.height);
      column = wide ? 2 : column + 1;
    }
    sheet.width = width;
    sheet.height = y + rowHeight;
    context.fillStyle = '#ffffff';
    context.fillRect(0, 0, sheet.width, sheet.height);
    context.fillStyle = '#212529';
    context.textBaseline = 'top';
    let textY = margin;
    for (const block of lines) {
      context.font = block.font;
      for (const line of block.lines) {
        context.fillText(line, margin, textY);
        textY += lineHeight(block.font);
      }
    }
    for (const p of placements) context.drawImage(p.canvas, p.x, p.y);
    sheet.toBlob(done, 'image/png');
  }
}

/**
 * The PNG sheet's own layout [CSS px, drawn at `scale`]: two columns, each chart as tall as on a desktop.
 */
const PNG_SHEET = {
  scale: 2,
  columnPx: 640,
  gapPx: 16,
  /** By chart id, else by width. */
  heightPx: { narrow: 272, wide: 384, map: 480 },
};

/** The sheet's header lines, in order, each with its font (at the sheet's scale). */
const PNG_HEADER = /** @type {const} */ ([
  { part: 'title', font: `600 ${20 * PNG_SHEET.scale}px sans-serif`, breakAnywhere: false },
  { part: 'description', font: `${14 * PNG_SHEET.scale}px sans-serif`, breakAnywhere: false },
  { part: 'link', font: `${11 * PNG_SHEET.scale}px monospace`, breakAnywhere: true },
]);

/**
 * `text` in lines no wider than `width` in `font`, broken at spaces (or anywhere, for a link).
 *
 * @param {CanvasRenderingContext2D} context
 * @param {string} font
 * @param {string} text
 * @param {number} width
 * @param {boolean} breakAnywhere
 */
function wrapLines(context, font, text, width, breakAnywhere) {
  context.font = font;
  const pieces = breakAnywhere ? [...text] : text.split(/\s+/).filter((word) => word !== '');
  const joiner = breakAnywhere ? '' : ' ';
  /** @type {string[]} */
  const lines = [];
  for (const piece of pieces) {
    const last = lines.at(-1);
    if (last !== undefined && context.measureText(last + joiner + piece).width <= width) {
      lines[lines.length - 1] = last + joiner + piece;
    } else {
      lines.push(piece);
    }
  }
  return lines;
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
