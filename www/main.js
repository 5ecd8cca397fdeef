// The page: wires the scenario editor, the two simulation workers (the run,
// and the run it is compared with), the plots, the summary, downloads and
// share links together. Drawing happens here (see web/src/lib.rs for why);
// each chart is drawn in its own task, so no redraw blocks the page for long.

import init, {
  PlotStore,
  decode_share_link,
  parse_scenario_text,
  preset_list,
  preset_scenario,
  scenario_text,
  share_link,
} from './pkg/quadftc_web.js';
import { ScenarioEditor, element } from './editor.js';

const DEFAULT_PRESET = 'paper-fig6';
/** Least time between two redraws while a run streams [ms]. */
const STREAM_REDRAW_MS = 150;
/**
 * No streaming redraw in a run's first moments [ms]: a run at full speed is
 * over by then, and drawing meanwhile would only take a core from the worker.
 */
const FIRST_STREAM_REDRAW_MS = 120;
/** Charts of the emergency landing, shown only for scenarios that have one. */
const LANDING_CHARTS = { map: hasWorld, timeline: hasEmergency };

const $ = (id) => document.getElementById(id);

/** Variants of the edited scenario that the compared run can fly. */
const VARIANTS = {
  'fdi-off': { text: 'FDI off', cascade: (c) => { c.fdi = false; } },
  'fdi-on': { text: 'FDI on', cascade: (c) => { c.fdi = true; } },
  pid: { text: 'PID rate loop', cascade: (c) => { c.rate_loop = 'pid'; } },
  'sliding-mode': { text: 'sliding-mode rate loop', cascade: (c) => { c.rate_loop = 'sliding_mode'; } },
  'delay-100ms': { text: 'identification delay 0.1 s', cascade: (c) => { c.fdi_delay_s = 0.1; } },
  'no-fault': { text: 'no faults', scenario: (s) => { s.faults = []; } },
};

let store;
let editor;
/** Every chart of the page, in page order (`PlotStore.charts()`). */
let charts = [];
const geometry = new Map();
let nextRunId = 1;
let presetName = DEFAULT_PRESET;
let redrawQueued = false;
let redrawRunning = false;
let lastRedrawMs = 0;
/** When the latest run was started [ms, page time]. */
let runStartedMs = 0;
const csvRequests = [];

/** The two runs: slot 0 is the run, slot 1 the one it is compared with. */
const runs = [0, 1].map((slot) => ({
  slot,
  worker: null,
  runId: 0,
  scenario: null,
  summary: null,
  state: 'idle',
  timeS: 0,
  totalSteps: 0,
  periodS: 0.01,
  stats: null,
  label: slot === 0 ? 'this run' : '',
}));

await init();
store = new PlotStore();
setUp();

function setUp() {
  charts = PlotStore.charts();
  buildCharts();
  for (const run of runs) {
    run.worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
    run.worker.onmessage = (event) => onWorkerMessage(run, event.data);
    run.worker.onerror = (event) => fail(`the simulation worker failed: ${event.message || 'unknown error'}`);
  }
  const select = $('preset');
  for (const { name, description } of preset_list()) {
    select.append(new Option(name, name));
    select.lastChild.title = description;
  }
  select.addEventListener('change', () => {
    if (select.value === '') return;
    presetName = select.value;
    editor.load(preset_scenario(select.value));
    showPresetDescription();
  });

  editor = new ScenarioEditor($('editor'), onScenarioEdited);
  const linked = scenarioFromLocation();
  if (linked) {
    presetName = 'link';
    select.prepend(new Option('(from the link)', ''));
    select.value = '';
    editor.load(linked);
  } else {
    select.value = DEFAULT_PRESET;
    editor.load(preset_scenario(DEFAULT_PRESET));
  }
  showPresetDescription();
  window.addEventListener('hashchange', () => {
    const scenario = scenarioFromLocation();
    if (scenario) {
      editor.load(scenario);
      startRun();
    }
  });

  $('run').addEventListener('click', startRun);
  $('pause').addEventListener('click', togglePause);
  $('step').addEventListener('click', stepOnce);
  $('reset').addEventListener('click', resetRuns);
  $('speed').addEventListener('change', () => {
    for (const run of runs) run.worker.postMessage({ type: 'speed', speed: currentSpeed() });
  });
  $('compare').addEventListener('change', onCompareChanged);
  $('keep').addEventListener('click', keepRun);
  $('copy-link').addEventListener('click', copyLink);
  $('download-csv').addEventListener('click', downloadCsv);
  $('download-toml').addEventListener('click', () => downloadScenario('toml'));
  $('download-json').addEventListener('click', () => downloadScenario('json'));
  $('download-png').addEventListener('click', downloadPng);
  $('advanced').addEventListener('toggle', refreshJsonText);
  $('apply-json').addEventListener('click', applyJsonText);
  new ResizeObserver(() => scheduleRedraw(true)).observe($('charts'));

  window.quadftc = { timeRedraw, runs };
  setRunState('idle');
  startRun();
}

