//! The scenario: one serde type, read from TOML or JSON, that describes a
//! whole run (vehicle, initial state, faults, sensors, controller). It feeds
//! the CLI, the browser, share links and the tests alike, and `validate`
//! refuses anything out of range with a message that names the field.

use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;

use serde::{Deserialize, Serialize};

use crate::aero::AeroSettings;
use crate::fault::Fault;
use crate::flight_settings::CascadeSettings;
use crate::model_error::ModelError;
pub use crate::refusal::{FieldName, Format, ScenarioError, one_line};
use crate::schema::{Choice, Expr, Field, Limit, Rule, number_text};
use crate::sensors::SensorOptions;
use crate::vehicle::VehicleParams;
use crate::wind::WindSettings;
use crate::world::WorldConfig;

/// Longest run a scenario may ask for `[s]`: ten minutes, more than an S500
/// battery lasts, and 60,001 telemetry rows at the default 100 Hz.
pub const MAX_DURATION_S: f64 = 600.0;

/// Most shapes of one kind a world may draw.
pub const MAX_DRAWN_SHAPES: u32 = 500;

/// Largest seed accepted: 2^53 - 1, so that a seed survives a trip through
/// JSON and JavaScript numbers (share links) exactly.
pub const MAX_SEED: u64 = (1 << 53) - 1;

/// Most plant steps a run may take (`duration_s / plant_step_s`): 600 s at
/// 10 kHz. A plant step of the cascade's closed loop costs about 1.2 µs
/// natively (`cargo run --release --example cost -p quadftc-sim`), so this
/// bounds a run to about 7 s of work, whatever the step asked for.
pub const MAX_PLANT_STEPS: f64 = 6_000_000.0;

/// Most control periods a run may take (`duration_s / control_period_s`):
/// 600 s at 1 kHz. Each one is a telemetry record; the default 100 Hz
/// reaches 60,000 in the longest run.
pub const MAX_CONTROL_STEPS: f64 = 600_000.0;

/// The run's top-level declarations.
pub const RUN_FIELDS: &[Field] = &[
    Field::text("description", "Description").doc("what the scenario shows, one line"),
    Field::number("duration_s", "Duration", "s")
        .above(0.0)
        .at_most(MAX_DURATION_S)
        .step(1.0)
        .required()
        .doc("simulated time, rounded to whole control periods; ten minutes is more than an S500 battery lasts"),
    Field::integer("seed", "Noise seed")
        .at_least(0.0)
        .at_most(MAX_SEED as f64)
        .doc("seed of every random stream; at most 2^53 - 1, so that it survives JavaScript numbers exactly"),
    Field::number("plant_step_s", "Plant step", "s")
        .at_least(1e-5)
        .at_most(0.01)
        .step(0.0005)
        .doc("fixed step of the plant integrator (1 kHz by default)"),
    Field::number("control_period_s", "Control period", "s")
        .min(Limit::Closed(Expr::Field("plant_step_s")))
        .at_most(0.1)
        .step(0.001)
        .doc("fixed control period Ts, a whole number of plant steps (the paper's 0.01 s)"),
];

