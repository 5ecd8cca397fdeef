// @ts-check
// The campaign panel: axes over the scenario being edited, run as a campaign across navigator.hardwareConcurrency
// campaign workers (campaign-worker.js), with the heat map and histograms (of the whole campaign or per value of
// an axis) filling in as cases finish. A click on a heat map cell opens its first case as a normal run. The
// campaign is a link of its own (`#c1....`), and its case table (byte for byte `quadftc sweep`'s cases.csv), aggregate and campaign file download. The cases,
// rows, aggregate and charts are the wasm CampaignView's, the same code as the CLI's.

import { CampaignView, decode_campaign_link, is_campaign_link, scenario_text } from './pkg/quadftc_web.js';
import { download } from './downloads.js';
import { postToCampaignWorker } from './protocol.js';

/** @typedef {import('./protocol.js').Scenario} Scenario */
/** @typedef {import('./protocol.js').FromCampaignWorker} FromCampaignWorker */

/**
 * Where a campaign is; the e2e tests read it from `body[data-campaign-state]`.
 *
 * @typedef {'idle' | 'running' | 'done' | 'stopped' | 'error'} CampaignState
 */

/** The scenario file the downloaded campaign file names as its base. */
const BASE_FILE = 'campaign-base.toml';
/** Least time between two redraws of the charts while cases arrive [ms]. */
const REDRAW_MS = 200;
/**
 * Cases each worker holds at once: the one it runs and the next, so that it never waits idle for the page to
 * read a row and hand it another.
 */
const CASES_PER_WORKER = 2;
/** The histograms CampaignView draws, by index. */
const HISTOGRAMS = 3;

/**
 * The axis a new panel starts with: what section 5.2 of the paper asks.
 *
 * @type {Array<{ path: string, values: string }>}
 */
const DEFAULT_AXES = [
  { path: 'faults[0].rotor', values: '1, 2, 3, 4' },
  { path: 'faults[0].loss', values: '0.1..0.5 x 5' },
];

/**
 * Creates an element with attributes and children.
 *
 * @param {string} tag
 * @param {Record<string, string>} [attributes]
 * @param {Array<Node | string>} [children]
 */
function element(tag, attributes = {}, children = []) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attributes)) node.setAttribute(name, value);
  node.append(...children);
  return node;
}

/**
 * The paths of a scenario's leaves that an axis can sweep (numbers, text, flags), `faults[0].loss` style.
 *
 * @param {unknown} value
 * @param {string} prefix
 * @param {string[]} out
 */
function leafPaths(value, prefix, out) {
  if (Array.isArray(value)) {
    value.forEach((item, i) => leafPaths(item, `${prefix}[${i}]`, out));
  } else if (value !== null && typeof value === 'object') {
    for (const [key, inner] of Object.entries(value)) leafPaths(inner, prefix ? `${prefix}.${key}` : key, out);
  } else if (prefix && value !== null) {
    out.push(prefix);
  }
  return out;
}

/**
 * An axis' values as written in the panel: a list (`1, 2, 3`; a word is text, `pid`) or a range
 * (`0.1..0.5 x 5`, both ends included), as the campaign file's `values` or `range`.
 *
 * @param {string} path
 * @param {string} text
 * @returns {{ path: string, values?: Array<number | string>, range?: { start: number, stop: number, count: number } }}
 */
export function axisOf(path, text) {
  const range = text.match(/^\s*(-?[\d.e+-]+)\s*\.\.\s*(-?[\d.e+-]+)\s*[x×]\s*(\d+)\s*$/);
  if (range) return { path, range: { start: Number(range[1]), stop: Number(range[2]), count: Number(range[3]) } };
  const values = text.split(',').map((t) => t.trim()).filter((t) => t !== '');
  return { path, values: values.map((t) => (t !== '' && Number.isFinite(Number(t)) ? Number(t) : t)) };
}

/**
 * An axis of a campaign file as the panel writes it.
 *
 * @param {{ path: string, values?: unknown[], range?: { start: number, stop: number, count?: number, step?: number } }} axis
 */
function axisText(axis) {
  if (axis.range) {
    const { start, stop, count, step } = axis.range;
    return count !== undefined ? `${start}..${stop} x ${count}` : `${start}..${stop} x ${Math.round((stop - start) / (step || 1)) + 1}`;
  }
  return (axis.values || []).join(', ');
}

