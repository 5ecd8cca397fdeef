// End-to-end tests of the playground in headless Chromium: what a user sees and does, checked on the page itself
// (canvas pixels, the summary, share links, the editor, downloads, playback). Run by `cargo xtask test`.

import assert from 'node:assert/strict';
import { mkdir, readFile, stat } from 'node:fs/promises';
import path from 'node:path';
import { test } from 'node:test';

import { PAGE_URL, RUN_TIMEOUT_MS, fieldSelector, openPage, pickPreset, run, setField, sharedBrowser, waitForRun } from './browser.mjs';

const ARTIFACTS = process.env.QUADFTC_ARTIFACTS || 'tests/artifacts';

/** Every chart the page draws, by the id of its canvas (`#chart-<id>`). */
const CHARTS = ['trajectory', 'position', 'attitude', 'rates', 'rotors', 'loss', 'fdi', 'thrust', 'torques'];

/** The emergency landing's charts, shown only for scenarios with a world or emergency logic. */
const LANDING_CHARTS = ['map', 'timeline'];

/** paper-fig6: 40 % loss of rotor 2 at 10 s. */
const FIG6 = { rotor: 2, loss: 0.4 };
/** How close the identified loss must be to the true one (the paper's Fig. 6 gets within 0.01). */
const LOSS_TOLERANCE = 0.03;

const shared = sharedBrowser();
const { withPage } = shared;

const summaryOf = (page) => page.evaluate(() => window.quadftcSummary);

/** The value text of one metric box of #summary, found by its name. */
function metricText(page, name) {
  return page.locator('#summary .metric', { has: page.locator('.name', { hasText: name }) }).locator('.value').innerText();
}

function assertDetected(summary, { rotor, loss }) {
  assert.equal(summary.fdi.detected, true, 'the fault was not detected');
  assert.equal(summary.fdi.rotor, rotor, 'the wrong rotor was identified');
  assert.ok(Math.abs(summary.fdi.loss - loss) < LOSS_TOLERANCE, `identified loss ${summary.fdi.loss}, true ${loss}`);
}

/** The same, read from the metric boxes a user sees. */
async function assertShownDetected(page, { rotor, loss }) {
  assert.match(await metricText(page, 'Fault detected'), new RegExp(`^rotor ${rotor}\\s+at \\d+\\.\\d\\d s`));
  const shown = await metricText(page, 'Estimated loss');
  const [, estimate, truth] = shown.match(/^([\d.]+)\s+true ([\d.]+)/) || [];
  assert.ok(estimate, `no estimated loss in "${shown}"`);
  assert.ok(Math.abs(Number(estimate) - loss) < LOSS_TOLERANCE, `shown loss ${estimate}, true ${loss}`);
  assert.equal(Number(truth), loss);
}

/**
 * Per chart: its size, the pixels not white (anything drawn: frame, axes, text, data) and the coloured ones
 * (the data series and markers: axes, text and grid are grey). Waits until two readings 250 ms apart agree,
 * as the page draws each chart in its own task after a run ends.
 */
async function chartPixels(page) {
  const read = () =>
    page.evaluate((ids) => {
      const counts = {};
      for (const id of ids) {
        const canvas = document.getElementById(`chart-${id}`);
        if (!canvas) continue;
        const { data } = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height);
        let ink = 0;
        let colour = 0;
        for (let i = 0; i < data.length; i += 4) {
          const [r, g, b, a] = [data[i], data[i + 1], data[i + 2], data[i + 3]];
          if (a === 0) continue;
          if (r < 240 || g < 240 || b < 240) ink += 1;
          if (Math.max(r, g, b) - Math.min(r, g, b) > 60) colour += 1;
        }
        counts[id] = { area: canvas.width * canvas.height, ink, colour };
      }
      return counts;
    }, [...CHARTS, ...LANDING_CHARTS]);
  let last = await read();
  for (let attempt = 0; attempt < 40; attempt += 1) {
    await page.waitForTimeout(250);
    const now = await read();
    if (JSON.stringify(now) === JSON.stringify(last)) return now;
    last = now;
  }
  assert.fail('the charts kept changing for 10 s after the run ended');
}

/** Every chart exists and has something drawn on at least 2 % of it. */
function assertAllDrawn(pixels) {
  for (const id of CHARTS) {
    const chart = pixels[id];
    assert.ok(chart, `no canvas #chart-${id}`);
    assert.ok(chart.area > 0, `#chart-${id} has no size`);
    assert.ok(chart.ink / chart.area > 0.02, `#chart-${id} is blank (${chart.ink} of ${chart.area} pixels drawn)`);
  }
}