/// Rules on the run's steps.
pub const RUN_RULES: &[Rule] = &[
    Rule {
        path: "control_period_s",
        doc: "a whole number of plant steps, so that control instants fall on plant steps",
        check: |s| {
            let ratio = s.control_period_s / s.plant_step_s;
            if libm::fabs(ratio - libm::round(ratio)) <= 1e-6 * ratio {
                return Ok(());
            }
            Err((
                "control_period_s".into(),
                format!(
                    "must be a whole number of plant steps ({} s), got {}",
                    number_text(s.plant_step_s),
                    number_text(s.control_period_s)
                ),
            ))
        },
    },
    Rule {
        path: "duration_s",
        doc: "at least one control period; at most 6,000,000 plant steps and 600,000 control periods \
              (MAX_PLANT_STEPS, MAX_CONTROL_STEPS: the work and telemetry a run may ask for), reported \
              against plant_step_s and control_period_s",
        check: |s| {
            let n = number_text;
            let (field, problem) = if s.duration_s < s.control_period_s {
                (
                    "duration_s",
                    format!(
                        "must be at least one control period ({} s), got {}",
                        n(s.control_period_s),
                        n(s.duration_s)
                    ),
                )
            } else if s.duration_s / s.plant_step_s > MAX_PLANT_STEPS {
                let problem = format!(
                    "must be at least {} s for a {} s run (duration_s over at most {} plant steps, MAX_PLANT_STEPS), got {}",
                    n(s.duration_s / MAX_PLANT_STEPS),
                    n(s.duration_s),
                    n(MAX_PLANT_STEPS),
                    n(s.plant_step_s)
                );
                ("plant_step_s", problem)
            } else if s.duration_s / s.control_period_s > MAX_CONTROL_STEPS {
                let problem = format!(
                    "must be at least {} s for a {} s run (duration_s over at most {} control periods, \
                     MAX_CONTROL_STEPS), got {}",
                    n(s.duration_s / MAX_CONTROL_STEPS),
                    n(s.duration_s),
                    n(MAX_CONTROL_STEPS),
                    n(s.control_period_s)
                );
                ("control_period_s", problem)
            } else {
                return Ok(());
            };
            Err((field.into(), problem))
        },
    },
    Rule {
        path: "control_period_s",
        doc: "at most 0.05 s with the cascade (MAX_CASCADE_CONTROL_PERIOD_S): its loops are tuned for 0.01 s \
              and the presets crash at 0.08 s",
        check: crate::flight_settings::cascade_control_period,
    },
];

/// How far from the origin a position may be `[m]`.
const FAR_M: f64 = 1e5;

/// The `[initial]` declarations.
pub const INITIAL_FIELDS: &[Field] = &[
    Field::number("initial.position_m[]", "Initial position", "m")
        .parts("x y z")
        .at_least(-FAR_M)
        .at_most(FAR_M)
        .step(0.5)
        .doc("x east, y north, z up in the world frame; default 10 m above the origin"),
    Field::number("initial.position_m[2]", "Initial altitude", "m")
        .at_least(0.0)
        .at_most(FAR_M)
        .step(0.5)
        .doc("z, the altitude of eq. (1); 0 starts on the ground"),
    Field::number("initial.velocity_mps[]", "Initial velocity", "m/s")
        .parts("x y z")
        .at_least(-100.0)
        .at_most(100.0)
        .doc("in the world frame"),
    Field::number("initial.euler_rad[]", "Initial attitude", "rad")
        .parts("roll pitch yaw")
        .at_least(-TWO_PI)
        .at_most(TWO_PI)
        .step(0.01)
        .doc("ZYX Euler angles roll, pitch, yaw"),
    Field::number("initial.euler_rad[1]", "Initial pitch", "rad")
        .at_least(-core::f64::consts::FRAC_PI_2)
        .at_most(core::f64::consts::FRAC_PI_2)
        .step(0.01)
        .doc("pitch, within ±π/2 where ZYX angles are unique"),
    Field::number("initial.body_rates_radps[]", "Initial body rates", "rad/s")
        .parts("p q r")
        .at_least(-50.0)
        .at_most(50.0)
        .step(0.01)
        .doc("p, q, r"),
    Field::number("initial.rotor_speeds_rpm[]", "Initial rotor speeds", "rpm")
        .min(Limit::Closed(Expr::Field("vehicle.rotor_speed_min_rpm")))
        .max(Limit::Closed(Expr::Field("vehicle.rotor_speed_max_rpm")))
        .step(10.0)
        .derived("hover speed in the air, 0 on the ground")
        .doc("rotor speeds at t = 0"),
];

const TWO_PI: f64 = 2.0 * core::f64::consts::PI;

/// Rules on the initial state.
pub const INITIAL_RULES: &[Rule] = &[Rule {
    path: "initial.velocity_mps[]",
    doc: "a run starting on the ground (z = 0) starts at rest",
    check: |s| {
        let initial = &s.initial;
        if !initial.on_ground() {
            return Ok(());
        }
        let moving = [("velocity_mps", &initial.velocity_mps), ("body_rates_radps", &initial.body_rates_radps)]
            .into_iter()
            .find_map(|(name, values)| values.iter().position(|x| *x != 0.0).map(|i| (name, i, values[i])));
        match moving {
            Some((name, i, value)) => Err((
                format!("initial.{name}[{i}]"),
                format!(
                    "must be 0 for a run starting on the ground (initial.position_m[2] = 0 starts at rest), got {}",
                    number_text(value)
                ),
            )),
            None => Ok(()),
        }
    },
}];

