// @ts-check
// The page: wires the scenario editor, the two runs (runs.js), the charts (charts.js), the summary
// (summary.js), share links (share.js) and downloads (downloads.js) to the page's controls. Drawing happens
// here, on the page's thread (see web/src/lib.rs for why).

import init, { PlotStore, parse_scenario_text, preset_list, preset_scenario, share_link } from './pkg/quadftc_web.js';
import { ScenarioEditor } from './editor.js';
import { CampaignPanel, campaignFromLocation } from './campaign.js';
import { Charts } from './charts.js';
import { StreamPacer } from './pacing.js';
import { $, byId, setText } from './dom.js';
import { downloadCsv, downloadPng, downloadScenario } from './downloads.js';
import { Runs, VARIANTS, variantOf } from './runs.js';
import { baseUrl, copyLink, scenarioFromLocation } from './share.js';
import { boardSupported, connectBoard } from './serial.js';
import { renderSummary } from './summary.js';
import { downloadUlog } from './ulog.js';

/** @typedef {import('./protocol.js').Scenario} Scenario */
/** @typedef {import('./runs.js').Run} Run */

const DEFAULT_PRESET = 'paper-fig6';
/** Where the layout turns to one column (style.css): the editor then starts folded, as a sheet. */
const NARROW_LAYOUT = '(max-width: 900px)';

/**
 * Where the page is: `loading`, `idle`, `running`, `paused`, `reset` (the runs wait at t = 0, as if paused),
 * `done` or `error`. The e2e tests read it from `body[data-run-state]`.
 *
 * @typedef {'loading' | 'idle' | 'running' | 'paused' | 'reset' | 'done' | 'error'} PageState
 */

await init();
const store = new PlotStore();
/** The preset the scenario started from (`link` for a share link), for file names and the kept run's label. */
let presetName = DEFAULT_PRESET;
/**
 * The share link of the run just started, until the address and the link field get it: with the run's first
 * show, or its end. Changing the address costs the browser a navigation's bookkeeping, which at the start
 * of a run would take a core from the worker (pacing.js). @type {string | null}
 */
let unpublishedLink = null;

/** Puts the started run's share link in the address and the link field, once. */
function publishLink() {
  if (unpublishedLink === null) return;
  history.replaceState(null, '', unpublishedLink);
  byId('share-link', HTMLInputElement).value = location.href;
  unpublishedLink = null;
}

/** Shows what the runs streamed so far. */
function showStreamed() {
  runs.takeIn();
  publishLink();
  updateProgress();
  showSummary();
  charts.scheduleRedraw();
}
const pacer = new StreamPacer(showStreamed);
const runs = new Runs(store, {
  // A run at full speed or in real time is shown at the pacer's pace; a step while paused at once.
  chunk: () => (document.body.dataset.runState === 'running' ? pacer.streamed() : showStreamed()),
  finished: onRunFinished,
  // What a failed run streamed before it failed is shown beside the failure.
  error: (message) => {
    pacer.stopped();
    showStreamed();
    fail(message);
  },
});
const editor = new ScenarioEditor($('editor'), onScenarioEdited);
const campaign = new CampaignPanel($('campaign-panel'), () => editor.value(), (scenario) => {
  editor.load(scenario);
  startRun();
});
const charts = new Charts(
  store,
  PlotStore.charts(),
  () => runs.slots,
  () => editor.value(),
  fail,
);
await setUp();

