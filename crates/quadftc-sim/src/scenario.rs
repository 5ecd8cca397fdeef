//! The scenario: one serde type, read from TOML or JSON, that describes a
//! whole run (vehicle, initial state, faults, sensors, controller). It feeds
//! the CLI, the browser, share links and the tests alike, and `validate`
//! refuses anything out of range with a message that names the field.

use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use core::fmt;

use serde::{Deserialize, Serialize};

use crate::aero::AeroSettings;
use crate::fault::Fault;
use crate::flight_settings::{CascadeSettings, TrajectoryConfig};
use crate::model_error::ModelError;
use crate::sensors::SensorOptions;
use crate::vehicle::VehicleParams;
use crate::wind::WindSettings;
use crate::world::WorldConfig;

/// Longest run a scenario may ask for `[s]`: ten minutes, more than an S500
/// battery lasts, and 60,001 telemetry rows at the default 100 Hz.
pub const MAX_DURATION_S: f64 = 600.0;

/// Most discrete gusts a wind may hold.
pub const MAX_GUSTS: usize = 64;

/// Most shapes of one kind a world may draw.
pub const MAX_DRAWN_SHAPES: u32 = 500;

/// Largest seed accepted: 2^53 - 1, so that a seed survives a trip through
/// JSON and JavaScript numbers (share links) exactly.
pub const MAX_SEED: u64 = (1 << 53) - 1;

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
    #[serde(default)]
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
    pub position_m: [f64; 3],
    /// Velocity in the world frame `[m/s]`.
    pub velocity_mps: [f64; 3],
    /// ZYX Euler angles `[roll, pitch, yaw]` `[rad]`.
    pub euler_rad: [f64; 3],
    /// Body rates `[p, q, r]` `[rad/s]`.
    pub body_rates_radps: [f64; 3],
    /// Rotor speeds `[rpm]`; default: hover speed in the air, 0 on the ground.
    #[serde(skip_serializing_if = "Option::is_none")]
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControllerConfig {
    /// Rotor speeds commanded directly, held between the steps of an
    /// optional time table.
    OpenLoop {
        /// Commanded rotor speeds from t = 0 `[rpm]`; default: hover speed.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rotor_speeds_rpm: Option<[f64; 4]>,
        /// Later commands, in time order: from each `at_s` on, its speeds hold.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        schedule: Vec<RotorSpeedStep>,
    },
    /// The flight code: EKF, three-loop fault-tolerant cascade, fault
    /// detection and the fault-aware mixer (section 4). The default.
    Cascade(CascadeSettings),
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
    pub rotor_speeds_rpm: [f64; 4],
}

/// The format a scenario is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// TOML, the format of the presets and of hand-written files.
    Toml,
    /// JSON, the format of share links and the browser.
    Json,
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Format::Toml => "TOML",
            Format::Json => "JSON",
        })
    }
}

/// Why a scenario was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioError {
    /// The text is not valid TOML/JSON, or does not have the scenario's shape
    /// (unknown field, wrong type, missing `duration_s`).
    Syntax {
        /// The format being read.
        format: Format,
        /// Where and what, in one line.
        message: String,
    },
    /// A value is out of its allowed range.
    Invalid {
        /// Dotted path of the field, e.g. `vehicle.mass_kg` or `faults[1].loss`.
        field: String,
        /// What the field must be, and what it was.
        problem: String,
    },
    /// No preset has this name.
    UnknownPreset {
        /// The name asked for.
        name: String,
    },
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Syntax { format, message } => write!(f, "invalid {format}: {message}"),
            ScenarioError::Invalid { field, problem } => write!(f, "{field}: {problem}"),
            ScenarioError::UnknownPreset { name } => {
                write!(f, "no preset named `{name}` (available: ")?;
                for (i, preset) in crate::presets::PRESETS.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    f.write_str(preset.name)?;
                }
                f.write_str(")")
            }
        }
    }
}