export class CampaignPanel {
  /**
   * @param {HTMLElement} container where the panel is built (a `<details>`)
   * @param {() => Scenario} scenario the scenario being edited: the campaign's base
   * @param {(scenario: Scenario) => void} openCase flies a case as a normal run
   */
  constructor(container, scenario, openCase) {
    this.container = container;
    this.scenario = scenario;
    this.openCase = openCase;
    /** @type {CampaignView | null} */
    this.view = null;
    /** @type {Scenario | null} */
    this.base = null;
    /**
     * The campaign workers, kept from one campaign to the next: a new worker compiles and instantiates the
     * wasm, and its hot functions are optimised again, all on the cores the cases need. @type {Worker[]}
     */
    this.pool = [];
    /**
     * The workers holding cases, and how many each: a new campaign drops them, a stopped one is over once none
     * is left. @type {Map<Worker, number>}
     */
    this.busy = new Map();
    this.campaignId = 0;
    this.nextCase = 0;
    /** @type {{ startedMs: number, wallMs: number, busyMs: number, plantSteps: number, workers: number }} */
    this.stats = { startedMs: 0, wallMs: 0, busyMs: 0, plantSteps: 0, workers: 0 };
    /** @type {ReturnType<typeof setTimeout> | null} */
    this.redrawTimer = null;
    const hardware = Math.max(1, navigator.hardwareConcurrency || 1);
    this.axesBox = element('div', { class: 'campaign-axes' });
    this.paths = element('datalist', { id: 'campaign-paths' });
    this.seeds = /** @type {HTMLInputElement} */ (element('input', { id: 'campaign-seeds', type: 'number', min: '1', step: '1', value: '2' }));
    this.workerCount = /** @type {HTMLSelectElement} */ (element('select', { id: 'campaign-workers' }));
    for (let n = 1; n <= hardware; n += 1) this.workerCount.append(new Option(String(n), String(n), n === hardware, n === hardware));
    this.figure = /** @type {HTMLSelectElement} */ (element('select', { id: 'campaign-figure' }));
    for (const name of CampaignView.heat_map_figures()) this.figure.append(new Option(name.replaceAll('_', ' '), name));
    this.figure.addEventListener('change', () => this.draw());
    this.histogramAxis = /** @type {HTMLSelectElement} */ (element('select', { id: 'campaign-histogram-axis' }));
    this.histogramAxis.addEventListener('change', () => this.draw());
    this.runButton = /** @type {HTMLButtonElement} */ (element('button', { type: 'button', id: 'campaign-run', class: 'primary' }, ['▶ Run campaign']));
    this.stopButton = /** @type {HTMLButtonElement} */ (element('button', { type: 'button', id: 'campaign-stop', disabled: '' }, ['Stop']));
    this.progress = element('span', { id: 'campaign-progress', class: 'hint', 'aria-live': 'polite' });
    this.error = element('p', { id: 'campaign-error', class: 'field-error', role: 'alert' });
    this.heat = /** @type {HTMLCanvasElement} */ (element('canvas', { id: 'campaign-heat', role: 'img', 'aria-label': 'campaign heat map; click a cell to fly its first case' }));
    this.histograms = Array.from({ length: HISTOGRAMS }, (_, i) =>
      /** @type {HTMLCanvasElement} */ (element('canvas', { id: `campaign-histogram-${i}`, role: 'img', 'aria-label': 'campaign histogram' })));
    this.link = /** @type {HTMLInputElement} */ (element('input', { id: 'campaign-link', type: 'text', readonly: '' }));
    const button = (/** @type {string} */ id, /** @type {string} */ text, /** @type {() => void} */ action) => {
      const b = /** @type {HTMLButtonElement} */ (element('button', { type: 'button', id, class: 'small' }, [text]));
      b.addEventListener('click', action);
      return b;
    };
    const addAxis = button('campaign-add-axis', 'Add axis', () => this.addAxis('', ''));
    this.container.append(
      element('summary', {}, ['Campaign: many flights of this scenario']),
      element('p', { class: 'hint' }, ['Axes over the scenario being edited: a field path and its values, a list (1, 2, 3) or a range (0.1..0.5 x 5). Every combination runs with each seed, on every core; the charts fill in as cases finish. Click a heat map cell to fly its first case.']),
      this.paths,
      this.axesBox,
      element('div', { class: 'row' }, [
        addAxis,
        element('label', { class: 'inline', for: 'campaign-seeds' }, ['Seeds per point ', this.seeds]),
        element('label', { class: 'inline', for: 'campaign-workers' }, ['Workers ', this.workerCount]),
      ]),
      element('div', { class: 'toolbar' }, [this.runButton, this.stopButton, this.progress]),
      this.error,
      element('div', { class: 'row' }, [
        element('label', { class: 'inline', for: 'campaign-figure' }, ['Heat map of ', this.figure]),
        element('label', { class: 'inline', for: 'campaign-histogram-axis' }, ['Histograms of ', this.histogramAxis]),
      ]),
      element('div', { class: 'campaign-charts' }, [this.heat, ...this.histograms]),
      element('div', { class: 'row' }, [this.link, button('campaign-copy-link', 'Copy campaign link', () => navigator.clipboard?.writeText(this.link.value))]),
      element('div', { class: 'downloads row' }, [
        button('campaign-download-cases', 'Cases CSV', () => this.save('cases.csv', this.view?.cases_csv(), 'text/csv')),
        button('campaign-download-aggregate', 'Aggregate CSV', () => this.save('aggregate.csv', this.view?.aggregate_csv(), 'text/csv')),
        button('campaign-download-toml', 'Campaign TOML', () => {
          this.save('campaign.toml', this.view?.campaign_toml(BASE_FILE), 'application/toml');
          if (this.base) this.save(BASE_FILE, scenario_text(this.base, 'toml'), 'application/toml');
        }),
      ]),
    );
    for (const axis of DEFAULT_AXES) this.addAxis(axis.path, axis.values);
    this.runButton.addEventListener('click', () => this.run(Number(this.workerCount.value)));
    this.stopButton.addEventListener('click', () => this.stop());
    this.heat.addEventListener('click', (event) => this.onHeatClick(event));
    this.container.addEventListener('toggle', () => this.refreshPaths());
    this.setState('idle');
    // The automation hooks of the e2e tests and the benchmark.
    Object.assign(window, {
      quadftcCampaign: {
        casesCsv: () => this.view?.cases_csv() ?? '',
        aggregateCsv: () => this.view?.aggregate_csv() ?? '',
        campaignToml: () => this.view?.campaign_toml(BASE_FILE) ?? '',
        baseToml: () => (this.base ? scenario_text(this.base, 'toml') : ''),
        stats: () => ({ ...this.stats }),
        run: (/** @type {number} */ workers) => this.run(workers),
      },
    });
  }