test('paper-fig6 runs, every chart is drawn with its data, and the summary shows rotor 2 losing about 0.4', async (t) => {
  const { page } = await withPage(t);
  // From another preset first, so that picking paper-fig6 is what brings its fault back.
  await pickPreset(page, 'hover');
  assert.equal((await run(page)).fdi.detected, false, 'hover has no fault to detect');
  await pickPreset(page, 'paper-fig6');
  assert.equal(await page.inputValue(fieldSelector('faults[0].loss')), '0.4');
  const summary = await run(page);
  assertDetected(summary, FIG6);
  assert.equal(summary.crashed, false);
  assert.equal(summary.end_reason, 'completed');
  await assertShownDetected(page, FIG6);
  assert.deepEqual(JSON.parse(await page.textContent('#summary-json')), summary);

  const flown = await chartPixels(page);
  assertAllDrawn(flown);
  // The same charts with no telemetry: Reset empties them (drawn at once here, not when the page gets to it).
  // Data adds coloured pixels to every one.
  await page.click('#reset');
  await page.waitForFunction(() => window.quadftc.runs[0].timeS === 0);
  await page.evaluate(() => window.quadftc.timeRedraw());
  const empty = await chartPixels(page);
  assertAllDrawn(empty);
  for (const id of CHARTS) {
    const [data, none] = [flown[id].colour, empty[id].colour];
    assert.ok(data > 1.5 * none + 100, `#chart-${id} shows no data: ${data} coloured pixels, ${none} when empty`);
  }
});

test('aela-crowded lands: the map and the state machine timeline are drawn, and the summary shows the landing', async (t) => {
  const { page } = await withPage(t);
  const isShown = (id) => page.locator(`figure[data-chart="${id}"]`).isVisible();
  await chartPixels(page);
  for (const id of LANDING_CHARTS) assert.equal(await isShown(id), false, `#chart-${id} shown for paper-fig6`);

  await pickPreset(page, 'aela-crowded');
  const summary = await run(page);
  assert.equal(summary.landing.outcome, 'landed');
  assert.ok(summary.landing.touchdown_speed_mps < 0.5, `touchdown at ${summary.landing.touchdown_speed_mps} m/s`);
  const pixels = await chartPixels(page);
  for (const id of LANDING_CHARTS) {
    assert.equal(await isShown(id), true, `#chart-${id} hidden for aela-crowded`);
    const chart = pixels[id];
    assert.ok(chart.ink / chart.area > 0.05, `#chart-${id} is blank (${chart.ink} of ${chart.area} pixels drawn)`);
    assert.ok(chart.colour / chart.area > 0.01, `#chart-${id} has no coloured data (${chart.colour} pixels)`);
  }
  assert.match(await metricText(page, 'Landing'), /^landed\s+touchdown 0\.\d\d m\/s, tilt [\d.]+°; [\d.]+ m from the nearest obstacle/);

  // The timeline's readout names the phase: landed at the end of the run.
  const canvas = page.locator('#chart-timeline');
  const { width, height } = await canvas.boundingBox();
  await canvas.hover({ position: { x: width * 0.9, y: height / 2 } });
  const readout = page.locator('figure[data-chart="timeline"] .readout');
  assert.match(await readout.innerText(), /phase\s+landed/);

  await mkdir(ARTIFACTS, { recursive: true });
  await page.locator('figure[data-chart="map"]').scrollIntoViewIfNeeded();
  await page.mouse.move(0, 0);
  await page.screenshot({ path: path.join(ARTIFACTS, 'aela-1280x800.png') });
});

test('aela-search: with no site in view the timeline shows the search before the landing', async (t) => {
  const { page } = await withPage(t);
  await pickPreset(page, 'aela-search');
  const summary = await run(page);
  assert.equal(summary.landing.outcome, 'landed');
  // Sweep the timeline's readout across the run: the phases in the order they show.
  const canvas = page.locator('#chart-timeline');
  await canvas.scrollIntoViewIfNeeded();
  const { width, height } = await canvas.boundingBox();
  const readout = page.locator('figure[data-chart="timeline"] .readout');
  const phases = [];
  for (let k = 0; k <= 60; k += 1) {
    await canvas.hover({ position: { x: width * (0.1 + 0.88 * (k / 60)), y: height / 2 } });
    if (!(await readout.isVisible())) continue;
    const phase = (await readout.innerText()).match(/phase\s+([a-z ]+)/)?.[1]?.trim();
    if (phase && phases.at(-1) !== phase) phases.push(phase);
  }
  const searching = phases.indexOf('searching');
  assert.ok(searching > 0, `no search in ${phases.join(' → ')}`);
  assert.ok(phases.indexOf('landed') > searching, `${phases.join(' → ')}`);
  assert.ok(phases.indexOf('stabilised') < searching, `${phases.join(' → ')}`);
});

test('the copied share link reopens the edited scenario in a fresh page with the identical summary', async (t) => {
  const contextOptions = { permissions: ['clipboard-read', 'clipboard-write'] };
  const { page } = await withPage(t, { contextOptions });
  // Away from the defaults, so that a link that failed to open (the page then flies paper-fig6) cannot pass.
  const edits = { 'faults[0].rotor': 3, 'faults[0].loss': 0.25, seed: 11, duration_s: 15 };
  for (const [field, value] of Object.entries(edits)) await setField(page, field, value);
  const summary = await run(page);
  assertDetected(summary, { rotor: 3, loss: 0.25 });

  await page.click('#copy-link');
  await page.waitForFunction(() => document.getElementById('copy-link').textContent !== 'Copy link');
  assert.equal(await page.textContent('#copy-link'), 'Copied', 'the clipboard refused the link');
  const link = await page.evaluate(() => navigator.clipboard.readText());
  assert.equal(link, await page.inputValue('#share-link'));
  assert.equal(link, page.url(), 'the address bar holds the link of the run');
  assert.match(link, new RegExp(`^${PAGE_URL.replace(/[.]/g, '\\.')}#v1\\.[A-Za-z0-9_-]+\\.[0-9a-f]{8}$`));

  const fresh = await withPage(t, { url: link });
  assert.deepEqual(await summaryOf(fresh.page), summary);
  assert.equal(await fresh.page.isHidden('#link-banner'), true);
  assert.equal(await fresh.page.inputValue('#preset'), '', 'the preset list should say the scenario came from the link');
  for (const [field, value] of Object.entries(edits)) {
    assert.equal(await fresh.page.inputValue(fieldSelector(field)), String(value), field);
  }
  assert.equal(await fresh.page.inputValue('#share-link'), link);
});

