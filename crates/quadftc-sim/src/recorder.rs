//! The run's recorder: it takes each control instant the plant loop hands
//! it (the telemetry record, and the flight code's output when the flight
//! code flies), keeps only the latest record and the running figures of the
//! summary, and refuses an instant that would put a non-finite number into
//! a record or the summary. What keeps every record is the caller's sink
//! (see `Simulation::run_to_end`), so a run's memory does not grow with its
//! duration.

use alloc::vec::Vec;

use quadftc_flight::CascadeOutput;
use quadftc_flight::emergency::Phase;
use quadftc_flight::fdi::{Identification, SecondRotor};

use crate::math::Vec3;
use crate::telemetry::{
    EndReason, FdiSummary, FinalState, FlightRecord, LandingOutcome, LandingSummary, Record, Summary, Touchdown,
    Tracking, WindSummary,
};
use crate::world::GroundMap;

/// The flight code's output as a telemetry record.
pub(crate) fn flight_record(out: &CascadeOutput) -> FlightRecord {
    let f3 = |a: [f32; 3]| a.map(f64::from);
    let f4 = |a: [f32; 4]| a.map(f64::from);
    let estimate = &out.estimate;
    let demand = &out.demand;
    FlightRecord {
        est_position_m: f3(estimate.position_world_m.into()),
        est_velocity_mps: f3(estimate.velocity_world_mps.into()),
        est_euler_rad: f3(estimate.euler.to_array()),
        est_body_rates_radps: f3(estimate.angular_velocity_body_radps.into()),
        est_rotor_speeds_rpm: f4(out.rotor_speed_model_rpm),
        virtual_inputs: f4([
            demand.thrust_n,
            demand.torque_body_nm.x,
            demand.torque_body_nm.y,
            demand.torque_body_nm.z,
        ]),
        rotor_cmd_rpm: f4(out.rotor_speed_cmd_rpm),
        ref_position_m: f3(out.reference.position_world_m.into()),
        ref_euler_rad: f3([out.attitude_setpoint.roll_rad, out.attitude_setpoint.pitch_rad, out.reference.yaw_rad]),
        ref_body_rates_radps: f3(out.rate_setpoint.angular_velocity_body_radps.into()),
        loss_estimate: f4(out.loss_estimate),
        fdi_jump_degps: out.fdi.rate_jump_radps.map(|x| f64::from(x.to_degrees())),
        emergency_phase: f64::from(out.emergency.phase as u8),
        emergency_reason: f64::from(out.emergency.reason as u8),
        site_m: out.emergency.site_world_m.map_or([f64::NAN; 2], |p| [f64::from(p.x), f64::from(p.y)]),
        site_report: out.emergency.site_report.map_or(f64::NAN, f64::from),
    }
}

/// What one step of the flight code computed that a run keeps: the
/// record's flight columns and what the summary counts. The simulation's
/// own flight code and a flight computer outside it (hardware in the loop,
/// see `FlightComputer`) both hand it this.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightStep {
    /// The record's flight columns; `rotor_cmd_rpm` is the command the
    /// plant follows over the next period.
    pub record: FlightRecord,
    /// Rotors the mixer left at a limit.
    pub rotor_at_limit: [bool; 4],
    /// The detector's latched identification.
    pub identification: Option<Identification>,
    /// Whether a second faulty rotor is confirmed.
    pub second_fault: bool,
    /// The second faulty rotor, once named.
    pub second_rotor: Option<SecondRotor>,
    /// The emergency logic's phase.
    pub emergency_phase: Phase,
    /// The site it flies to, or the safe crash's target `[m]`.
    pub site_world_m: Option<[f32; 2]>,
    /// That site's clearance `[m]`.
    pub site_clearance_m: Option<f32>,
}