  /**
   * @param {string} name
   * @param {string | undefined} text
   * @param {string} type
   */
  save(name, text, type) {
    if (text) download(name, new Blob([text], { type }));
  }

  /** Offers the edited scenario's fields as axis paths. */
  refreshPaths() {
    this.paths.replaceChildren(...leafPaths(this.scenario(), '', []).map((path) => new Option(path, path)));
  }

  /**
   * @param {string} path
   * @param {string} values
   */
  addAxis(path, values) {
    const pathInput = /** @type {HTMLInputElement} */ (element('input', { type: 'text', class: 'campaign-path', list: 'campaign-paths', value: path, 'aria-label': 'axis field path', placeholder: 'faults[0].loss' }));
    const valuesInput = /** @type {HTMLInputElement} */ (element('input', { type: 'text', class: 'campaign-values', value: values, 'aria-label': 'axis values', placeholder: '0.1, 0.2 or 0.1..0.5 x 5' }));
    const row = element('div', { class: 'row campaign-axis' }, [pathInput, valuesInput]);
    const remove = /** @type {HTMLButtonElement} */ (element('button', { type: 'button', class: 'small', 'aria-label': 'remove axis' }, ['×']));
    remove.addEventListener('click', () => row.remove());
    row.append(remove);
    this.axesBox.append(row);
  }