/// Most entries an open-loop schedule may hold: each control step looks
/// through them, and 256 steps is one every 2.3 s of the longest run.
pub const MAX_SCHEDULE_STEPS: f64 = 256.0;

/// The `[controller]` declarations common to both kinds, and the open loop's.
pub const CONTROLLER_FIELDS: &[Field] = &[
    Field::choice(
        "controller.kind",
        "Controller",
        &[
            Choice { value: "cascade", label: "Fault-tolerant cascade (section 4)" },
            Choice { value: "open_loop", label: "Open loop (fixed rotor speeds)" },
        ],
    )
    .doc("what drives the rotors; the cascade by default"),
    Field::number("controller.rotor_speeds_rpm[]", "Commanded rotor speeds", "rpm")
        .min(Limit::Closed(Expr::Field("vehicle.rotor_speed_min_rpm")))
        .max(Limit::Closed(Expr::Field("vehicle.rotor_speed_max_rpm")))
        .step(10.0)
        .derived("hover speed")
        .doc("open loop: rotor speeds commanded from t = 0"),
    Field::list("controller.schedule", "Schedule")
        .parts("Step")
        .at_least(0.0)
        .at_most(MAX_SCHEDULE_STEPS)
        .doc("open loop: later commands, in time order"),
    Field::number("controller.schedule[].at_s", "From", "s")
        .min(Limit::Closed(Expr::Previous(0.0)))
        .max(Limit::Closed(Expr::Field("duration_s")))
        .step(0.5)
        .required()
        .doc("open loop: from this time on the entry's speeds hold"),
    Field::number("controller.schedule[].rotor_speeds_rpm[]", "Rotor speeds", "rpm")
        .min(Limit::Closed(Expr::Field("vehicle.rotor_speed_min_rpm")))
        .max(Limit::Closed(Expr::Field("vehicle.rotor_speed_max_rpm")))
        .step(10.0)
        .required()
        .doc("open loop: the commanded rotor speeds"),
];

/// A complete run description.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// What the scenario shows, one line.
    #[serde(default)]
    pub description: String,
    /// Simulated time `[s]`, from one control period to [`MAX_DURATION_S`];
    /// rounded to a whole number of control periods.
    pub duration_s: f64,
    /// Seed of every random stream (sensor noise and biases).
    #[serde(default, deserialize_with = "crate::whole_number::deserialize")]
    pub seed: u64,
    /// Fixed step of the plant integrator `[s]` (1 kHz by default).
    #[serde(default = "default_plant_step_s")]
    pub plant_step_s: f64,
    /// Fixed control period Ts `[s]`, a whole number of plant steps
    /// (the paper's 0.01 s by default).
    #[serde(default = "default_control_period_s")]
    pub control_period_s: f64,
    /// The vehicle; fields left out take their Table 1 (`s500`) value.
    #[serde(default)]
    pub vehicle: VehicleParams,
    /// The state at t = 0.
    #[serde(default)]
    pub initial: InitialState,
    /// Rotor faults, in any order.
    #[serde(default)]
    pub faults: Vec<Fault>,
    /// Sensor options.
    #[serde(default)]
    pub sensors: SensorOptions,
    /// What drives the rotors.
    #[serde(default)]
    pub controller: ControllerConfig,
    /// The ground below, its camera and companion computer (section 2);
    /// absent, the ground is bare and no camera flies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<WorldConfig>,
    /// Aerodynamics beyond eqs. (1)-(2) (`aero.rs`); absent, all off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aero: Option<AeroSettings>,
    /// Steady wind, turbulence and gusts (`wind.rs`); absent, still air.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wind: Option<WindSettings>,
    /// What the flight code believes about the vehicle (`model_error.rs`);
    /// absent, it knows the plant exactly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_error: Option<ModelError>,
}

fn default_plant_step_s() -> f64 {
    0.001
}

fn default_control_period_s() -> f64 {
    0.01
}

