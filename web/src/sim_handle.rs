//! The simulation as the Web Worker owns it: created from a scenario object,
//! stepped a number of control periods at a time, its new telemetry taken as
//! one flat `Float64Array` (row after row, in `COLUMNS` order), with the
//! camera frames the companion processed since, reset to t = 0. With a board
//! ([`SimHandle::with_board`]) the flight code is the board's, in the loop.

use js_sys::{Float64Array, Function, SharedArrayBuffer};
use quadftc_hil::host::{HilComputer, HilError, StreamLink};
use quadftc_sim::telemetry::{COLUMNS, Record, push_row_values};
use quadftc_sim::{Scenario, Simulation, to_csv};
use wasm_bindgen::prelude::*;

use crate::aela::encode_frame;
use crate::board::{BoardLink, BoardPort, log_status_text};
use crate::scenario_tools::{js_error, scenario_from_js, to_js};

/// One run in progress, with every record since t = 0 kept for the CSV.
#[wasm_bindgen]
pub struct SimHandle {
    scenario: Scenario,
    simulation: Simulation,
    /// Every record so far, the initial one included.
    records: Vec<Record>,
    /// How many of `records` were already handed out by `take_telemetry`.
    records_taken: usize,
    /// The camera frames not yet handed out by `take_frames`, as rows of
    /// [`crate::aela::FRAME_VALUES`].
    fresh_frames: Vec<f64>,
    /// Frames the simulation had processed when last looked at.
    frames_seen: u64,
    /// The board flying the flight code, when there is one.
    board: Option<HilComputer<BoardLink>>,
}

/// Bursts sent for one period before the board counts as gone, as `quadftc hil`.
const BOARD_ATTEMPTS: u32 = 10;

#[wasm_bindgen]
impl SimHandle {
    /// Sets up a run from a scenario object (the JSON shape of `Scenario`).
    /// A wrong shape or an out-of-range value is refused with a message that
    /// names the field, e.g. `faults[0].loss: must be within 0..=1`.
    #[wasm_bindgen(constructor)]
    pub fn new(scenario: JsValue) -> Result<SimHandle, JsValue> {
        let scenario = scenario_from_js(scenario)?;
        SimHandle::from_scenario(scenario).map_err(js_error)
    }

    /// Sets up a run whose flight code is a board's, in the loop: the
    /// board's answers arrive in `inbox` (a `BoardInbox`'s buffer, filled by
    /// the page from the serial port), and `send` takes each frame for the
    /// board as a `Uint8Array`. The board must be in its hardware-in-the-loop
    /// mode and fresh (it flies one run from t = 0). Blocks until the board
    /// answers the first period: call it in a worker.
    pub fn with_board(scenario: JsValue, inbox: SharedArrayBuffer, send: Function) -> Result<SimHandle, JsValue> {
        let scenario = scenario_from_js(scenario)?;
        let link = StreamLink::new(BoardPort::new(inbox, send), log_status_text as fn(u64, &str));
        let mut board = HilComputer::new(link, scenario.control_period_s, BOARD_ATTEMPTS);
        let started = Simulation::with_flight_computer(scenario.clone(), &mut board);
        if let Some(error) = board.error() {
            return Err(JsValue::from_str(&board_error(error)));
        }
        let simulation = started.map_err(js_error)?;
        Ok(SimHandle::around(scenario, simulation, Some(board)))
    }

    /// Why the board's run stopped, when it did (the run then ends at its
    /// last record as a numerical failure, which this replaces).
    pub fn board_error(&self) -> Option<String> {
        self.board.as_ref().and_then(|board| board.error()).map(board_error)
    }

    /// Advances up to `periods` control periods and returns how many were
    /// run: fewer once the run has finished (completed or crashed).
    pub fn step(&mut self, periods: u32) -> u32 {
        let mut done = 0;
        while done < periods {
            let stepped = match &mut self.board {
                Some(board) => self.simulation.step_with(board),
                None => self.simulation.step(),
            };
            let Some(record) = stepped else { break };
            self.records.push(record);
            self.collect_frame();
            done += 1;
        }
        done
    }

    /// The records not yet taken, row after row, each row the values of
    /// [`quadftc_sim::COLUMNS`] in order. The array owns its buffer, so the
    /// worker can transfer it to the page without a copy.
    pub fn take_telemetry(&mut self) -> Float64Array {
        let fresh = &self.records[self.records_taken..];
        let mut flat = Vec::with_capacity(fresh.len() * COLUMNS.len());
        for record in fresh {
            push_row_values(record, &mut flat);
        }
        self.records_taken = self.records.len();
        Float64Array::from(flat.as_slice())
    }

