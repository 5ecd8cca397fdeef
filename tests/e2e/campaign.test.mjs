// End-to-end tests of the playground's campaign panel in headless Chromium: a small campaign run across the
// page's workers gives, case for case, the rows and aggregate `quadftc sweep` writes for the same campaign
// file; a heat map click flies that case; the campaign's link sets the same campaign up again. Run by
// `cargo xtask test` (QUADFTC_CLI names the quadftc binary it built). The run's ULog download is checked here too,
// against `quadftc run --ulog`.

import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtemp, readFile, rm, writeFile } from 'node:fs/promises';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { test } from 'node:test';

import { PAGE_URL, RUN_TIMEOUT_MS, pickPreset, sharedBrowser, waitForRun } from './browser.mjs';

/** The command line the page is compared with. */
const CLI = process.env.QUADFTC_CLI || 'target/debug/quadftc';

/** Table 2's hover (8 s, a fault at 5 s): two rotors × two losses × two seeds, eight short cases. */
const PRESET = 'paper-table2';
const AXES = [
  { path: 'faults[0].rotor', values: '1, 3' },
  { path: 'faults[0].loss', values: '0.2..0.4 x 2' },
];
const SEEDS = 2;
const CASES = 8;

const { withPage } = sharedBrowser();

const waitForCampaign = (page) =>
  page.waitForFunction(() => ['done', 'error'].includes(document.body.dataset.campaignState), null, { timeout: RUN_TIMEOUT_MS, polling: 100 });

/** Sets the panel's axes and seeds as a user types them, then runs the campaign on `workers` workers. */
async function runCampaign(page, workers) {
  await page.click('#campaign-panel > summary');
  const rows = page.locator('.campaign-axis');
  for (const [i, axis] of AXES.entries()) {
    await rows.nth(i).locator('.campaign-path').fill(axis.path);
    await rows.nth(i).locator('.campaign-values').fill(axis.values);
  }
  await page.fill('#campaign-seeds', String(SEEDS));
  await page.selectOption('#campaign-workers', String(workers));
  await page.click('#campaign-run');
  await waitForCampaign(page);
  assert.equal(await page.evaluate(() => document.body.dataset.campaignState), 'done', await page.locator('#campaign-error').innerText());
}

/** What the page offers for download, and the CLI's run of the same files. */
async function pageAndCli(page) {
  const files = await page.evaluate(() => {
    const c = window.quadftcCampaign;
    return { cases: c.casesCsv(), aggregate: c.aggregateCsv(), campaign: c.campaignToml(), base: c.baseToml() };
  });
  const dir = await mkdtemp(path.join(tmpdir(), 'quadftc-campaign-e2e-'));
  try {
    await writeFile(path.join(dir, 'campaign.toml'), files.campaign);
    await writeFile(path.join(dir, 'campaign-base.toml'), files.base);
    const out = path.join(dir, 'results');
    execFileSync(CLI, ['sweep', path.join(dir, 'campaign.toml'), '--out', out, '--jobs', '2'], { stdio: ['ignore', 'ignore', 'inherit'] });
    const cli = { cases: await readFile(path.join(out, 'cases.csv'), 'utf8'), aggregate: await readFile(path.join(out, 'aggregate.csv'), 'utf8') };
    return { files, cli };
  } finally {
    await rm(dir, { recursive: true, force: true });
  }
}

test('a campaign in the page gives the rows and aggregate of quadftc sweep, byte for byte', async (t) => {
  const { page } = await withPage(t);
  await pickPreset(page, PRESET);
  await runCampaign(page, 2);
  const { files, cli } = await pageAndCli(page);
  assert.equal(files.cases.trim().split('\n').length, CASES + 1, 'a header and one row per case');
  assert.equal(files.cases, cli.cases, 'the page\'s cases.csv differs from the CLI\'s');
  assert.equal(files.aggregate, cli.aggregate, 'the page\'s aggregate.csv differs from the CLI\'s');
  const stats = await page.evaluate(() => window.quadftcCampaign.stats());
  assert.equal(stats.workers, 2);
  assert.ok(stats.plantSteps > 0 && stats.busyMs > 0, JSON.stringify(stats));
  // The histograms per value of an axis: the choice lists the axes, and the chart is drawn again as bands.
  const options = await page.locator('#campaign-histogram-axis option').allInnerTexts();
  assert.deepEqual(options, ['the whole campaign', ...AXES.map((axis) => `each value of ${axis.path}`)]);
  const picture = () => page.evaluate(() => /** @type {HTMLCanvasElement} */ (document.getElementById('campaign-histogram-0')).toDataURL());
  const whole = await picture();
  await page.selectOption('#campaign-histogram-axis', '0');
  assert.notEqual(await picture(), whole, 'the loss error histogram is not drawn per rotor');
});