/// The state at t = 0. An altitude of 0 starts the vehicle resting on the
/// ground; anything above starts it in the air.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialState {
    /// Position `[x, y, z]` in the world frame (x east, y north, z up, the
    /// altitude of eq. 1) `[m]`. Default: 10 m above the origin.
    #[serde(deserialize_with = "crate::fixed_array::deserialize")]
    pub position_m: [f64; 3],
    /// Velocity in the world frame `[m/s]`.
    #[serde(deserialize_with = "crate::fixed_array::deserialize")]
    pub velocity_mps: [f64; 3],
    /// ZYX Euler angles `[roll, pitch, yaw]` `[rad]`.
    #[serde(deserialize_with = "crate::fixed_array::deserialize")]
    pub euler_rad: [f64; 3],
    /// Body rates `[p, q, r]` `[rad/s]`.
    #[serde(deserialize_with = "crate::fixed_array::deserialize")]
    pub body_rates_radps: [f64; 3],
    /// Rotor speeds `[rpm]`; default: hover speed in the air, 0 on the ground.
    #[serde(deserialize_with = "crate::fixed_array::option", skip_serializing_if = "Option::is_none")]
    pub rotor_speeds_rpm: Option<[f64; 4]>,
}

impl Default for InitialState {
    fn default() -> Self {
        InitialState {
            position_m: [0.0, 0.0, 10.0],
            velocity_mps: [0.0; 3],
            euler_rad: [0.0; 3],
            body_rates_radps: [0.0; 3],
            rotor_speeds_rpm: None,
        }
    }
}

impl InitialState {
    /// True when the run starts resting on the ground.
    pub fn on_ground(&self) -> bool {
        self.position_m[2] == 0.0
    }
}

/// What drives the rotors.
///
/// Read through `ControllerFields` rather than serde's internally tagged
/// enum, which buffers the table and loses the path of a wrong value
/// (`controller.fdi`, not just `controller`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", try_from = "ControllerFields")]
pub enum ControllerConfig {
    /// Rotor speeds commanded directly, held between the steps of an
    /// optional time table.
    OpenLoop {
        /// Commanded rotor speeds from t = 0 `[rpm]`; default: hover speed.
        #[serde(skip_serializing_if = "Option::is_none")]
        rotor_speeds_rpm: Option<[f64; 4]>,
        /// Later commands, in time order: from each `at_s` on, its speeds hold.
        #[serde(skip_serializing_if = "Vec::is_empty")]
        schedule: Vec<RotorSpeedStep>,
    },
    /// The flight code: EKF, three-loop fault-tolerant cascade, fault
    /// detection and the fault-aware mixer (section 4). The default.
    Cascade(CascadeSettings),
}

/// The controller kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum ControllerKind {
    OpenLoop,
    Cascade,
}

/// Declares the cascade's fields once, for `ControllerFields`: each
/// becomes an optional slot there (`#[serde(default)]`, in this order, so
/// serde's "expected one of" list is unchanged), an entry in the open-loop
/// refusal list, and a line of the `CascadeSettings` built from it.
/// `default` takes an absent field from `CascadeSettings::default()`;
/// `optional` keeps it an `Option` (an absent section stays off). A field
/// of `CascadeSettings` missing here, or one here it lacks, does not build.
macro_rules! cascade_fields {
    ($($name:ident: $ty:ty => $how:ident),* $(,)?) => {
        /// Every field of both controller kinds, as read, each in its own slot.
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct ControllerFields {
            kind: ControllerKind,
            #[serde(default, deserialize_with = "crate::fixed_array::option")]
            rotor_speeds_rpm: Option<[f64; 4]>,
            #[serde(default)]
            schedule: Option<Vec<RotorSpeedStep>>,
            $(
                #[serde(default)]
                $name: Option<$ty>,
            )*
        }

        impl ControllerFields {
            /// The cascade's fields, each named with whether it was given.
            fn cascade_given(&self) -> [(&'static str, bool); [$(stringify!($name)),*].len()] {
                [$((stringify!($name), self.$name.is_some())),*]
            }

            /// The cascade, each absent field as its `how` says.
            fn into_cascade(self) -> CascadeSettings {
                let d = CascadeSettings::default();
                CascadeSettings { $($name: cascade_fields!(@take self, d, $name, $how)),* }
            }
        }
    };
    (@take $f:ident, $d:ident, $name:ident, default) => {
        $f.$name.unwrap_or($d.$name)
    };
    (@take $f:ident, $d:ident, $name:ident, optional) => {
        $f.$name
    };
}

cascade_fields! {
    rate_loop: crate::flight_settings::RateLoopChoice => default,
    fdi: bool => default,
    fdi_delay_s: f64 => default,
    fdi_threshold_degps: f64 => default,
    trajectory: crate::flight_settings::TrajectoryConfig => default,
    emergency: crate::flight_settings::EmergencySettings => optional,
    relaxed_hover: bool => default,
}

impl TryFrom<ControllerFields> for ControllerConfig {
    type Error = String;

    fn try_from(f: ControllerFields) -> Result<Self, String> {
        use crate::flight_settings::refuse_foreign;
        Ok(match f.kind {
            ControllerKind::OpenLoop => {
                refuse_foreign("open_loop", &f.cascade_given())?;
                ControllerConfig::OpenLoop {
                    rotor_speeds_rpm: f.rotor_speeds_rpm,
                    schedule: f.schedule.unwrap_or_default(),
                }
            }
            ControllerKind::Cascade => {
                refuse_foreign(
                    "cascade",
                    &[("rotor_speeds_rpm", f.rotor_speeds_rpm.is_some()), ("schedule", f.schedule.is_some())],
                )?;
                ControllerConfig::Cascade(f.into_cascade())
            }
        })
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig::Cascade(CascadeSettings::default())
    }
}

/// One step of an open-loop time table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorSpeedStep {
    /// Time from which these speeds are commanded `[s]`.
    pub at_s: f64,
    /// Commanded rotor speeds `[rpm]`.
    #[serde(deserialize_with = "crate::fixed_array::deserialize")]
    pub rotor_speeds_rpm: [f64; 4],
}