impl FlightStep {
    /// What a run keeps of a flight-code output.
    pub fn of(out: &CascadeOutput) -> Self {
        FlightStep {
            record: flight_record(out),
            rotor_at_limit: out.mixer.saturation.rotor_at_limit,
            identification: out.fdi.identification,
            second_fault: out.fdi.second_fault,
            second_rotor: out.fdi.second_rotor,
            emergency_phase: out.emergency.phase,
            site_world_m: out.emergency.site_world_m.map(|p| [p.x, p.y]),
            site_clearance_m: out.emergency.site_clearance_m,
        }
    }
}

/// One control instant as the plant loop hands it over.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ControlInstant<'a> {
    /// The telemetry record of the instant.
    pub record: Record,
    /// Tilt of the body z axis from the vertical `[deg]`.
    pub tilt_deg: f64,
    /// Whether the vehicle rests on the ground.
    pub on_ground: bool,
    /// The flight code's step, when the flight code flies.
    pub flight: Option<&'a FlightStep>,
}

/// What the emergency logic did, for the summary.
#[derive(Clone, Copy, Debug, Default)]
struct LandingTracker {
    /// When it left the nominal phase `[s]`.
    since_s: Option<f64>,
    outcome: LandingOutcome,
    site_m: Option<[f64; 2]>,
    clearance_m: Option<f64>,
}

impl LandingTracker {
    /// Follows the emergency logic's phases.
    fn update(&mut self, step: &FlightStep, t_s: f64) {
        if step.emergency_phase == Phase::Nominal {
            return;
        }
        self.since_s = self.since_s.or(Some(t_s));
        if let Some(site) = step.site_world_m {
            self.site_m = Some(site.map(f64::from));
            self.clearance_m = step.site_clearance_m.map(f64::from);
        }
        self.outcome = match step.emergency_phase {
            Phase::Landed => LandingOutcome::Landed,
            Phase::SafeCrash => LandingOutcome::SafeCrash,
            _ => LandingOutcome::None,
        };
    }
}

/// Running sums for the summary's tracking figures.
#[derive(Clone, Copy, Debug, Default)]
struct TrackingSums {
    records: u64,
    squared_error_m2: f64,
    max_error_m: f64,
    max_tilt_deg: f64,
    last_error_m: f64,
}

/// The latest record and the summary's running figures.
#[derive(Clone, Debug)]
pub(crate) struct Recorder {
    latest: Record,
    latest_on_ground: bool,
    fdi: FdiSummary,
    /// `None` for a controller without a reference (the open loop).
    tracking: Option<TrackingSums>,
    landing: LandingTracker,
    touchdowns: Vec<Touchdown>,
    saturated_s: [f64; 4],
    /// The vehicle's mass, for the touchdown's energy `[kg]`.
    mass_kg: f64,
    /// Records, summed horizontal wind speed and the wind's maxima.
    wind_records: u64,
    wind_speed_sum_mps: f64,
    wind: WindSummary,
}

impl Recorder {
    /// A recorder with nothing recorded; `tracks_reference` when the
    /// controller follows a reference whose tracking the summary measures;
    /// `mass_kg` the vehicle's mass.
    pub fn new(tracks_reference: bool, mass_kg: f64) -> Self {
        Recorder {
            mass_kg,
            latest: Record::default(),
            latest_on_ground: false,
            fdi: FdiSummary::default(),
            tracking: tracks_reference.then(TrackingSums::default),
            landing: LandingTracker::default(),
            touchdowns: Vec::new(),
            saturated_s: [0.0; 4],
            wind_records: 0,
            wind_speed_sum_mps: 0.0,
            wind: WindSummary::default(),
        }
    }

    /// The latest record accepted.
    pub fn latest(&self) -> &Record {
        &self.latest
    }