async function setUp() {
  setUpScenarioSheet();
  charts.build($('charts'));
  const select = byId('preset', HTMLSelectElement);
  for (const { name, description } of preset_list()) {
    const option = new Option(name, name);
    option.title = description;
    select.append(option);
  }
  select.addEventListener('change', () => {
    if (select.value === '') return;
    presetName = select.value;
    editor.load(preset_scenario(select.value));
    showPresetDescription();
  });

  // A campaign link (`#c1....`) holds its base scenario; it is never read as a scenario's link.
  const campaignLink = campaignFromLocation();
  const linked = campaignLink !== undefined ? null : await scenarioFromLocation((link) => runs.decodeLink(link));
  if (campaignLink) {
    loadFromLink(campaignLink.base);
  } else if (linked && 'scenario' in linked) {
    loadFromLink(linked.scenario);
  } else {
    select.value = DEFAULT_PRESET;
    editor.load(preset_scenario(DEFAULT_PRESET));
    showPresetDescription();
    if (linked) showLinkBanner(`This link could not be opened: ${linked.error}. The default scenario (${DEFAULT_PRESET}) is loaded instead.`);
  }
  if (campaignLink) campaign.open(campaignLink.campaignJson, campaignLink.base);
  window.addEventListener('hashchange', onHashChange);

  $('run').addEventListener('click', () => startRun());
  byId('connect-board', HTMLButtonElement).hidden = !boardSupported();
  $('connect-board').addEventListener('click', flyOnBoard);
  $('pause').addEventListener('click', togglePause);
  $('step').addEventListener('click', stepOnce);
  $('reset').addEventListener('click', resetRuns);
  $('speed').addEventListener('change', () => runs.tellAll({ type: 'speed', speed: currentSpeed() }));
  $('compare').addEventListener('change', onCompareChanged);
  $('keep').addEventListener('click', keepRun);
  $('copy-link').addEventListener('click', copyLink);
  $('download-csv').addEventListener('click', () => downloadCsv(fileBase(), runs.csv()));
  $('download-ulog').addEventListener('click', () => downloadUlog(fileBase(), runs.slots[0].scenario || editor.value(), runs.csv()));
  $('download-toml').addEventListener('click', () => downloadScenario(fileBase(), runs.slots[0].scenario || editor.value(), 'toml'));
  $('download-json').addEventListener('click', () => downloadScenario(fileBase(), runs.slots[0].scenario || editor.value(), 'json'));
  $('download-png').addEventListener('click', () =>
    downloadPng(fileBase(), byId('download-png', HTMLButtonElement), (done) => charts.composePng(pngHeader(), done)),
  );
  $('advanced').addEventListener('toggle', refreshJsonText);
  $('apply-json').addEventListener('click', applyJsonText);
  new ResizeObserver(() => charts.scheduleRedraw()).observe($('charts'));

  // The automation hooks of the e2e tests and the benchmark.
  Object.assign(window, {
    quadftc: {
      timeRedraw: () => charts.timeRedraw(),
      chartsIdle: () => charts.idle(),
      // Where a chart against time (or the timeline) put its plotting area, in canvas pixels; null for the others.
      chartGeometry: (/** @type {string} */ id) => charts.geometry.get(id) ?? null,
      // The header lines of the PNG sheet downloaded last, and its height on the sheet [px].
      pngHeader: () => charts.pngHeader,
      runs: runs.slots,
    },
  });
  setRunState('idle');
  // The banner, if any, is about this first run: it stays until the next.
  startRun({ keepBanner: true });
}

/**
 * Shows a scenario that came from a share link; the preset menu says so.
 *
 * @param {Scenario} scenario
 */
function loadFromLink(scenario) {
  const select = byId('preset', HTMLSelectElement);
  if (!select.querySelector('option[value=""]')) select.prepend(new Option('(from the link)', ''));
  select.value = '';
  presetName = 'link';
  editor.load(scenario);
  showPresetDescription();
}

/** A link arriving by hashchange flies at once; a refused one leaves the run shown as it is, and says so. */
async function onHashChange() {
  const campaignLink = campaignFromLocation();
  if (campaignLink !== undefined) {
    if (campaignLink) {
      loadFromLink(campaignLink.base);
      campaign.open(campaignLink.campaignJson, campaignLink.base);
    }
    return;
  }
  const linked = await scenarioFromLocation((link) => runs.decodeLink(link));
  if (!linked) return;
  if ('scenario' in linked) {
    loadFromLink(linked.scenario);
    startRun();
    return;
  }
  // The address goes back to the link of the run shown, which is what Copy link copies.
  const shown = runs.slots[0].scenario;
  if (shown) history.replaceState(null, '', share_link(baseUrl(), shown));
  showLinkBanner(`This link could not be opened: ${linked.error}. The run shown before it is kept.`);
}

/**
 * Says why a link could not be opened and what the page shows instead; the next run clears it.
 *
 * @param {string} message
 */
function showLinkBanner(message) {
  const banner = $('link-banner');
  banner.textContent = message;
  banner.hidden = false;
}

/**
 * The automation hooks of the e2e tests and the benchmark: each slot's summary once its run has finished (or
 * was kept), else undefined. Called at every change of a run's state.
 */
function publishSummaries() {
  /** @param {Run} run */
  const finished = (run) => ((run.state === 'done' || run.state === 'kept') && run.summary ? run.summary : undefined);
  const [run, compared] = runs.slots;
  Object.assign(window, { quadftcSummary: finished(run), quadftcCompareSummary: finished(compared) });
}

/**
 * The Scenario button, the first stop from the top: it folds the editor away or opens it (on a phone, where it
 * starts folded, as a sheet below the run's controls) and then moves the focus into it.
 */