impl Scenario {
    /// Reads and validates a TOML scenario.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let scenario = parse_toml(text)?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Reads and validates a JSON scenario.
    pub fn from_json_str(text: &str) -> Result<Scenario, ScenarioError> {
        let scenario = parse_json(text)?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// The scenario as TOML, every field written out so that it can be
    /// edited and read back unchanged.
    pub fn to_toml_string(&self) -> String {
        // Serialising plain data with finite floats cannot fail; the
        // fallback keeps the no-panic rule without hiding a real error.
        toml::to_string(self).unwrap_or_else(|e| format!("# could not write TOML: {e}\n"))
    }

    /// The scenario as compact JSON.
    pub fn to_json_string(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }

    /// Number of control periods in the run.
    pub fn control_steps(&self) -> u64 {
        libm::round(self.duration_s / self.control_period_s) as u64
    }

    /// Number of plant steps in one control period.
    pub fn plant_steps_per_control_period(&self) -> u64 {
        libm::round(self.control_period_s / self.plant_step_s) as u64
    }

    /// Checks every value against its declared range and every rule of the
    /// declared schema ([`crate::schema`]); the first failure names its field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        crate::schema::validate(self)
    }
}

/// Line and column (both 1-based) of a byte offset.
fn line_and_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

fn toml_error(text: &str, error: &toml::de::Error, path: Option<String>) -> ScenarioError {
    let at = error.span().map(|span| line_and_column(text, span.start));
    ScenarioError::syntax(Format::Toml, at, path.as_deref().unwrap_or(""), error.message())
}

#[cfg(feature = "std")]
fn parse_toml(text: &str) -> Result<Scenario, ScenarioError> {
    let deserializer = toml::Deserializer::parse(text).map_err(|e| toml_error(text, &e, None))?;
    serde_path_to_error::deserialize(deserializer).map_err(|e| {
        let path = e.path().to_string();
        toml_error(text, e.inner(), Some(path))
    })
}

#[cfg(not(feature = "std"))]
fn parse_toml(text: &str) -> Result<Scenario, ScenarioError> {
    toml::from_str(text).map_err(|e| toml_error(text, &e, None))
}

fn json_error(error: &serde_json::Error, path: Option<String>) -> ScenarioError {
    // serde_json ends its message with where; the refusal says it once, in front.
    let message = error.to_string();
    let at = (error.line() > 0).then(|| (error.line(), error.column()));
    let suffix = format!(" at line {} column {}", error.line(), error.column());
    let problem = message.strip_suffix(suffix.as_str()).unwrap_or(&message);
    ScenarioError::syntax(Format::Json, at, path.as_deref().unwrap_or(""), problem)
}

