//! The fixed-step closed loop: at every control instant the sensors are
//! sampled and the controller (the open loop, or the flight code) turns
//! them into rotor commands, which the plant then follows for one period,
//! integrated with RK4 over the period's plant steps, with ground contact
//! checked after each step. With a world, the downward camera takes a
//! frame at its rate and the companion computer's report reaches the flight
//! code at the same control instant (section 2).

use alloc::boxed::Box;
use alloc::string::ToString;
use alloc::vec::Vec;

use quadftc_companion::{CameraPose, DetectorConfig, Frame, detect};
use quadftc_flight::Cascade;
use quadftc_flight::emergency::{LandingReport, MAX_CANDIDATES};
use quadftc_flight::measurements::{GpsMeasurement, ImuMeasurement, SensorInputs};

use crate::dynamics::{HeldAir, PlantModel, PlantState};
use crate::fault::{TIME_TOLERANCE_S, rotor_losses_at, steady_rotor_losses};
use crate::math::{Attitude, EulerAngles, Quaternion, Vec3};
pub use crate::recorder::FlightStep;
use crate::recorder::{ControlInstant, Recorder};
use crate::scenario::{ControllerConfig, RotorSpeedStep, Scenario, ScenarioError};
use crate::sensors::{ImuSample, SensorReadings, SensorSuite};
use crate::telemetry::{EndReason, FlightRecord, Record, Summary, Touchdown, TrueState};
use crate::wind::WindField;
use crate::world::{Camera, GroundMap, footprint_m};

/// Turns a count of plant steps into a time.
#[derive(Clone, Copy, Debug)]
enum PlantClock {
    /// The plant rate is a whole number of hertz (1 kHz by default): dividing
    /// the count by it gives the double nearest to the decimal time (0.35,
    /// not the 0.35000000000000003 of 350 × 0.001).
    WholeRate { rate_hz: f64 },
    /// Any other step: the count times the step.
    Step { step_s: f64 },
}

impl PlantClock {
    fn new(plant_step_s: f64) -> Self {
        let rate_hz = 1.0 / plant_step_s;
        let whole_rate_hz = libm::round(rate_hz);
        if libm::fabs(rate_hz - whole_rate_hz) < 1e-9 * rate_hz {
            PlantClock::WholeRate { rate_hz: whole_rate_hz }
        } else {
            PlantClock::Step { step_s: plant_step_s }
        }
    }

    fn time_s(self, plant_steps: u64) -> f64 {
        match self {
            PlantClock::WholeRate { rate_hz } => plant_steps as f64 / rate_hz,
            PlantClock::Step { step_s } => plant_steps as f64 * step_s,
        }
    }
}

/// Relative excess of thrust over weight needed to leave the ground.
const LIFT_OFF_MARGIN: f64 = 1e-6;

/// Whether the vehicle flies or rests on the ground.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Contact {
    Airborne,
    OnGround,
}

/// The open-loop controller: the scenario's rotor speeds, held between the
/// steps of its time table.
#[derive(Clone, Debug)]
struct OpenLoopController {
    initial_rpm: [f64; 4],
    schedule: Vec<RotorSpeedStep>,
}

impl OpenLoopController {
    fn new(scenario: &Scenario, rotor_speeds_rpm: &Option<[f64; 4]>, schedule: &[RotorSpeedStep]) -> Self {
        OpenLoopController {
            initial_rpm: rotor_speeds_rpm.unwrap_or([scenario.vehicle.hover_rotor_speed_rpm(); 4]),
            schedule: schedule.to_vec(),
        }
    }

    /// The command in force at `t_s`; open loop, the readings are not used.
    fn update(&mut self, _readings: &SensorReadings, t_s: f64) -> [f64; 4] {
        let latest = self.schedule.iter().rev().find(|step| step.at_s <= t_s + TIME_TOLERANCE_S);
        latest.map_or(self.initial_rpm, |step| step.rotor_speeds_rpm)
    }
}

/// What drives the rotors.
#[derive(Clone, Debug)]
enum Controller {
    OpenLoop(OpenLoopController),
    /// Boxed: the flight code's state (the EKF's covariance above all) is a
    /// few kilobytes.
    Cascade(Box<Cascade>),
    /// The flight code on another computer (hardware in the loop), handed
    /// to each step: see [`Simulation::with_flight_computer`].
    External,
}

/// The flight code running outside the simulation (hardware in the loop):
/// at each control instant it gets what the simulation's own flight code
/// would get and answers with what that step computed.
pub trait FlightComputer {
    /// One flight-code step on `inputs` and the companion's `report` (at a
    /// camera instant), over the control period `dt_s` `[s]`.
    fn update(&mut self, inputs: &SensorInputs, report: Option<&LandingReport>, dt_s: f32) -> FlightStep;
}

