// End-to-end tests of the playground for every visitor: a phone (390×844, and 360×740 for the smallest), a
// desktop (1280×800), touch, keyboard only, an automated accessibility audit (axe-core, WCAG 2.1 A and AA) after
// a run, readouts on every chart, the landed rest shaded, and chart text contrast in the compare overlay. Run by
// `cargo xtask test` beside playground.test.mjs.

import assert from 'node:assert/strict';
import { createRequire } from 'node:module';
import { readFile } from 'node:fs/promises';
import { test } from 'node:test';

import { pickPreset, run, sharedBrowser, waitForRun } from './browser.mjs';

/** axe-core's browser bundle, injected into the page to audit it. */
const AXE_SOURCE = readFile(createRequire(import.meta.url).resolve('axe-core/axe.min.js'), 'utf8');
/** The rule sets of WCAG 2.1 levels A and AA, as axe-core tags them. */
const WCAG_21_AA = ['wcag2a', 'wcag2aa', 'wcag21a', 'wcag21aa'];

const PHONE = { width: 390, height: 844 };
const DESKTOP = { width: 1280, height: 800 };
/** The narrowest screen the layout is made for. */
const SMALL_PHONE = { width: 360, height: 740 };

/** The charts against time (`TIME_CHARTS` of web/src/plots/time_chart.rs), by chart id. */
const TIME_CHARTS = ['position', 'attitude', 'rates', 'rotors', 'loss', 'fdi', 'thrust', 'torques', 'wind'];
/** A preset that lands and rests, with every chart shown: the map and the timeline too. */
const LANDING_PRESET = 'aela-crowded';

/** Touch on every size: a phone as a phone, the desktop as a touch screen (so a tap is a tap). */
const touchOn = (viewport) => (viewport.width < 600 ? { hasTouch: true, isMobile: true } : { hasTouch: true });

const { withPage } = sharedBrowser();

/** The WCAG 2.1 A and AA violations axe-core finds on the page as it is, each as `rule: targets`. */
async function axeViolations(page) {
  await page.addScriptTag({ content: await AXE_SOURCE });
  const violations = await page.evaluate(
    async (tags) => (await window.axe.run(document, { runOnly: { type: 'tag', values: tags } })).violations,
    WCAG_21_AA,
  );
  return violations.map((v) => `${v.id} (${v.help}): ${v.nodes.map((n) => n.target.join(' ')).slice(0, 5).join(', ')}`);
}

/** Waits until every chart has been drawn after the run, and no redraw is waiting. */
function chartsDrawn(page) {
  return page.waitForFunction(() => window.quadftc.chartsIdle(), null, { polling: 100 });
}

/**
 * Every shown element that sticks out of the viewport sideways, or out of the chart it belongs to, each as
 * `tag#id.class: its span, and what it leaves`.
 */
function overflowing(page) {
  return page.evaluate(() => {
    const width = document.documentElement.clientWidth;
    const name = (el) => `${el.tagName.toLowerCase()}${el.id ? `#${el.id}` : ''}${el.className && typeof el.className === 'string' ? `.${el.className.split(' ').join('.')}` : ''}`;
    const found = [];
    for (const el of document.body.querySelectorAll('*')) {
      if (el.closest('[hidden], .visually-hidden')) continue;
      const r = el.getBoundingClientRect();
      if (r.width === 0 || r.height === 0) continue;
      if (r.left < -0.5 || r.right > width + 0.5) found.push(`${name(el)}: ${r.left.toFixed(0)} to ${r.right.toFixed(0)} px, viewport ${width} px`);
      const figure = el.parentElement?.closest('figure.chart');
      if (figure) {
        const f = figure.getBoundingClientRect();
        if (r.left < f.left - 0.5 || r.right > f.right + 0.5 || r.top < f.top - 0.5 || r.bottom > f.bottom + 0.5) {
          found.push(`${name(el)}: outside its chart ${figure.dataset.chart}`);
        }
      }
    }
    return found;
  });
}

/**
 * The charts with ink in their outermost pixel columns or top row: text cut off by the canvas edge (a title
 * or legend too long for a phone) leaves ink there; every chart keeps a margin.
 */
