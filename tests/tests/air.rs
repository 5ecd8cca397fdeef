//! The detector in real air: seeded campaigns of the closed loop with every
//! aerodynamic term on, a steady wind and Dryden turbulence, and with the
//! flight code's model of the vehicle deliberately wrong (`[model_error]`).
//! Each campaign has a short version here and a long one, `#[ignore]`d:
//! `cargo test --release -p quadftc-tests --test air -- --ignored --nocapture`
//! (the figures docs/paper.md quotes).

use quadftc_flight::emergency::{Phase, TransitionReason};
use quadftc_sim::aero::AeroSettings;
use quadftc_sim::fault::Fault;
use quadftc_sim::model_error::{Belief, ModelError};
use quadftc_sim::rng::Rng;
use quadftc_sim::telemetry::{LandingOutcome, Summary};
use quadftc_sim::wind::{TurbulenceLevel, WindSettings};
use quadftc_sim::{Scenario, Simulation, preset};

/// The trajectories of a false-alarm campaign: hover and maneuvers.
const TRAJECTORIES: [&str; 4] = ["hover", "waypoints", "helix", "paper-fig5-0pct"];

/// Length of one false-alarm flight `[s]` (the longest a scenario may be).
const FLIGHT_S: f64 = 600.0;

/// The air of a campaign: every aerodynamic term, a 5 m/s wind from the
/// west at 10 m, and the turbulence level.
fn in_air(scenario: &mut Scenario, turbulence: TurbulenceLevel) {
    scenario.aero = Some(AeroSettings::all_on());
    scenario.wind = Some(WindSettings { speed_mps: 5.0, from_deg: 270.0, turbulence, ..WindSettings::default() });
}

/// Runs a scenario to its end without keeping its records.
fn fly(scenario: Scenario) -> Summary {
    let mut simulation = Simulation::new(scenario).expect("a valid scenario");
    while simulation.step().is_some() {}
    simulation.summary()
}

/// False alarms over `flights` fault-free flights of [`FLIGHT_S`], on two
/// threads: the flights with a detection, and the simulated hours.
fn false_alarms(turbulence: TurbulenceLevel, model_error: bool, flights: u64, seed_base: u64) -> (u64, f64) {
    let flight = |k: u64| {
        let name = TRAJECTORIES[(k % 4) as usize];
        let mut scenario = preset(name).expect("preset");
        scenario.seed = seed_base + k;
        scenario.duration_s = FLIGHT_S;
        scenario.faults.clear();
        in_air(&mut scenario, turbulence);
        if model_error {
            scenario.model_error = Some(wrong_model(seed_base + k));
        }
        let summary = fly(scenario);
        assert!(!summary.crashed, "{name}, seed {}: crashed", seed_base + k);
        if summary.fdi.detected {
            println!("  false alarm: {name}, seed {}: {:?}", seed_base + k, summary.fdi);
        }
        if (k + 1).is_multiple_of(20) {
            println!("  {turbulence:?}: flight {} of {flights} done", k + 1);
        }
        u64::from(summary.fdi.detected)
    };
    let alarms = std::thread::scope(|scope| {
        let workers: Vec<_> =
            (0..2).map(|half| scope.spawn(move || (half..flights).step_by(2).map(flight).sum::<u64>())).collect();
        workers.into_iter().map(|w| w.join().expect("worker")).sum()
    });
    (alarms, flights as f64 * FLIGHT_S / 3600.0)
}