/// The sensor readings as the flight code receives them: f32, its own types.
/// Public so that a second copy of the flight code (the firmware's step
/// benchmark) can be fed exactly what the simulation's own copy is fed.
pub fn sensor_inputs(readings: &SensorReadings) -> SensorInputs {
    let v = |v: Vec3| quadftc_flight::math::Vec3::new(v.x as f32, v.y as f32, v.z as f32);
    SensorInputs {
        imu: readings.imu.map(|imu| ImuMeasurement {
            angular_velocity_body_radps: v(imu.angular_velocity_body_radps),
            specific_force_body_mps2: v(imu.specific_force_body_mps2),
        }),
        magnetic_field_body_ut: readings.magnetic_field_body_ut.map(v),
        gps: readings.gps.map(|gps| GpsMeasurement {
            position_world_m: v(gps.position_world_m),
            velocity_world_mps: v(gps.velocity_world_mps),
        }),
        sonar_range_m: readings.sonar_range_m.map(|r| r as f32),
        barometer_altitude_m: readings.barometer_altitude_m.map(|a| a as f32),
    }
}

/// The world below and what looks at it: the map, the camera and the
/// companion computer's detector.
#[derive(Clone, Debug)]
struct WorldRun {
    map: GroundMap,
    camera: Camera,
    detector: DetectorConfig,
    /// Control periods between two frames.
    frame_periods: u64,
}

/// One camera frame as the companion processed it, for display: when,
/// what the camera covered and what the companion reported.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraFrame {
    /// When the frame was taken `[s]`.
    pub t_s: f64,
    /// The ground the true pose's image covers, its corners in order
    /// (see [`footprint_m`]) `[m]`.
    pub footprint_m: Option<[[f64; 2]; 4]>,
    /// The companion's report on it.
    pub report: LandingReport,
    /// The decision maker's score of each of the report's candidates, in
    /// report order, as it would rank them at this instant from the
    /// estimated position (`Cascade::rank_sites`); `None` for a candidate
    /// it does not score (not landable, or out of reach).
    pub decision_scores: [Option<f32>; MAX_CANDIDATES],
}

/// A run in progress: the plant loop. It owns the plant, the sensors, the
/// controller and the world the camera sees, and hands each control instant
/// to its recorder (`recorder.rs`), which keeps the latest record and the
/// summary's running figures.
#[derive(Clone, Debug)]
pub struct Simulation {
    scenario: Scenario,
    model: PlantModel,
    state: PlantState,
    contact: Contact,
    sensors: SensorSuite,
    /// What the sensors read at the current instant.
    readings: SensorReadings,
    /// The latest inertial sample, held between IMU samples for telemetry.
    latest_imu: ImuSample,
    /// Sensor sampling instants so far: the control instants, and the
    /// instant of a crash between two of them.
    sample_instants: u64,
    controller: Controller,
    /// The command computed at the current instant, which the plant follows
    /// over the next period.
    pending_command_rpm: [f64; 4],
    /// Rotors the controller left at their limits with that command.
    pending_at_limit: [bool; 4],
    /// The pose the flight code estimated at the latest control instant:
    /// the one the companion has when the next frame is taken; `None`
    /// before the flight code's first step.
    estimated_pose: Option<CameraPose>,
    /// The site the flight code flew to at the latest control instant (the
    /// latest it could have sent to the companion) `[x, y]` `[m]`.
    site_target_m: Option<[f64; 2]>,
    control_steps_done: u64,
    control_steps_total: u64,
    plant_steps_per_period: u64,
    plant_steps_done: u64,
    clock: PlantClock,
    end_reason: Option<EndReason>,
    world: Option<WorldRun>,
    /// The wind field, when the scenario has a `[wind]`.
    wind: Option<WindField>,
    /// The wind at the current plant step (world) `[m/s]`.
    wind_now_mps: Vec3,
    /// The `[aero]` wrench held over plant steps.
    held_air: HeldAir,
    /// The latest camera frame and how many frames there were.
    last_frame: Option<CameraFrame>,
    frames_taken: u64,
    recorder: Recorder,
}

/// A finished run: its telemetry, from t = 0 to the end, and its summary.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// One record per control instant, the initial one included.
    pub records: Vec<Record>,
    /// The run's summary.
    pub summary: Summary,
}

/// Validates the scenario and runs it to its end, keeping every record.
/// A caller that does not need them all keeps memory bounded with
/// [`Simulation::run_to_end`] instead.
pub fn run(scenario: &Scenario) -> Result<RunOutput, ScenarioError> {
    let mut records = Vec::new();
    let summary = Simulation::new(scenario.clone())?.run_to_end(|record| {
        records.push(*record);
        Ok::<(), core::convert::Infallible>(())
    });
    let Ok(summary) = summary;
    Ok(RunOutput { records, summary })
}

impl Simulation {
    /// Sets up a run from a scenario, refusing it if it is invalid.
    pub fn new(scenario: Scenario) -> Result<Self, ScenarioError> {
        scenario.validate()?;
        Self::from_validated(scenario)
    }

    /// Sets up a run whose flight code is `computer` (hardware in the
    /// loop), which must then be handed to every [`Simulation::step_with`].
    /// The scenario's controller must be the flight code (`cascade`): its
    /// settings are what the flight computer flies with.
    pub fn with_flight_computer(scenario: Scenario, computer: &mut dyn FlightComputer) -> Result<Self, ScenarioError> {
        scenario.validate()?;
        if !matches!(scenario.controller, ControllerConfig::Cascade(_)) {
            return Err(ScenarioError::invalid(
                "controller.kind",
                "a flight computer flies the flight code: the controller must be `cascade`",
            ));
        }
        Self::start(scenario, Some(computer))
    }