/** Broken links: how each is made from a good fragment `v1.<data>.<check>`, and what the banner must say. */
const BROKEN_LINKS = [
  {
    name: 'one character of the data changed',
    fragment: (good) => {
      const at = Math.floor(good.length / 2);
      return good.slice(0, at) + (good[at] === 'A' ? 'B' : 'A') + good.slice(at + 1);
    },
    message: /the check does not match the scenario data; the link was altered or cut short/,
  },
  {
    name: 'an unknown version',
    fragment: (good) => good.replace(/^v1\./, 'v9.'),
    message: /link format v9, and this version of quadftc understands v1 only/,
  },
  {
    name: 'the check cut off',
    fragment: (good) => good.slice(0, good.lastIndexOf('.')),
    message: /2 dot-separated part\(s\) where a v1 link has three .* cut short/,
  },
  {
    name: 'a character that is not base64url',
    fragment: (good) => good.replace(/^v1\.(.{10})./, 'v1.$1*'),
    message: /not valid base64url at character 11/,
  },
  { name: 'garbage', fragment: () => 'hello-world', message: /it does not start with a version such as `v1\.`/ },
  {
    // Refused by its length alone, before a worker decodes it or the editor builds a row of it.
    name: 'longer than the size limit',
    fragment: (good) => good + 'A'.repeat(300_000),
    message: /it is 3\d{5} bytes long, and a link may be at most \d+ bytes/,
  },
];

/** A good fragment to break, made once: of a scenario unlike the default, so a damaged link that opened anyway shows rotor 4. */
let goodFragment;
function makeGoodFragment() {
  goodFragment ??= (async () => {
    const { context, page, errors } = await openPage(shared.browser);
    await setField(page, 'faults[0].rotor', 4);
    await run(page);
    const fragment = page.url().split('#')[1];
    await context.close();
    assert.deepEqual(errors, [], 'the page raised errors');
    return fragment;
  })();
  return goodFragment;
}

for (const broken of BROKEN_LINKS) {
  test(`a broken link (${broken.name}) names what is wrong, and the page flies the default scenario`, async (t) => {
    const good = await makeGoodFragment();
    const fragment = broken.fragment(good);
    assert.notEqual(fragment, good);
    const { page } = await withPage(t, { url: `${PAGE_URL}#${fragment}` });
    assert.equal(await page.isVisible('#link-banner'), true, 'no banner');
    const banner = await page.textContent('#link-banner');
    assert.match(banner, broken.message);
    assert.match(banner, /paper-fig6\) is loaded instead/);
    assert.equal(await page.inputValue('#preset'), 'paper-fig6');
    assertDetected(await summaryOf(page), FIG6);
    // Still usable: the default runs again on request.
    assertDetected(await run(page), FIG6);
  });
}

test('a waypoint line that is not numbers disables Run until it is fixed', async (t) => {
  const { page } = await withPage(t);
  await pickPreset(page, 'waypoints');
  const points = fieldSelector('controller.trajectory.points');
  const slot = '[data-error-for="controller.trajectory.points"]';
  const good = await page.inputValue(points);
  assert.equal(await page.isEnabled('#run'), true);
  await page.fill(points, '1 2 x');
  assert.match(await page.textContent(slot), /line 1: write x y z/);
  assert.equal(await page.isDisabled('#run'), true, 'Run stays enabled with a refused waypoint');
  await page.fill(points, good);
  assert.equal(await page.textContent(slot), '');
  assert.equal(await page.isEnabled('#run'), true);
  assert.equal((await run(page)).end_reason, 'completed');
});