impl core::error::Error for ScenarioError {}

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

    /// Checks every value against its allowed range.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let mut check = Checker::default();
        check.range("duration_s", self.duration_s, Bound::Above(0.0), Bound::AtMost(MAX_DURATION_S), "s");
        if self.seed > MAX_SEED {
            check.fail("seed", format!("must be at most 2^53 - 1 = {MAX_SEED}, got {}", self.seed));
        }
        check.range("plant_step_s", self.plant_step_s, Bound::AtLeast(1e-5), Bound::AtMost(0.01), "s");
        check.range(
            "control_period_s",
            self.control_period_s,
            Bound::AtLeast(self.plant_step_s),
            Bound::AtMost(0.1),
            "s",
        );
        check.result()?;
        let ratio = self.control_period_s / self.plant_step_s;
        if libm::fabs(ratio - libm::round(ratio)) > 1e-6 * ratio {
            check.fail(
                "control_period_s",
                format!(
                    "must be a whole number of plant steps ({} s), got {}",
                    self.plant_step_s, self.control_period_s
                ),
            );
        }
        check.range(
            "duration_s",
            self.duration_s,
            Bound::AtLeast(self.control_period_s),
            Bound::AtMost(MAX_DURATION_S),
            "s (at least one control period)",
        );
        self.validate_vehicle(&mut check);
        check.result()?;
        self.validate_initial(&mut check);
        self.validate_faults(&mut check);
        self.validate_controller(&mut check);
        self.validate_world(&mut check);
        self.validate_air(&mut check);
        check.result()
    }

    fn validate_air(&self, check: &mut Checker) {
        use Bound::{Above, AtLeast, AtMost};
        if let Some(aero) = &self.aero {
            check.each("aero.parasitic_drag_kgpm", &aero.parasitic_drag_kgpm, AtLeast(0.0), AtMost(1.0), "N/(m/s)²");
            let per_rad = "N/((m/s)·(rad/s))";
            check.range("aero.rotor_drag_kgprad", aero.rotor_drag_kgprad, AtLeast(0.0), AtMost(0.01), per_rad);
            check.range("aero.induced_inflow_kgprad", aero.induced_inflow_kgprad, AtLeast(0.0), AtMost(0.01), per_rad);
            let flapping = aero.flapping_kgmprad;
            check.range("aero.flapping_kgmprad", flapping, AtLeast(0.0), AtMost(1e-3), "N·m/((m/s)·(rad/s))");
            check.range("aero.rotor_radius_m", aero.rotor_radius_m, Above(0.0), AtMost(2.0), "m");
            check.range("aero.rotor_height_m", aero.rotor_height_m, AtLeast(0.0), AtMost(2.0), "m");
        }
        if let Some(wind) = &self.wind {
            check.range("wind.speed_mps", wind.speed_mps, AtLeast(0.0), AtMost(30.0), "m/s");
            check.range("wind.from_deg", wind.from_deg, AtLeast(-360.0), AtMost(360.0), "deg");
            check.range("wind.reference_height_m", wind.reference_height_m, Above(0.0), AtMost(300.0), "m");
            check.range("wind.profile_exponent", wind.profile_exponent, AtLeast(0.0), AtMost(1.0), "");
            if let Some(sigma) = &wind.turbulence_sigma_mps {
                check.each("wind.turbulence_sigma_mps", sigma, AtLeast(0.0), AtMost(10.0), "m/s");
            }
            if let Some(scale) = &wind.turbulence_scale_m {
                check.each("wind.turbulence_scale_m", scale, AtLeast(1.0), AtMost(2000.0), "m");
            }
            if wind.gusts.len() > MAX_GUSTS {
                check.fail("wind.gusts", format!("at most {MAX_GUSTS} gusts, got {}", wind.gusts.len()));
            }
            for (i, gust) in wind.gusts.iter().enumerate() {
                check.range(&format!("wind.gusts[{i}].at_s"), gust.at_s, AtLeast(0.0), AtMost(MAX_DURATION_S), "s");
                check.range(&format!("wind.gusts[{i}].duration_s"), gust.duration_s, Above(0.0), AtMost(60.0), "s");
                check.each(&format!("wind.gusts[{i}].peak_mps"), &gust.peak_mps, AtLeast(-30.0), AtMost(30.0), "m/s");
            }
        }
        if let Some(error) = &self.model_error {
            // Whatever the form, the believed value is checked as a ratio to
            // the true one: within a factor of two either way.
            let v = &self.vehicle;
            let believed = error.believed_vehicle(v);
            let ratio = |field: &str, belief: f64, truth: f64, check: &mut Checker| {
                check.range(field, belief / truth, AtLeast(0.5), AtMost(2.0), "times the vehicle's value");
            };
            ratio("model_error.mass_kg", believed.mass_kg, v.mass_kg, check);
            ratio("model_error.thrust_coefficient", believed.thrust_coefficient, v.thrust_coefficient, check);
            ratio("model_error.drag_coefficient", believed.drag_coefficient, v.drag_coefficient, check);
            for axis in 0..3 {
                let field = format!("model_error.inertia_kgm2[{axis}]");
                ratio(&field, believed.inertia_kgm2[axis], v.inertia_kgm2[axis], check);
            }
            let tau = believed.motor_time_constant_s;
            ratio("model_error.motor_time_constant_s", tau, v.motor_time_constant_s, check);
            check.range("model_error.rotor_spread", error.rotor_spread, AtLeast(0.0), AtMost(0.2), "");
        }
    }

    fn validate_world(&self, check: &mut Checker) {
        use Bound::{Above, AtLeast, AtMost};
        let Some(world) = &self.world else { return };
        if world.seed > MAX_SEED {
            check.fail("world.seed", format!("must be at most 2^53 - 1 = {MAX_SEED}, got {}", world.seed));
        }
        check.range("world.extent_m", world.extent_m, AtLeast(1.0), AtMost(1000.0), "m");
        let counts = [
            ("world.buildings", world.buildings),
            ("world.trees", world.trees),
            ("world.people", world.people),
            ("world.ponds", world.ponds),
            ("world.roads", world.roads),
        ];
        for (field, count) in counts {
            if count > MAX_DRAWN_SHAPES {
                check.fail(field, format!("must be at most {MAX_DRAWN_SHAPES}, got {count}"));
            }
        }
        for (i, shape) in world.shapes.iter().enumerate() {
            let field = format!("world.shapes[{i}]");
            check.each(&format!("{field}.center_m"), &shape.center_m, AtLeast(-1e4), AtMost(1e4), "m");
            check.range(&format!("{field}.yaw_rad"), shape.yaw_rad, AtLeast(-100.0), AtMost(100.0), "rad");
            match shape.radius_m {
                Some(radius) => check.range(&format!("{field}.radius_m"), radius, Above(0.0), AtMost(1e3), "m"),
                None => check.each(
                    &format!("{field}.size_m"),
                    &shape.size_m,
                    Above(0.0),
                    AtMost(1e4),
                    "m (a rectangle needs both sides; give radius_m for a disc)",
                ),
            }
        }
        let camera = &world.camera;
        check.range("world.camera.field_of_view_deg", camera.field_of_view_deg, AtLeast(10.0), AtMost(150.0), "deg");
        if !(8..=256).contains(&camera.resolution_px) {
            check.fail("world.camera.resolution_px", format!("must be 8 to 256, got {}", camera.resolution_px));
        }
        let control_rate_hz = 1.0 / self.control_period_s;
        check.range(
            "world.camera.rate_hz",
            camera.rate_hz,
            Above(0.0),
            AtMost(control_rate_hz * (1.0 + 1e-9)),
            "Hz (at most the control rate)",
        );
        check.range("world.camera.misclassification", camera.misclassification, AtLeast(0.0), AtMost(0.5), "");
        let companion = &world.companion;
        check.range("world.companion.vehicle_radius_m", companion.vehicle_radius_m, Above(0.0), AtMost(5.0), "m");
        let uncertainty = companion.position_uncertainty_m;
        check.range("world.companion.position_uncertainty_m", uncertainty, AtLeast(0.0), AtMost(20.0), "m");
        check.range("world.companion.person_margin_m", companion.person_margin_m, AtLeast(0.0), AtMost(50.0), "m");
    }

    fn validate_vehicle(&self, check: &mut Checker) {
        use Bound::{Above, AtLeast, AtMost, Below};
        let v = &self.vehicle;
        check.range("vehicle.mass_kg", v.mass_kg, Above(0.0), AtMost(100.0), "kg");
        check.range("vehicle.thrust_coefficient", v.thrust_coefficient, Above(0.0), AtMost(1e-3), "N/rpm²");
        check.range("vehicle.drag_coefficient", v.drag_coefficient, Above(0.0), AtMost(1e-4), "N·m/rpm²");
        check.range("vehicle.arm_length_m", v.arm_length_m, Above(0.0), AtMost(5.0), "m");
        check.each("vehicle.inertia_kgm2", &v.inertia_kgm2, Above(0.0), AtMost(100.0), "kg·m²");
        check.range("vehicle.rotor_inertia_kgm2", v.rotor_inertia_kgm2, AtLeast(0.0), AtMost(1.0), "kg·m²");
        check.each(
            "vehicle.translational_drag_nspm",
            &v.translational_drag_nspm,
            AtLeast(0.0),
            AtMost(10.0),
            "N/(m/s)",
        );
        let rotational_drag = &v.rotational_drag_nmsprad2;
        check.each("vehicle.rotational_drag_nmsprad2", rotational_drag, AtLeast(0.0), AtMost(10.0), "N·m/(rad/s)²");
        // The explicit RK4 step is stable for h/τ below about 2.8; one plant
        // step per time constant keeps it accurate as well.
        let tau = v.motor_time_constant_s;
        check.range("vehicle.motor_time_constant_s", tau, AtLeast(self.plant_step_s), AtMost(1.0), "s");
        check.range("vehicle.rotor_speed_max_rpm", v.rotor_speed_max_rpm, Above(0.0), AtMost(100_000.0), "rpm");
        let max_rpm = v.rotor_speed_max_rpm;
        check.range("vehicle.rotor_speed_min_rpm", v.rotor_speed_min_rpm, AtLeast(0.0), Below(max_rpm), "rpm");
        check.range("vehicle.gravity_mps2", v.gravity_mps2, Above(0.0), AtMost(100.0), "m/s²");
        let speed = v.safe_touchdown_speed_mps;
        check.range("vehicle.safe_touchdown_speed_mps", speed, Above(0.0), AtMost(100.0), "m/s");
        let tilt = v.safe_touchdown_tilt_deg;
        check.range("vehicle.safe_touchdown_tilt_deg", tilt, Above(0.0), AtMost(90.0), "deg");
    }

    fn validate_initial(&self, check: &mut Checker) {
        use Bound::{AtLeast, AtMost};
        let initial = &self.initial;
        let [x, y, z] = initial.position_m;
        check.range("initial.position_m[0]", x, AtLeast(-1e5), AtMost(1e5), "m");
        check.range("initial.position_m[1]", y, AtLeast(-1e5), AtMost(1e5), "m");
        check.range("initial.position_m[2]", z, AtLeast(0.0), AtMost(1e5), "m (z is the altitude; 0 is on the ground)");
        check.each("initial.velocity_mps", &initial.velocity_mps, AtLeast(-100.0), AtMost(100.0), "m/s");
        let two_pi = 2.0 * core::f64::consts::PI;
        let half_pi = core::f64::consts::FRAC_PI_2;
        let [roll, pitch, yaw] = initial.euler_rad;
        check.range("initial.euler_rad[0]", roll, AtLeast(-two_pi), AtMost(two_pi), "rad");
        check.range("initial.euler_rad[1]", pitch, AtLeast(-half_pi), AtMost(half_pi), "rad");
        check.range("initial.euler_rad[2]", yaw, AtLeast(-two_pi), AtMost(two_pi), "rad");
        check.each("initial.body_rates_radps", &initial.body_rates_radps, AtLeast(-50.0), AtMost(50.0), "rad/s");
        if let Some(speeds) = &initial.rotor_speeds_rpm {
            self.check_rotor_speeds(check, "initial.rotor_speeds_rpm", speeds);
        }
        if initial.on_ground() {
            let moving = initial.velocity_mps.iter().chain(&initial.body_rates_radps).any(|x| *x != 0.0);
            if moving {
                check.fail(
                    "initial",
                    "a run starting on the ground (position_m z = 0) must start at rest: velocity_mps and \
                     body_rates_radps must be zero"
                        .to_string(),
                );
            }
        }
    }

    fn validate_faults(&self, check: &mut Checker) {
        for (i, fault) in self.faults.iter().enumerate() {
            if !(1..=4).contains(&fault.rotor) {
                check.fail(&format!("faults[{i}].rotor"), format!("must be 1, 2, 3 or 4, got {}", fault.rotor));
            }
            check.range(&format!("faults[{i}].loss"), fault.loss, Bound::AtLeast(0.0), Bound::AtMost(1.0), "");
            check.range(
                &format!("faults[{i}].at_s"),
                fault.at_s,
                Bound::AtLeast(0.0),
                Bound::AtMost(self.duration_s),
                "s",
            );
            check.range(
                &format!("faults[{i}].ramp_s"),
                fault.ramp_s,
                Bound::AtLeast(0.0),
                Bound::AtMost(MAX_DURATION_S),
                "s",
            );
        }
    }

    fn validate_controller(&self, check: &mut Checker) {
        match &self.controller {
            ControllerConfig::OpenLoop { rotor_speeds_rpm, schedule } => {
                if let Some(speeds) = rotor_speeds_rpm {
                    self.check_rotor_speeds(check, "controller.rotor_speeds_rpm", speeds);
                }
                let mut previous_at_s = 0.0;
                for (i, step) in schedule.iter().enumerate() {
                    let field = format!("controller.schedule[{i}].at_s");
                    check.range(&field, step.at_s, Bound::AtLeast(previous_at_s), Bound::AtMost(self.duration_s), "s");
                    previous_at_s = step.at_s;
                    self.check_rotor_speeds(
                        check,
                        &format!("controller.schedule[{i}].rotor_speeds_rpm"),
                        &step.rotor_speeds_rpm,
                    );
                }
            }
            ControllerConfig::Cascade(settings) => self.validate_cascade(check, settings),
        }
    }

    fn validate_cascade(&self, check: &mut Checker, settings: &CascadeSettings) {
        check.range(
            "controller.fdi_delay_s",
            settings.fdi_delay_s,
            Bound::AtLeast(self.control_period_s - 1e-9),
            Bound::AtMost(self.duration_s.max(self.control_period_s)),
            "s (the detector needs one control period)",
        );
        check.range(
            "controller.fdi_threshold_degps",
            settings.fdi_threshold_degps,
            Bound::Above(0.0),
            Bound::AtMost(180.0),
            "°/s",
        );
        if let Some(emergency) = &settings.emergency {
            use Bound::{Above, AtLeast, AtMost};
            let e = emergency;
            check.range(
                "controller.emergency.max_survivable_loss",
                e.max_survivable_loss,
                AtLeast(0.0),
                AtMost(0.9),
                "",
            );
            check.range(
                "controller.emergency.horizontal_speed_mps",
                e.horizontal_speed_mps,
                Above(0.0),
                AtMost(10.0),
                "m/s",
            );
            check.range("controller.emergency.tilt_deg", e.tilt_deg, Above(0.0), AtMost(45.0), "deg");
            check.range("controller.emergency.descent_speed_mps", e.descent_speed_mps, Above(0.0), AtMost(5.0), "m/s");
            check.range("controller.emergency.min_limit_fraction", e.min_limit_fraction, Above(0.0), AtMost(1.0), "");
            check.range("controller.emergency.flare_altitude_m", e.flare_altitude_m, AtLeast(0.2), AtMost(20.0), "m");
            check.range(
                "controller.emergency.touchdown_speed_mps",
                e.touchdown_speed_mps,
                Above(0.0),
                AtMost(self.vehicle.safe_touchdown_speed_mps),
                "m/s (at most vehicle.safe_touchdown_speed_mps)",
            );
            check.range("controller.emergency.settle_s", e.settle_s, AtLeast(0.0), AtMost(60.0), "s");
            check.range("controller.emergency.max_reach_m", e.max_reach_m, Above(0.0), AtMost(10_000.0), "m");
            check.range(
                "controller.emergency.safe_crash_steer_s",
                e.safe_crash_steer_s,
                AtLeast(0.0),
                AtMost(60.0),
                "s",
            );
            check.range("controller.emergency.search_leg_m", e.search_leg_m, AtLeast(1.0), AtMost(1_000.0), "m");
            check.range("controller.emergency.search_time_s", e.search_time_s, AtLeast(0.0), AtMost(3_600.0), "s");
            check.range(
                "controller.emergency.search_radius_m",
                e.search_radius_m,
                AtLeast(e.search_leg_m),
                AtMost(10_000.0),
                "m (at least controller.emergency.search_leg_m)",
            );
        }
        let far = 10_000.0;
        match &settings.trajectory {
            TrajectoryConfig::Hover { position_m, yaw_rad } => {
                if let Some(p) = position_m {
                    check.each("controller.trajectory.position_m", p, Bound::AtLeast(-far), Bound::AtMost(far), "m");
                }
                if let Some(yaw) = yaw_rad {
                    check.range(
                        "controller.trajectory.yaw_rad",
                        *yaw,
                        Bound::AtLeast(-100.0),
                        Bound::AtMost(100.0),
                        "rad",
                    );
                }
            }
            TrajectoryConfig::HeadingRate { target_m, move_start_s, move_duration_s, yaw_rate_radps } => {
                check.each("controller.trajectory.target_m", target_m, Bound::AtLeast(-far), Bound::AtMost(far), "m");
                check.range(
                    "controller.trajectory.move_start_s",
                    *move_start_s,
                    Bound::AtLeast(0.0),
                    Bound::AtMost(MAX_DURATION_S),
                    "s",
                );
                check.range(
                    "controller.trajectory.move_duration_s",
                    *move_duration_s,
                    Bound::AtLeast(0.5),
                    Bound::AtMost(MAX_DURATION_S),
                    "s",
                );
                check.range(
                    "controller.trajectory.yaw_rate_radps",
                    *yaw_rate_radps,
                    Bound::AtLeast(-1.0),
                    Bound::AtMost(1.0),
                    "rad/s",
                );
            }
            TrajectoryConfig::Waypoints { points, cruise_speed_mps, hold_s } => {
                let max = quadftc_flight::trajectory::MAX_WAYPOINTS;
                if points.is_empty() || points.len() > max {
                    check.fail(
                        "controller.trajectory.points",
                        format!("must hold 1 to {max} waypoints, got {}", points.len()),
                    );
                }
                for (i, point) in points.iter().enumerate() {
                    let field = format!("controller.trajectory.points[{i}]");
                    check.each(
                        &format!("{field}.position_m"),
                        &point.position_m,
                        Bound::AtLeast(-far),
                        Bound::AtMost(far),
                        "m",
                    );
                    check.range(
                        &format!("{field}.yaw_rad"),
                        point.yaw_rad,
                        Bound::AtLeast(-100.0),
                        Bound::AtMost(100.0),
                        "rad",
                    );
                }
                check.range(
                    "controller.trajectory.cruise_speed_mps",
                    *cruise_speed_mps,
                    Bound::AtLeast(0.1),
                    Bound::AtMost(10.0),
                    "m/s",
                );
                check.range(
                    "controller.trajectory.hold_s",
                    *hold_s,
                    Bound::AtLeast(0.0),
                    Bound::AtMost(MAX_DURATION_S),
                    "s",
                );
            }
            TrajectoryConfig::Helix { center_m, angular_rate_radps, climb_rate_mps, ramp_s } => {
                check.each("controller.trajectory.center_m", center_m, Bound::AtLeast(-far), Bound::AtMost(far), "m");
                check.range(
                    "controller.trajectory.angular_rate_radps",
                    *angular_rate_radps,
                    Bound::AtLeast(-2.0),
                    Bound::AtMost(2.0),
                    "rad/s",
                );
                check.range(
                    "controller.trajectory.climb_rate_mps",
                    *climb_rate_mps,
                    Bound::AtLeast(-2.0),
                    Bound::AtMost(2.0),
                    "m/s",
                );
                check.range("controller.trajectory.ramp_s", *ramp_s, Bound::AtLeast(0.5), Bound::AtMost(60.0), "s");
                let dx = self.initial.position_m[0] - center_m[0];
                let dy = self.initial.position_m[1] - center_m[1];
                let radius = libm::sqrt(dx * dx + dy * dy);
                if check.first_error.is_none() && radius < 0.1 {
                    check.fail(
                        "controller.trajectory.center_m",
                        "must be at least 0.1 m from the initial position (it sets the radius)".to_string(),
                    );
                }
            }
        }
    }

    fn check_rotor_speeds(&self, check: &mut Checker, field: &str, speeds: &[f64; 4]) {
        let v = &self.vehicle;
        let (low, high) = (Bound::AtLeast(v.rotor_speed_min_rpm), Bound::AtMost(v.rotor_speed_max_rpm));
        check.each(field, speeds, low, high, "rpm (vehicle.rotor_speed_min_rpm to vehicle.rotor_speed_max_rpm)");
    }
}