    /// Sets up a run from a scenario already validated. Its first control
    /// instant must be finite: a run has at least the record at t = 0.
    fn from_validated(scenario: Scenario) -> Result<Self, ScenarioError> {
        Self::start(scenario, None)
    }

    /// [`Simulation::from_validated`], the flight code on `computer` when it is outside.
    fn start(scenario: Scenario, computer: Option<&mut dyn FlightComputer>) -> Result<Self, ScenarioError> {
        let vehicle = &scenario.vehicle;
        let initial = &scenario.initial;
        let contact = if initial.on_ground() { Contact::OnGround } else { Contact::Airborne };
        let default_rotor_rpm = match contact {
            Contact::Airborne => vehicle.hover_rotor_speed_rpm(),
            Contact::OnGround => 0.0,
        };
        let state = PlantState {
            position_world_m: Vec3::from(initial.position_m),
            velocity_world_mps: Vec3::from(initial.velocity_mps),
            attitude: Quaternion::from_euler(EulerAngles::from_array(initial.euler_rad)),
            angular_velocity_body_radps: Vec3::from(initial.body_rates_radps),
            rotor_speed_rpm: initial.rotor_speeds_rpm.unwrap_or([default_rotor_rpm; 4]),
        };
        let controller = match &scenario.controller {
            ControllerConfig::OpenLoop { rotor_speeds_rpm, schedule } => {
                Controller::OpenLoop(OpenLoopController::new(&scenario, rotor_speeds_rpm, schedule))
            }
            ControllerConfig::Cascade(settings) => {
                // The flight code is built from what it believes (`[model_error]`).
                let config = settings.to_flight(&scenario.believed_vehicle(), initial, scenario.control_period_s);
                let cascade = Cascade::new(config).map_err(|e| ScenarioError::invalid("vehicle", e.to_string()))?;
                match computer {
                    Some(_) => Controller::External,
                    None => Controller::Cascade(Box::new(cascade)),
                }
            }
        };
        let recorder = Recorder::new(
            matches!(controller, Controller::Cascade(_) | Controller::External),
            scenario.vehicle.mass_kg,
        );
        let world = scenario.world.as_ref().map(|world| WorldRun {
            map: GroundMap::new(world),
            camera: Camera::new(&world.camera, scenario.seed),
            detector: world.companion.detector(),
            frame_periods: libm::round(1.0 / (world.camera.rate_hz * scenario.control_period_s)).max(1.0) as u64,
        });
        let mut model = PlantModel::new(vehicle);
        if let Some(aero) = &scenario.aero {
            model = model.with_aero(aero, vehicle);
        }
        if let Some(error) = scenario.model_error.as_ref().filter(|error| error.rotor_spread > 0.0) {
            let (thrust_factors, drag_factors) = error.rotor_factors(scenario.seed);
            model = model.with_rotor_factors(thrust_factors, drag_factors);
        }
        let wind = scenario.wind.as_ref().map(|wind| WindField::new(wind, scenario.seed, scenario.plant_step_s));
        let mut simulation = Simulation {
            model,
            state,
            contact,
            sensors: SensorSuite::new(&scenario.sensors, scenario.seed, scenario.control_period_s),
            readings: SensorReadings::default(),
            latest_imu: ImuSample::default(),
            sample_instants: 0,
            controller,
            pending_command_rpm: [0.0; 4],
            pending_at_limit: [false; 4],
            estimated_pose: None,
            site_target_m: None,
            control_steps_done: 0,
            control_steps_total: scenario.control_steps(),
            plant_steps_per_period: scenario.plant_steps_per_control_period(),
            plant_steps_done: 0,
            clock: PlantClock::new(scenario.plant_step_s),
            end_reason: None,
            world,
            wind,
            wind_now_mps: Vec3::zeros(),
            held_air: HeldAir::default(),
            last_frame: None,
            frames_taken: 0,
            recorder,
            scenario,
        };
        simulation.sample_sensors();
        if !simulation.control(computer) {
            return Err(ScenarioError::invalid("scenario", "gives a non-finite number at t = 0 (a numerical failure)"));
        }
        Ok(simulation)
    }