test('the link banner belongs to its run: a later run clears it, a bad link by hashchange keeps the run shown, a good one names the link in the preset menu', async (t) => {
  const good = await makeGoodFragment();
  const { page } = await withPage(t, { url: `${PAGE_URL}#hello-world` });
  assert.equal(await page.isVisible('#link-banner'), true, 'no banner for a broken link');
  await run(page);
  assert.equal(await page.isHidden('#link-banner'), true, 'the banner outlived the run it was about');

  // A bad link arriving by hashchange: the run shown stays, and the banner says so.
  await setField(page, 'faults[0].rotor', 3);
  const kept = await run(page);
  const keptUrl = page.url();
  await page.evaluate(() => { location.hash = 'v9.garbage.00000000'; });
  await page.waitForSelector('#link-banner:not([hidden])');
  const banner = await page.textContent('#link-banner');
  assert.match(banner, /link format v9/);
  assert.doesNotMatch(banner, /default scenario/, 'the banner says the default is loaded, but the run shown is kept');
  assert.match(banner, /kept/);
  assert.deepEqual(await summaryOf(page), kept);
  assert.equal(await page.inputValue(fieldSelector('faults[0].rotor')), '3');
  assert.equal(page.url(), keptUrl, 'the address should hold the link of the run shown');

  // A good link by hashchange: it runs, the banner goes, and the preset menu says where it came from.
  await page.evaluate((fragment) => { location.hash = fragment; }, good);
  await page.waitForFunction(() => window.quadftcSummary?.fdi.rotor === 4, null, { timeout: RUN_TIMEOUT_MS });
  assert.equal(await page.isHidden('#link-banner'), true);
  assert.equal(await page.inputValue('#preset'), '', 'the preset menu still names the old preset');
  assert.equal(await page.locator('#preset option:checked').innerText(), '(from the link)');
});

test('Copy link copies the scenario that ran, not one edited since', async (t) => {
  const contextOptions = { permissions: ['clipboard-read', 'clipboard-write'] };
  const { page } = await withPage(t, { contextOptions });
  const ran = page.url();
  await setField(page, 'faults[0].loss', 0.2);
  await page.click('#copy-link');
  await page.waitForFunction(() => document.getElementById('copy-link').textContent !== 'Copy link');
  assert.equal(await page.evaluate(() => navigator.clipboard.readText()), ran, 'the copied link is of the edited scenario');
  assert.equal(await page.inputValue('#share-link'), ran);
});

test('Keep this run sets window.quadftcCompareSummary to the kept summary', async (t) => {
  const { page } = await withPage(t);
  const first = await summaryOf(page);
  assert.equal(await page.evaluate(() => window.quadftcCompareSummary), undefined);
  await page.click('#keep');
  assert.deepEqual(await page.evaluate(() => window.quadftcCompareSummary), first);
  await page.selectOption('#compare', 'none');
  assert.equal(await page.evaluate(() => window.quadftcCompareSummary), undefined, 'a compare summary with nothing compared');
});

test('editing a fault in the form changes the run', async (t) => {
  const { page } = await withPage(t);
  assertDetected(await summaryOf(page), FIG6);
  await setField(page, 'faults[0].rotor', 4);
  await setField(page, 'faults[0].loss', 0.2);
  const edited = { rotor: 4, loss: 0.2 };
  assertDetected(await run(page), edited);
  await assertShownDetected(page, edited);
});

test('an invalid value is refused next to its field and disables Run until it is fixed', async (t) => {
  const { page } = await withPage(t);
  const loss = fieldSelector('faults[0].loss');
  const slot = '[data-error-for="faults[0].loss"]';
  const linkBefore = await page.inputValue('#share-link');
  await page.fill(loss, '1.5');
  // The editor's own range check or the wasm validator's: either names the range and the value.
  assert.match(await page.textContent(slot), /must be .*\b1, got 1\.5$/);
  assert.equal(await page.isVisible(slot), true);
  const besideField = await page.evaluate(([input, slot]) => document.querySelector(input).closest('.field').contains(document.querySelector(slot)), [loss, slot]);
  assert.equal(besideField, true, 'the message is not next to its field');
  assert.equal(await page.getAttribute(loss, 'aria-invalid'), 'true');
  assert.equal(await page.isDisabled('#run'), true);
  assert.equal(await page.inputValue('#share-link'), linkBefore, 'a refused value must not reach the share link');
  await page.fill(loss, '');
  assert.match(await page.textContent(slot), /enter a number/);
  assert.equal(await page.isDisabled('#run'), true);

  await page.fill(loss, '0.3');
  assert.equal(await page.textContent(slot), '');
  assert.equal(await page.getAttribute(loss, 'aria-invalid'), null);
  assert.equal(await page.isEnabled('#run'), true);
  assertDetected(await run(page), { rotor: 2, loss: 0.3 });
});

test('the editor follows the scenario: a longer duration admits a later onset, and a rebuilt form forgets old refusals', async (t) => {
  const { page } = await withPage(t);
  const onset = fieldSelector('faults[0].at_s');
  const onsetSlot = '[data-error-for="faults[0].at_s"]';
  await page.fill(onset, '30');
  assert.match(await page.textContent(onsetSlot), /^Fault 1 · Onset must be between 0 and 20 s, got 30$/);
  await setField(page, 'duration_s', 40);
  await page.fill(onset, '30');
  assert.equal(await page.textContent(onsetSlot), '', 'the onset is still checked against the old duration');
  assert.equal(await page.isEnabled('#run'), true);

  await page.fill(fieldSelector('faults[0].loss'), '');
  assert.equal(await page.isDisabled('#run'), true);
  // Adding a fault rebuilds the form from accepted values: nothing stays refused.
  await page.click('#add-fault');
  assert.equal(await page.isEnabled('#run'), true, 'a refusal typed into the old form still disables Run');
  assert.equal(await page.locator('.field-error:not(:empty)').count(), 0);
  const summary = await run(page);
  assert.equal(summary.duration_s, 40);
});