function inkAtCanvasEdges(page) {
  return page.evaluate(() => {
    const clipped = [];
    for (const canvas of document.querySelectorAll('figure.chart:not([hidden]) canvas')) {
      const { width, height } = canvas;
      const context = canvas.getContext('2d');
      const strips = { left: [0, 0, 2, height], right: [width - 2, 0, 2, height], top: [0, 0, width, 2] };
      for (const [side, strip] of Object.entries(strips)) {
        const { data } = context.getImageData(...strip);
        let ink = 0;
        for (let i = 0; i < data.length; i += 4) if (data[i + 3] > 0 && Math.min(data[i], data[i + 1], data[i + 2]) < 200) ink += 1;
        if (ink > 0) clipped.push(`${canvas.id} ${side} (${ink} px)`);
      }
    }
    return clipped;
  });
}

/** The ids of the elements Tab reaches from the top of the page, up to `stops` of them or until `wanted`. */
async function tabStops(page, stops, wanted) {
  await page.evaluate(() => {
    document.activeElement?.blur();
    window.scrollTo(0, 0);
  });
  // Focus navigation starts from the top of the document again.
  await page.mouse.click(1, 1);
  const reached = [];
  for (let i = 0; i < stops && reached.at(-1) !== wanted; i += 1) {
    await page.keyboard.press('Tab');
    reached.push(await page.evaluate(() => document.activeElement?.id || document.activeElement?.tagName));
  }
  return reached;
}

for (const viewport of [DESKTOP, PHONE]) {
  const phone = viewport === PHONE;
  test(`at ${viewport.width}×${viewport.height}: nothing overflows its chart or the viewport, the editor is one tap from the top, Tab reaches Run within 3 stops and Enter runs, and axe-core finds no WCAG 2.1 A or AA violation`, async (t) => {
    const contextOptions = phone ? { hasTouch: true, isMobile: true } : {};
    const { page } = await withPage(t, { viewport, contextOptions });
    await chartsDrawn(page);
    assert.deepEqual(await overflowing(page), []);
    assert.deepEqual(await inkAtCanvasEdges(page), [], 'text cut off at a canvas edge');

    // Keyboard only: Run within three Tab stops from the top, and Enter flies the scenario again.
    const stops = await tabStops(page, 3, 'run');
    assert.equal(stops.at(-1), 'run', `Tab from the top reaches ${stops.join(', ')}`);
    const before = await page.evaluate(() => window.quadftc.runs[0].runId);
    await page.keyboard.press('Enter');
    await waitForRun(page);
    assert.ok((await page.evaluate(() => window.quadftc.runs[0].runId)) > before, 'Enter on Run did not run');
    await chartsDrawn(page);

    const button = page.locator('#edit-scenario');
    const box = await button.boundingBox();
    assert.ok(box.y >= 0 && box.y + box.height <= viewport.height, 'the Scenario button is not on the first screen');
    if (phone) {
      // On a phone: the run first (the controls, then the summary), the editor folded, the charts full width.
      assert.equal(await page.isHidden('#scenario-sheet'), true, 'the editor starts open on a phone');
      const [summary, charts] = await Promise.all(['#summary', '#charts'].map((s) => page.locator(s).boundingBox()));
      assert.ok(summary.y < viewport.height && summary.y < charts.y, 'the summary is not first on the phone');
      const widths = await page.$$eval('figure.chart:not([hidden])', (figures) => figures.map((f) => f.getBoundingClientRect().width));
      for (const width of widths) assert.ok(Math.abs(width - charts.width) < 1, `a chart ${width} px wide of ${charts.width} px`);
      await button.tap();
      assert.equal(await page.evaluate(() => document.activeElement?.id), 'preset', 'the sheet did not take the focus');
      // Escape folds it again, back to its button; a second tap opens it once more.
      await page.keyboard.press('Escape');
      assert.equal(await page.isHidden('#scenario-sheet'), true, 'Escape did not fold the sheet');
      assert.equal(await page.evaluate(() => document.activeElement?.id), 'edit-scenario');
      await button.tap();
    }
    const preset = await page.locator('#preset').boundingBox();
    assert.ok(preset && preset.y >= 0 && preset.y + preset.height <= viewport.height, 'the editor is not in view');
    assert.equal(await button.getAttribute('aria-expanded'), 'true');
    // Every control of the editor has a name of its own (two faults' rotors too), and the progress bar one.
    await page.click('#add-fault');
    const names = [...(await page.locator('#editor').ariaSnapshot()).matchAll(/- (?:spinbutton|combobox|checkbox|textbox) "([^"]+)"/g)].map((m) => m[1]);
    assert.ok(names.length > 10, `only ${names.length} named controls in the editor`);
    assert.deepEqual(names.filter((name, i) => names.indexOf(name) !== i), [], 'controls that share a name');
    assert.equal(await page.getByRole('progressbar', { name: 'Run progress' }).count(), 1);
    // The audit sees a chart's data table open too.
    const tableView = page.locator('figure[data-chart="loss"] .chart-data');
    await tableView.locator('summary').click();
    await tableView.locator('th', { hasText: 'rotor 2' }).waitFor();
    assert.deepEqual(await overflowing(page), []);
    assert.deepEqual(await axeViolations(page), []);
    await page.screenshot({ path: `${process.env.QUADFTC_ARTIFACTS || 'tests/artifacts'}/access-${viewport.width}x${viewport.height}.png` });
  });
}