function setUpScenarioSheet() {
  const button = byId('edit-scenario', HTMLButtonElement);
  const sheet = $('scenario-sheet');
  /** @param {boolean} open */
  const show = (open) => {
    sheet.hidden = !open;
    button.setAttribute('aria-expanded', String(open));
    $('layout').classList.toggle('editor-closed', !open);
  };
  show(!window.matchMedia(NARROW_LAYOUT).matches);
  button.addEventListener('click', () => {
    const open = sheet.hidden === true;
    show(open);
    if (open) byId('preset', HTMLSelectElement).focus();
  });
  // On a phone the sheet covers the run: Escape folds it and goes back to its button.
  sheet.addEventListener('keydown', (event) => {
    if (event.key !== 'Escape' || !window.matchMedia(NARROW_LAYOUT).matches) return;
    show(false);
    button.focus();
  });
}

function showPresetDescription() {
  const scenario = editor.value();
  $('preset-description').textContent = scenario.description || '';
}

/**
 * @param {Scenario} _scenario
 * @param {boolean} valid
 */
function onScenarioEdited(_scenario, valid) {
  // The validator the worker runs (check_scenario) decides, with the form's own checks.
  byId('run', HTMLButtonElement).disabled = !valid;
  if (byId('advanced', HTMLDetailsElement).open && document.activeElement !== $('scenario-json')) refreshJsonText();
}

function currentSpeed() {
  const value = byId('speed', HTMLSelectElement).value;
  return value === 'max' ? Infinity : Number(value);
}

/** @param {PageState} state */
function setRunState(state) {
  document.body.dataset.runState = state;
  // The summary changes with every chunk of a streaming run: a screen reader hears it once the run ends.
  $('summary').setAttribute('aria-busy', String(state === 'running'));
  const button = (/** @type {string} */ id) => byId(id, HTMLButtonElement);
  // After Reset the runs wait at t = 0, as if paused.
  const active = state === 'running' || state === 'paused' || state === 'reset';
  button('pause').disabled = !active;
  button('step').disabled = !active;
  button('reset').disabled = state === 'idle' || state === 'loading';
  setText(button('pause'), state === 'paused' || state === 'reset' ? 'Resume' : 'Pause');
  const run = runs.slots[0];
  button('download-csv').disabled = run.state === 'idle';
  button('download-ulog').disabled = run.state === 'idle';
  button('download-png').disabled = run.state === 'idle';
  button('keep').disabled = run.state !== 'done';
}

// ---- Runs -------------------------------------------------------------------

/** The connected board's `close`, once one has been connected (serial.js). @type {(() => Promise<void>) | null} */
let closeBoard = null;

/** "Connect a board": asks for its serial port, then flies the edited scenario with the board's flight code. */
async function flyOnBoard() {
  if (!editor.isValid()) return;
  if (closeBoard) await closeBoard();
  closeBoard = null;
  try {
    const board = await connectBoard();
    closeBoard = board.close;
    startRun({ board: board.channel });
  } catch (error) {
    // No port picked: nothing to say.
    if (error instanceof Error && error.name === 'NotFoundError') return;
    fail(`The board's serial port cannot be opened: ${error instanceof Error ? error.message : String(error)}`);
  }
}

/**
 * Flies the edited scenario (and the compared variant). The address and the share link become this run's
 * (`publishLink`).
 *
 * @param {{ keepBanner?: boolean, board?: import('./protocol.js').BoardChannel }} [options] keepBanner: the
 *   link banner is about this run; board: the run's flight code is the connected board's
 */
function startRun({ keepBanner = false, board = undefined } = {}) {
  if (!editor.isValid()) return;
  const scenario = editor.value();
  unpublishedLink = share_link(baseUrl(), scenario);
  if (!keepBanner) $('link-banner').hidden = true;
  $('run-error').hidden = true;
  pacer.runStarted();
  runs.start(runs.slots[0], scenario, currentSpeed(), false, board);
  const variant = VARIANTS[byId('compare', HTMLSelectElement).value];
  if (variant) {
    const compared = variantOf(scenario, variant);
    if (compared) {
      runs.slots[1].label = variant.text;
      runs.start(runs.slots[1], compared, currentSpeed());
    } else {
      runs.stop(runs.slots[1]);
    }
  }
  updateCompareNote();
  publishSummaries();
  setRunState('running');
}

function togglePause() {
  const resume = document.body.dataset.runState !== 'running';
  runs.tellActive({ type: resume ? 'resume' : 'pause' });
  setRunState(resume ? 'running' : 'paused');
}

function stepOnce() {
  runs.tellActive({ type: 'step' });
  setRunState('paused');
}

function resetRuns() {
  runs.reset();
  publishSummaries();
  setRunState('reset');
}