test("the editor's ranges are the validator's declared ones (cruise speed, helix climb and ramp)", async (t) => {
  const { page } = await withPage(t);
  // (preset, field, value typed, the range its refusal must name)
  const cases = [
    ['waypoints', 'controller.trajectory.cruise_speed_mps', '15', /must be between 0\.1 and 10 m\/s, got 15$/],
    ['helix', 'controller.trajectory.climb_rate_mps', '3', /must be between -2 and 2 m\/s, got 3$/],
    ['helix', 'controller.trajectory.ramp_s', '0.2', /must be between 0\.5 and 60 s, got 0\.2$/],
  ];
  for (const [preset, path, value, range] of cases) {
    await pickPreset(page, preset);
    await page.fill(fieldSelector(path), value);
    assert.match(await page.textContent(`[data-error-for="${path}"]`), range, `${preset} ${path}`);
    assert.equal(await page.isDisabled('#run'), true);
  }
});

test('the sections built from the schema alone: one field of each switched on, edited, range-checked and flown', async (t) => {
  const { page } = await withPage(t);
  await pickPreset(page, 'paper-fig6');
  // The JSON view shows the scenario as edited while it is open.
  await page.click('#advanced > summary');
  const open = (title) => page.click(`details[data-section-title="${title}"] > summary`);
  // (section title, its switch or null when always present, field, value, how it reads back from the JSON)
  const cases = [
    ['Vehicle', null, 'vehicle.mass_kg', '1.7', (s) => s.vehicle.mass_kg, 1.7],
    ['Emergency landing', '#section-controller-emergency', 'controller.emergency.max_reach_m', '50', (s) => s.controller.emergency.max_reach_m, 50],
    ['World', '#section-world', 'world.people', '3', (s) => s.world.people, 3],
    ['Aerodynamics', '#section-aero', 'aero.rotor_height_m', '0.25', (s) => s.aero.rotor_height_m, 0.25],
    ['Wind', '#section-wind', 'wind.speed_mps', '2', (s) => s.wind.speed_mps, 2],
  ];
  for (const [title, toggle, path, value, read, expected] of cases) {
    await open(title);
    if (toggle) await page.check(toggle);
    await page.fill(fieldSelector(path), value);
    const scenario = JSON.parse(await page.inputValue('#scenario-json'));
    assert.equal(read(scenario), expected, `${title}: ${path} did not reach the scenario`);
    assert.equal(await page.locator('.field-error:not(:empty)').count(), 0, `${title}: a refusal after ${path} = ${value}`);
  }
  // A belief of the model error: the choice of "exact" or a table, then the table's own field.
  await open('Model error');
  await page.check('#section-model-error');
  await setField(page, 'model_error.mass_kg', '=factor');
  await page.fill(fieldSelector('model_error.mass_kg.factor'), '1.2');
  assert.deepEqual(JSON.parse(await page.inputValue('#scenario-json')).model_error.mass_kg, { factor: 1.2 });

  // Each range is the declaration's, checked where it is typed.
  await page.fill(fieldSelector('wind.speed_mps'), '40');
  assert.match(await page.textContent('[data-error-for="wind.speed_mps"]'), /must be between 0 and 30 m\/s, got 40$/);
  assert.equal(await page.isDisabled('#run'), true);
  await page.fill(fieldSelector('wind.speed_mps'), '2');
  assert.equal(await page.isEnabled('#run'), true);
  // Switched off, a section leaves the scenario.
  await page.uncheck('#section-aero');
  assert.equal(JSON.parse(await page.inputValue('#scenario-json')).aero, undefined);

  const summary = await run(page);
  assert.equal(summary.duration_s, 20);
});

test('Reset flies the same run again from t = 0, and a kept run is compared with the next one', async (t) => {
  const { page } = await withPage(t);
  const first = await summaryOf(page);
  await page.click('#reset');
  await page.waitForFunction(() => document.body.dataset.runState === 'reset');
  assert.equal(await page.evaluate(() => window.quadftcSummary), undefined);
  await page.click('#pause'); // Resume
  await waitForRun(page);
  assert.deepEqual(await summaryOf(page), first, 'the reset run differs from the first');

  await page.click('#keep');
  assert.equal(await page.inputValue('#compare'), 'kept');
  assert.match(await page.textContent('#compare-note'), /kept run/);
  await setField(page, 'faults[0].loss', 0.2);
  const second = await run(page);
  assertDetected(second, { rotor: 2, loss: 0.2 });
  assert.deepEqual(await page.evaluate(() => window.quadftc.runs[1].summary), first, 'the kept run changed');
  assert.match(await metricText(page, 'Fault detected'), /vs rotor 2/);
});