    /// Runs the controller on the current readings and hands the instant to
    /// the recorder: the command for the next period, and the record at
    /// this instant. Returns false, ending the run as a numerical failure,
    /// when the instant holds a non-finite number (the recorder refuses it).
    /// An external flight code is `computer`; without one, its motors stop
    /// (a NaN command).
    fn control(&mut self, computer: Option<&mut dyn FlightComputer>) -> bool {
        let t_s = self.time_s();
        let report = match self.controller {
            Controller::Cascade(_) | Controller::External => self.camera_report(),
            Controller::OpenLoop(_) => None,
        };
        let dt_s = self.scenario.control_period_s as f32;
        let inputs = sensor_inputs(&self.readings);
        let step = match (&mut self.controller, computer) {
            (Controller::OpenLoop(_), _) => None,
            (Controller::Cascade(cascade), _) => {
                Some(FlightStep::of(&cascade.update_with_report(&inputs, report.as_ref(), dt_s)))
            }
            (Controller::External, Some(computer)) => Some(computer.update(&inputs, report.as_ref(), dt_s)),
            (Controller::External, None) => None,
        };
        let (flight, at_limit) = match (&mut self.controller, &step) {
            (_, Some(step)) => (step.record, step.rotor_at_limit),
            (Controller::OpenLoop(open_loop), None) => {
                let command = open_loop.update(&self.readings, t_s);
                (FlightRecord { rotor_cmd_rpm: command, ..FlightRecord::default() }, [false; 4])
            }
            (_, None) => (FlightRecord::default(), [false; 4]),
        };
        let instant = ControlInstant {
            record: Record {
                truth: self.true_state(t_s),
                rotor_losses: rotor_losses_at(&self.scenario.faults, t_s),
                gyro_radps: self.latest_imu.angular_velocity_body_radps.into(),
                accel_mps2: self.latest_imu.specific_force_body_mps2.into(),
                wind_mps: self.wind_now_mps.into(),
                flight,
            },
            tilt_deg: self.state.attitude.tilt_rad().to_degrees(),
            on_ground: self.contact == Contact::OnGround,
            flight: step.as_ref(),
        };
        if !self.recorder.accept(&instant) {
            self.end_reason = Some(EndReason::NumericalFailure);
            return false;
        }
        self.pending_command_rpm = flight.rotor_cmd_rpm;
        self.pending_at_limit = at_limit;
        if let Some(step) = &step {
            self.estimated_pose =
                Some(CameraPose { position_world_m: flight.est_position_m, euler_rad: flight.est_euler_rad });
            self.site_target_m = step.site_world_m.map(|p| p.map(f64::from));
        }
        true
    }

    /// The true state now, in the scenario's units.
    fn true_state(&self, t_s: f64) -> TrueState {
        TrueState {
            t_s,
            position_m: self.state.position_world_m.into(),
            velocity_mps: self.state.velocity_world_mps.into(),
            euler_rad: self.state.attitude.to_euler().to_array(),
            body_rates_radps: self.state.angular_velocity_body_radps.into(),
            rotor_speeds_rpm: self.state.rotor_speed_rpm,
        }
    }

    /// At a camera instant: the frame the camera takes from the true pose,
    /// processed by the companion with the pose the flight code estimated
    /// at the previous instant and the site it was flying to (the latest it
    /// could have sent).
    fn camera_report(&mut self) -> Option<LandingReport> {
        let world = self.world.as_mut()?;
        if !self.control_steps_done.is_multiple_of(world.frame_periods) {
            return None;
        }
        let estimated = self.estimated_pose?;
        let truth = CameraPose {
            position_world_m: self.state.position_world_m.into(),
            euler_rad: self.state.attitude.to_euler().to_array(),
        };
        let image = world.camera.render(&world.map, &truth);
        let camera = world.camera.model();
        let frame = Frame { image, pose: estimated, camera, target_world_m: self.site_target_m };
        let report = detect(&world.detector, &frame);
        let decision_scores = match &self.controller {
            Controller::Cascade(cascade) => {
                let [x, y, z] = estimated.position_world_m.map(|v| v as f32);
                cascade.rank_sites(&report, quadftc_flight::math::Vec3::new(x, y, z)).scores
            }
            Controller::OpenLoop(_) | Controller::External => [None; MAX_CANDIDATES],
        };
        self.last_frame = Some(CameraFrame {
            t_s: self.time_s(),
            footprint_m: footprint_m(&camera, &truth),
            report,
            decision_scores,
        });
        self.frames_taken += 1;
        Some(report)
    }

    /// The ground map below, when the scenario has a world.
    pub fn ground_map(&self) -> Option<&GroundMap> {
        self.world.as_ref().map(|world| &world.map)
    }

    /// The latest camera frame the companion processed, if any.
    pub fn last_frame(&self) -> Option<&CameraFrame> {
        self.last_frame.as_ref()
    }

    /// How many camera frames have been processed since t = 0.
    pub fn frames_taken(&self) -> u64 {
        self.frames_taken
    }

    /// What the sensors read at the current instant.
    pub fn readings(&self) -> &SensorReadings {
        &self.readings
    }

    /// Samples the sensors at the current instant.
    fn sample_sensors(&mut self) {
        let specific_force = self.specific_force_body_mps2();
        self.readings = self.sensors.sample(self.sample_instants, self.time_s(), &self.state, specific_force);
        self.sample_instants += 1;
        if let Some(imu) = self.readings.imu {
            self.latest_imu = imu;
        }
    }

    /// Simulated time now `[s]`, counted in plant steps so it never drifts.
    pub fn time_s(&self) -> f64 {
        self.clock.time_s(self.plant_steps_done)
    }

    /// True once the run has completed, crashed or failed numerically.
    pub fn is_finished(&self) -> bool {
        self.end_reason.is_some()
    }

    /// The record of the latest control instant (after a numerical failure,
    /// of the last finite one).
    pub fn record(&self) -> Record {
        *self.recorder.latest()
    }