  /** The campaign file the form describes, as the TOML's shape. */
  campaignFile() {
    const axes = [...this.axesBox.querySelectorAll('.campaign-axis')].map((row) => {
      const [path, values] = [...row.querySelectorAll('input')].map((input) => input.value.trim());
      return axisOf(path, values);
    }).filter((axis) => axis.path !== '');
    const base = this.scenario();
    return { description: `campaign over ${base.description || 'the edited scenario'}`, base: { file: BASE_FILE }, seeds: Math.max(1, Math.round(Number(this.seeds.value) || 1)), axes };
  }

  /**
   * Fills the form from a campaign (a campaign link's) and runs it over `base`.
   *
   * @param {string} campaignJson
   * @param {Scenario} base
   */
  open(campaignJson, base) {
    const file = JSON.parse(campaignJson);
    this.axesBox.replaceChildren();
    for (const axis of file.axes || []) this.addAxis(axis.path, axisText(axis));
    this.seeds.value = String(file.seeds || 1);
    /** @type {HTMLDetailsElement} */ (this.container).open = true;
    this.start(JSON.stringify(file), base, Number(this.workerCount.value));
  }

  /**
   * Runs the form's campaign over the edited scenario on `workers` workers.
   *
   * @param {number} workers
   */
  run(workers) {
    this.start(JSON.stringify(this.campaignFile()), structuredClone(this.scenario()), workers);
  }

  /**
   * @param {string} campaignJson
   * @param {Scenario} base
   * @param {number} workers
   */
  start(campaignJson, base, workers) {
    this.dropBusyWorkers();
    this.error.textContent = '';
    try {
      this.view?.free();
      this.view = new CampaignView(campaignJson, base);
    } catch (error) {
      this.view = null;
      this.fail(error instanceof Error ? error.message : String(error));
      return;
    }
    this.base = base;
    const axes = /** @type {{ axes: string[] }} */ (this.view.outline()).axes;
    this.histogramAxis.replaceChildren(
      new Option('the whole campaign', ''),
      ...axes.map((path, i) => new Option(`each value of ${path}`, String(i))),
    );
    this.campaignId += 1;
    this.nextCase = 0;
    const count = Math.max(1, Math.min(workers, this.view.case_count()));
    this.stats = { startedMs: performance.now(), wallMs: 0, busyMs: 0, plantSteps: 0, workers: count };
    this.link.value = this.view.link(location.href.split('#')[0]);
    this.setState('running');
    this.draw();
    while (this.pool.length < count) this.pool.push(this.newWorker());
    for (const worker of this.pool.slice(0, count)) {
      postToCampaignWorker(worker, { type: 'campaign-plan', campaignId: this.campaignId, campaignJson, base });
      for (let i = 0; i < CASES_PER_WORKER; i += 1) this.dispatch(worker);
    }
  }

  /** A campaign worker for the pool. */
  newWorker() {
    const worker = new Worker(new URL('./campaign-worker.js', import.meta.url), { type: 'module' });
    worker.onmessage = (event) => this.onMessage(worker, /** @type {FromCampaignWorker} */ (event.data));
    worker.onerror = (event) => this.fail(`a campaign worker failed: ${event.message || 'unknown error'}`);
    return worker;
  }

  /** Ends the cases still running (a new campaign does not wait for the old one's): their workers go. */
  dropBusyWorkers() {
    for (const worker of this.busy.keys()) worker.terminate();
    this.pool = this.pool.filter((worker) => !this.busy.has(worker));
    this.busy.clear();
  }

  /**
   * Hands `worker` the next case, if any is left.
   *
   * @param {Worker} worker
   */
  dispatch(worker) {
    if (!this.view || this.nextCase >= this.view.case_count()) return;
    postToCampaignWorker(worker, { type: 'campaign-case', campaignId: this.campaignId, k: this.nextCase });
    this.busy.set(worker, (this.busy.get(worker) ?? 0) + 1);
    this.nextCase += 1;
  }

  /**
   * @param {Worker} worker
   * @param {FromCampaignWorker} message
   */
  onMessage(worker, message) {
    if (message.campaignId !== this.campaignId || !this.view) return;
    if (message.type === 'campaign-error') {
      this.fail(message.message);
      return;
    }
    const held = (this.busy.get(worker) ?? 1) - 1;
    if (held > 0) this.busy.set(worker, held);
    else this.busy.delete(worker);
    this.view.push_row(message.k, message.line);
    this.stats.busyMs += message.busyMs;
    this.stats.plantSteps += message.plantSteps;
    if (document.body.dataset.campaignState === 'running') this.dispatch(worker);
    const done = this.view.done();
    const total = this.view.case_count();
    this.stats.wallMs = performance.now() - this.stats.startedMs;
    if (done === total) {
      this.setState('done');
      this.draw();
    } else if (this.busy.size === 0 && document.body.dataset.campaignState === 'stopped') {
      this.draw();
    } else {
      this.scheduleDraw();
    }
  }