    /// The camera frames processed since the last call, row after row of
    /// [`crate::aela::FRAME_VALUES`] numbers (read back by `PlotStore::append_frames`);
    /// empty without a world.
    pub fn take_frames(&mut self) -> Float64Array {
        let flat = Float64Array::from(self.fresh_frames.as_slice());
        self.fresh_frames.clear();
        flat
    }

    /// The ground map below as plain objects (`[{ground, center_m, size_m,
    /// yaw_rad, radius_m?}]`, the scenario's shape format), `null` without a
    /// world.
    pub fn ground_map(&self) -> Result<JsValue, JsValue> {
        match self.simulation.ground_map() {
            Some(map) => to_js(&map.shapes),
            None => Ok(JsValue::NULL),
        }
    }

    /// True once the run has completed or crashed.
    pub fn is_finished(&self) -> bool {
        self.simulation.is_finished()
    }

    /// Simulated time now `[s]`.
    pub fn time_s(&self) -> f64 {
        self.simulation.time_s()
    }

    /// The scenario's control period Ts `[s]`: the worker's fixed step.
    pub fn control_period_s(&self) -> f64 {
        self.scenario.control_period_s
    }

    /// Control periods in the whole scenario.
    pub fn control_steps_total(&self) -> f64 {
        self.scenario.control_steps() as f64
    }

    /// The summary so far as JSON text, byte for byte what
    /// `quadftc run --summary` prints for the same run.
    pub fn summary_json(&self) -> String {
        summary_json(&self.simulation)
    }

    /// The telemetry so far as CSV, byte for byte what `quadftc run --out`
    /// writes for the same run.
    pub fn csv(&self) -> String {
        to_csv(&self.records)
    }

    /// Starts the same scenario again from t = 0; refused with a board,
    /// which flies one run from t = 0 per start.
    pub fn reset(&mut self) -> Result<(), JsValue> {
        if self.board.is_some() {
            return Err(JsValue::from_str(
                "a board's run cannot start again: restart the board in its hardware-in-the-loop mode and connect it again",
            ));
        }
        *self = SimHandle::from_scenario(self.scenario.clone()).map_err(js_error)?;
        Ok(())
    }
}

impl SimHandle {
    /// Sets up a run from a scenario already read.
    pub fn from_scenario(scenario: Scenario) -> Result<SimHandle, quadftc_sim::ScenarioError> {
        let simulation = Simulation::new(scenario.clone())?;
        Ok(SimHandle::around(scenario, simulation, None))
    }

    /// The handle of a simulation just set up, at t = 0.
    fn around(scenario: Scenario, simulation: Simulation, board: Option<HilComputer<BoardLink>>) -> SimHandle {
        let records = vec![simulation.record()];
        let mut handle = SimHandle {
            scenario,
            simulation,
            records,
            records_taken: 0,
            fresh_frames: Vec::new(),
            frames_seen: 0,
            board,
        };
        // The first frame is taken at t = 0, before any step.
        handle.collect_frame();
        handle
    }

    /// Keeps the simulation's latest frame if it is new.
    fn collect_frame(&mut self) {
        let taken = self.simulation.frames_taken();
        if taken == self.frames_seen {
            return;
        }
        self.frames_seen = taken;
        if let Some(frame) = self.simulation.last_frame() {
            self.fresh_frames.extend_from_slice(&encode_frame(frame));
        }
    }
}

/// The summary as the CLI prints it (`serde_json::to_string`).
fn summary_json(simulation: &Simulation) -> String {
    // A summary is numbers, booleans and strings only: serialising it cannot fail.
    serde_json::to_string(&simulation.summary()).unwrap_or_default()
}

/// What went wrong with the board, for the page.
fn board_error(error: &HilError<std::io::Error>) -> String {
    match error {
        HilError::Link(e) => format!("the link to the board failed: {e}"),
        HilError::NoAnswer { time_usec, attempts } => format!(
            "the board did not answer the period at {:.2} s ({attempts} bursts sent): is it in its hardware-in-the-loop mode, and fresh?",
            *time_usec as f64 * 1e-6
        ),
        HilError::BadAnswer { time_usec } => format!(
            "the board's answer at {:.2} s carries a code the flight code does not have",
            *time_usec as f64 * 1e-6
        ),
    }
}
