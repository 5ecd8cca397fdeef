//! The simulation as the Web Worker owns it: created from a scenario object,
//! stepped a number of control periods at a time, its new telemetry taken as
//! one flat `Float64Array` (row after row, in `COLUMNS` order), with the
//! camera frames the companion processed since, reset to t = 0.

use js_sys::Float64Array;
use quadftc_sim::telemetry::{COLUMNS, Record, push_row_values};
use quadftc_sim::{Scenario, Simulation, to_csv};
use wasm_bindgen::prelude::*;

use crate::aela::encode_frame;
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
}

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

    /// Advances up to `periods` control periods and returns how many were
    /// run: fewer once the run has finished (completed or crashed).
    pub fn step(&mut self, periods: u32) -> u32 {
        let mut done = 0;
        while done < periods {
            let Some(record) = self.simulation.step() else { break };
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

    /// Starts the same scenario again from t = 0.
    pub fn reset(&mut self) -> Result<(), JsValue> {
        *self = SimHandle::from_scenario(self.scenario.clone()).map_err(js_error)?;
        Ok(())
    }
}

impl SimHandle {
    /// Sets up a run from a scenario already read.
    pub fn from_scenario(scenario: Scenario) -> Result<SimHandle, quadftc_sim::ScenarioError> {
        let simulation = Simulation::new(scenario.clone())?;
        let records = vec![simulation.record()];
        let mut handle =
            SimHandle { scenario, simulation, records, records_taken: 0, fresh_frames: Vec::new(), frames_seen: 0 };
        // The first frame is taken at t = 0, before any step.
        handle.collect_frame();
        Ok(handle)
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