  /** Hands out no new case; the ones the workers hold (CASES_PER_WORKER each) finish and are kept. */
  stop() {
    if (document.body.dataset.campaignState !== 'running') return;
    this.setState('stopped');
  }

  /** @param {string} message */
  fail(message) {
    // A worker that failed may be broken: the pool starts afresh.
    for (const worker of this.pool) worker.terminate();
    this.pool = [];
    this.busy.clear();
    this.error.textContent = message;
    this.setState('error');
  }

  /** @param {CampaignState} state */
  setState(state) {
    document.body.dataset.campaignState = state;
    this.runButton.disabled = state === 'running';
    this.stopButton.disabled = state !== 'running';
  }

  scheduleDraw() {
    if (this.redrawTimer !== null) return;
    this.redrawTimer = setTimeout(() => {
      this.redrawTimer = null;
      this.draw();
    }, REDRAW_MS);
  }

  /**
   * Sizes a canvas to its box at the page's pixel ratio; false when it is not shown.
   *
   * @param {HTMLCanvasElement} canvas
   */
  fit(canvas) {
    const rect = canvas.getBoundingClientRect();
    const scale = window.devicePixelRatio || 1;
    const [width, height] = [Math.round(rect.width * scale), Math.round(rect.height * scale)];
    if (width === 0 || height === 0) return false;
    if (canvas.width !== width || canvas.height !== height) Object.assign(canvas, { width, height });
    return true;
  }

  /**
   * Draws the charts and the progress line. Every change to the page costs a layout, a paint and a composite on
   * the cores the workers need, so it is done here, at most every REDRAW_MS while cases arrive, not per case.
   */
  draw() {
    if (!this.view) return;
    const rate = this.stats.plantSteps / (this.stats.wallMs / 1000 || Infinity);
    this.progress.textContent = `${this.view.done()} of ${this.view.case_count()} cases, ${(rate / 1e6).toFixed(2)} M plant steps/s on ${this.stats.workers} worker(s)`;
    const scale = window.devicePixelRatio || 1;
    if (this.fit(this.heat)) this.view.draw_heat_map(this.heat, this.figure.value, scale);
    // The whole campaign's histograms, or one band per value of the chosen axis.
    const axis = this.histogramAxis.value === '' ? undefined : Number(this.histogramAxis.value);
    this.histograms.forEach((canvas, i) => {
      if (this.view && this.fit(canvas)) this.view.draw_histogram(canvas, i, axis, scale);
    });
  }

  /** @param {MouseEvent} event */
  onHeatClick(event) {
    if (!this.view) return;
    const rect = this.heat.getBoundingClientRect();
    const x = ((event.clientX - rect.left) * this.heat.width) / rect.width;
    const y = ((event.clientY - rect.top) * this.heat.height) / rect.height;
    const k = this.view.heat_map_case_at(this.heat.width, this.heat.height, x, y, window.devicePixelRatio || 1);
    if (k !== undefined) this.openCase(/** @type {Scenario} */ (this.view.case_scenario(k)));
  }
}

/**
 * The campaign of the address's campaign link (`#c1....`): undefined when the address holds none (it may hold a
 * scenario's link), null when it is refused, which the link banner then says.
 *
 * @returns {{ campaignJson: string, base: Scenario } | null | undefined}
 */
export function campaignFromLocation() {
  if (!is_campaign_link(location.hash)) return undefined;
  const banner = /** @type {HTMLElement} */ (document.getElementById('link-banner'));
  try {
    const decoded = decode_campaign_link(location.href);
    banner.hidden = true;
    return decoded;
  } catch (error) {
    banner.textContent = `This campaign link could not be opened: ${error instanceof Error ? error.message : String(error)}.`;
    banner.hidden = false;
    return null;
  }
}
