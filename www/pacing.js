// @ts-check
// How often a run that streams is sent and shown: the worker sends its telemetry at most every so often, and the
// page shows it not in the run's first moments, then at most every so often.
// Every change to the page (the clock, the progress bar, the summary, a chart) costs a paint, a raster and a
// composite on the browser's threads; on a two-core machine those take the cores from the worker (`cargo xtask
// bench` prints the worker's speed in the page's runs and alone; docs/campaigns.md). A run at full speed is over
// before the first show is due, and is shown once, done.

/**
 * Least time between two chunks of telemetry the worker sends while a run streams [ms] (worker.js): each message
 * wakes the page's thread, which then takes a core from the worker. Under the shows' spacing, so that each show
 * has something new.
 */
export const STREAM_SEND_MS = 100;
/** Least time between two shows of a streaming run [ms]. */
export const STREAM_SHOW_MS = 150;
/** No show in a run's first moments [ms]: a 60 s flight at full speed is over by then. */
export const FIRST_STREAM_SHOW_MS = 120;

export class StreamPacer {
  /** @param {() => void} show draws what the runs have streamed so far */
  constructor(show) {
    this.show = show;
    /** When the latest run was started [ms, page time]. */
    this.runStartedMs = 0;
    /** When the latest show began [ms, page time]. */
    this.lastShownMs = 0;
    /** @type {ReturnType<typeof setTimeout> | null} */
    this.timer = null;
  }

  /** A run was started: the first show waits for its first moments. */
  runStarted() {
    this.runStartedMs = performance.now();
  }

  /** Something new streamed in: it is shown once a show is due (one show for all that arrives meanwhile). */
  streamed() {
    if (this.timer !== null) return;
    const due = Math.max(this.lastShownMs + STREAM_SHOW_MS, this.runStartedMs + FIRST_STREAM_SHOW_MS);
    this.timer = setTimeout(() => {
      this.timer = null;
      this.lastShownMs = performance.now();
      this.show();
    }, Math.max(0, due - performance.now()));
  }

  /** The runs stopped streaming (done, paused or failed): whoever stopped them shows the page now. */
  stopped() {
    if (this.timer !== null) clearTimeout(this.timer);
    this.timer = null;
  }
}