test('on a phone a tap on a chart shows a readout; arrow keys move it; each chart has a text alternative and a data table', async (t) => {
  const { page } = await withPage(t, { viewport: PHONE, contextOptions: { hasTouch: true, isMobile: true } });
  await chartsDrawn(page);
  const figure = page.locator('figure[data-chart="loss"]');
  const canvas = page.locator('#chart-loss');
  await canvas.scrollIntoViewIfNeeded();
  const { width, height } = await canvas.boundingBox();
  await canvas.tap({ position: { x: width * 0.8, y: height / 2 } });
  const readout = figure.locator('.readout');
  assert.equal(await readout.isVisible(), true, 'a tap shows no readout');
  const value = async (label) => {
    const rows = (await readout.innerText()).split('\n').map((row) => row.split('\t'));
    return Number(rows.find(([name]) => name === label)?.[1]);
  };
  assert.ok((await value('t')) > 12, `t = ${await value('t')} s four fifths across`);
  assert.equal(await value('rotor 2'), 0.4);

  // Keyboard: focus the chart, End goes to the end of the run, an arrow key a step back.
  await canvas.focus();
  await page.keyboard.press('End');
  assert.equal(await value('t'), 20);
  await page.keyboard.press('ArrowLeft');
  assert.equal(await value('t'), 19.8);
  assert.match(await figure.locator('[aria-live]').innerText(), /^t 19\.8 s, rotor 1 0, rotor 2 0\.4,/);

  // The data table reads what the cursor reads.
  await figure.locator('.chart-data summary').tap();
  await figure.locator('.chart-data table th', { hasText: 'rotor 2' }).waitFor();
  const table = await figure.locator('.chart-data table').innerText();
  assert.match(table, /t\s+19\.8\s+s/);
  assert.match(table, /rotor 2\s+0\.4/);

  // The text alternative: what the chart shows and its key values.
  const described = await canvas.getAttribute('aria-describedby');
  const text = await page.locator(`#${described}`).textContent();
  assert.match(text, /^Rotor loss, true against estimated\. The run, 0 to 20 s\. Marked: fault r2 at 10 s; detected r2 at 10\.01 s\. Extremes: .*rotor 2 0 to 0\.4;/);
  assert.equal(await canvas.getAttribute('aria-label'), 'Rotor loss, true against estimated');
  for (const id of await page.$$eval('figure.chart:not([hidden]) canvas', (all) => all.map((c) => c.id))) {
    const alternative = await page.locator(`#${id}-text`).textContent();
    assert.match(alternative, /The run, 0 to 20 s\./, `#${id} has no text alternative`);
    assert.equal(await page.getAttribute(`#${id}`, 'tabindex'), '0', `#${id} cannot be focused`);
  }
});

/**
 * A chart against time read down one pixel column at time `t_s`, inside its plotting area: the share of pure white
 * pixels (the plain background) and of light green ones (the landed shading: green over white).
 */
function columnAt(page, id, t_s) {
  return page.evaluate(
    ([id, t_s]) => {
      const g = window.quadftc.chartGeometry(id);
      const canvas = /** @type {HTMLCanvasElement} */ (document.getElementById(`chart-${id}`));
      const x = Math.round(g.left_px + ((t_s - g.t_start_s) / (g.t_end_s - g.t_start_s)) * (g.right_px - g.left_px));
      const { data } = canvas.getContext('2d').getImageData(x, g.top_px + 1, 1, g.bottom_px - g.top_px - 2);
      let white = 0;
      let green = 0;
      /** How often each light green colour appears, by its RGBA text. @type {Map<string, number>} */
      const greens = new Map();
      for (let i = 0; i < data.length; i += 4) {
        const [r, gr, b] = [data[i], data[i + 1], data[i + 2]];
        if (r === 255 && gr === 255 && b === 255) white += 1;
        else if (Math.min(r, gr, b) > 180 && gr > r + 10 && gr > b) {
          green += 1;
          const key = [...data.subarray(i, i + 4)].join(',');
          greens.set(key, (greens.get(key) ?? 0) + 1);
        }
      }
      const count = data.length / 4;
      // The shading's own colour: the light green seen most, where nothing else is drawn over it.
      const colour = [...greens].sort((a, b) => b[1] - a[1])[0]?.[0].split(',').map(Number) ?? [];
      return { white: white / count, green: green / count, colour };
    },
    [id, t_s],
  );
}