/// One end of an allowed range.
#[derive(Clone, Copy)]
enum Bound {
    /// Strictly greater than.
    Above(f64),
    /// Greater than or equal.
    AtLeast(f64),
    /// Strictly less than.
    Below(f64),
    /// Less than or equal.
    AtMost(f64),
}

/// Collects the first validation failure; later checks are skipped so the
/// user gets one clear message about the first bad field.
#[derive(Default)]
struct Checker {
    first_error: Option<ScenarioError>,
}

impl Checker {
    fn fail(&mut self, field: &str, problem: String) {
        if self.first_error.is_none() {
            self.first_error = Some(ScenarioError::Invalid { field: field.to_string(), problem });
        }
    }

    fn range(&mut self, field: &str, value: f64, low: Bound, high: Bound, unit: &str) {
        if self.first_error.is_some() {
            return;
        }
        let describe = || {
            let low_text = match low {
                Bound::Above(x) => format!("greater than {x}"),
                Bound::AtLeast(x) => format!("at least {x}"),
                Bound::Below(_) | Bound::AtMost(_) => String::new(),
            };
            let high_text = match high {
                Bound::Below(x) => format!("less than {x}"),
                Bound::AtMost(x) => format!("at most {x}"),
                Bound::Above(_) | Bound::AtLeast(_) => String::new(),
            };
            let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
            format!("{low_text} and {high_text}{unit}")
        };
        if !value.is_finite() {
            self.fail(field, format!("must be a finite number ({}), got {value}", describe()));
            return;
        }
        let low_ok = match low {
            Bound::Above(x) => value > x,
            Bound::AtLeast(x) => value >= x,
            Bound::Below(_) | Bound::AtMost(_) => true,
        };
        let high_ok = match high {
            Bound::Below(x) => value < x,
            Bound::AtMost(x) => value <= x,
            Bound::Above(_) | Bound::AtLeast(_) => true,
        };
        if !(low_ok && high_ok) {
            self.fail(field, format!("must be {}, got {value}", describe()));
        }
    }

