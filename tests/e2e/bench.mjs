// The playground's speed benchmark, run by `cargo xtask bench`: how fast the worker flies paper-fig6 and a 60 s
// version of it, whether the page stays responsive meanwhile, and how long redrawing every chart takes. It prints
// figures and a table of its targets; it never fails on a figure (a shared machine is noisy).

import { cpus, loadavg } from 'node:os';

import { launch, openPage, run, setField } from './browser.mjs';

/** Runs per scenario: enough for a median that one noisy run cannot move. */
const RUNS = 7;
/** Pause before each run, for the previous run's chart drawing to finish [ms]. */
const IDLE_BEFORE_RUN_MS = 400;
/** Redraws timed per scenario. */
const REDRAWS = 10;
/** The targets. */
const TARGET_SPEED = 1000;
const TARGET_TASK_MS = 50;
const TARGET_REDRAW_MS = 100;

/** The scenarios: paper-fig6 as the page loads it, then the same flown for 60 s. */
const CASES = [
  { name: 'paper-fig6, 20 s', durationS: null },
  { name: 'paper-fig6, 60 s', durationS: 60 },
];

/**
 * Installed before the page's own scripts: records every main-thread task over 50 ms (the long-task API's own
 * threshold), buffered so that none is missed before the observer's first callback.
 */
function observeLongTasks() {
  window.quadftcLongTasks = [];
  new PerformanceObserver((list) => {
    for (const { startTime, duration } of list.getEntries()) window.quadftcLongTasks.push({ startTime, duration });
  }).observe({ type: 'longtask', buffered: true });
}

function spread(values) {
  const sorted = [...values].sort((a, b) => a - b);
  const middle = Math.floor(sorted.length / 2);
  const median = sorted.length % 2 ? sorted[middle] : (sorted[middle - 1] + sorted[middle]) / 2;
  return { median, min: sorted[0], max: sorted.at(-1) };
}

/** Real-time factors of one run's stats: simulated time over time inside SimHandle.step, and over the worker's wall clock. */
function speeds({ simulatedS, busyMs, wallMs }) {
  return { busy: (simulatedS * 1000) / busyMs, wall: (simulatedS * 1000) / wallMs };
}

const lastStats = (page) => page.evaluate(() => window.quadftc.runs[0].stats);
const times = (x) => `${Math.round(x).toLocaleString('en')}×`;
const ms = (x) => `${x.toFixed(1)} ms`;
const range = ({ median, min, max }, format) => `${format(median)} (min ${format(min)}, max ${format(max)})`;
const describeTasks = (tasks) =>
  tasks.length ? `${tasks.length} over ${TARGET_TASK_MS} ms, longest ${ms(Math.max(...tasks))}` : `none over ${TARGET_TASK_MS} ms`;

/** Durations of the long tasks that started at or after `since` (page time) [ms]. */
function longTasksSince(page, since) {
  return page.evaluate((since) => window.quadftcLongTasks.filter((t) => t.startTime >= since).map((t) => t.duration), since);
}

/**
 * The same flights in the run's worker with the page idle: SimHandle driven directly (bursts of 500 periods, the
 * telemetry taken after each, as worker.js takes it), so nothing of the page's shares the cores; each flight
 * after `idleMs` of idling, as the page's runs start after IDLE_BEFORE_RUN_MS, or back to back (0). What the
 * page's runs fall short of the flights after the same idling is the page's own doing; what those fall short of
 * the back-to-back ones is the machine's (a core that idled starts slow). Returns each case's speeds.
 */
async function measureWorkerAlone(page, idleMs) {
  const worker = page.workers().find((w) => new URL(w.url()).pathname.endsWith('/worker.js'));
  return worker.evaluate(async ({ cases, runs, idleMs }) => {
    const { SimHandle, preset_scenario } = await import('./pkg/quadftc_web.js');
    const fly = (durationS) => {
      const scenario = preset_scenario('paper-fig6');
      if (durationS !== null) scenario.duration_s = durationS;
      const startedMs = performance.now();
      const sim = new SimHandle(scenario);
      let busyMs = 0;
      while (!sim.is_finished()) {
        const begin = performance.now();
        sim.step(500);
        busyMs += performance.now() - begin;
        sim.take_telemetry();
        sim.take_frames();
        sim.summary_json();
      }
      const simulatedS = sim.time_s();
      sim.free();
      return { simulatedS, busyMs, wallMs: performance.now() - startedMs };
    };
    const flights = [];
    for (const { durationS } of cases) {
      const each = [];
      for (let i = 0; i < runs; i += 1) {
        if (idleMs > 0) await new Promise((resolve) => setTimeout(resolve, idleMs));
        each.push(fly(durationS));
      }
      flights.push(each);
    }
    return flights;
  }, { cases: CASES, runs: RUNS, idleMs });
}