/** The scenario of the address's share link; null when there is none or it is broken. */
function scenarioFromLocation() {
  const banner = $('link-banner');
  if (location.hash === '' || location.hash === '#') return null;
  try {
    const scenario = decode_share_link(location.href);
    banner.hidden = true;
    return scenario;
  } catch (error) {
    banner.textContent = `This link could not be opened: ${error.message}. The default scenario (${DEFAULT_PRESET}) is loaded instead.`;
    banner.hidden = false;
    return null;
  }
}

function showPresetDescription() {
  const scenario = editor.value();
  $('preset-description').textContent = scenario.description || '';
}

function onScenarioEdited(scenario, valid) {
  $('run').disabled = !valid;
  if (valid) $('share-link').value = share_link(baseUrl(), scenario);
  if ($('advanced').open && document.activeElement !== $('scenario-json')) refreshJsonText();
}

function baseUrl() {
  return location.href.split('#')[0];
}

function currentSpeed() {
  const value = $('speed').value;
  return value === 'max' ? Infinity : Number(value);
}

function setRunState(state) {
  document.body.dataset.runState = state;
  // After Reset the runs wait at t = 0, as if paused.
  const active = state === 'running' || state === 'paused' || state === 'reset';
  $('pause').disabled = !active;
  $('step').disabled = !active;
  $('reset').disabled = state === 'idle' || state === 'loading';
  $('pause').textContent = state === 'paused' || state === 'reset' ? 'Resume' : 'Pause';
  $('download-csv').disabled = runs[0].state === 'idle';
  $('download-png').disabled = runs[0].state === 'idle';
  $('keep').disabled = runs[0].state !== 'done';
}

// ---- Runs -------------------------------------------------------------------

function startRun() {
  if (!editor.isValid()) return;
  const scenario = editor.value();
  history.replaceState(null, '', share_link(baseUrl(), scenario));
  $('share-link').value = location.href;
  window.quadftcSummary = undefined;
  $('run-error').hidden = true;
  runStartedMs = performance.now();
  startSlot(runs[0], scenario);
  const compare = $('compare').value;
  const variant = VARIANTS[compare];
  if (variant) {
    const compared = variantOf(scenario, variant);
    if (compared) {
      runs[1].label = variant.text;
      startSlot(runs[1], compared);
    } else {
      stopSlot(runs[1]);
    }
  }
  updateCompareNote();
  setRunState('running');
}

function variantOf(scenario, variant) {
  const copy = structuredClone(scenario);
  if (variant.scenario) variant.scenario(copy);
  if (variant.cascade) {
    if (copy.controller.kind !== 'cascade') return null;
    variant.cascade(copy.controller);
  }
  return copy;
}

/** Starts a run in its worker; `paused` leaves it at t = 0 until Resume or Step. */
function startSlot(run, scenario, paused = false) {
  run.runId = nextRunId++;
  run.scenario = scenario;
  run.summary = null;
  run.state = 'running';
  run.timeS = 0;
  run.stats = null;
  store.clear(run.slot);
  run.worker.postMessage({ type: 'start', scenario, speed: currentSpeed(), runId: run.runId, paused });
}

/** Forgets a run, and has its worker stop stepping it. */
function stopSlot(run) {
  run.runId = nextRunId++;
  run.state = 'idle';
  run.scenario = null;
  run.summary = null;
  run.worker.postMessage({ type: 'stop' });
  store.clear(run.slot);
}