    /// Advances one control period and returns the record at its end, or
    /// `None` when the run had already finished or has just failed
    /// numerically (its last record is then the previous one).
    pub fn step(&mut self) -> Option<Record> {
        self.advance(None).then(|| self.record())
    }

    /// [`Simulation::step`] with the flight code on `computer` (a run set
    /// up by [`Simulation::with_flight_computer`]).
    pub fn step_with(&mut self, computer: &mut dyn FlightComputer) -> Option<Record> {
        self.advance(Some(computer)).then(|| self.record())
    }

    /// One control period, the flight code on `computer` when it is
    /// outside; true when it made a record (the recorder's latest).
    fn advance(&mut self, computer: Option<&mut dyn FlightComputer>) -> bool {
        if self.is_finished() {
            return false;
        }
        let limited_rpm = self.limit_rotor_command(self.pending_command_rpm);
        // Every RK4 stage time of the period lies before the end of the step after it.
        let after_period_s = self.clock.time_s(self.plant_steps_done + self.plant_steps_per_period + 1);
        let steady_losses = steady_rotor_losses(&self.scenario.faults, self.time_s(), after_period_s);

        for _ in 0..self.plant_steps_per_period {
            self.plant_step(limited_rpm, steady_losses);
            if self.is_finished() {
                break;
            }
        }
        if self.end_reason == Some(EndReason::NumericalFailure) {
            return false;
        }
        if !self.is_finished() {
            self.control_steps_done += 1;
            if self.control_steps_done >= self.control_steps_total {
                self.end_reason = Some(EndReason::Completed);
            }
        }
        self.sample_sensors();
        self.control(computer)
    }

    /// Runs to the end, handing `sink` the record of the current instant,
    /// then each following one as it is made, and returns the summary. The
    /// run keeps no record itself: its memory does not grow with its
    /// duration. An error of the sink stops the run and is returned.
    pub fn run_to_end<E>(mut self, mut sink: impl FnMut(&Record) -> Result<(), E>) -> Result<Summary, E> {
        // Each record handed over where the recorder keeps it, not copied out.
        sink(self.recorder.latest())?;
        while self.advance(None) {
            sink(self.recorder.latest())?;
        }
        Ok(self.summary())
    }

    /// The run's summary so far.
    pub fn summary(&self) -> Summary {
        self.recorder.summary(self.end_reason, self.ground_map())
    }

    /// What an accelerometer at the centre of mass feels: the acceleration
    /// minus gravity, in the body frame `[m/s²]`.
    fn specific_force_body_mps2(&self) -> Vec3 {
        let vehicle = &self.scenario.vehicle;
        let gravity = Vec3::new(0.0, 0.0, vehicle.gravity_mps2);
        let acceleration = match self.contact {
            Contact::OnGround => Vec3::zeros(),
            Contact::Airborne => {
                // The acceleration does not depend on the rotor command (only
                // the rotors' own acceleration does), so any command serves.
                let losses = rotor_losses_at(&self.scenario.faults, self.time_s());
                let (state, rpm) = (&self.state, &self.state.rotor_speed_rpm);
                self.model.derivative_in_wind(state, rpm, &losses, self.wind_now_mps).acceleration_world_mps2
            }
        };
        self.state.attitude.rotate_world_to_body(acceleration + gravity)
    }

    /// Clamps a command to the motors' speed range, counting the time each
    /// rotor spends saturated: clamped here, or left at a limit by the
    /// flight code's mixer (which never commands beyond one).
    fn limit_rotor_command(&mut self, command_rpm: [f64; 4]) -> [f64; 4] {
        let v = &self.scenario.vehicle;
        // The recorder refused any non-finite command: this one is finite.
        core::array::from_fn(|i| {
            let command = command_rpm[i];
            let limited = command.clamp(v.rotor_speed_min_rpm, v.rotor_speed_max_rpm);
            if limited != command || self.pending_at_limit[i] {
                self.recorder.add_saturated(i, self.scenario.control_period_s);
            }
            limited
        })
    }

    /// One plant step under `command_rpm`; `steady_losses` are the rotor
    /// losses when no fault changes over the period (the same bits as
    /// looking them up at each stage time).
    fn plant_step(&mut self, command_rpm: [f64; 4], steady_losses: Option<[f64; 4]>) {
        let h = self.scenario.plant_step_s;
        let t_s = self.time_s();
        if self.contact == Contact::OnGround && self.lifts_off(t_s) {
            self.contact = Contact::Airborne;
        }
        if let Some(wind) = &mut self.wind {
            self.wind_now_mps = wind.update(t_s, self.state.position_world_m, self.state.velocity_world_mps);
        }
        // Still air without `[aero]` is eqs. (1)-(5) bit for bit (v − 0 is v).
        let wind_mps = self.wind_now_mps;
        let (model, state, held) = (&self.model, &self.state, &mut self.held_air);
        let mut next = match steady_losses {
            Some(losses) => model.rk4_step_held(state, &command_rpm, t_s, h, |_| losses, wind_mps, held),
            None => {
                let faults = &self.scenario.faults;
                model.rk4_step_held(state, &command_rpm, t_s, h, |t| rotor_losses_at(faults, t), wind_mps, held)
            }
        };
        if !next.is_finite() {
            // The last line of defence: inputs that validation let through
            // but the integration cannot carry end the run here, the state
            // left at its last finite value, rather than spreading NaN.
            self.end_reason = Some(EndReason::NumericalFailure);
            return;
        }
        self.plant_steps_done += 1;

        match self.contact {
            // Only the rotors move while the ground holds the vehicle.
            Contact::OnGround => next = self.resting(next.rotor_speed_rpm),
            Contact::Airborne if next.position_world_m.z < 0.0 => {
                if next.velocity_world_mps.z < 0.0 {
                    next = self.touch_down(&next);
                } else {
                    // Rising but still at ground level (the first step of a
                    // lift-off): the ground only stops it from sinking in.
                    next.position_world_m.z = 0.0;
                }
            }
            Contact::Airborne => {}
        }
        if self.end_reason != Some(EndReason::NumericalFailure) {
            self.state = next;
        }
    }