    /// [`Checker::range`] for every element of an array field, named `field[i]`.
    fn each(&mut self, field: &str, values: &[f64], low: Bound, high: Bound, unit: &str) {
        for (i, value) in values.iter().enumerate() {
            self.range(&format!("{field}[{i}]"), *value, low, high, unit);
        }
    }

    fn result(&mut self) -> Result<(), ScenarioError> {
        match self.first_error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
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
    let mut message = String::new();
    if let Some(span) = error.span() {
        let (line, column) = line_and_column(text, span.start);
        message.push_str(&format!("line {line}, column {column}: "));
    }
    if let Some(path) = path.filter(|p| !p.is_empty() && p != ".") {
        message.push_str(&format!("{path}: "));
    }
    message.push_str(error.message().trim());
    ScenarioError::Syntax { format: Format::Toml, message }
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
    let mut message = String::new();
    if let Some(path) = path.filter(|p| !p.is_empty() && p != ".") {
        message.push_str(&format!("{path}: "));
    }
    message.push_str(&error.to_string());
    ScenarioError::Syntax { format: Format::Json, message }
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
    use alloc::vec;

    fn base() -> Scenario {
        Scenario::from_toml_str("duration_s = 2.0\n").expect("minimal scenario")
    }

    /// An edit that makes the base scenario invalid.
    type Edit = fn(&mut Scenario);

    /// The field each invalid edit must be refused for.
    fn refused_field(edit: Edit) -> String {
        let mut scenario = base();
        edit(&mut scenario);
        match scenario.validate() {
            Err(ScenarioError::Invalid { field, .. }) => field,
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn each_invalid_value_is_refused_by_its_field() {
        let cases: [(Edit, &str); 12] = [
            (|s| s.duration_s = 0.005, "duration_s"),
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
                "initial",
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
            (|s| model_error(s).mass_kg = Belief::Factor(3.0), "model_error.mass_kg"),
            (|s| model_error(s).thrust_coefficient = Belief::Value(1e-9), "model_error.thrust_coefficient"),
            (|s| model_error(s).inertia_kgm2 = Belief::Factor([1.0, 0.1, 1.0]), "model_error.inertia_kgm2[1]"),
            (|s| model_error(s).motor_time_constant_s = Belief::Value(-0.03), "model_error.motor_time_constant_s"),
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