function togglePause() {
  const resume = document.body.dataset.runState !== 'running';
  for (const run of activeRuns()) run.worker.postMessage({ type: resume ? 'resume' : 'pause' });
  setRunState(resume ? 'running' : 'paused');
}

function stepOnce() {
  for (const run of activeRuns()) run.worker.postMessage({ type: 'step' });
  setRunState('paused');
}

function resetRuns() {
  for (const run of runs) {
    if (run.scenario && run.state !== 'kept') {
      // A new id: whatever the worker sent before the reset (a `done` on
      // its way, say) no longer counts.
      run.runId = nextRunId++;
      run.state = 'running';
      run.stats = null;
      run.summary = null;
      store.clear(run.slot);
      run.worker.postMessage({ type: 'reset', runId: run.runId });
    }
  }
  window.quadftcSummary = undefined;
  setRunState('reset');
}

/** Runs that a worker is (or could be) stepping. */
function activeRuns() {
  return runs.filter((run) => run.scenario && run.state !== 'kept' && run.state !== 'error');
}

function onWorkerMessage(run, message) {
  // A CSV answers the request that asked for it, whichever run is current.
  if (message.type === 'csv') {
    csvRequests.shift()?.(message.text);
    return;
  }
  if (message.runId !== run.runId) return;
  switch (message.type) {
    case 'started':
      run.totalSteps = message.totalSteps;
      run.periodS = message.periodS;
      store.set_ground_map(run.slot, message.groundMap);
      break;
    case 'chunk':
      store.append(run.slot, message.rows);
      store.append_frames(run.slot, message.frames);
      run.timeS = message.timeS;
      run.summary = JSON.parse(message.summaryJson);
      updateProgress();
      scheduleRedraw(false);
      break;
    case 'reset':
      store.clear(run.slot);
      run.summary = null;
      break;
    case 'done':
      run.summary = JSON.parse(message.summaryJson);
      run.stats = message.stats;
      run.state = 'done';
      onRunFinished(run);
      break;
    case 'error':
      run.state = 'error';
      fail(message.message);
      break;
    default:
      break;
  }
}

function onRunFinished(run) {
  if (run.slot === 0) window.quadftcSummary = run.summary;
  else window.quadftcCompareSummary = run.summary;
  renderSummary();
  if (activeRuns().every((r) => r.state === 'done')) {
    scheduleRedraw(true);
    setRunState('done');
  }
}

function fail(message) {
  const box = $('run-error');
  box.textContent = message;
  box.hidden = false;
  setRunState('error');
}

function updateProgress() {
  const run = runs[0];
  const total = run.totalSteps * run.periodS;
  $('progress').value = total > 0 ? Math.min(1, run.timeS / total) : 0;
  $('clock').textContent = `t = ${run.timeS.toFixed(2)} s of ${total.toFixed(2)} s`;
  renderSummary();
}

// ---- Compare ----------------------------------------------------------------

function onCompareChanged() {
  const value = $('compare').value;
  if (value === 'none') {
    stopSlot(runs[1]);
  } else if (value === 'kept') {
    if (runs[1].state !== 'kept') keepRun();
  } else if (runs[0].scenario) {
    const compared = variantOf(runs[0].scenario, VARIANTS[value]);
    if (compared) {
      runs[1].label = VARIANTS[value].text;
      // A paused page starts the compared run paused too, so both stay in step.
      const state = document.body.dataset.runState;
      const paused = state === 'paused' || state === 'reset';
      startSlot(runs[1], compared, paused);
      if (!paused) setRunState('running');
    } else {
      stopSlot(runs[1]);
      $('compare-note').textContent = `“${VARIANTS[value].text}” needs the cascade controller.`;
      renderSummary();
      scheduleRedraw(true);
      return;
    }
  }
  updateCompareNote();
  renderSummary();
  scheduleRedraw(true);
}

/** Keeps the finished run in slot 1, to compare the next run with. */
function keepRun() {
  const run = runs[0];
  if (run.state !== 'done') {
    $('compare').value = runs[1].state === 'kept' ? 'kept' : 'none';
    $('compare-note').textContent = 'Only a finished run can be kept.';
    return;
  }
  if (runs[1].scenario && runs[1].state !== 'kept') runs[1].worker.postMessage({ type: 'stop' });
  runs[1].runId = nextRunId++;
  store.copy_run(0, 1);
  Object.assign(runs[1], {
    scenario: structuredClone(run.scenario),
    summary: run.summary,
    state: 'kept',
    label: `kept run (${presetName})`,
  });
  $('compare').value = 'kept';
  updateCompareNote();
  renderSummary();
  scheduleRedraw(true);
}