/** Pixels of exactly `colour` (RGBA) above a chart's plotting area: its title and legend strip. */
function legendPixelsOf(page, id, colour) {
  return page.evaluate(
    ([id, colour]) => {
      const g = window.quadftc.chartGeometry(id);
      const canvas = /** @type {HTMLCanvasElement} */ (document.getElementById(`chart-${id}`));
      const { data } = canvas.getContext('2d').getImageData(0, 0, canvas.width, g.top_px);
      let found = 0;
      for (let i = 0; i < data.length; i += 4) if (colour.every((c, k) => data[i + k] === c)) found += 1;
      return found;
    },
    [id, colour],
  );
}

/** The readout of a chart's figure as `{label: value text}`. */
async function readoutOf(figure) {
  const rows = (await figure.locator('.readout').innerText()).split('\n').map((row) => row.split('\t'));
  return Object.fromEntries(rows.map(([label, value]) => [label, value]));
}

for (const viewport of [DESKTOP, PHONE, SMALL_PHONE]) {
  test(`at ${viewport.width}×${viewport.height} after ${LANDING_PRESET}: nothing overflows with every chart shown, a tap and the arrow keys read every chart (the map, the 3-D view and the timeline too), the time charts shade the landed rest, and axe-core finds no violation`, async (t) => {
    const { page } = await withPage(t, { viewport, contextOptions: touchOn(viewport) });
    if (viewport.width < 600) await page.tap('#edit-scenario');
    await pickPreset(page, LANDING_PRESET);
    const summary = await run(page);
    assert.equal(summary.landing.outcome, 'landed');
    await chartsDrawn(page);
    const shown = await page.$$eval('figure.chart:not([hidden])', (figures) => figures.map((f) => f.dataset.chart));
    assert.deepEqual(shown, ['trajectory', 'map', 'timeline', ...TIME_CHARTS]);
    assert.deepEqual(await overflowing(page), []);
    assert.deepEqual(await inkAtCanvasEdges(page), [], 'text cut off at a canvas edge');

    const duration = await page.evaluate(() => window.quadftc.runs[0].scenario.duration_s);
    for (const id of shown) {
      const figure = page.locator(`figure[data-chart="${id}"]`);
      const canvas = page.locator(`#chart-${id}`);
      await canvas.scrollIntoViewIfNeeded();
      const { width, height } = await canvas.boundingBox();
      // Touch: a tap late in the run shows the values there.
      await canvas.tap({ position: { x: width * 0.85, y: height * 0.6 } });
      assert.equal(await figure.locator('.readout').isVisible(), true, `a tap on ${id} shows no readout`);
      const tapped = await readoutOf(figure);
      assert.ok(Number(tapped.t) > duration / 2, `${id}: a tap at 85 % reads t = ${tapped.t} s`);
      assert.ok(Object.keys(tapped).length >= 2, `${id}: the readout holds only ${Object.keys(tapped)}`);
      // Keyboard: End goes to the end of the run, an arrow key back one step, and the live region says so.
      await canvas.focus();
      await page.keyboard.press('End');
      const last = await readoutOf(figure);
      assert.equal(Number(last.t), duration, `${id}: End does not read the last record`);
      if (id === 'timeline') assert.deepEqual([tapped.phase !== undefined, last.phase], [true, 'landed']);
      await page.keyboard.press('ArrowLeft');
      const stepped = Number((await readoutOf(figure)).t);
      assert.ok(stepped < duration && stepped > 0.95 * duration, `${id}: ArrowLeft reads t = ${stepped} s`);
      assert.match(await figure.locator('[aria-live]').innerText(), new RegExp(`^t ${stepped} s, \\S`), `${id}: nothing announced`);
      await canvas.blur();
    }

    // Each chart's text alternative says what it shows and its key values: the fault, its detection, and what the
    // chart is about (the path and where it ended, the chosen site, the phases).
    const alternative = (/** @type {string} */ id) => page.locator(`#chart-${id}-text`).textContent();
    const marked = /The run, 0 to 60 s\. Marked: fault r2 at 6 s; detected r2 at 6\.01 s\./;
    for (const id of shown) assert.match(await alternative(id), marked, `#chart-${id}`);
    assert.match(await alternative('trajectory'), /Flown: x -?[\d.]+ to -?[\d.]+ m; y .* Ends at x -?[\d.]+, y -?[\d.]+, z -?[\d.]+ m\.$/);
    assert.match(await alternative('map'), /Chosen site: x -?[\d.]+, y -?[\d.]+ m\.$/);
    assert.match(await alternative('timeline'), /Phases: nominal from 0 s, fault detected from 6\.01 s \(fault identified\), .*, landed from [\d.]+ s \(touchdown\)\.$/);

    // The landed rest: shaded at the end of every chart against time, white before the fault, in the legend, and
    // said in the text alternative.
    const landedS = Number((await page.locator('#chart-timeline-text').textContent()).match(/landed from ([\d.]+) s/)?.[1]);
    assert.ok(landedS > 0 && landedS < duration - 0.5, `landed at ${landedS} s of ${duration} s`);
    for (const id of TIME_CHARTS) {
      const resting = await columnAt(page, id, (landedS + duration) / 2);
      const flying = await columnAt(page, id, 1);
      assert.ok(resting.green > 0.5 && resting.white < 0.05, `${id}: the landed rest is not shaded (${JSON.stringify(resting)})`);
      assert.ok(flying.white > 0.5 && flying.green < 0.05, `${id}: shaded before the landing (${JSON.stringify(flying)})`);
      // The legend's swatch: the shading's own colour, at least a 22×12 px sample of it.
      const scale = await page.evaluate(() => window.devicePixelRatio);
      const swatch = await legendPixelsOf(page, id, resting.colour);
      assert.ok(swatch >= 0.9 * 22 * 12 * scale * scale, `${id}: no legend entry for the landed shading (${swatch} px)`);
      const text = await page.locator(`#chart-${id}-text`).textContent();
      assert.match(text, new RegExp(`Shaded: landed, at rest, from ${landedS} s to the end\\.`), `${id}: ${text}`);
    }
    assert.deepEqual(await axeViolations(page), []);
  });
}