test('compare mode flies the same scenario with FDI off alongside, and the charts show both', async (t) => {
  const { page } = await withPage(t);
  const alone = await chartPixels(page);
  await page.selectOption('#compare', 'fdi-off');
  await page.evaluate(() => {
    window.quadftcCompareSummary = undefined;
  });
  const summary = await run(page);
  await page.waitForFunction(() => window.quadftcCompareSummary !== undefined);
  const compared = await page.evaluate(() => window.quadftcCompareSummary);
  assertDetected(summary, FIG6);
  assert.equal(compared.fdi.detected, false, 'FDI off must detect nothing');
  assert.notDeepEqual(compared.tracking, summary.tracking);
  assert.match(await page.textContent('#compare-note'), /FDI off/);
  assert.match(await metricText(page, 'Fault detected'), /vs none/);
  const both = await chartPixels(page);
  assertAllDrawn(both);
  // The compared run's faded lines change every chart.
  for (const id of CHARTS) assert.notDeepEqual(both[id], alone[id], `#chart-${id} does not show the compared run`);
});

test('hovering a chart shows a time cursor and the values at that time', async (t) => {
  const { page } = await withPage(t);
  await chartPixels(page);
  const figure = page.locator('figure[data-chart="loss"]');
  const canvas = page.locator('#chart-loss');
  const { width, height } = await canvas.boundingBox();
  // Four fifths across: late in the run, after the fault at 10 s.
  await canvas.hover({ position: { x: width * 0.8, y: height / 2 } });
  assert.equal(await figure.locator('.cursor').isVisible(), true, 'no cursor');
  assert.equal(await figure.locator('.readout').isVisible(), true, 'no readout');
  const rows = (await figure.locator('.readout').innerText()).split('\n').map((row) => row.split('\t'));
  const value = (label) => Number(rows.find(([name]) => name === label)?.[1]);
  assert.ok(value('t') > 12 && value('t') < 20, `t = ${value('t')} s four fifths across a 20 s run`);
  assert.equal(value('rotor 2'), FIG6.loss);
  assert.equal(value('rotor 1'), 0);
  assert.ok(Math.abs(value('2 est') - FIG6.loss) < LOSS_TOLERANCE, `estimated loss of rotor 2 read ${value('2 est')}`);
  // Left of the axes there is no time to show.
  await canvas.hover({ position: { x: 2, y: height / 2 } });
  assert.equal(await figure.locator('.readout').isHidden(), true, 'the readout stays outside the axes');
});