    /// Takes a control instant into the record and the summary. Returns
    /// false, keeping nothing of it, when it holds a non-finite number
    /// where a value was computed or would make one in the summary: the
    /// run must then end as a numerical failure.
    pub fn accept(&mut self, instant: &ControlInstant<'_>) -> bool {
        let record = &instant.record;
        let tracking = match self.tracking {
            Some(sums) => match tracked(sums, record, instant.tilt_deg) {
                Some(next) => Some(next),
                None => return false,
            },
            None => None,
        };
        if !record_is_finite(record, instant.flight) {
            return false;
        }
        let t_s = record.truth.t_s;
        if let Some(step) = instant.flight {
            self.landing.update(step, t_s);
            self.take_fdi(step, t_s);
        }
        self.tracking = tracking;
        let [east, north, _] = record.wind_mps;
        let speed = libm::sqrt(east * east + north * north);
        self.wind_records += 1;
        self.wind_speed_sum_mps += speed;
        self.wind.max_speed_mps = self.wind.max_speed_mps.max(speed);
        self.wind.max_airspeed_mps = self.wind.max_airspeed_mps.max(record.airspeed_mps());
        self.latest = *record;
        self.latest_on_ground = instant.on_ground;
        true
    }

    /// Follows the detector's first identification and a second rotor.
    fn take_fdi(&mut self, step: &FlightStep, t_s: f64) {
        if let Some(identification) = step.identification {
            // The time is the first detection's; the loss follows its refinement.
            self.fdi = FdiSummary {
                detected: true,
                rotor: Some(identification.rotor),
                loss: Some(f64::from(identification.loss)),
                loss_at_detection: Some(f64::from(identification.loss_at_detection)),
                time_s: self.fdi.time_s.or(Some(t_s)),
                ..self.fdi
            };
        }
        // Only a confirmed second rotor counts: one named with the first in
        // the same jump may still be dropped.
        if step.second_fault {
            self.fdi.second_fault = true;
            if let Some(second) = step.second_rotor {
                self.fdi.second_rotor = Some(second.rotor);
                self.fdi.second_loss = Some(f64::from(second.loss));
            }
        }
    }

    /// Adds a contact with the ground coming from the air.
    pub fn add_touchdown(&mut self, touchdown: Touchdown) {
        self.touchdowns.push(touchdown);
    }

    /// Adds one control period during which `rotor` was at a speed limit.
    pub fn add_saturated(&mut self, rotor: usize, period_s: f64) {
        self.saturated_s[rotor] += period_s;
    }

    /// The summary of the run so far, ended for `end_reason` (`None` while
    /// it runs); `map` is the true ground map, when there is one.
    pub fn summary(&self, end_reason: Option<EndReason>, map: Option<&GroundMap>) -> Summary {
        let truth = self.latest.truth;
        Summary {
            crashed: end_reason == Some(EndReason::Crashed),
            end_reason: end_reason.unwrap_or(EndReason::Running),
            duration_s: truth.t_s,
            final_state: FinalState { truth, on_ground: self.latest_on_ground },
            touchdowns: self.touchdowns.clone(),
            saturated_s: self.saturated_s,
            fdi: self.fdi,
            tracking: self.tracking.map(|sums| Tracking {
                rms_position_error_m: libm::sqrt(sums.squared_error_m2 / sums.records.max(1) as f64),
                max_position_error_m: sums.max_error_m,
                max_tilt_deg: sums.max_tilt_deg,
                final_position_error_m: sums.last_error_m,
            }),
            landing: self.landing_summary(end_reason, map),
            wind: WindSummary {
                mean_speed_mps: self.wind_speed_sum_mps / self.wind_records.max(1) as f64,
                ..self.wind
            },
        }
    }