/// Simulated hours of a long campaign: `variable` in the environment, or `default`.
fn campaign_hours(variable: &str, default: f64) -> f64 {
    std::env::var(variable).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Two control periods, with room for the f64 times `[s]`.
const TWO_PERIODS_S: f64 = 0.0201;

/// One detection case's outcome.
#[derive(Debug)]
struct Outcome {
    seed: u64,
    rotor: u8,
    loss: f64,
    /// The refined estimate f̂; NaN when none.
    estimate: f64,
    right_rotor: bool,
    /// From the fault to the detection `[s]`; infinite when none.
    delay_s: f64,
    /// |f̂ − f| of the refined estimate.
    loss_error: f64,
}

/// Detection of `cases` seeded losses of 20-50 % on each rotor in turn, at
/// a time within a period chosen by the seed, in hover at 12 m.
fn detections(turbulence: TurbulenceLevel, model_error: bool, cases: u64, seed_base: u64) -> Vec<Outcome> {
    let case = |k: u64| {
        let seed = seed_base + k;
        let rotor = (k % 4) as u8 + 1;
        let loss = [0.2, 0.3, 0.4, 0.5][(k / 4 % 4) as usize];
        // 5-6 s, anywhere within a control period.
        let at_s = 5.0 + (seed.wrapping_mul(0x9E37_79B9) % 1000) as f64 * 0.001;
        let mut scenario = preset("hover").expect("preset");
        scenario.seed = seed;
        scenario.duration_s = at_s + 3.0;
        scenario.initial.position_m[2] = 12.0;
        scenario.faults = vec![Fault { rotor, loss, at_s, ramp_s: 0.0 }];
        in_air(&mut scenario, turbulence);
        if model_error {
            scenario.model_error = Some(wrong_model(seed));
        }
        let fdi = fly(scenario).fdi;
        Outcome {
            seed,
            rotor,
            loss,
            estimate: fdi.loss.unwrap_or(f64::NAN),
            right_rotor: fdi.rotor == Some(rotor),
            delay_s: fdi.time_s.map_or(f64::INFINITY, |t| t - at_s),
            loss_error: fdi.loss.map_or(f64::INFINITY, |f| (f - loss).abs()),
        }
    };
    // Two threads, each on every other case; the outcomes in case order.
    let halves: Vec<Vec<Outcome>> = std::thread::scope(|scope| {
        let workers: Vec<_> =
            (0..2).map(|half| scope.spawn(move || (half..cases).step_by(2).map(case).collect())).collect();
        workers.into_iter().map(|w| w.join().expect("worker")).collect()
    });
    let mut outcomes: Vec<Outcome> = halves.into_iter().flatten().collect();
    outcomes.sort_by_key(|o| o.seed);
    outcomes
}

/// The model errors, each sign drawn from the seed: ±10 % on mass,
/// b, d and each moment of inertia, +50 % on τ, and a ±3 % spread of the
/// plant's rotors.
fn wrong_model(seed: u64) -> ModelError {
    let sign = |bit: u32| if (seed.wrapping_mul(0x2545_F491_4F6C_DD1D) >> (20 + bit)) & 1 == 0 { 0.9 } else { 1.1 };
    ModelError {
        mass_kg: Belief::Factor(sign(0)),
        thrust_coefficient: Belief::Factor(sign(1)),
        drag_coefficient: Belief::Factor(sign(2)),
        inertia_kgm2: Belief::Factor([sign(3), sign(4), sign(5)]),
        motor_time_constant_s: Belief::Factor(1.5),
        rotor_spread: 0.03,
    }
}

/// Prints and returns the fractions (identified within two periods with
/// |f̂ − f| ≤ 0.05, right rotor within two periods), with the worst delay
/// and error, the worst case, and the detections before the fault (false
/// alarms, which latch before the real fault).
fn report(label: &str, outcomes: &[Outcome]) -> (f64, f64) {
    let n = outcomes.len() as f64;
    let in_time = |o: &&Outcome| o.right_rotor && o.delay_s <= TWO_PERIODS_S;
    let good = outcomes.iter().filter(in_time).filter(|o| o.loss_error <= 0.05).count();
    let right = outcomes.iter().filter(in_time).count();
    let identified: Vec<&Outcome> = outcomes.iter().filter(|o| o.right_rotor).collect();
    let early = outcomes.iter().filter(|o| o.delay_s < 0.0).count();
    let worst_delay = identified.iter().map(|o| o.delay_s).fold(0.0, f64::max);
    let worst = identified.iter().max_by(|a, b| a.loss_error.total_cmp(&b.loss_error));
    let worst_error = worst.map_or(0.0, |o| o.loss_error);
    let mean_error = identified.iter().map(|o| o.loss_error).sum::<f64>() / identified.len().max(1) as f64;
    println!(
        "{label}: {good}/{} within two periods and 0.05, right rotor within two periods {right}/{}; \
         worst delay {worst_delay:.3} s, \
         |f̂ − f| mean {mean_error:.4} worst {worst_error:.4}; detected before the fault {early}",
        outcomes.len(),
        outcomes.len()
    );
    if let Some(o) = worst {
        println!("  worst: seed {}, rotor {}, loss {}, estimate {:.4}", o.seed, o.rotor, o.loss, o.estimate);
    }
    (good as f64 / n, right as f64 / n)
}

#[test]
fn no_false_alarm_in_an_hour_of_light_turbulence() {
    let (alarms, hours) = false_alarms(TurbulenceLevel::Light, false, 6, 40_000);
    println!("light: {alarms} false alarms in {hours} h");
    assert_eq!(alarms, 0);
}

#[test]
fn no_false_alarm_in_an_hour_of_light_turbulence_with_a_wrong_model() {
    let (alarms, hours) = false_alarms(TurbulenceLevel::Light, true, 6, 45_000);
    println!("light, model errors: {alarms} false alarms in {hours} h");
    assert_eq!(alarms, 0);
}

#[test]
fn losses_of_twenty_percent_or_more_are_identified_in_light_turbulence() {
    let (good, right) = report("light", &detections(TurbulenceLevel::Light, false, 16, 50_000));
    assert!(good >= 0.99 && right >= 0.99, "{good} {right}");
}

/// The wrong model moves eq. (27)'s estimate by up to 0.1 for a 0.5 loss;
/// the trim check brings it back within 0.05.
#[test]
fn losses_are_identified_within_five_percent_with_a_wrong_model() {
    let (good, right) = report("light, model errors", &detections(TurbulenceLevel::Light, true, 32, 55_000));
    assert!(good >= 0.99 && right >= 0.99, "{good} {right}");
}

/// 100 h of light and 20 h of moderate turbulence, and 20 h of light
/// turbulence with the wrong model (12 minutes on two shared cores);
/// `QUADFTC_LIGHT_HOURS`, `QUADFTC_MODERATE_HOURS` and
/// `QUADFTC_MODEL_ERROR_HOURS` change the hours.
#[test]
#[ignore = "long campaign: run with --ignored"]
fn campaign_false_alarms() {
    let levels = [
        (TurbulenceLevel::Light, false, campaign_hours("QUADFTC_LIGHT_HOURS", 100.0), 100_000),
        (TurbulenceLevel::Moderate, false, campaign_hours("QUADFTC_MODERATE_HOURS", 20.0), 200_000),
        (TurbulenceLevel::Light, true, campaign_hours("QUADFTC_MODEL_ERROR_HOURS", 20.0), 700_000),
    ];
    for (level, model_error, hours, base) in levels {
        let flights = (hours * 3600.0 / FLIGHT_S).ceil() as u64;
        let (alarms, hours) = false_alarms(level, model_error, flights, base);
        let model = if model_error { ", model errors" } else { "" };
        println!("{level:?}{model}: {alarms} false alarms in {hours} h");
    }
}

#[test]
#[ignore = "long campaign: run with --ignored"]
fn campaign_detection() {
    report("light", &detections(TurbulenceLevel::Light, false, 400, 300_000));
    report("moderate", &detections(TurbulenceLevel::Moderate, false, 400, 400_000));
}

#[test]
#[ignore = "long campaign: run with --ignored"]
fn campaign_detection_model_errors() {
    report("light, model errors", &detections(TurbulenceLevel::Light, true, 400, 500_000));
    report("steady wind, model errors", &detections(TurbulenceLevel::None, true, 400, 600_000));
}

/// How a windy landing went beyond its summary, from its telemetry: what
/// tells the failures apart.
#[derive(Clone, Copy, Debug, Default)]
struct Course {
    /// From the identification to the attitude counting as settled `[s]`.
    settle_s: Option<f64>,
    /// Times a newer report moved the site.
    site_changes: u32,
    /// Time the final descent's reference stood still low over the site,
    /// waiting for a lull `[s]`.
    waited_s: f64,
    /// The emergency phase at the end.
    last_phase: Option<Phase>,
}

/// One emergency-landing world of `tests/tests/aela.rs` (the aela-land
/// preset, world `world`, a loss of 10-50 % on one rotor at 2-10 s drawn as
/// there) flown in light turbulence with every aerodynamic term and a
/// 5 m/s wind: the summary once landed (and two seconds more), or at the
/// end, and the course.
fn windy_landing(world: u64) -> (Summary, Course) {
    let mut rng = Rng::new(world, 7_000);
    let rotor = 1 + (rng.next_u64() % 4) as u8;
    let loss = 0.1 + 0.4 * rng.uniform_open();
    let at_s = 2.0 + 8.0 * rng.uniform_open();
    let mut scenario = preset("aela-land").expect("preset");
    scenario.seed = world;
    scenario.world.as_mut().expect("aela-land has a world").seed = world;
    scenario.faults = vec![Fault { rotor, loss, at_s, ramp_s: 0.0 }];
    scenario.duration_s = 90.0;
    in_air(&mut scenario, TurbulenceLevel::Light);
    let control_period_s = scenario.control_period_s;
    let mut simulation = Simulation::new(scenario).expect("a valid scenario");
    let mut landed_at_s = None;
    let mut course = Course::default();
    let (mut identified_s, mut previous) = (None, None::<(Phase, f64)>);
    while let Some(record) = simulation.step() {
        let flight = &record.flight;
        let phase = Phase::from_code(flight.emergency_phase as u8);
        let reason = TransitionReason::from_code(flight.emergency_reason as u8);
        if let (Some(phase), Some((before, reference_z_m))) = (phase, previous) {
            if phase == Phase::FaultDetected && before == Phase::Nominal {
                identified_s = Some(record.truth.t_s);
            }
            if phase == Phase::Stabilised && before == Phase::FaultDetected {
                course.settle_s = course.settle_s.or(identified_s.map(|at| record.truth.t_s - at));
            }
            if phase == Phase::SiteSelected
                && before != Phase::SiteSelected
                && reason == Some(TransitionReason::SiteChanged)
            {
                course.site_changes += 1;
            }
            let still = flight.ref_position_m[2] == reference_z_m;
            if phase == Phase::Descending && before == Phase::Descending && still && reference_z_m < 1.0 {
                course.waited_s += control_period_s;
            }
        }
        course.last_phase = phase;
        previous = phase.map(|p| (p, flight.ref_position_m[2]));
        let t_s = simulation.time_s();
        if landed_at_s.is_none() && (t_s * 10.0).round() % 10.0 == 0.0 {
            landed_at_s = (simulation.summary().landing.outcome == LandingOutcome::Landed).then_some(t_s);
        }
        if landed_at_s.is_some_and(|at| t_s > at + 2.0) {
            break;
        }
    }
    (simulation.summary(), course)
}

/// Why a windy landing did not land on a free site, the classes of the
/// campaign's tally: the aela test's targets (touchdown under 0.5 m/s
/// and 10°, more than the vehicle's 0.4 m from any obstacle or person), or
/// None when it met them.
fn failure(s: &Summary) -> Option<&'static str> {
    let l = &s.landing;
    let (Some(speed), Some(tilt)) = (l.touchdown_speed_mps, l.touchdown_tilt_deg) else {
        return Some("never touched down");
    };
    let free = l.outcome == LandingOutcome::Landed && !s.crashed && l.nearest_obstacle_m.is_some_and(|d| d > 0.4);
    Some(match () {
        _ if speed >= 1.0 => "hit the ground at 1 m/s or more",
        _ if tilt >= 10.0 => "touched down tilted 10° or more",
        _ if speed >= 0.5 => "touched down at 0.5-1 m/s",
        _ if !free => "crashed or landed elsewhere",
        _ => return None,
    })
}

