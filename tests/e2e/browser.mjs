// Headless Chromium and the playground page, shared by the end-to-end tests and the speed benchmark.

import assert from 'node:assert/strict';
import { after, before } from 'node:test';

import { chromium } from 'playwright-core';

/** The served page, e.g. http://127.0.0.1:8080/ (set by `cargo xtask test` and `cargo xtask bench`). */
export const PAGE_URL = process.env.QUADFTC_URL || 'http://127.0.0.1:8080/';

/** The system's Chromium: the tests never download a browser. */
const CHROMIUM = process.env.QUADFTC_CHROMIUM || '/usr/bin/chromium';

/** Headless, and quiet: no network of its own, so nothing but the page competes for the two cores. */
const CHROMIUM_ARGS = [
  '--headless',
  '--no-sandbox',
  '--disable-gpu',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--no-first-run',
];

/** How long a page may take to load, compile its wasm and finish a run: generous, the machine is shared [ms]. */
export const RUN_TIMEOUT_MS = 90_000;

export function launch() {
  return chromium.launch({ executablePath: CHROMIUM, args: CHROMIUM_ARGS });
}

/**
 * Opens `url` in a fresh context (its own storage, clipboard and permissions) and waits for the run the page
 * starts by itself. `errors` collects uncaught page errors and console errors, which no test expects.
 */
export async function openPage(browser, { url = PAGE_URL, viewport = { width: 1280, height: 800 }, contextOptions = {}, initScript } = {}) {
  const context = await browser.newContext({ viewport, acceptDownloads: true, ...contextOptions });
  if (initScript) await context.addInitScript(initScript);
  const page = await context.newPage();
  const errors = [];
  page.on('pageerror', (error) => errors.push(`page error: ${error.message}`));
  page.on('console', (message) => {
    if (message.type() === 'error') errors.push(`console error: ${message.text()}`);
  });
  await page.goto(url);
  await waitForRun(page);
  return { context, page, errors };
}

/** Opens the page for test `t` and, once the test is over, checks it raised no error and closes it. */
export async function withPage(browser, t, options = {}) {
  const opened = await openPage(browser, options);
  t.after(async () => {
    await opened.context.close();
    assert.deepEqual(opened.errors, [], 'the page raised errors');
  });
  return opened;
}

/**
 * One browser for the tests of a file: launched before its first test, closed after its last. Returns it as
 * `shared.browser` (set once the first test starts) and `shared.withPage(t, options)`, `withPage` on it.
 */
export function sharedBrowser() {
  const shared = {
    /** @type {import('playwright-core').Browser | undefined} */
    browser: undefined,
    withPage: (t, options) => withPage(shared.browser, t, options),
  };
  before(async () => {
    shared.browser = await launch();
  });
  after(async () => {
    await shared.browser?.close();
  });
  return shared;
}

/** Waits until the run started last has finished: the Run handler clears `quadftcSummary` before it starts one. */
export async function waitForRun(page) {
  await page.waitForFunction(
    () => document.body.dataset.runState === 'done' && window.quadftcSummary !== undefined,
    null,
    { timeout: RUN_TIMEOUT_MS, polling: 50 },
  );
}

/** Presses Run and waits for the run to finish; returns its summary. */
export async function run(page) {
  await page.click('#run');
  await waitForRun(page);
  return page.evaluate(() => window.quadftcSummary);
}

/** The editor's field for a scenario path: `faults[0].loss` is `#field-faults-0-loss`. */
export function fieldSelector(path) {
  return `#field-${path.replace(/[^a-z0-9]+/gi, '-')}`;
}

/** Types a value into an editor field as a user would (select, then replace). */
export async function setField(page, path, value) {
  const field = page.locator(fieldSelector(path));
  if ((await field.evaluate((node) => node.tagName)) === 'SELECT') await field.selectOption(String(value));
  else await field.fill(String(value));
}

/** Picks a preset; the editor loads it (no run starts). */
export async function pickPreset(page, name) {
  await page.selectOption('#preset', name);
}