test('the campaign workers stay for the next campaign; one started over a running one drops the busy ones and gives the same rows', async (t) => {
  const { page } = await withPage(t);
  await pickPreset(page, PRESET);
  await runCampaign(page, 2);
  const casesCsv = () => page.evaluate(() => window.quadftcCampaign.casesCsv());
  const first = await casesCsv();
  const campaignWorkers = () => page.workers().filter((worker) => worker.url().endsWith('/campaign-worker.js')).length;
  assert.equal(campaignWorkers(), 2, 'the two workers were not kept after the campaign');
  await page.evaluate(() => {
    window.quadftcCampaign.run(2);
    window.quadftcCampaign.run(2);
  });
  await waitForCampaign(page);
  assert.equal(await casesCsv(), first, 'the campaign run over a running one differs');
  // The workers of the abandoned campaign's cases were replaced, not added to.
  for (let i = 0; i < 50 && campaignWorkers() !== 2; i += 1) await page.waitForTimeout(100);
  assert.equal(campaignWorkers(), 2);
});

test('a click on a heat map cell flies that cell\'s first case as a normal run', async (t) => {
  const { page } = await withPage(t);
  await pickPreset(page, PRESET);
  await runCampaign(page, 1);
  // The heat map's rows are rotors 1 and 3, its columns losses 0.2 and 0.4: the bottom right cell is
  // rotor 3 at 0.4, whose first case is 6 (point 3 of 2 seeds; seed 2, the base's).
  const box = await page.locator('#campaign-heat').boundingBox();
  await page.evaluate(() => { window.quadftcSummary = undefined; });
  await page.mouse.click(box.x + box.width * 0.9, box.y + box.height * 0.7);
  await waitForRun(page);
  const scenario = await page.evaluate(() => window.quadftc.runs[0].scenario);
  assert.deepEqual([scenario.faults[0].rotor, scenario.faults[0].loss, scenario.seed], [3, 0.4, 2]);
  const summary = await page.evaluate(() => window.quadftcSummary);
  const row = (await page.evaluate(() => window.quadftcCampaign.casesCsv())).split('\n')[7];
  assert.ok(row.startsWith('6,'), row);
  assert.equal(summary.fdi.rotor, 3, 'the case flown is not the one clicked');
});

test('the campaign link sets up and runs the same campaign', async (t) => {
  const { page } = await withPage(t);
  await pickPreset(page, PRESET);
  await runCampaign(page, 2);
  const link = await page.inputValue('#campaign-link');
  assert.ok(link.startsWith(PAGE_URL) && link.includes('#c1.'), link);
  const cases = await page.evaluate(() => window.quadftcCampaign.casesCsv());
  const { page: opened } = await withPage(t, { url: link });
  await waitForCampaign(opened);
  assert.equal(await opened.evaluate(() => window.quadftcCampaign.casesCsv()), cases);
  const damaged = link.slice(0, -3);
  const { page: refused } = await withPage(t, { url: damaged });
  assert.match(await refused.locator('#link-banner').innerText(), /campaign link could not be opened/);
});

test('the ULog download of a run is the file quadftc run --ulog writes, byte for byte', async (t) => {
  // The page flies paper-fig6 as it loads.
  const { page } = await withPage(t);
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#download-ulog')]);
  assert.equal(download.suggestedFilename(), 'quadftc-paper-fig6.ulg');
  const dir = await mkdtemp(path.join(tmpdir(), 'quadftc-ulog-e2e-'));
  try {
    const fromPage = path.join(dir, 'page.ulg');
    await download.saveAs(fromPage);
    const fromCli = path.join(dir, 'cli.ulg');
    execFileSync(CLI, ['run', '--preset', 'paper-fig6', '--ulog', fromCli], { stdio: ['ignore', 'ignore', 'inherit'] });
    const [a, b] = [await readFile(fromPage), await readFile(fromCli)];
    assert.ok(a.length > 100_000, `${a.length} bytes`);
    assert.ok(a.equals(b), `the page's ULog (${a.length} bytes) differs from the CLI's (${b.length} bytes)`);
  } finally {
    await rm(dir, { recursive: true, force: true });
  }
});