/** Flies the case RUNS times; returns the speeds, the long tasks over the runs and the redraw times. */
async function measure(page, { durationS }) {
  if (durationS !== null) await setField(page, 'duration_s', durationS);
  // By start time: the observer delivers entries late, so one from before may still come in.
  const since = await page.evaluate(() => performance.now());
  const runs = [];
  for (let i = 0; i < RUNS; i += 1) {
    // Each run starts on an idle page, as a user's does: the previous run's
    // charts are drawn by then, so the worker does not share the cores with them.
    await page.waitForTimeout(IDLE_BEFORE_RUN_MS);
    await run(page);
    runs.push(speeds(await lastStats(page)));
  }
  // The last run's charts are drawn after it ends, in tasks of their own: they count too.
  await page.waitForTimeout(1000);
  const longTasks = await longTasksSince(page, since);
  const redraws = [];
  for (let i = 0; i < REDRAWS; i += 1) redraws.push(await page.evaluate(() => window.quadftc.timeRedraw()));
  return {
    busy: spread(runs.map((r) => r.busy)),
    wall: spread(runs.map((r) => r.wall)),
    longTasks,
    redraw: spread(redraws),
  };
}

const browser = await launch();
try {
  const { page, context } = await openPage(browser, { initScript: observeLongTasks });
  // Other work on the machine slows every figure: say how busy it was, here and at the end.
  const loadAtStart = loadavg()[0];
  console.log(`playground speed: Chromium ${browser.version()}, ${RUNS} runs per scenario at "as fast as possible"`);
  const first = speeds(await lastStats(page));
  const loading = await longTasksSince(page, 0);
  console.log(`first run after loading (paper-fig6, after the worker's hidden warm-up run): ${times(first.busy)} real time stepping, ${times(first.wall)} start to done`);
  console.log(`  main-thread long tasks while loading and flying it: ${describeTasks(loading)}`);
  const results = [];
  for (const scenario of CASES) {
    const result = await measure(page, scenario);
    results.push(result);
    console.log(`${scenario.name}:`);
    console.log(`  real-time factor, stepping (simulated / time in SimHandle.step): ${range(result.busy, times)}`);
    console.log(`  real-time factor, worker wall clock (simulated / start to done): ${range(result.wall, times)}`);
    console.log(`  main-thread long tasks during the runs: ${describeTasks(result.longTasks)}`);
    console.log(`  redrawing all charts (${REDRAWS} times): ${range(result.redraw, ms)}`);
  }
  for (const idleMs of [IDLE_BEFORE_RUN_MS, 0]) {
    const alone = await measureWorkerAlone(page, idleMs);
    const when = idleMs > 0 ? `each after ${idleMs} ms idle, as the runs above` : 'back to back';
    for (const [i, scenario] of CASES.entries()) {
      const flights = alone[i].map(speeds);
      console.log(`${scenario.name}, the worker alone (SimHandle stepped directly, the page idle), ${when}:`);
      console.log(`  stepping ${range(spread(flights.map((r) => r.busy)), times)}, start to done ${range(spread(flights.map((r) => r.wall)), times)}`);
    }
  }
  await context.close();
  console.log(`machine: ${cpus().length} cores, load average ${loadAtStart.toFixed(1)} at the start, ${loadavg()[0].toFixed(1)} at the end`);

  const [fig6, long] = results;
  const allTasks = results.flatMap((r) => r.longTasks);
  const rows = [
    [`paper-fig6 at ≥ ${TARGET_SPEED}× real time, stepping (median)`, times(fig6.busy.median), fig6.busy.median >= TARGET_SPEED],
    [`paper-fig6 at ≥ ${TARGET_SPEED}× real time, worker wall clock (median)`, times(fig6.wall.median), fig6.wall.median >= TARGET_SPEED],
    [`no main-thread task over ${TARGET_TASK_MS} ms while running`, describeTasks(allTasks), allTasks.length === 0],
    [`redraw all plots of a 60 s run < ${TARGET_REDRAW_MS} ms (median)`, ms(long.redraw.median), long.redraw.median < TARGET_REDRAW_MS],
  ];
  const width = Math.max(...rows.map(([target]) => target.length));
  console.log(`\n${'target'.padEnd(width)}  ${'met'.padEnd(3)}  measured`);
  for (const [target, measured, met] of rows) console.log(`${target.padEnd(width)}  ${(met ? 'yes' : 'NO').padEnd(3)}  ${measured}`);
} finally {
  await browser.close();
}
