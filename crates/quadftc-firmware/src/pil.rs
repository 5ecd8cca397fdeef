//! Processor in the loop, like PX4's SIH: the plant (quadftc-sim) and the
//! flight code stepped together on the microcontroller. Everything here is
//! plain logic so that the host runs it too: the binary under QEMU only
//! adds semihosting and a cycle counter, and the host tests check that
//! this module gives exactly what the native simulator gives.

use alloc::format;
use alloc::string::String;

use quadftc_flight::Cascade;
use quadftc_sim::Simulation;
use quadftc_sim::scenario::{ControllerConfig, Format, Scenario, ScenarioError};
use quadftc_sim::simulation::sensor_inputs;
use quadftc_sim::telemetry::{Summary, TelemetryDigest};

/// What a processor-in-the-loop run leaves: what `quadftc run --summary`
/// prints, and the fingerprint of every record.
#[derive(Clone, Debug, PartialEq)]
pub struct PilRun {
    /// The run's summary.
    pub summary: Summary,
    /// [`TelemetryDigest`] of every record, the initial one included.
    pub digest: u64,
    /// Records digested.
    pub records: u64,
}

/// Why a scenario cannot be run or profiled.
#[derive(Clone, Debug, PartialEq)]
pub enum PilError {
    /// The scenario does not parse or validate.
    Scenario(ScenarioError),
    /// The step profile needs the flight code (`[controller] kind = "cascade"`).
    NotTheFlightCode,
    /// The profiled copy of the flight code commanded other rotor speeds
    /// than the simulation's own copy, at this record.
    Diverged {
        /// Index of the record.
        record: u64,
    },
}

impl core::fmt::Display for PilError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PilError::Scenario(e) => write!(f, "{e}"),
            PilError::NotTheFlightCode => f.write_str("the scenario's controller is not the flight code (cascade)"),
            PilError::Diverged { record } => {
                write!(f, "the profiled flight code diverged from the simulation's at record {record}")
            }
        }
    }
}

impl From<ScenarioError> for PilError {
    fn from(e: ScenarioError) -> Self {
        PilError::Scenario(e)
    }
}

/// The format of a scenario file, by its name as the CLI decides it: JSON
/// for `.json` (any case), TOML otherwise.
pub fn format_of(path: &str) -> Format {
    let is_json = path.rsplit_once('.').is_some_and(|(_, ext)| ext.eq_ignore_ascii_case("json"));
    if is_json { Format::Json } else { Format::Toml }
}

/// Parses a scenario in the given format.
pub fn parse(text: &str, format: Format) -> Result<Scenario, ScenarioError> {
    match format {
        Format::Json => Scenario::from_json_str(text),
        Format::Toml => Scenario::from_toml_str(text),
    }
}

/// Runs a scenario to its end, digesting each record as it comes instead
/// of keeping them: a 20 s run has 2001 records of 67 values, more than
/// a Pixhawk's RAM.
pub fn run(scenario: Scenario) -> Result<PilRun, ScenarioError> {
    let mut simulation = Simulation::new(scenario)?;
    let mut digest = TelemetryDigest::new();
    digest.push(&simulation.record());
    let mut records = 1;
    while let Some(record) = simulation.step() {
        digest.push(&record);
        records += 1;
    }
    Ok(PilRun { summary: simulation.summary(), digest: digest.value(), records })
}

/// The summary line, byte for byte what `quadftc run --summary` prints.
pub fn summary_line(summary: &Summary) -> String {
    // Serialising a Summary (numbers, booleans, plain strings) cannot fail.
    serde_json::to_string(summary).unwrap_or_default()
}

/// The digest line that follows the summary.
pub fn digest_line(run: &PilRun) -> String {
    format!("telemetry digest: {:016x} over {} records", run.digest, run.records)
}

/// The cost of the flight code's steps over a run, in the unit of the
/// measuring function (instructions under QEMU), and the run itself: its
/// summary and digest are [`run`]'s, so a profile is also checked against
/// the native run bit for bit, at no second flight.
#[derive(Clone, Debug, PartialEq)]
pub struct StepProfile {
    /// Steps measured.
    pub steps: u64,
    /// Mean cost of a step.
    pub mean: f64,
    /// Costliest step.
    pub max: u64,
    /// Flight time of the costliest step `[s]`.
    pub max_at_s: f64,
    /// The run profiled.
    pub run: PilRun,
}