/** @param {Run} run */
function onRunFinished(run) {
  publishSummaries();
  if (runs.active().every((r) => r.state === 'done')) {
    pacer.stopped();
    showStreamed();
    setRunState('done');
  } else {
    showSummary();
  }
}

/** @param {string} message */
function fail(message) {
  publishLink();
  const box = $('run-error');
  box.textContent = message;
  box.hidden = false;
  setRunState('error');
}

function updateProgress() {
  const run = runs.slots[0];
  const total = run.totalSteps * run.periodS;
  byId('progress', HTMLProgressElement).value = total > 0 ? Math.min(1, run.timeS / total) : 0;
  $('clock').textContent = `t = ${run.timeS.toFixed(2)} s of ${total.toFixed(2)} s`;
}

// ---- Compare ----------------------------------------------------------------

function onCompareChanged() {
  const value = byId('compare', HTMLSelectElement).value;
  const [run, compared] = runs.slots;
  if (value === 'none') {
    runs.stop(compared);
  } else if (value === 'kept') {
    if (compared.state !== 'kept') keepRun();
  } else if (run.scenario) {
    const scenario = variantOf(run.scenario, VARIANTS[value]);
    if (scenario) {
      compared.label = VARIANTS[value].text;
      // A paused page starts the compared run paused too, so both stay in step.
      const state = document.body.dataset.runState;
      const paused = state === 'paused' || state === 'reset';
      runs.start(compared, scenario, currentSpeed(), paused);
      if (!paused) setRunState('running');
    } else {
      runs.stop(compared);
      $('compare-note').textContent = `“${VARIANTS[value].text}” needs the cascade controller.`;
      publishSummaries();
      showSummary();
      charts.scheduleRedraw();
      return;
    }
  }
  updateCompareNote();
  publishSummaries();
  showSummary();
  charts.scheduleRedraw();
}

/** Keeps the finished run in slot 1, to compare the next run with. */
function keepRun() {
  const [run, compared] = runs.slots;
  if (run.state !== 'done') {
    byId('compare', HTMLSelectElement).value = compared.state === 'kept' ? 'kept' : 'none';
    $('compare-note').textContent = 'Only a finished run can be kept.';
    return;
  }
  runs.keep(`kept run (${presetName})`);
  byId('compare', HTMLSelectElement).value = 'kept';
  updateCompareNote();
  publishSummaries();
  showSummary();
  charts.scheduleRedraw();
}

function updateCompareNote() {
  const run = runs.slots[1];
  setText($('compare-note'), run.scenario ? `Faded lines: ${run.label}.` : '');
}

// ---- Summary ----------------------------------------------------------------

/** Shows the summary of the run, with the compared run's beside it. */
function showSummary() {
  const [run, compared] = runs.slots;
  if (!run.summary) return;
  /** @param {Run} r */
  const input = (r) => ({ summary: /** @type {import('./summary.js').Summary} */ (r.summary), stats: r.stats, trueLoss: trueLoss(r) });
  renderSummary($('summary'), $('summary-json'), input(run), compared.summary ? input(compared) : null);
}

/**
 * The true loss of the rotor the run's detector named, from the run's telemetry.
 *
 * @param {Run} run
 */
function trueLoss(run) {
  const rotor = run.summary?.fdi.rotor;
  return rotor == null ? undefined : store.true_loss(run.slot, rotor);
}

// ---- Files ------------------------------------------------------------------

function fileBase() {
  return `quadftc-${presetName}`;
}

/** What the PNG sheet prints above the charts: the run's title, its scenario's description and share link. */
function pngHeader() {
  const scenario = runs.slots[0].scenario ?? editor.value();
  const compared = runs.slots[1].scenario ? `, compared with ${runs.slots[1].label}` : '';
  return {
    title: `quadftc playground: ${presetName === 'link' ? 'a shared scenario' : presetName}${compared}`,
    description: scenario.description || '',
    link: share_link(baseUrl(), scenario),
  };
}

function refreshJsonText() {
  if (!byId('advanced', HTMLDetailsElement).open) return;
  byId('scenario-json', HTMLTextAreaElement).value = JSON.stringify(editor.value(), null, 2);
  $('json-error').textContent = '';
}

function applyJsonText() {
  try {
    // The wasm reader fills defaults, validates, and names the field it refuses.
    editor.load(parse_scenario_text(byId('scenario-json', HTMLTextAreaElement).value, 'json'));
    $('json-error').textContent = '';
  } catch (error) {
    // The message names the field by its label; the JSON text knows it by its path.
    const path = error instanceof Error && 'field' in error ? String(error.field) : '';
    const message = error instanceof Error ? error.message : String(error);
    $('json-error').textContent = path ? `${message} (${path})` : message;
  }
}