/// Flies `worlds` windy landings on two threads and prints the figures:
/// the fraction landed on a free site, with the mean and worst touchdown,
/// and each failure's class with its course.
fn windy_landings(worlds: std::ops::RangeInclusive<u64>) -> f64 {
    let all: Vec<u64> = worlds.collect();
    let flown: Vec<(u64, Summary, Course)> = std::thread::scope(|scope| {
        let halves: Vec<_> = all
            .chunks(all.len().div_ceil(2))
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&w| {
                            let (summary, course) = windy_landing(w);
                            (w, summary, course)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        halves.into_iter().flat_map(|h| h.join().expect("worker")).collect()
    });
    let landed: Vec<&Summary> = flown.iter().map(|(_, s, _)| s).filter(|s| failure(s).is_none()).collect();
    let speeds: Vec<f64> = landed.iter().filter_map(|s| s.landing.touchdown_speed_mps).collect();
    let tilts: Vec<f64> = landed.iter().filter_map(|s| s.landing.touchdown_tilt_deg).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    println!(
        "windy landings: {}/{} on a free site; touchdown speed mean {:.3} worst {:.3} m/s, tilt mean {:.2} worst {:.2}°",
        landed.len(),
        flown.len(),
        mean(&speeds),
        worst(&speeds),
        mean(&tilts),
        worst(&tilts)
    );
    let mut tally: Vec<(&str, u32)> = Vec::new();
    for (world, s, course) in &flown {
        let Some(class) = failure(s) else { continue };
        match tally.iter_mut().find(|(c, _)| *c == class) {
            Some((_, n)) => *n += 1,
            None => tally.push((class, 1)),
        }
        let l = &s.landing;
        println!(
            "  world {world}: {class}; settled {} after the fault, {} site changes, waited {:.1} s for a lull, \
             last phase {}; rotor {:?} loss {:.3}, second fault {:?}; touchdown {:.3} m/s, {:.1}°, {:?}",
            course.settle_s.map_or("never".into(), |t| format!("{t:.1} s")),
            course.site_changes,
            course.waited_s,
            course.last_phase.map_or("?", Phase::name),
            s.fdi.rotor,
            s.fdi.loss.unwrap_or(f64::NAN),
            s.fdi.second_rotor,
            l.touchdown_speed_mps.unwrap_or(f64::NAN),
            l.touchdown_tilt_deg.unwrap_or(f64::NAN),
            s.end_reason
        );
    }
    println!("  failures: {tally:?}");
    landed.len() as f64 / flown.len() as f64
}

/// The short version: the first 40 of those worlds, of which all 40 land on a
/// free site, held to a floor two below that (not to the target): it
/// fails when the damaged vehicle's tilt limit cuts its lean into the wind
/// again (`PositionGains::max_maneuver_tilt_rad`), which left 31 of the
/// 200, or when the final descent no longer waits low for a lull
/// (`EmergencyConfig::lull_height_m`), which left 21 of these 40.
#[test]
fn a_damaged_vehicle_leaning_into_the_wind_lands_in_more_windy_worlds() {
    let landed = windy_landings(1..=40);
    assert!(landed >= 0.95, "{landed}");
}

/// The 200 worlds of `tests/tests/aela.rs` in light turbulence and a 5 m/s
/// wind: the share landed on a free site (the aela test's targets at the
/// touchdown, under 0.5 m/s and 10°, more than 0.4 m from any obstacle or
/// person), held to the target of at least 95 %; 195 of 200 land
/// (docs/paper.md "The detector under them"). Ignored as the long campaign.
#[test]
#[ignore = "long campaign: run with --ignored"]
fn campaign_windy_landings() {
    let landed = windy_landings(1..=200);
    assert!(landed >= 0.95, "{landed}");
}

/// Six of the windy worlds whose faulty rotor (0.42-0.49 lost) is held at
/// its top speed leaning into the wind: the yaw-keeping landing had no
/// authority left and each hit the ground at 3.5-7.4 m/s. Judged by that
/// rotor's saturation in flight (`EmergencyConfig::saturated_share_for_relaxed`),
/// yaw is given up for the relaxed hover's room and each touches down
/// under 1 m/s.
#[test]
fn a_faulty_rotor_held_at_its_top_speed_in_the_wind_touches_down_slowly() {
    let worlds = [23, 48, 63, 64, 164, 170];
    let summaries: Vec<(u64, Summary)> = std::thread::scope(|scope| {
        let halves: Vec<_> = worlds
            .chunks(3)
            .map(|chunk| scope.spawn(move || chunk.iter().map(|&w| (w, windy_landing(w).0)).collect::<Vec<_>>()))
            .collect();
        halves.into_iter().flat_map(|h| h.join().expect("worker")).collect()
    });
    for (world, summary) in &summaries {
        let landing = &summary.landing;
        println!(
            "world {world}: {:?} at {:?} m/s, {:?}°",
            landing.outcome, landing.touchdown_speed_mps, landing.touchdown_tilt_deg
        );
        assert!(
            landing.outcome == LandingOutcome::Landed && landing.touchdown_speed_mps.is_some_and(|v| v < 1.0),
            "world {world}: {:?}",
            landing
        );
    }
}