/// Profiles the flight code (estimator, fault detection, cascade, mixer and,
/// when enabled, the emergency logic: one `Cascade::update_with_report`) over a whole run: a second copy of the flight
/// code is fed exactly the simulation's sensor inputs, and `measure` runs
/// each of its steps and returns the step's cost. The copy must command
/// the same rotor speeds as the simulation's own flight code at every
/// record, or the profile would be of some other flight.
pub fn profile_flight_steps(
    scenario: Scenario,
    mut measure: impl FnMut(&mut dyn FnMut()) -> u64,
) -> Result<StepProfile, PilError> {
    let ControllerConfig::Cascade(settings) = &scenario.controller else {
        return Err(PilError::NotTheFlightCode);
    };
    let config = settings.to_flight(&scenario.believed_vehicle(), &scenario.initial, scenario.control_period_s);
    let dt_s = scenario.control_period_s as f32;
    let mut cascade = Cascade::new(config).map_err(|_| PilError::NotTheFlightCode)?;
    let mut simulation = Simulation::new(scenario)?;
    let (mut steps, mut max, mut max_at_s) = (0u64, 0u64, 0.0f64);
    let mut total = 0u64;
    let mut record = simulation.record();
    let mut digest = TelemetryDigest::new();
    digest.push(&record);
    let mut frames_seen = 0;
    loop {
        let inputs = sensor_inputs(simulation.readings());
        // The companion's report on a frame taken at this instant, which the
        // simulation's flight code received with these inputs.
        let report = (simulation.frames_taken() > frames_seen).then(|| simulation.last_frame().map(|f| f.report));
        let report = report.flatten();
        frames_seen = simulation.frames_taken();
        let mut commanded = [0f32; 4];
        let cost =
            measure(&mut || commanded = cascade.update_with_report(&inputs, report.as_ref(), dt_s).rotor_speed_cmd_rpm);
        if commanded.map(f64::from) != record.flight.rotor_cmd_rpm {
            return Err(PilError::Diverged { record: steps });
        }
        total += cost;
        if cost > max {
            max = cost;
            max_at_s = record.truth.t_s;
        }
        steps += 1;
        match simulation.step() {
            Some(next) => {
                record = next;
                digest.push(&record);
            }
            None => break,
        }
    }
    let run = PilRun { summary: simulation.summary(), digest: digest.value(), records: steps };
    Ok(StepProfile { steps, mean: total as f64 / steps.max(1) as f64, max, max_at_s, run })
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_sim::preset;
    use quadftc_sim::telemetry::telemetry_digest;

    #[test]
    fn a_pil_run_gives_the_native_summary_and_digest() {
        let scenario = preset("paper-fig6").expect("preset");
        let native = quadftc_sim::run(&scenario).expect("valid");
        let pil = run(scenario).expect("valid");
        assert_eq!(pil.summary, native.summary);
        assert_eq!(summary_line(&pil.summary), serde_json::to_string(&native.summary).unwrap());
        assert_eq!(pil.records, native.records.len() as u64);
        assert_eq!(pil.digest, telemetry_digest(&native.records));
        assert!(pil.summary.fdi.detected);
    }

    #[test]
    fn the_profile_counts_every_step_and_checks_the_commands() {
        let scenario = preset("paper-fig7-40pct").expect("preset");
        let records = quadftc_sim::run(&scenario).expect("valid").records.len() as u64;
        let mut calls = 0;
        let profile = profile_flight_steps(scenario, |step| {
            step();
            calls += 1;
            // A stand-in cost that grows, so the maximum is the last step.
            calls
        })
        .expect("the copy flies like the simulation's flight code");
        assert_eq!(profile.run, run(preset("paper-fig7-40pct").expect("preset")).expect("valid"));
        assert_eq!(profile.steps, records);
        assert_eq!(profile.max, records);
        assert_eq!(profile.max_at_s, 20.0);
        assert!((profile.mean - (records as f64 + 1.0) / 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_profile_that_skips_the_step_is_caught() {
        let scenario = preset("paper-fig6").expect("preset");
        let err = profile_flight_steps(scenario, |_| 1).expect_err("commands were not computed");
        assert_eq!(err, PilError::Diverged { record: 0 });
        let open_loop = preset("free-fall").expect("preset");
        assert_eq!(profile_flight_steps(open_loop, |_| 1), Err(PilError::NotTheFlightCode));
    }

    #[test]
    fn file_names_choose_the_format() {
        assert_eq!(format_of("a/b.JSON"), Format::Json);
        assert_eq!(format_of("fig6.toml"), Format::Toml);
        assert_eq!(format_of("noext"), Format::Toml);
    }
}
