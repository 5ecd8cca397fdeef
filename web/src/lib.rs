//! quadftc-web: quadftc in the browser. It only adapts the simulator and the
//! flight code to JavaScript; it holds no simulation logic of its own.
//!
//! Two halves, for the two threads of the page:
//!
//! - [`SimHandle`] lives in the Web Worker: it owns a
//!   [`quadftc_sim::Simulation`], steps it a given number of control periods
//!   and hands the new telemetry over as a `Float64Array` that the worker
//!   transfers to the page.
//! - [`PlotStore`] lives on the page: it keeps the telemetry of up to two runs
//!   (the run and the one it is compared with) and draws every chart with
//!   plotters on an `HtmlCanvasElement`. Plotters lays out text with the
//!   page's `window`, which a worker does not have, so
//!   drawing cannot move into the worker.
//!
//! [`campaign`] is the campaign panel's: [`campaign::CampaignPlan`] runs
//! cases in the campaign workers, [`campaign::CampaignView`] collects their
//! rows on the page and draws its charts.
//!
//! [`board`] is "Connect a board": a [`SimHandle`] whose flight code is a
//! board's, over the page's serial port.
//!
//! The free functions of [`scenario_tools`] (presets, validation, TOML, share
//! links) are plain conversions that either thread may call.

pub mod aela;
pub mod board;
pub mod campaign;
pub mod campaign_charts;
pub mod decimate;
pub mod plots;
pub mod scenario_tools;
pub mod sim_handle;
pub mod ulog_download;

pub use plots::PlotStore;
pub use sim_handle::SimHandle;