    /// True when the rotors push up harder than the weight, by a margin of
    /// one part in a million: at exactly hover thrust a vehicle resting on
    /// the ground stays there instead of hopping on rounding noise.
    fn lifts_off(&self, t_s: f64) -> bool {
        let vehicle = &self.scenario.vehicle;
        let losses = rotor_losses_at(&self.scenario.faults, t_s);
        let thrust = self.model.rotor_wrench(&self.state.rotor_speed_rpm, &losses).thrust_n;
        thrust * self.state.attitude.body_z_in_world().z > vehicle.weight_n() * (1.0 + LIFT_OFF_MARGIN)
    }

    /// The state of a vehicle resting level on the ground below its current
    /// position, heading kept.
    fn resting(&self, rotor_speed_rpm: [f64; 4]) -> PlantState {
        let heading = self.state.attitude.to_euler().yaw_rad;
        let mut position = self.state.position_world_m;
        position.z = 0.0;
        PlantState {
            position_world_m: position,
            velocity_world_mps: Vec3::zeros(),
            attitude: Quaternion::from_euler(EulerAngles { roll_rad: 0.0, pitch_rad: 0.0, yaw_rad: heading }),
            angular_velocity_body_radps: Vec3::zeros(),
            rotor_speed_rpm,
        }
    }