function updateCompareNote() {
  const run = runs[1];
  $('compare-note').textContent = run.scenario ? `Faded lines: ${run.label}.` : '';
}

// ---- Summary ----------------------------------------------------------------

function metric(name, value, tone = '', detail = '') {
  const text = element('div', { class: 'value', text: value }, [detail ? element('small', { text: ` ${detail}` }) : null]);
  return element('div', { class: `metric ${tone}` }, [element('div', { class: 'name', text: name }), text]);
}

function describe(run) {
  const s = run.summary;
  const scenario = run.scenario;
  const outcome = s.crashed ? 'crashed' : s.end_reason === 'completed' ? 'completed' : 'running';
  const fdi = s.fdi;
  const trueLoss = fdi.detected ? trueLossOf(scenario, fdi.rotor) : null;
  return {
    outcome,
    outcomeTone: s.crashed ? 'bad' : outcome === 'completed' ? 'good' : '',
    detection: fdi.detected ? `rotor ${fdi.rotor}` : 'none',
    detectionDetail: fdi.detected ? `at ${fdi.time_s.toFixed(2)} s` : '',
    loss: fdi.detected ? fdi.loss.toFixed(3) : '—',
    lossDetail: trueLoss === null ? '' : `true ${trueLoss.toFixed(3)}`,
    tracking: s.tracking ? `${s.tracking.rms_position_error_m.toFixed(3)} m` : '—',
    trackingDetail: s.tracking ? `max ${s.tracking.max_position_error_m.toFixed(2)} m` : '',
    tilt: s.tracking ? `${s.tracking.max_tilt_deg.toFixed(1)}°` : '—',
    saturated: `${s.saturated_s.reduce((a, b) => a + b, 0).toFixed(2)} s`,
    speed: run.stats ? `${realTimeFactor(run.stats.simulatedS, run.stats.wallMs)}×` : '…',
    speedDetail: run.stats ? `stepping alone ${realTimeFactor(run.stats.simulatedS, run.stats.busyMs)}×` : '',
    ...describeLanding(s.landing),
  };
}