#[cfg(feature = "std")]
fn parse_json(text: &str) -> Result<Scenario, ScenarioError> {
    let mut deserializer = serde_json::Deserializer::from_str(text);
    let scenario: Scenario = serde_path_to_error::deserialize(&mut deserializer).map_err(|e| {
        let path = e.path().to_string();
        json_error(e.inner(), Some(path))
    })?;
    deserializer.end().map_err(|e| json_error(&e, None))?;
    Ok(scenario)
}

#[cfg(not(feature = "std"))]
fn parse_json(text: &str) -> Result<Scenario, ScenarioError> {
    serde_json::from_str(text).map_err(|e| json_error(&e, None))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight_settings::TrajectoryConfig;
    use alloc::vec;

    fn base() -> Scenario {
        Scenario::from_toml_str("duration_s = 2.0\n").expect("minimal scenario")
    }

    /// Every field a controller kind writes (its `Serialize`, the one
    /// declaration of what it holds) is refused, by name, in a controller
    /// of the other kind: `ControllerFields` reads both kinds' fields in one
    /// table, so each must be in the other kind's refusal list.
    #[test]
    fn each_controller_kind_refuses_every_field_of_the_other_by_name() {
        let cascade = ControllerConfig::Cascade(CascadeSettings {
            emergency: Some(crate::flight_settings::EmergencySettings::default()),
            ..CascadeSettings::default()
        });
        let open_loop = ControllerConfig::OpenLoop {
            rotor_speeds_rpm: Some([3000.0; 4]),
            schedule: vec![RotorSpeedStep { at_s: 1.0, rotor_speeds_rpm: [3000.0; 4] }],
        };
        for (written, other_kind) in [(&cascade, "open_loop"), (&open_loop, "cascade")] {
            let serde_json::Value::Object(fields) = serde_json::to_value(written).expect("serialises") else {
                panic!("a controller is a table")
            };
            assert!(fields.len() > 2, "{fields:?}");
            for (name, value) in fields.iter().filter(|(name, _)| *name != "kind") {
                let text =
                    serde_json::json!({ "duration_s": 2.0, "controller": { "kind": other_kind, name.clone(): value } });
                let error = Scenario::from_json_str(&text.to_string()).expect_err(name).to_string();
                assert!(error.contains(&alloc::format!("`{name}`")), "`{name}` in {other_kind}: {error}");
            }
        }
    }

    /// An edit that makes the base scenario invalid.
    type Edit = fn(&mut Scenario);

    /// The field each invalid edit must be refused for.
    fn refused_field(edit: Edit) -> FieldName {
        let mut scenario = base();
        edit(&mut scenario);
        match scenario.validate() {
            Err(ScenarioError::Invalid { field, .. }) => field,
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn each_invalid_value_is_refused_by_its_field() {
        let cases: [(Edit, &str); 13] = [
            (|s| s.duration_s = 0.005, "duration_s"),
            // Positive in f64 and 0 in the flight code's f32.
            (|s| s.vehicle.gravity_mps2 = 5e-324, "vehicle.gravity_mps2"),
            (|s| s.duration_s = f64::INFINITY, "duration_s"),
            (|s| s.seed = MAX_SEED + 1, "seed"),
            (|s| s.control_period_s = 0.0105, "control_period_s"),
            (|s| s.plant_step_s = 0.02, "plant_step_s"),
            (|s| s.vehicle.inertia_kgm2[1] = -0.1, "vehicle.inertia_kgm2[1]"),
            (|s| s.vehicle.rotor_speed_min_rpm = 5000.0, "vehicle.rotor_speed_min_rpm"),
            (|s| s.vehicle.motor_time_constant_s = 0.0001, "vehicle.motor_time_constant_s"),
            (|s| s.initial.position_m[2] = -1.0, "initial.position_m[2]"),
            (
                |s| {
                    s.initial.position_m = [0.0; 3];
                    s.initial.velocity_mps = [0.0, 0.0, -1.0];
                },
                "initial.velocity_mps[2]",
            ),
            (|s| s.faults = vec![Fault { rotor: 1, loss: 0.2, at_s: 3.0, ramp_s: 0.0 }], "faults[0].at_s"),
            (
                |s| {
                    s.controller = ControllerConfig::OpenLoop {
                        rotor_speeds_rpm: None,
                        schedule: vec![
                            RotorSpeedStep { at_s: 1.0, rotor_speeds_rpm: [3000.0; 4] },
                            RotorSpeedStep { at_s: 0.5, rotor_speeds_rpm: [3000.0; 4] },
                        ],
                    }
                },
                "controller.schedule[1].at_s",
            ),
        ];
        for (edit, field) in cases {
            assert_eq!(refused_field(edit), field);
        }
    }

    /// The cascade section of the base scenario, to edit.
    fn cascade(s: &mut Scenario) -> &mut CascadeSettings {
        match &mut s.controller {
            ControllerConfig::Cascade(settings) => settings,
            ControllerConfig::OpenLoop { .. } => unreachable!("the default controller is the cascade"),
        }
    }

    /// The base scenario's world, added, to edit.
    fn world(s: &mut Scenario) -> &mut crate::world::WorldConfig {
        s.world.get_or_insert_with(crate::world::WorldConfig::default)
    }

    /// The base scenario's emergency settings, added, to edit.
    fn emergency(s: &mut Scenario) -> &mut crate::flight_settings::EmergencySettings {
        cascade(s).emergency.get_or_insert_with(Default::default)
    }

    #[test]
    fn each_invalid_world_or_emergency_value_is_refused_by_its_field() {
        use crate::world::{Ground, Shape};
        fn disc(radius_m: Option<f64>) -> Shape {
            Shape { ground: Ground::Person, center_m: [0.0; 2], size_m: [0.0; 2], yaw_rad: 0.0, radius_m }
        }
        let cases: [(Edit, &str); 13] = [
            (|s| world(s).extent_m = 0.5, "world.extent_m"),
            (|s| world(s).people = 501, "world.people"),
            (|s| world(s).shapes = vec![disc(Some(-1.0))], "world.shapes[0].radius_m"),
            (|s| world(s).shapes = vec![disc(None)], "world.shapes[0].size_m[0]"),
            (|s| world(s).camera.resolution_px = 4, "world.camera.resolution_px"),
            (|s| world(s).camera.rate_hz = 200.0, "world.camera.rate_hz"),
            (|s| world(s).companion.vehicle_radius_m = 0.0, "world.companion.vehicle_radius_m"),
            (|s| emergency(s).max_survivable_loss = 0.95, "controller.emergency.max_survivable_loss"),
            (|s| emergency(s).touchdown_speed_mps = 2.0, "controller.emergency.touchdown_speed_mps"),
            (|s| emergency(s).tilt_deg = 60.0, "controller.emergency.tilt_deg"),
            (|s| emergency(s).search_leg_m = 0.0, "controller.emergency.search_leg_m"),
            (|s| emergency(s).search_time_s = -1.0, "controller.emergency.search_time_s"),
            (|s| emergency(s).search_radius_m = 5.0, "controller.emergency.search_radius_m"),
        ];
        for (edit, field) in cases {
            assert_eq!(refused_field(edit), field);
        }
    }

    fn aero(s: &mut Scenario) -> &mut AeroSettings {
        s.aero.get_or_insert_with(AeroSettings::all_on)
    }

    fn wind(s: &mut Scenario) -> &mut WindSettings {
        s.wind.get_or_insert_with(WindSettings::default)
    }

    fn model_error(s: &mut Scenario) -> &mut ModelError {
        s.model_error.get_or_insert_with(ModelError::default)
    }

    #[test]
    fn each_invalid_air_or_model_error_value_is_refused_by_its_field() {
        use crate::model_error::Belief;
        use crate::wind::Gust;
        let cases: [(Edit, &str); 14] = [
            (|s| aero(s).parasitic_drag_kgpm[2] = -0.1, "aero.parasitic_drag_kgpm[2]"),
            (|s| aero(s).rotor_drag_kgprad = 0.1, "aero.rotor_drag_kgprad"),
            (|s| aero(s).induced_inflow_kgprad = f64::NAN, "aero.induced_inflow_kgprad"),
            (|s| aero(s).flapping_kgmprad = 1.0, "aero.flapping_kgmprad"),
            (|s| aero(s).rotor_radius_m = 0.0, "aero.rotor_radius_m"),
            (|s| wind(s).speed_mps = 40.0, "wind.speed_mps"),
            (|s| wind(s).reference_height_m = 0.0, "wind.reference_height_m"),
            (|s| wind(s).turbulence_scale_m = Some([100.0, 0.5, 10.0]), "wind.turbulence_scale_m[1]"),
            (
                |s| wind(s).gusts = vec![Gust { at_s: 1.0, duration_s: 0.0, peak_mps: [1.0; 3] }],
                "wind.gusts[0].duration_s",
            ),
            (|s| model_error(s).mass_kg = Belief::Factor(3.0), "model_error.mass_kg.factor"),
            (|s| model_error(s).thrust_coefficient = Belief::Value(1e-9), "model_error.thrust_coefficient.value"),
            (|s| model_error(s).inertia_kgm2 = Belief::Factor([1.0, 0.1, 1.0]), "model_error.inertia_kgm2.factor[1]"),
            (
                |s| model_error(s).motor_time_constant_s = Belief::Value(-0.03),
                "model_error.motor_time_constant_s.value",
            ),
            (|s| model_error(s).rotor_spread = 0.5, "model_error.rotor_spread"),
        ];
        for (edit, field) in cases {
            assert_eq!(refused_field(edit), field);
        }
        let mut every_term = base();
        every_term.aero = Some(AeroSettings::all_on());
        every_term.wind = Some(WindSettings { speed_mps: 5.0, ..WindSettings::default() });
        every_term.model_error = Some(ModelError { rotor_spread: 0.03, ..ModelError::default() });
        assert_eq!(every_term.validate(), Ok(()));
    }

    #[test]
    fn each_invalid_cascade_value_is_refused_by_its_field() {
        let cases: [(Edit, &str); 7] = [
            (|s| cascade(s).fdi_delay_s = 0.005, "controller.fdi_delay_s"),
            (|s| cascade(s).fdi_threshold_degps = 0.0, "controller.fdi_threshold_degps"),
            (
                |s| {
                    cascade(s).trajectory =
                        TrajectoryConfig::Waypoints { points: Vec::new(), cruise_speed_mps: 1.0, hold_s: 0.0 }
                },
                "controller.trajectory.points",
            ),
            (
                |s| {
                    cascade(s).trajectory = TrajectoryConfig::HeadingRate {
                        target_m: [0.0, f64::NAN, 1.0],
                        move_start_s: 0.0,
                        move_duration_s: 5.0,
                        yaw_rate_radps: 0.1,
                    }
                },
                "controller.trajectory.target_m[1]",
            ),
            (
                |s| {
                    cascade(s).trajectory = TrajectoryConfig::HeadingRate {
                        target_m: [0.0, 0.0, 1.0],
                        move_start_s: 0.0,
                        move_duration_s: 0.1,
                        yaw_rate_radps: 0.1,
                    }
                },
                "controller.trajectory.move_duration_s",
            ),
            (
                |s| {
                    cascade(s).trajectory = TrajectoryConfig::Helix {
                        center_m: [0.0, 0.0],
                        angular_rate_radps: 0.3,
                        climb_rate_mps: 0.0,
                        ramp_s: 2.0,
                    }
                },
                "controller.trajectory.center_m",
            ),
            (
                |s| {
                    cascade(s).trajectory = TrajectoryConfig::Helix {
                        center_m: [3.0, 0.0],
                        angular_rate_radps: 5.0,
                        climb_rate_mps: 0.0,
                        ramp_s: 2.0,
                    }
                },
                "controller.trajectory.angular_rate_radps",
            ),
        ];
        for (edit, field) in cases {
            assert_eq!(refused_field(edit), field);
        }
    }

    #[test]
    fn a_controller_section_without_kind_is_refused_with_a_clear_message() {
        let message = Scenario::from_toml_str("duration_s = 1.0\n[controller]\nrate_loop = \"pid\"\n")
            .expect_err("kind is required inside [controller]")
            .to_string();
        assert!(message.contains("kind"), "{message}");
    }

    #[test]
    fn defaults_are_an_airborne_hover_at_ten_metres() {
        let scenario = base();
        assert_eq!(scenario.initial.position_m, [0.0, 0.0, 10.0]);
        assert!(!scenario.initial.on_ground());
        assert_eq!(scenario.vehicle, VehicleParams::s500());
        assert_eq!(scenario.control_steps(), 200);
        assert_eq!(scenario.plant_steps_per_control_period(), 10);
    }
}