    /// Handles an airborne step that ended below the ground: records the
    /// touchdown, and either rests the vehicle or ends the run as a crash.
    fn touch_down(&mut self, below_ground: &PlantState) -> PlantState {
        let vehicle = &self.scenario.vehicle;
        let speed_mps = below_ground.velocity_world_mps.norm();
        let tilt_deg = below_ground.attitude.tilt_rad().to_degrees();
        if !(speed_mps.is_finite() && tilt_deg.is_finite()) {
            // A speed too large for a double (the state itself is finite):
            // the summary could not write it.
            self.end_reason = Some(EndReason::NumericalFailure);
            return *below_ground;
        }
        let safe = speed_mps <= vehicle.safe_touchdown_speed_mps && tilt_deg <= vehicle.safe_touchdown_tilt_deg;
        self.recorder.add_touchdown(Touchdown {
            t_s: self.time_s(),
            position_m: [below_ground.position_world_m.x, below_ground.position_world_m.y],
            speed_mps,
            vertical_speed_mps: -below_ground.velocity_world_mps.z,
            tilt_deg,
            safe,
        });
        self.contact = Contact::OnGround;
        if !safe {
            self.end_reason = Some(EndReason::Crashed);
            // The wreck keeps its attitude and position on the ground.
            let mut wreck = *below_ground;
            wreck.position_world_m.z = 0.0;
            wreck.velocity_world_mps = Vec3::zeros();
            wreck.angular_velocity_body_radps = Vec3::zeros();
            return wreck;
        }
        let mut rest = self.resting(below_ground.rotor_speed_rpm);
        rest.position_world_m.x = below_ground.position_world_m.x;
        rest.position_world_m.y = below_ground.position_world_m.y;
        rest
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preset;
    use crate::telemetry::telemetry_digest;
    use quadftc_flight::emergency::{Phase, SiteCandidate};

    #[test]
    fn a_world_run_keeps_its_map_and_each_camera_frame() {
        let mut simulation = Simulation::new(preset("aela-land").expect("aela-land")).expect("valid");
        assert!(!simulation.ground_map().expect("a world").shapes.is_empty());
        // The first frame is taken at t = 0, before any step.
        let mut frames = Vec::new();
        loop {
            if frames.len() < simulation.frames_taken() as usize {
                frames.push(*simulation.last_frame().expect("a frame"));
            }
            if simulation.time_s() >= 10.0 || simulation.step().is_none() {
                break;
            }
        }
        assert_eq!(frames.len(), simulation.frames_taken() as usize);
        // 1 Hz over 10 s, every frame from a level enough pose to see the ground.
        assert!((10..=11).contains(&frames.len()), "{}", frames.len());
        assert!(frames.windows(2).all(|w| w[1].t_s > w[0].t_s));
        assert!(frames.iter().all(|f| f.footprint_m.is_some()));
        let without = Simulation::new(preset("s500").expect("s500")).expect("valid");
        assert!(without.ground_map().is_none() && without.last_frame().is_none());
    }

    #[test]
    fn the_site_report_names_the_frame_whose_candidate_was_chosen() {
        // The map shows the candidates of the frame numbered `site_report`:
        // the n-th frame taken must be the n-th report the flight code got,
        // and the chosen site one of that frame's candidates. aela-crowded
        // changes its site once a person walks onto the first.
        let safe_crash = f64::from(Phase::SafeCrash as u8);
        for name in ["aela-land", "aela-crowded", "aela-search"] {
            let mut simulation = Simulation::new(preset(name).expect("preset")).expect("valid");
            let mut frames = Vec::new();
            let mut chosen = Vec::new();
            while let Some(record) = simulation.step() {
                if frames.len() < simulation.frames_taken() as usize {
                    frames.push(*simulation.last_frame().expect("a frame"));
                }
                let flight = record.flight;
                if flight.site_report.is_finite() && flight.emergency_phase != safe_crash {
                    let frame: &CameraFrame = &frames[flight.site_report as usize];
                    let at = |c: &SiteCandidate| [c.position_world_m.x, c.position_world_m.y].map(f64::from);
                    assert!(
                        frame.report.candidates().iter().any(|c| at(c) == flight.site_m),
                        "{name} at {} s: the site {:?} is no candidate of frame {}",
                        record.truth.t_s,
                        flight.site_m,
                        flight.site_report
                    );
                    if chosen.last() != Some(&flight.site_report) {
                        chosen.push(flight.site_report);
                    }
                }
            }
            assert!(!chosen.is_empty(), "{name} chose no site");
        }
    }

    /// The flight code as a computer outside the simulation.
    struct OutsideCascade(Cascade);

    impl FlightComputer for OutsideCascade {
        fn update(&mut self, inputs: &SensorInputs, report: Option<&LandingReport>, dt_s: f32) -> FlightStep {
            FlightStep::of(&self.0.update_with_report(inputs, report, dt_s))
        }
    }

    #[test]
    fn a_flight_computer_outside_flies_the_same_run() {
        // A fault and its identification, and an emergency landing with the
        // companion's reports: the records and summary of the simulation's
        // own flight code.
        for name in ["paper-fig6", "aela-crowded"] {
            let scenario = preset(name).expect("preset");
            let native = run(&scenario).expect("valid");
            let ControllerConfig::Cascade(settings) = &scenario.controller else { panic!("{name} flies the cascade") };
            let config = settings.to_flight(&scenario.vehicle, &scenario.initial, scenario.control_period_s);
            let mut computer = OutsideCascade(Cascade::new(config).expect("valid"));
            let mut simulation = Simulation::with_flight_computer(scenario, &mut computer).expect("valid");
            let mut records = vec![simulation.record()];
            while let Some(record) = simulation.step_with(&mut computer) {
                records.push(record);
            }
            assert_eq!(simulation.summary(), native.summary, "{name}");
            assert_eq!(telemetry_digest(&records), telemetry_digest(&native.records), "{name}: the records differ");
            let open_loop = preset("free-fall").expect("preset");
            assert!(
                Simulation::with_flight_computer(open_loop, &mut computer).is_err(),
                "an open loop has no flight code"
            );
        }
    }

    #[test]
    fn a_summary_taken_mid_run_says_running() {
        let mut simulation = Simulation::new(preset("s500").expect("s500")).expect("valid");
        assert_eq!(simulation.summary().end_reason, EndReason::Running);
        while simulation.step().is_some() {}
        assert_eq!(simulation.summary().end_reason, EndReason::Completed);
        assert_eq!(simulation.step(), None, "a finished run does not step");
    }

    #[test]
    fn readings_are_sampled_at_the_instant_of_each_record() {
        // Noise off, a descent through the sonar's range: at every instant the
        // sonar (10 Hz) and the barometer (50 Hz) report the altitude of the
        // record taken at that same instant, and GPS fixes arrive at 5 Hz.
        let mut scenario = preset("touchdown").expect("touchdown");
        scenario.sensors.noise = false;
        let mut simulation = Simulation::new(scenario).expect("valid");
        let (mut sonar_samples, mut gps_samples) = (0, 0);
        while let Some(record) = simulation.step() {
            let readings = simulation.readings();
            assert_eq!(readings.time_s, record.truth.t_s);
            let altitude = record.truth.position_m[2];
            if let Some(range) = readings.sonar_range_m {
                assert!((range - altitude).abs() < 1e-12, "t = {}: sonar {range} vs {altitude}", readings.time_s);
                sonar_samples += 1;
            }
            if let Some(baro) = readings.barometer_altitude_m {
                assert_eq!(baro, altitude);
            }
            gps_samples += usize::from(readings.gps.is_some());
        }
        // 6 s: GPS at 5 Hz gives 30 fixes after t = 0; the sonar sees the
        // ground from 1 m down to its 0.2 m minimum (about 2.7 s of the descent).
        assert_eq!(gps_samples, 30);
        assert!((20..=30).contains(&sonar_samples), "{sonar_samples} sonar samples");
    }

    /// Runs a scenario without validating it (the guard must hold for any
    /// input validation lets through, whatever its ranges are); its records
    /// and summary.
    fn run_unvalidated(scenario: Scenario) -> (Vec<Record>, Summary) {
        let mut records = Vec::new();
        let simulation = Simulation::from_validated(scenario).expect("a finite first instant");
        let Ok(summary) = simulation.run_to_end(|record| {
            records.push(*record);
            Ok::<(), core::convert::Infallible>(())
        });
        (records, summary)
    }

    /// Asserts that nothing of a run is non-finite but the `NaN` of the
    /// CSV's "no value" columns (`no_value`), and that the summary's final
    /// state is its last record's.
    fn assert_finite_outputs(records: &[Record], summary: &Summary, no_value: &[&str]) {
        let csv = crate::to_csv(records);
        let header: Vec<&str> = csv.lines().next().expect("a header").split(',').collect();
        for line in csv.lines().skip(1) {
            for (name, value) in header.iter().zip(line.split(',')) {
                let number: f64 = value.parse().expect("a number");
                assert!(number.is_finite() || no_value.contains(name), "{name} = {value} in {line}");
            }
        }
        let json = serde_json::to_string(summary).expect("a summary");
        let (head, _) = json.split_once("\"touchdowns\"").expect("touchdowns");
        assert!(!head.contains("null"), "{json}");
        assert!(summary.tracking.is_none_or(|t| !serde_json::to_string(&t).expect("tracking").contains("null")));
        assert_eq!(summary.final_state.truth, records.last().expect("a record").truth);
    }

    /// The open loop's "no value" columns: everything the flight code would compute.
    fn open_loop_no_value() -> Vec<&'static str> {
        let computed = ["rotor1_cmd_rpm", "rotor2_cmd_rpm", "rotor3_cmd_rpm", "rotor4_cmd_rpm"];
        let first_flight = crate::COLUMNS.iter().position(|c| c.name == "est_x_m").expect("est_x_m");
        crate::COLUMNS[first_flight..].iter().map(|c| c.name).filter(|n| !computed.contains(n)).collect()
    }