/** The emergency landing's outcome for the summary; nothing when the logic never left nominal flight. */
function describeLanding(landing) {
  if (!landing || landing.outcome === 'none') return { landing: null };
  const details = [];
  if (landing.touchdown_speed_mps !== null) {
    details.push(`touchdown ${landing.touchdown_speed_mps.toFixed(2)} m/s, tilt ${landing.touchdown_tilt_deg.toFixed(1)}°`);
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

/** Simulated time over the wall time it took, rounded for reading. */
function realTimeFactor(simulatedS, elapsedMs) {
  return Math.round((simulatedS * 1000) / Math.max(elapsedMs, 1e-3)).toLocaleString('en');
}

function trueLossOf(scenario, rotor) {
  const faults = scenario.faults.filter((f) => f.rotor === rotor);
  return faults.length === 0 ? 0 : 1 - faults.reduce((kept, f) => kept * (1 - f.loss), 1);
}

function renderSummary() {
  const a = runs[0];
  if (!a.summary) return;
  const d = describe(a);
  const b = runs[1].summary ? describe(runs[1]) : null;
  const vs = (field) => (b ? `vs ${b[field]}` : '');
  const boxes = [
    metric('Outcome', d.outcome, d.outcomeTone, vs('outcome')),
    metric('Fault detected', d.detection, a.summary.fdi.detected ? 'good' : '', b ? vs('detection') : d.detectionDetail),
    metric('Estimated loss f̂', d.loss, '', b ? vs('loss') : d.lossDetail),
    metric('RMS tracking error', d.tracking, '', b ? vs('tracking') : d.trackingDetail),
    metric('Largest tilt', d.tilt, '', vs('tilt')),
    metric('Rotor time at limits', d.saturated, '', vs('saturated')),
    metric('Real-time factor', d.speed, '', d.speedDetail),
  ];
  if (d.landing) boxes.splice(1, 0, metric('Landing', d.landing, d.landingTone, b && b.landing ? vs('landing') : d.landingDetail));
  $('summary').replaceChildren(...boxes);
  $('summary-json').textContent = JSON.stringify(a.summary, null, 2);
}

// ---- Charts -----------------------------------------------------------------

function buildCharts() {
  const container = $('charts');
  for (const chart of charts) {
    const id = chart.id;
    const canvas = element('canvas', { id: `chart-${id}`, role: 'img', 'aria-label': `${id} chart` });
    const cursor = element('div', { class: 'cursor', hidden: true });
    const readout = element('div', { class: 'readout', hidden: true });
    const figure = element('figure', { class: `chart${chart.wide ? ' wide' : ''}`, 'data-chart': id }, [
      canvas,
      cursor,
      readout,
    ]);
    container.append(figure);
    canvas.addEventListener('pointermove', (event) => showReadout(chart, canvas, cursor, readout, event));
    canvas.addEventListener('pointerleave', () => {
      cursor.hidden = true;
      readout.hidden = true;
    });
  }
}

function drawOptions() {
  const scenarios = runs.filter((r) => r.scenario).map((r) => r.scenario);
  const a = runs[0].scenario || editor.value();
  const markers = [];
  for (const run of runs) {
    if (!run.scenario) continue;
    const suffix = run.slot === 1 ? ' (faded)' : '';
    for (const fault of run.scenario.faults) {
      markers.push({ t_s: fault.at_s, label: `fault r${fault.rotor}${suffix}`, kind: 'fault', slot: run.slot });
    }
    const fdi = run.summary && run.summary.fdi;
    if (fdi && fdi.detected) {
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

function drawChart(chart, options) {
  const canvas = $(`chart-${chart.id}`);
  const rect = canvas.getBoundingClientRect();
  const scale = options.scale;
  const width = Math.max(1, Math.round(rect.width * scale));
  const height = Math.max(1, Math.round(rect.height * scale));
  if (canvas.width !== width || canvas.height !== height) {
    canvas.width = width;
    canvas.height = height;
  }
  geometry.set(chart.id, store.draw(canvas, chart, options));
}

/** Queues a redraw of every chart, each in its own task; streaming redraws are spaced out. */
function scheduleRedraw(now) {
  if (redrawQueued) return;
  redrawQueued = true;
  const due = Math.max(lastRedrawMs + STREAM_REDRAW_MS, runStartedMs + FIRST_STREAM_REDRAW_MS);
  const wait = now ? 0 : Math.max(0, due - performance.now());
  setTimeout(() => requestAnimationFrame(redrawAll), wait);
}

function redrawAll() {
  if (redrawRunning) {
    setTimeout(redrawAll, 20);
    return;
  }
  redrawQueued = false;
  redrawRunning = true;
  lastRedrawMs = performance.now();
  const options = drawOptions();
  showLandingCharts();
  const queue = charts.filter((chart) => !$(`chart-${chart.id}`).parentElement.hidden);
  const next = () => {
    const chart = queue.shift();
    if (chart === undefined) {
      redrawRunning = false;
      return;
    }
    try {
      drawChart(chart, options);
    } catch (error) {
      redrawRunning = false;
      fail(`drawing the ${chart.id} chart failed: ${error.message || error}`);
      return;
    }
    setTimeout(next, 0);
  };
  next();
}

/** Shows the map and timeline only when the run (or the compared run) has a world or emergency logic. */
function showLandingCharts() {
  const scenarios = runs.filter((r) => r.scenario).map((r) => r.scenario);
  for (const [id, wanted] of Object.entries(LANDING_CHARTS)) {
    $(`chart-${id}`).parentElement.hidden = !scenarios.some(wanted);
  }
}

function hasWorld(scenario) {
  return scenario.world !== undefined && scenario.world !== null;
}

function hasEmergency(scenario) {
  return scenario.controller.kind === 'cascade' && scenario.controller.emergency != null;
}

/** Draws every shown chart in one go and returns how long it took [ms] (for the benchmark). */
function timeRedraw() {
  const options = drawOptions();
  showLandingCharts();
  const begin = performance.now();
  for (const chart of charts.filter((c) => !$(`chart-${c.id}`).parentElement.hidden)) drawChart(chart, options);
  return performance.now() - begin;
}

function showReadout(chart, canvas, cursor, readout, event) {
  const g = geometry.get(chart.id);
  const scale = window.devicePixelRatio || 1;
  if (!g) return;
  const x = event.offsetX * scale;
  if (x < g.left_px || x > g.right_px || store.rows(0) === 0) {
    cursor.hidden = true;
    readout.hidden = true;
    return;
  }
  const t = g.t_start_s + ((x - g.left_px) / (g.right_px - g.left_px)) * (g.t_end_s - g.t_start_s);
  cursor.style.left = `${event.offsetX}px`;
  cursor.hidden = false;
  const values = store.readout(chart, 0, t);
  const compared = store.rows(1) > 0 ? store.readout(chart, 1, t) : null;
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

function formatValue(value) {
  if (!Number.isFinite(value)) return '—';
  const magnitude = Math.abs(value);
  if (magnitude !== 0 && (magnitude < 1e-3 || magnitude >= 1e5)) return value.toExponential(3);
  // Four significant digits, never fewer integer digits (9000 stays 9000).
  const text = magnitude >= 1e4 ? value.toFixed(0) : value.toPrecision(4);
  return text.includes('.') ? text.replace(/0+$/, '').replace(/\.$/, '') : text;
}

// ---- Share and downloads ----------------------------------------------------

async function copyLink() {
  const link = $('share-link').value;
  try {
    await navigator.clipboard.writeText(link);
    $('copy-link').textContent = 'Copied';
  } catch {
    $('share-link').select();
    $('copy-link').textContent = 'Select and copy';
  }
  setTimeout(() => {
    $('copy-link').textContent = 'Copy link';
  }, 1500);
}

function fileBase() {
  return `quadftc-${presetName}`;
}

function download(name, blob) {
  const url = URL.createObjectURL(blob);
  const anchor = document.createElement('a');
  anchor.href = url;
  anchor.download = name;
  document.body.append(anchor);
  anchor.click();
  anchor.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

function downloadCsv() {
  const text = new Promise((resolve) => csvRequests.push(resolve));
  runs[0].worker.postMessage({ type: 'csv' });
  text.then((csv) => download(`${fileBase()}.csv`, new Blob([csv], { type: 'text/csv' })));
}

function downloadScenario(format) {
  const scenario = runs[0].scenario || editor.value();
  const type = format === 'json' ? 'application/json' : 'application/toml';
  download(`${fileBase()}.${format}`, new Blob([scenario_text(scenario, format)], { type }));
}

function downloadPng() {
  const button = $('download-png');
  button.disabled = true;
  button.textContent = 'Preparing PNG…';
  // Let the label show before the page is busy composing and encoding.
  setTimeout(() => {
    composePng((blob) => {
      download(`${fileBase()}.png`, blob);
      button.textContent = 'Plots PNG';
      button.disabled = false;
    });
  }, 30);
}

/** Draws every chart onto one sheet, two columns wide, and encodes it as PNG. */
function composePng(done) {
  const shown = charts.filter((chart) => !$(`chart-${chart.id}`).parentElement.hidden);
  const gap = 8;
  const columnWidth = Math.max(...shown.filter((c) => !c.wide).map((c) => $(`chart-${c.id}`).width));
  const width = 2 * columnWidth + gap;
  let y = 0;
  const placements = [];
  let column = 0;
  let rowHeight = 0;
  for (const chart of shown) {
    const canvas = $(`chart-${chart.id}`);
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
  const context = sheet.getContext('2d');
  context.fillStyle = '#ffffff';
  context.fillRect(0, 0, sheet.width, sheet.height);
  for (const p of placements) context.drawImage(p.canvas, p.x, p.y, p.w, (p.canvas.height * p.w) / p.canvas.width);
  sheet.toBlob(done, 'image/png');
}

function refreshJsonText() {
  if (!$('advanced').open) return;
  $('scenario-json').value = JSON.stringify(editor.value(), null, 2);
  $('json-error').textContent = '';
}

function applyJsonText() {
  try {
    // The wasm reader fills defaults, validates, and names the field it refuses.
    editor.load(parse_scenario_text($('scenario-json').value, 'json'));
    $('json-error').textContent = '';
  } catch (error) {
    $('json-error').textContent = error.message;
  }
}