test('in the compare overlay the compared run\'s marker label keeps at least 4.5:1 contrast, as the run\'s does', async (t) => {
  const { page } = await withPage(t);
  await page.selectOption('#compare', 'fdi-off');
  await run(page);
  await page.waitForFunction(() => window.quadftcCompareSummary !== undefined);
  await chartsDrawn(page);
  // The fault labels at the top of the loss chart, right of the fault's line at 10 s, one text line each: the
  // run's "fault r2" on the first, the compared run's "fault r2 (faded)" on the third (web/src/plots/time_chart.rs,
  // marker_label_line). Counted: pixels in the fault's hue (red far above green and blue) dark enough for 4.5:1
  // on white, which only the labels' text is (the marker and data lines in that hue reach 3.4-3.9:1).
  const [flown, compared] = await page.evaluate(() => {
    const linear = (/** @type {number} */ c) => (c / 255 <= 0.03928 ? c / 255 / 12.92 : ((c / 255 + 0.055) / 1.055) ** 2.4);
    const contrast = (/** @type {number[]} */ [r, g, b]) => 1.05 / (0.2126 * linear(r) + 0.7152 * linear(g) + 0.0722 * linear(b) + 0.05);
    const g = window.quadftc.chartGeometry('loss');
    const canvas = /** @type {HTMLCanvasElement} */ (document.getElementById('chart-loss'));
    const scale = window.devicePixelRatio;
    const x = Math.round(g.left_px + ((10 - g.t_start_s) / (g.t_end_s - g.t_start_s)) * (g.right_px - g.left_px));
    const line = (/** @type {number} */ n) => {
      const { data } = canvas.getContext('2d').getImageData(x, g.top_px + Math.round((1 + 13 * n) * scale), Math.round(160 * scale), Math.round(14 * scale));
      let found = 0;
      for (let i = 0; i < data.length; i += 4) {
        const [r, gr, b] = [data[i], data[i + 1], data[i + 2]];
        if (r > 1.6 * gr && r > 3 * b + 20 && contrast([r, gr, b]) >= 4.5) found += 1;
      }
      return found;
    };
    return [line(0), line(2)];
  });
  assert.ok(flown > 10, `the run's fault label has ${flown} pixels of 4.5:1`);
  assert.ok(compared >= flown, `the compared run's fault label is faded: ${compared} pixels of 4.5:1, the run's ${flown}`);
});