    #[test]
    fn a_roll_inertia_too_small_to_integrate_ends_as_a_numerical_failure() {
        // 1e-300 kg·m²: the roll acceleration of the rotor 2 loss overflows
        // at the fault (t = 1 s), which wrote NaN positions before.
        let mut scenario = preset("open-loop-rotor2-loss").expect("preset");
        scenario.vehicle.inertia_kgm2[0] = 1e-300;
        let (records, summary) = run_unvalidated(scenario);
        assert_eq!(summary.end_reason, EndReason::NumericalFailure);
        assert!(!summary.crashed);
        assert_eq!(summary.duration_s, 1.0, "the last finite record is the fault's");
        assert_finite_outputs(&records, &summary, &open_loop_no_value());
    }

    #[test]
    fn a_control_period_the_flight_code_cannot_fly_ends_as_a_numerical_failure() {
        // A hover flown at 10 Hz with the identification used 0.1 s late:
        // the torques went NaN at 9.9 s and the NaN commands stopped the
        // motors before.
        let mut scenario = preset("hover").expect("preset");
        scenario.control_period_s = 0.1;
        if let ControllerConfig::Cascade(settings) = &mut scenario.controller {
            settings.fdi_delay_s = 0.1;
        }
        let (records, summary) = run_unvalidated(scenario);
        assert_eq!(summary.end_reason, EndReason::NumericalFailure);
        assert!(summary.duration_s < 10.0, "{}", summary.duration_s);
        assert_finite_outputs(&records, &summary, &["site_x_m", "site_y_m", "site_report"]);
    }

    #[test]
    fn a_non_finite_plant_state_ends_the_run_at_its_last_finite_record() {
        for name in ["s500", "hover"] {
            let mut simulation = Simulation::new(preset(name).expect("preset")).expect("valid");
            for _ in 0..10 {
                simulation.step();
            }
            let before = simulation.record();
            simulation.state.angular_velocity_body_radps.x = f64::NAN;
            assert_eq!(simulation.step(), None, "{name}");
            assert!(simulation.is_finished());
            // Compared by digest: the open loop's "no value" NaNs are not equal to themselves.
            let digest = |record: Record| crate::telemetry::telemetry_digest(&[record]);
            assert_eq!(digest(simulation.record()), digest(before), "{name}");
            let summary = simulation.summary();
            assert_eq!(summary.end_reason, EndReason::NumericalFailure, "{name}");
            assert_eq!(summary.final_state.truth, before.truth, "{name}");
            assert_eq!(simulation.step(), None, "a failed run does not step");
        }
    }

    #[test]
    fn a_first_instant_that_is_not_finite_is_refused() {
        let mut scenario = preset("s500").expect("preset");
        scenario.initial.position_m[0] = f64::NAN;
        assert!(matches!(Simulation::from_validated(scenario), Err(ScenarioError::Invalid { .. })));
    }

    #[test]
    fn the_clock_gives_decimal_times_at_whole_rates() {
        assert_eq!(PlantClock::new(0.001).time_s(350), 0.35);
        assert_eq!(PlantClock::new(0.01 / 160.0).time_s(160), 0.01);
        assert_eq!(PlantClock::new(0.003).time_s(2), 0.006);
    }
}