/** Downloads and what each must hold, for a run whose duration was edited to 12.5 s (Ts = 0.01 s). */
const DURATION_S = 12.5;
const DOWNLOADS = [
  {
    button: '#download-csv',
    file: 'quadftc-paper-fig6.csv',
    check: async ({ text }) => {
      const lines = text.trimEnd().split('\n');
      assert.match(lines[0], /^t_s,x_m,y_m,z_m,/);
      // One row at t = 0, then one per control period.
      assert.equal(lines.length - 1, Math.round(DURATION_S / 0.01) + 1);
      assert.equal(Number(lines.at(-1).split(',')[0]), DURATION_S);
    },
  },
  {
    button: '#download-toml',
    file: 'quadftc-paper-fig6.toml',
    check: async ({ text, page }) => {
      // The top-level key, read by hand; then the page's own reader must give back the scenario that ran.
      const topLevel = text.split(/^\[/m)[0];
      assert.equal(Number(topLevel.match(/^duration_s\s*=\s*(\S+)/m)?.[1]), DURATION_S);
      assert.deepEqual(await parsedByPage(page, text, 'toml'), await page.evaluate(() => window.quadftc.runs[0].scenario));
    },
  },
  {
    button: '#download-json',
    file: 'quadftc-paper-fig6.json',
    check: async ({ text, page }) => {
      assert.equal(JSON.parse(text).duration_s, DURATION_S);
      assert.deepEqual(await parsedByPage(page, text, 'json'), await page.evaluate(() => window.quadftc.runs[0].scenario));
    },
  },
  {
    button: '#download-png',
    file: 'quadftc-paper-fig6.png',
    check: async ({ bytes, page }) => {
      assert.deepEqual([...bytes.subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a], 'not a PNG');
      // Width and height from the IHDR chunk: two 640 px columns and their 16 px gap at 2×, every chart stacked.
      const [width, height] = [bytes.readUInt32BE(16), bytes.readUInt32BE(20)];
      assert.equal(width, 2 * (2 * 640 + 16), 'the plots sheet is not drawn at 2×');
      assert.ok(height >= 3000, `the plots sheet is only ${width}x${height}`);
      // The header above the charts: the title, the scenario's description and the run's share link, each line
      // printed as its own band of ink in the header's rows.
      const header = await page.evaluate(() => window.quadftc.pngHeader());
      const scenario = await page.evaluate(() => window.quadftc.runs[0].scenario);
      assert.equal(header.lines[0], 'quadftc playground: paper-fig6');
      assert.ok(header.lines.join(' ').includes(scenario.description.split(/\s+/).join(' ')), `no description in ${header.lines}`);
      assert.ok(header.lines.join('').endsWith(await page.inputValue('#share-link')), `no share link in ${header.lines}`);
      const bands = await page.evaluate(
        async ([base64, rows]) => {
          const image = new Image();
          image.src = `data:image/png;base64,${base64}`;
          await image.decode();
          const canvas = new OffscreenCanvas(image.width, rows);
          const context = canvas.getContext('2d');
          context.drawImage(image, 0, 0);
          const { data } = context.getImageData(0, 0, image.width, rows);
          let count = 0;
          let inked = false;
          for (let y = 0; y < rows; y += 1) {
            let ink = false;
            for (let x = 0; x < image.width && !ink; x += 1) ink = data[4 * (y * image.width + x)] < 128;
            if (ink && !inked) count += 1;
            inked = ink;
          }
          return count;
        },
        [bytes.toString('base64'), header.heightPx],
      );
      assert.equal(bands, header.lines.length, `${bands} lines of ink in the header of ${header.lines.length} lines`);
    },
  },
];

function parsedByPage(page, text, format) {
  return page.evaluate(
    async ([text, format]) => (await import('./pkg/quadftc_web.js')).parse_scenario_text(text, format),
    [text, format],
  );
}

test('downloads: CSV telemetry, the scenario as TOML and JSON, the plots as PNG', async (t) => {
  const { page } = await withPage(t);
  await setField(page, 'duration_s', DURATION_S);
  await run(page);
  for (const download of DOWNLOADS) {
    const [file] = await Promise.all([page.waitForEvent('download'), page.click(download.button)]);
    assert.equal(file.suggestedFilename(), download.file);
    const bytes = await readFile(await file.path());
    await download.check({ text: bytes.toString('utf8'), bytes, page }).catch((error) => {
      error.message = `${download.file}: ${error.message}`;
      throw error;
    });
  }
});

/** Simulated time of the run as the page knows it [s]. */
const simTime = (page) => page.evaluate(() => window.quadftc.runs[0].timeS);

/** Waits until the run's time stops changing (chunks sent before a pause may still arrive); returns it [s]. */
async function settledTime(page) {
  let last = await simTime(page);
  for (let attempt = 0; attempt < 40; attempt += 1) {
    await page.waitForTimeout(300);
    const now = await simTime(page);
    if (now === last) return now;
    last = now;
  }
  assert.fail('the run kept advancing while paused');
}

test('at real time, Pause holds, Step advances one control period, Resume goes on, and the result is unchanged', async (t) => {
  const { page } = await withPage(t);
  const atFullSpeed = await summaryOf(page);
  await page.selectOption('#speed', '1');
  await page.click('#run');
  await page.waitForFunction(() => window.quadftc.runs[0].timeS > 0.2);
  assert.equal(await page.getAttribute('body', 'data-run-state'), 'running');

  await page.click('#pause');
  assert.equal(await page.getAttribute('body', 'data-run-state'), 'paused');
  assert.equal(await page.textContent('#pause'), 'Resume');
  const paused = await settledTime(page);
  assert.ok(paused < 19, `the run was not paused in time (t = ${paused} s)`);
  await page.waitForTimeout(500);
  assert.equal(await simTime(page), paused, 'time went on while paused');

  const period = await page.evaluate(() => window.quadftc.runs[0].periodS);
  let expected = paused;
  for (let step = 1; step <= 2; step += 1) {
    const before = await simTime(page);
    await page.click('#step');
    await page.waitForFunction((t) => window.quadftc.runs[0].timeS !== t, before);
    expected += period;
    const now = await settledTime(page);
    assert.ok(Math.abs(now - expected) < 1e-9, `step ${step}: t = ${now} s, expected ${expected} s`);
    assert.match(await page.textContent('#clock'), new RegExp(`^t = ${now.toFixed(2)} s of 20\\.00 s$`));
  }

  await page.click('#pause');
  assert.equal(await page.getAttribute('body', 'data-run-state'), 'running');
  await page.waitForFunction((t) => window.quadftc.runs[0].timeS > t + 0.1, expected);
  // Finish at full speed: pausing and stepping must not change a single bit of the result.
  await page.selectOption('#speed', 'max');
  await waitForRun(page);
  assert.deepEqual(await summaryOf(page), atFullSpeed);
});

test('a streaming run is shown at the pacer\'s pace: not in its first moments, then at most every so often', async (t) => {
  const { page } = await withPage(t);
  const pace = await page.evaluate(async () => {
    const { STREAM_SHOW_MS, FIRST_STREAM_SHOW_MS } = await import('./pacing.js');
    return { every: STREAM_SHOW_MS, first: FIRST_STREAM_SHOW_MS };
  });
  await page.selectOption('#speed', '1');
  // When Run was pressed and when the clock changed since, in page time [ms].
  await page.evaluate(() => {
    const seen = { startedMs: 0, shownMs: [] };
    window.quadftcShows = seen;
    document.getElementById('run').addEventListener('click', () => { seen.startedMs = performance.now(); }, { capture: true });
    new MutationObserver(() => seen.shownMs.push(performance.now())).observe(document.getElementById('clock'), { childList: true, characterData: true, subtree: true });
  });
  await page.click('#run');
  await page.waitForTimeout(1500);
  const { startedMs, shownMs, endMs } = await page.evaluate(() => ({ ...window.quadftcShows, endMs: performance.now() }));
  await page.click('#pause');
  assert.ok(shownMs.length >= 5, `the clock changed ${shownMs.length} times in 1.5 s of a run at real time`);
  assert.ok(shownMs[0] - startedMs >= pace.first, `first shown ${(shownMs[0] - startedMs).toFixed(1)} ms after Run`);
  // Counted, not timed show by show: a show's own work (taking in the telemetry) moves its change of the clock.
  const most = 1 + Math.floor((endMs - shownMs[0]) / pace.every);
  assert.ok(shownMs.length <= most, `${shownMs.length} shows in ${(endMs - shownMs[0]).toFixed(0)} ms, at most ${most} at one every ${pace.every} ms`);
});

/** Screenshots for the README and for a reviewer, taken after a finished run. */
const SCREENSHOTS = [
  { file: 'playground-1280x800.png', viewport: { width: 1280, height: 800 }, fullPage: false },
  { file: 'playground-phone.png', viewport: { width: 390, height: 844 }, fullPage: true },
];

for (const shot of SCREENSHOTS) {
  test(`the screenshot ${shot.file} is saved as an artifact, and nothing sticks out sideways`, async (t) => {
    await mkdir(ARTIFACTS, { recursive: true });
    const { page } = await withPage(t, { viewport: shot.viewport });
    await chartPixels(page);
    // A page wider than the viewport makes a phone scroll the whole page left and right.
    const width = await page.evaluate(() => document.documentElement.scrollWidth);
    assert.ok(width <= shot.viewport.width, `the page is ${width} px wide in a ${shot.viewport.width} px viewport`);
    const file = path.join(ARTIFACTS, shot.file);
    await page.screenshot({ path: file, fullPage: shot.fullPage });
    assert.ok((await stat(file)).size > 20_000, `${file} is too small to show the page`);
  });
}

test('every declared scenario field has a control in the editor, the hand-laid-out sections and each fault row included', async (t) => {
  const { page } = await withPage(t);
  // The paths the form has a control for, and those it names as edited in the JSON, in the scenario shown.
  const collect = () =>
    page.evaluate(() => {
      const values = (attribute) => [...document.querySelectorAll(`#editor [${attribute}]`)].flatMap((node) => node.getAttribute(attribute).split(' '));
      return { controls: [...values('data-field'), ...values('data-path'), ...values('data-entry-fields')], json: values('data-json-fields') };
    });
  const controls = new Set();
  const json = new Set();
  const add = ({ controls: c, json: j }) => {
    const generic = (path) => path.replace(/\[\d+\]/g, '[]');
    for (const path of c) controls.add(path).add(generic(path)).add(generic(path).replace(/\[\]$/, ''));
    for (const path of j) json.add(generic(path));
  };
  const load = (scenario) =>
    page.evaluate((text) => {
      document.querySelector('#scenario-json').value = text;
      document.querySelector('#apply-json').click();
    }, JSON.stringify(scenario));
  // Every preset, then with every optional section switched on.
  const presets = await page.$$eval('#preset option', (options) => options.map((o) => o.value).filter((v) => v !== ''));
  for (const name of presets) {
    await pickPreset(page, name);
    add(await collect());
    // Each switch re-renders the form, so find the next one afresh.
    const next = '#editor input[data-section]:not(:checked)';
    while ((await page.locator(next).count()) > 0) await page.locator(next).first().evaluate((node) => node.click());
    add(await collect());
  }
  // The options no preset writes: a hover point and heading, initial rotor speeds, an open loop with a schedule.
  const { fields, hover } = await page.evaluate(async () => {
    const wasm = await import('./pkg/quadftc_web.js');
    return { fields: wasm.scenario_fields(), hover: wasm.preset_scenario('hover') };
  });
  const faulty = { ...hover, faults: [{ rotor: 2, loss: 0.3, at_s: 5, ramp_s: 0 }, { rotor: 4, loss: 0.2, at_s: 6, ramp_s: 1 }] };
  await load({ ...faulty, initial: { ...hover.initial, rotor_speeds_rpm: [3000, 3000, 3000, 3000] }, controller: { ...hover.controller, trajectory: { kind: 'hover', position_m: [0, 0, 10], yaw_rad: 0 } } });
  add(await collect());
  await load({ ...hover, controller: { kind: 'open_loop', rotor_speeds_rpm: [3000, 3000, 3000, 3000], schedule: [{ at_s: 1, rotor_speeds_rpm: [3100, 3000, 3100, 3000] }] } });
  add(await collect());

  const declared = new Map(fields.map((f) => [f.path, f]));
  const covered = (path) => {
    if (controls.has(path) || controls.has(path.replace(/\[\]$/, '')) || json.has(path)) return true;
    // A list edited in the JSON carries its entries' fields.
    if ([...json].some((list) => path.startsWith(`${list}[].`))) return true;
    // A choice's alternative tables (a belief's factor) are its control's options.
    const parent = declared.get(path.replace(/\[\]$/, '').replace(/\.[^.]*$/, ''));
    return parent !== undefined && parent.kind.type === 'choice' && covered(parent.path);
  };
  const missing = fields.filter((f) => !covered(f.path)).map((f) => `${f.section}: ${f.path}`);
  assert.deepEqual(missing, [], 'declared fields with no control in the editor');
  // The second fault's row has every per-fault field.
  await load(faulty);
  for (const f of fields.filter((d) => d.path.startsWith('faults[].'))) {
    assert.equal(await page.locator(`.fault-row[data-fault="1"] [data-field="${f.path.replace('[]', '[1]')}"]`).count(), 1, f.path);
  }
});