    /// The summary's landing figures so far.
    fn landing_summary(&self, end_reason: Option<EndReason>, map: Option<&GroundMap>) -> LandingSummary {
        let landing = &self.landing;
        let Some(since_s) = landing.since_s else { return LandingSummary::default() };
        let touchdown = self.touchdowns.iter().find(|t| t.t_s >= since_s);
        // Measured where the vehicle met the ground: a bounce or a slide
        // afterwards does not move the landing.
        let nearest_obstacle_m = match (map, touchdown) {
            (Some(map), Some(t)) => Some(map.nearest_obstacle_m(t.position_m[0], t.position_m[1])),
            _ => None,
        };
        let outcome = match landing.outcome {
            LandingOutcome::Landed if end_reason == Some(EndReason::Crashed) => LandingOutcome::None,
            outcome => outcome,
        };
        LandingSummary {
            outcome,
            site_x_m: landing.site_m.map(|p| p[0]),
            site_y_m: landing.site_m.map(|p| p[1]),
            clearance_m: landing.clearance_m,
            touchdown_speed_mps: touchdown.map(|t| t.speed_mps),
            touchdown_tilt_deg: touchdown.map(|t| t.tilt_deg),
            touchdown_energy_j: touchdown.map(|t| 0.5 * self.mass_kg * t.speed_mps * t.speed_mps),
            nearest_obstacle_m: nearest_obstacle_m.filter(|d| d.is_finite()),
        }
    }
}

/// The tracking sums with one more instant, `None` if one would be
/// non-finite.
fn tracked(sums: TrackingSums, record: &Record, tilt_deg: f64) -> Option<TrackingSums> {
    let reference = Vec3::from(record.flight.ref_position_m);
    let error_m = (Vec3::from(record.truth.position_m) - reference).norm();
    let next = TrackingSums {
        records: sums.records + 1,
        squared_error_m2: sums.squared_error_m2 + error_m * error_m,
        max_error_m: sums.max_error_m.max(error_m),
        max_tilt_deg: sums.max_tilt_deg.max(tilt_deg),
        last_error_m: error_m,
    };
    let finite = [next.squared_error_m2, next.max_error_m, next.max_tilt_deg, next.last_error_m];
    finite.iter().all(|x| x.is_finite()).then_some(next)
}

/// True when every value of the record that was computed is finite: the
/// true state and the sensors always, the flight code's values when it
/// flies (its site may be absent), and the rotor command of the open loop,
/// which computes nothing else (the rest of its record is the `NaN` that
/// means "no value"). Without the flight code's output, the record's
/// flight part is the open loop's.
fn record_is_finite(record: &Record, flight_step: Option<&FlightStep>) -> bool {
    let finite = |values: &[f64]| values.iter().all(|x| x.is_finite());
    let truth = &record.truth;
    let plant = [
        &truth.position_m[..],
        &truth.velocity_mps,
        &truth.euler_rad,
        &truth.body_rates_radps,
        &truth.rotor_speeds_rpm,
        &record.rotor_losses,
        &record.gyro_radps,
        &record.accel_mps2,
        &record.wind_mps,
        &record.flight.rotor_cmd_rpm,
    ];
    if !finite(&[truth.t_s]) || !plant.iter().all(|values| finite(values)) {
        return false;
    }
    let Some(step) = flight_step else { return true };
    let flight = &record.flight;
    let computed = [
        &flight.est_position_m[..],
        &flight.est_velocity_mps,
        &flight.est_euler_rad,
        &flight.est_body_rates_radps,
        &flight.est_rotor_speeds_rpm,
        &flight.virtual_inputs,
        &flight.ref_position_m,
        &flight.ref_euler_rad,
        &flight.ref_body_rates_radps,
        &flight.loss_estimate,
        &flight.fdi_jump_degps,
    ];
    let site = step.site_world_m.is_none_or(|p| p.iter().all(|x| x.is_finite()));
    let clearance = step.site_clearance_m.is_none_or(f32::is_finite);
    let identification = step.identification.is_none_or(|i| i.loss.is_finite() && i.loss_at_detection.is_finite());
    let second = step.second_rotor.is_none_or(|s| s.loss.is_finite());
    computed.iter().all(|values| finite(values)) && site && clearance && identification && second
}
