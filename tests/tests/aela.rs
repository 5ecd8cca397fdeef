//! The autonomous emergency landing architecture of section 2
//! (Fig. 1): a damaged vehicle finds a free site with its camera and the
//! companion computer, flies there and lands; one it cannot control is cut
//! down over the emptiest area in view. `cargo test -p quadftc-tests --test
//! aela -- --nocapture` prints the measured figures.

use quadftc_flight::emergency::{EmergencyConfig, Phase, TransitionReason};
use quadftc_sim::fault::Fault;
use quadftc_sim::rng::Rng;
use quadftc_sim::telemetry::LandingOutcome;
use quadftc_sim::world::{Ground, GroundMap};
use quadftc_sim::{Scenario, Simulation, Summary, preset};

/// Radius of the vehicle with its propellers, the detector's default `[m]`.
const VEHICLE_RADIUS_M: f64 = 0.4;

/// The emergency landing's touchdown targets (docs/paper.md).
const MAX_TOUCHDOWN_SPEED_MPS: f64 = 0.5;
const MAX_TOUCHDOWN_TILT_DEG: f64 = 10.0;

/// The aela-land preset over world `world_seed` with `faults` instead of its own.
fn scenario(world_seed: u64, faults: Vec<Fault>) -> Scenario {
    let mut scenario = preset("aela-land").expect("aela-land");
    scenario.seed = world_seed;
    scenario.world.as_mut().expect("aela-land has a world").seed = world_seed;
    scenario.faults = faults;
    scenario.duration_s = 90.0;
    scenario
}

fn fault(rotor: u8, loss: f64, at_s: f64) -> Fault {
    Fault { rotor, loss, at_s, ramp_s: 0.0 }
}

/// Runs until the emergency logic has landed (and two seconds more, so the
/// summary holds the rest after the touchdown) or the run ends; the summary,
/// the reason the first record of the safe crash gives, if there is one,
/// and how the vehicle flew while a safe crash steered.
fn fly(scenario: &Scenario) -> (Summary, Option<TransitionReason>, Steering) {
    let mut simulation = Simulation::new(scenario.clone()).expect("valid scenario");
    let mut landed_at_s = None;
    let mut safe_crash_reason = None;
    let mut steering = Steering::default();
    while let Some(record) = simulation.step() {
        let (phase, reason) = codes(&record);
        if phase == Some(Phase::SafeCrash) {
            safe_crash_reason = safe_crash_reason.or(reason);
            if !matches!(reason, Some(TransitionReason::MotorsCut | TransitionReason::ControlLost)) {
                steering.add(&record.truth);
            } else if steering.cut.is_none() {
                let falling = -record.truth.velocity_mps[2] > f64::from(EmergencyConfig::default().safe_crash_sink_mps);
                steering.cut = Some(Cut { height_m: record.truth.position_m[2], reason, falling });
            }
        }
        let t_s = simulation.time_s();
        if (t_s * 10.0).round() % 10.0 == 0.0 && landed_at_s.is_none() {
            let outcome = simulation.summary().landing.outcome;
            if outcome == LandingOutcome::Landed {
                landed_at_s = Some(t_s);
            }
        }
        if landed_at_s.is_some_and(|at| t_s > at + 2.0) {
            break;
        }
    }
    (simulation.summary(), safe_crash_reason, steering)
}

/// The emergency phase and reason a record carries.
fn codes(record: &quadftc_sim::Record) -> (Option<Phase>, Option<TransitionReason>) {
    let code = |v: f64| (v.is_finite() && (0.0..=255.0).contains(&v)).then_some(v as u8);
    (
        code(record.flight.emergency_phase).and_then(Phase::from_code),
        code(record.flight.emergency_reason).and_then(TransitionReason::from_code),
    )
}

/// The largest yaw rate, sink rate and tilt while a safe crash steered,
/// before the cut.
#[derive(Clone, Copy, Debug, Default)]
struct Steering {
    max_yaw_rate_radps: f64,
    max_sink_mps: f64,
    max_tilt_deg: f64,
    /// The motor cut, if there was one.
    cut: Option<Cut>,
}

/// Where and why the motors were cut.
#[derive(Clone, Copy, Debug)]
struct Cut {
    /// True height at the cut `[m]`.
    height_m: f64,
    reason: Option<TransitionReason>,
    /// Sinking faster than the safe crash's limit at the cut: the vehicle
    /// could no longer hold itself up.
    falling: bool,
}

impl Cut {
    /// True for a cut above 2 m of a vehicle that could still have
    /// descended under control (not a lost control, not a fall).
    fn too_high(&self) -> bool {
        self.height_m > 2.0 && self.reason == Some(TransitionReason::MotorsCut) && !self.falling
    }
}

impl Steering {
    fn add(&mut self, truth: &quadftc_sim::telemetry::TrueState) {
        let [roll, pitch, _] = truth.euler_rad;
        self.max_yaw_rate_radps = self.max_yaw_rate_radps.max(truth.body_rates_radps[2].abs());
        self.max_sink_mps = self.max_sink_mps.max(-truth.velocity_mps[2]);
        self.max_tilt_deg = self.max_tilt_deg.max((roll.cos() * pitch.cos()).clamp(-1.0, 1.0).acos().to_degrees());
    }

    fn worst(self, other: Steering) -> Steering {
        Steering {
            max_yaw_rate_radps: self.max_yaw_rate_radps.max(other.max_yaw_rate_radps),
            max_sink_mps: self.max_sink_mps.max(other.max_sink_mps),
            max_tilt_deg: self.max_tilt_deg.max(other.max_tilt_deg),
            cut: self.cut.or(other.cut),
        }
    }
}

/// Where the vehicle ended, on the true map: the ground there and the
/// distance to the nearest obstacle or person `[m]`.
fn ground_below(scenario: &Scenario, summary: &Summary) -> (Ground, f64) {
    let map = GroundMap::new(scenario.world.as_ref().expect("world"));
    let [x, y, _] = summary.final_state.truth.position_m;
    (map.ground_at(x, y), map.nearest_obstacle_m(x, y))
}

/// One world's result.
struct Outcome {
    world: u64,
    /// The fault and how the run ended, for the failure report.
    story: String,
    landed: bool,
    touched_down: bool,
    speed_mps: f64,
    tilt_deg: f64,
    ground: Ground,
    nearest_obstacle_m: f64,
    /// The motor cut of a safe crash.
    cut: Option<Cut>,
    /// The largest |f̂ − f| over the faulty rotors, f̂ as the summary names
    /// them (zero for a rotor not named).
    loss_error: f64,
    /// Whether every fault started at the same instant.
    in_one_period: bool,
}

/// The faults a campaign draws.
#[derive(Clone, Copy, Debug)]
enum Draw {
    /// One rotor losing `min_loss` to `min_loss + loss_span` `[-]`.
    SingleRotor { min_loss: f64, loss_span: f64 },
    /// Two opposite propellers gone (1 and 3, or 2 and 4): in half the
    /// worlds in the same period, in the other half the second 2-8 s after
    /// the first.
    TwoOpposite,
}

/// The faults a campaign draws, and what its touchdowns must meet.
#[derive(Clone, Copy, Debug)]
struct Campaign {
    /// The random stream of the draws.
    stream: u64,
    draw: Draw,
    /// Touchdown bounds `[m/s]`, `[deg]`.
    max_speed_mps: f64,
    max_tilt_deg: f64,
}

/// 10-50 %: the paper's range, flown keeping yaw.
const WITHIN_LIMIT: Campaign = Campaign {
    stream: 7_000,
    draw: Draw::SingleRotor { min_loss: 0.1, loss_span: 0.4 },
    max_speed_mps: MAX_TOUCHDOWN_SPEED_MPS,
    max_tilt_deg: MAX_TOUCHDOWN_TILT_DEG,
};

/// 55-100 %: beyond the survivable limit, landed in relaxed hover. The
/// spinning body leans by the equilibrium's tilt (up to 16° with a
/// propeller gone, docs/paper.md), so the bounds are the vehicle's own
/// safe touchdown, 1 m/s and 15°.
const BEYOND_LIMIT: Campaign = Campaign {
    stream: 7_100,
    draw: Draw::SingleRotor { min_loss: 0.55, loss_span: 0.45 },
    max_speed_mps: 1.0,
    max_tilt_deg: 15.0,
};

/// Two opposite propellers gone: the relaxed hover on the other two
/// (no tilt at its equilibrium, docs/paper.md), the same touchdown bounds.
const TWO_OPPOSITE: Campaign =
    Campaign { stream: 7_200, draw: Draw::TwoOpposite, max_speed_mps: 1.0, max_tilt_deg: 15.0 };

/// The faults of `draw` from `rng`, and their story for a failure report.
fn draw_faults(rng: &mut Rng, draw: Draw) -> (Vec<Fault>, String) {
    match draw {
        Draw::SingleRotor { min_loss, loss_span } => {
            let rotor = 1 + (rng.next_u64() % 4) as u8;
            let loss = min_loss + loss_span * rng.uniform_open();
            let at_s = 2.0 + 8.0 * rng.uniform_open();
            (vec![fault(rotor, loss, at_s)], format!("rotor {rotor} loss {loss:?} at {at_s:?} s"))
        }
        Draw::TwoOpposite => {
            let first = 1 + (rng.next_u64() % 4) as u8;
            let second = (first + 1) % 4 + 1;
            let at_s = 2.0 + 8.0 * rng.uniform_open();
            let after_s = if rng.next_u64().is_multiple_of(2) { 0.0 } else { 2.0 + 6.0 * rng.uniform_open() };
            let faults = vec![fault(first, 1.0, at_s), fault(second, 1.0, at_s + after_s)];
            (faults, format!("rotors {first} at {at_s:?} s and {second} {after_s:?} s later gone"))
        }
    }
}

fn campaign_case(world: u64, campaign: Campaign) -> Outcome {
    let mut rng = Rng::new(world, campaign.stream);
    let (faults, drawn) = draw_faults(&mut rng, campaign.draw);
    let scenario = scenario(world, faults);
    let (summary, crash_reason, steering) = fly(&scenario);
    let (ground, nearest_obstacle_m) = ground_below(&scenario, &summary);
    let landing = summary.landing;
    let touched_down = landing.touchdown_speed_mps.is_some();
    let speed_mps = landing.touchdown_speed_mps.unwrap_or(f64::NAN);
    let tilt_deg = landing.touchdown_tilt_deg.unwrap_or(f64::NAN);
    let landed = landing.outcome == LandingOutcome::Landed
        && !summary.crashed
        && speed_mps < campaign.max_speed_mps
        && tilt_deg < campaign.max_tilt_deg
        && !ground.is_obstacle()
        && nearest_obstacle_m > VEHICLE_RADIUS_M;
    let story = format!(
        "{drawn}; detected {:?} at {:?} s, second rotor {:?} {:?}; outcome {:?} ({crash_reason:?}); end {:?} \
         at {:.1} s",
        summary.fdi.loss,
        summary.fdi.time_s,
        summary.fdi.second_rotor,
        summary.fdi.second_loss,
        landing.outcome,
        summary.end_reason,
        summary.duration_s
    );
    let cut = steering.cut;
    let fdi = summary.fdi;
    let estimate = |rotor: u8| {
        let named = |r: Option<u8>, loss: Option<f64>| (r == Some(rotor)).then(|| loss.unwrap_or(0.0));
        named(fdi.rotor, fdi.loss).or_else(|| named(fdi.second_rotor, fdi.second_loss)).unwrap_or(0.0)
    };
    let loss_error = scenario.faults.iter().map(|f| (estimate(f.rotor) - f.loss).abs()).fold(0.0, f64::max);
    let in_one_period = scenario.faults.iter().all(|f| f.at_s == scenario.faults[0].at_s);
    Outcome {
        world,
        story,
        landed,
        touched_down,
        speed_mps,
        tilt_deg,
        ground,
        nearest_obstacle_m,
        cut,
        loss_error,
        in_one_period,
    }
}

/// The emergency landing's first target (docs/paper.md): over 200 seeded
/// worlds with a single-rotor loss of 10-50 % at a random time, the vehicle
/// lands on a free site in at least 95 % of them, never on an obstacle or a person, touchdown under 0.5 m/s
/// and 10° (paper section 2: "without colliding with human or animal").
#[test]
fn over_200_worlds_a_single_rotor_loss_lands_on_a_free_site() {
    let outcomes = fly_campaign(WITHIN_LIMIT, &(1..=200).collect::<Vec<u64>>());
    let landed = outcomes.iter().filter(|o| o.landed).count();
    let touched: Vec<&Outcome> = outcomes.iter().filter(|o| o.touched_down).collect();
    let worst_speed = touched.iter().map(|o| o.speed_mps).fold(0.0, f64::max);
    let worst_tilt = touched.iter().map(|o| o.tilt_deg).fold(0.0, f64::max);
    let nearest = touched.iter().map(|o| o.nearest_obstacle_m).fold(f64::INFINITY, f64::min);
    println!(
        "AELA, 200 worlds: landed on a free site in {landed}/200 ({:.1} %); over {} touchdowns the worst speed \
         {worst_speed:.3} m/s, the worst tilt {worst_tilt:.2}°, the nearest obstacle {nearest:.2} m",
        landed as f64 / 2.0,
        touched.len()
    );
    for o in outcomes.iter().filter(|o| !o.landed) {
        println!(
            "  world {}: not landed ({}; touched down {}, {:.3} m/s, {:.2}°, on {:?}, {:.2} m from an obstacle)",
            o.world, o.story, o.touched_down, o.speed_mps, o.tilt_deg, o.ground, o.nearest_obstacle_m
        );
    }
    for o in &touched {
        assert!(
            !o.ground.is_obstacle() && o.nearest_obstacle_m > VEHICLE_RADIUS_M,
            "world {}: on {:?}",
            o.world,
            o.ground
        );
        assert!(o.speed_mps < MAX_TOUCHDOWN_SPEED_MPS, "world {}: {} m/s", o.world, o.speed_mps);
        assert!(o.tilt_deg < MAX_TOUCHDOWN_TILT_DEG, "world {}: {}°", o.world, o.tilt_deg);
    }
    assert_no_cut_at_altitude("within the limit", &outcomes);
    assert_no_fall_with_motors_running("within the limit", &outcomes);
    assert!(landed >= 190, "landed in {landed} of 200 worlds");
}

/// Flies `worlds` of `campaign` on two threads.
fn fly_campaign(campaign: Campaign, worlds: &[u64]) -> Vec<Outcome> {
    std::thread::scope(|scope| {
        let halves: Vec<_> = worlds
            .chunks(worlds.len().div_ceil(2))
            .map(|chunk| scope.spawn(move || chunk.iter().map(|&w| campaign_case(w, campaign)).collect::<Vec<_>>()))
            .collect();
        halves.into_iter().flat_map(|h| h.join().expect("worker")).collect()
    })
}

/// Fails if a motor was cut above 2 m while the vehicle could still
/// descend under control ([`Cut::too_high`]) in any of `outcomes`.
fn assert_no_cut_at_altitude(name: &str, outcomes: &[Outcome]) {
    for o in outcomes {
        assert!(
            !o.cut.is_some_and(|c| c.too_high()),
            "{name}, world {}: cut at altitude: {:?} ({})",
            o.world,
            o.cut,
            o.story
        );
    }
}

/// The touchdown speed above which a vehicle whose motors were never cut
/// fell rather than landed `[m/s]`: the relaxed-hover landings' bound (a
/// landing keeping yaw touches down under 0.5).
const MAX_SPEED_WITH_MOTORS_RUNNING_MPS: f64 = 1.0;

/// Fails if in any of `outcomes` the vehicle hit the ground faster than
/// [`MAX_SPEED_WITH_MOTORS_RUNNING_MPS`] with no motor cut decided: a fall
/// with its motors running, which nothing else decides (two opposite
/// rotors gone in one control period, undetected, came down at 9-12 m/s).
fn assert_no_fall_with_motors_running(name: &str, outcomes: &[Outcome]) {
    for o in outcomes.iter().filter(|o| o.touched_down && o.cut.is_none()) {
        assert!(
            o.speed_mps <= MAX_SPEED_WITH_MOTORS_RUNNING_MPS,
            "{name}, world {}: down at {:.2} m/s with the motors running ({})",
            o.world,
            o.speed_mps,
            o.story
        );
    }
}

/// Flies `worlds` of a relaxed-hover `campaign`; prints the landed share
/// and the touchdowns (worst beside mean), checks that no motor was cut
/// above 2 m while the vehicle could still descend, that none fell with
/// its motors running, that no landing
/// touched down on an obstacle or a person, and that at least
/// `min_landed_percent` landed on a free site.
fn relaxed_hover_campaign(name: &str, campaign: Campaign, worlds: &[u64], min_landed_percent: usize) -> Vec<Outcome> {
    let outcomes = fly_campaign(campaign, worlds);
    let n = outcomes.len();
    let landed: Vec<&Outcome> = outcomes.iter().filter(|o| o.landed).collect();
    let touched: Vec<&Outcome> = outcomes.iter().filter(|o| o.touched_down).collect();
    let stat = |value: fn(&Outcome) -> f64| {
        let worst = landed.iter().map(|o| value(o)).fold(0.0, f64::max);
        let mean = landed.iter().map(|o| value(o)).sum::<f64>() / landed.len().max(1) as f64;
        (mean, worst)
    };
    let (speed_mean, speed_worst) = stat(|o| o.speed_mps);
    let (tilt_mean, tilt_worst) = stat(|o| o.tilt_deg);
    let nearest = landed.iter().map(|o| o.nearest_obstacle_m).fold(f64::INFINITY, f64::min);
    let cuts: Vec<f64> = outcomes.iter().filter_map(|o| o.cut).map(|c| c.height_m).collect();
    let error_mean = outcomes.iter().map(|o| o.loss_error).sum::<f64>() / n.max(1) as f64;
    let error_worst = outcomes.iter().map(|o| o.loss_error).fold(0.0, f64::max);
    println!(
        "AELA {name}, {n} worlds: landed on a free site in {}/{n} ({:.1} %); touchdown speed mean {speed_mean:.3}, \
         worst {speed_worst:.3} m/s; tilt mean {tilt_mean:.2}, worst {tilt_worst:.2}°; nearest obstacle {nearest:.2} m; \
         motor cuts at {cuts:.2?} m; |f̂ − f| of the faulty rotors mean {error_mean:.4}, worst {error_worst:.4}",
        landed.len(),
        100.0 * landed.len() as f64 / n as f64
    );
    for o in outcomes.iter().filter(|o| !o.landed) {
        println!(
            "  world {}: not landed ({}; touched down {}, {:.3} m/s, {:.2}°, on {:?}; cut {:?})",
            o.world, o.story, o.touched_down, o.speed_mps, o.tilt_deg, o.ground, o.cut
        );
    }
    assert_no_cut_at_altitude(name, &outcomes);
    assert_no_fall_with_motors_running(name, &outcomes);
    // A landing never touches down on an obstacle or a person (a safe
    // crash after a failed search may come down over water).
    for o in touched.iter().filter(|o| o.cut.is_none()) {
        assert!(!o.ground.is_obstacle(), "{name}, world {}: on {:?}", o.world, o.ground);
    }
    assert!(landed.len() * 100 >= min_landed_percent * n, "{name}: landed in {} of {n} worlds", landed.len());
    outcomes
}

/// One rotor losing 55-100 % at a random time (the 10-50 % test's worlds
/// and draws, its own stream): beyond the survivable limit the vehicle
/// lands in relaxed hover on a free site. 20 worlds here; the 200 of the
/// issue's target with `--ignored`.
#[test]
fn beyond_the_survivable_loss_a_single_rotor_lands_in_relaxed_hover() {
    let outcomes = relaxed_hover_campaign(
        "beyond the limit (one rotor, 55-100 %)",
        BEYOND_LIMIT,
        &(1..=20).collect::<Vec<u64>>(),
        95,
    );
    assert_losses_identified(&outcomes);
}

/// [`beyond_the_survivable_loss_a_single_rotor_lands_in_relaxed_hover`] over 200 worlds.
#[test]
#[ignore = "long campaign: 200 worlds"]
fn beyond_the_survivable_loss_over_200_worlds() {
    let outcomes = relaxed_hover_campaign(
        "beyond the limit (one rotor, 55-100 %)",
        BEYOND_LIMIT,
        &(1..=200).collect::<Vec<u64>>(),
        95,
    );
    assert_losses_identified(&outcomes);
}

/// Where an unsurvivable fault ended: the decision and the reason its first
/// record gives, and the impact point's distance to the nearest person and
/// to the nearest person, building or road on the true map `[m]`.
fn crash_case(world: u64, faults: Vec<Fault>) -> (Summary, Option<TransitionReason>, Steering, f64, f64) {
    let mut scenario = scenario(world, faults);
    // The paper's logic: beyond the survivable loss, the safe crash (with
    // relaxed hover on, the default, a single rotor's loss lands: see
    // `beyond_the_survivable_loss_a_single_rotor_lands_in_relaxed_hover`).
    if let quadftc_sim::ControllerConfig::Cascade(settings) = &mut scenario.controller {
        settings.relaxed_hover = false;
    }
    let (summary, reason, steering) = fly(&scenario);
    let map = GroundMap::new(scenario.world.as_ref().expect("world"));
    let [x, y, _] = summary.final_state.truth.position_m;
    let to_person = map.distance_to_m(x, y, |g| g == Ground::Person);
    let to_hazard = map.distance_to_m(x, y, |g| matches!(g, Ground::Person | Ground::Building | Ground::Road));
    (summary, reason, steering, to_person, to_hazard)
}

/// The emergency landing's second target (docs/paper.md), and section 2
/// ("otherwise MCDM switches to a safe crash"): a loss beyond the
/// survivable limit (60 % and 70 %; beyond 52 % the faulty rotor cannot
/// carry its share of the weight) or a second faulty rotor leads to the
/// safe-crash decision in every world, and never near a person; the second
/// rotor may fail later (adjacent or opposite to the first) or in the same
/// control period. The vehicle comes down over an empty area, clear of
/// people, buildings and roads, whenever the companion reported one. At
/// 60-70 % no trim holds yaw: the mixer gives it up for thrust and the
/// reduced-attitude law steers the spinning vehicle (up to 9 and 14 rad/s),
/// which before could not hold itself up and fell where it was in 3 of the
/// 20 worlds.
#[test]
fn unsurvivable_faults_crash_safely_over_an_empty_area() {
    // Name, faults, and the reason the safe crash must be decided for (None:
    // the loss beyond the limit or the control lost, whichever comes first).
    let second_fault = Some(TransitionReason::SecondFault);
    let cases: Vec<(&str, Vec<Fault>, Option<TransitionReason>)> = vec![
        ("70 % on rotor 1", vec![fault(1, 0.7, 5.0)], None),
        ("60 % on rotor 2", vec![fault(2, 0.6, 5.0)], None),
        ("40 % on rotor 1, then 40 % on rotor 2", vec![fault(1, 0.4, 5.0), fault(2, 0.4, 9.0)], second_fault),
        ("30 % on rotors 1 and 2 at the same instant", vec![fault(1, 0.3, 5.0), fault(2, 0.3, 5.0)], second_fault),
        ("40 % on rotor 2, then 40 % on rotor 4", vec![fault(2, 0.4, 5.0), fault(4, 0.4, 9.0)], second_fault),
    ];
    const PERSON_MARGIN_M: f64 = 2.0;
    for (name, faults, expected_reason) in &cases {
        let (mut nearest_person_m, mut nearest_hazard_m, mut on_hazard) = (f64::INFINITY, f64::INFINITY, 0);
        let mut with_area = 0;
        let mut reasons = Vec::new();
        let mut steered = Steering::default();
        let (mut highest_cut_m, mut impact_mps) = (0.0f64, 0.0f64);
        for world in 1..=20 {
            let (summary, reason, steering, to_person, to_hazard) = crash_case(world, faults.clone());
            steered = steered.worst(steering);
            let landing = summary.landing;
            assert_eq!(landing.outcome, LandingOutcome::SafeCrash, "{name}, world {world}: {landing:?}");
            if let Some(expected) = expected_reason {
                assert_eq!(reason, Some(*expected), "{name}, world {world}");
                // Both faulty rotors named in the summary.
                let fdi = summary.fdi;
                let mut named = [fdi.rotor, fdi.second_rotor];
                named.sort();
                let mut faulty: Vec<Option<u8>> = faults.iter().map(|f| Some(f.rotor)).collect();
                faulty.sort();
                assert!(fdi.second_fault && named[..] == faulty[..], "{name}, world {world}: {fdi:?}");
            }
            assert!(to_person >= PERSON_MARGIN_M, "{name}, world {world}: down {to_person:.2} m from a person");
            // The crash target: the emptiest area of the companion's report,
            // or the ground below when a fresh report found it empty.
            if landing.site_x_m.is_some() {
                with_area += 1;
                assert!(to_hazard >= PERSON_MARGIN_M, "{name}, world {world}: down {to_hazard:.2} m from a hazard");
            }
            // Flown down while it can fly: never cut above 2 m unless
            // control is lost or it falls.
            assert!(!steering.cut.is_some_and(|c| c.too_high()), "{name}, world {world}: {:?}", steering.cut);
            if let Some(cut) = steering.cut {
                highest_cut_m = highest_cut_m.max(cut.height_m);
                impact_mps = impact_mps.max(landing.touchdown_speed_mps.unwrap_or(0.0));
            }
            nearest_person_m = nearest_person_m.min(to_person);
            nearest_hazard_m = nearest_hazard_m.min(to_hazard);
            on_hazard += usize::from(to_hazard == 0.0);
            if !reasons.contains(&reason) {
                reasons.push(reason);
            }
        }
        println!(
            "{name}: safe crash in 20/20 worlds (first reasons {reasons:?}), {with_area} with an empty area \
             reported; nearest person {nearest_person_m:.2} m, nearest person, building or road \
             {nearest_hazard_m:.2} m, {on_hazard} down on a building or road; while steering, yaw rate up to \
             {:.1} rad/s, sink at most {:.2} m/s, tilt at most {:.1}°; cut at most {highest_cut_m:.2} m up, impact \
             at most {impact_mps:.2} m/s",
            steered.max_yaw_rate_radps, steered.max_sink_mps, steered.max_tilt_deg
        );
    }
}

/// The aela-* presets (README) show what their descriptions say.
#[test]
fn the_aela_presets_end_as_described() {
    let cases = [
        ("aela-land", LandingOutcome::Landed),
        ("aela-crowded", LandingOutcome::Landed),
        ("aela-safe-crash", LandingOutcome::SafeCrash),
        ("aela-second-fault", LandingOutcome::SafeCrash),
        ("aela-search", LandingOutcome::Landed),
        ("aela-nowhere", LandingOutcome::SafeCrash),
        ("aela-prop-lost", LandingOutcome::Landed),
        ("two-adjacent-lost", LandingOutcome::SafeCrash),
    ];
    for (name, expected) in cases {
        let scenario = preset(name).expect("preset");
        let output = quadftc_sim::run(&scenario).expect("run");
        let landing = output.summary.landing;
        assert_eq!(landing.outcome, expected, "{name}: {landing:?}");
        if expected == LandingOutcome::Landed {
            let (speed, tilt) =
                (landing.touchdown_speed_mps.expect("touchdown"), landing.touchdown_tilt_deg.expect("tilt"));
            // Landed spinning, the body leans by the relaxed hover's tilt.
            let max_tilt_deg =
                if name == "aela-prop-lost" { BEYOND_LIMIT.max_tilt_deg } else { MAX_TOUCHDOWN_TILT_DEG };
            assert!(speed < MAX_TOUCHDOWN_SPEED_MPS && tilt < max_tilt_deg, "{name}: {landing:?}");
            assert!(landing.nearest_obstacle_m.expect("map") > VEHICLE_RADIUS_M, "{name}: {landing:?}");
            // The distance is the first touchdown's after the fault, at its
            // point on the true map (it bounces a few centimetres after).
            let map = GroundMap::new(scenario.world.as_ref().expect("world"));
            let fault_s = scenario.faults[0].at_s;
            let touchdown = output.summary.touchdowns.iter().find(|t| t.t_s > fault_s).expect("a touchdown");
            let [x, y] = touchdown.position_m;
            assert_eq!(landing.nearest_obstacle_m, Some(map.nearest_obstacle_m(x, y)), "{name}");
        }
        println!("{name}: {landing:?}");
    }
}

/// With `[controller.emergency]` absent, a world and its camera
/// change nothing the flight code does: the telemetry is the same bits as
/// without the world.
#[test]
fn without_the_emergency_logic_a_world_changes_nothing() {
    let mut with_world = preset("aela-land").expect("preset");
    if let quadftc_sim::ControllerConfig::Cascade(settings) = &mut with_world.controller {
        settings.emergency = None;
    }
    let without_world = Scenario { world: None, ..with_world.clone() };
    let [a, b] = [with_world, without_world].map(|s| quadftc_sim::run(&s).expect("run"));
    assert_eq!(quadftc_sim::to_csv(&a.records), quadftc_sim::to_csv(&b.records));
    assert_eq!(a.summary, b.summary);
    assert_eq!(a.summary.landing.outcome, LandingOutcome::None);
}

/// The phases a run went through, each with the reason it began, in order.
fn phase_story(records: &[quadftc_sim::Record]) -> Vec<(Phase, TransitionReason)> {
    let mut story: Vec<(Phase, TransitionReason)> = Vec::new();
    for record in records {
        if let (Some(phase), Some(reason)) = codes(record)
            && story.last() != Some(&(phase, reason))
        {
            story.push((phase, reason));
        }
    }
    story
}

/// The emergency landing's third target (docs/paper.md): "a site chosen
/// that is free of obstacles" needs a site in view; with none (a lake
/// below), the vehicle flies the expanding-square search until the camera
/// sees landable ground, and lands there. Over 10 seeded
/// worlds around the aela-search preset's lake, every run searches first and
/// lands on a free site.
#[test]
fn with_no_site_in_view_the_vehicle_searches_and_lands_beyond_it() {
    let mut searched_s = Vec::new();
    for world in 1..=10 {
        let mut scenario = preset("aela-search").expect("preset");
        scenario.world.as_mut().expect("world").seed = world;
        scenario.seed = world;
        let output = quadftc_sim::run(&scenario).expect("run");
        let story = phase_story(&output.records);
        let began = output.records.iter().find(|r| r.flight.emergency_phase == Phase::Searching as u8 as f64);
        let ended = output.records.iter().find(|r| r.flight.emergency_phase == Phase::SiteSelected as u8 as f64);
        assert!(
            story.contains(&(Phase::Searching, TransitionReason::NoSiteInView)),
            "world {world}: no search: {story:?}"
        );
        let (ground, nearest_m) = ground_below(&scenario, &output.summary);
        let landing = output.summary.landing;
        assert_eq!(landing.outcome, LandingOutcome::Landed, "world {world}: {story:?} {landing:?}");
        assert!(!ground.is_obstacle() && nearest_m > VEHICLE_RADIUS_M, "world {world}: on {ground:?}, {nearest_m} m");
        assert!(landing.touchdown_speed_mps.expect("touchdown") < MAX_TOUCHDOWN_SPEED_MPS, "world {world}");
        searched_s.push(ended.expect("a site").truth.t_s - began.expect("a search").truth.t_s);
    }
    let longest = searched_s.iter().copied().fold(0.0, f64::max);
    println!("aela-search, 10 worlds: searched then landed in 10/10; longest search {longest:.1} s");
}

/// Nowhere to land within the search's time (the aela-nowhere preset: a
/// 400 m lake, a 20 s search): the decision is the safe crash, down over
/// the emptiest ground seen and cut near the ground
/// (`search_failed_cut_altitude_m`, 1 m), not from the search height.
#[test]
fn a_search_that_finds_nothing_ends_in_a_low_safe_crash() {
    let scenario = preset("aela-nowhere").expect("preset");
    let output = quadftc_sim::run(&scenario).expect("run");
    let story = phase_story(&output.records);
    let landing = output.summary.landing;
    assert_eq!(landing.outcome, LandingOutcome::SafeCrash, "{story:?}");
    let when =
        |test: &dyn Fn(&quadftc_sim::Record) -> bool| output.records.iter().find(|r| test(r)).map(|r| r.truth.t_s);
    let failed_s = when(&|r| r.flight.emergency_reason == TransitionReason::SearchFailed as u8 as f64).expect("failed");
    let searched_s = when(&|r| r.flight.emergency_phase == Phase::Searching as u8 as f64).expect("a search");
    let search_s = failed_s - searched_s;
    assert!((search_s - 20.0).abs() < 0.05, "searched {search_s} s: {story:?}");
    let impact = output.summary.touchdowns.last().expect("an impact");
    // A fall from 1 m: 4.4 m/s, plus the slow descent it began from.
    assert!(impact.speed_mps < 5.5, "impact at {} m/s", impact.speed_mps);
    // Over the target it went down to.
    let target = [landing.site_x_m.expect("a target"), landing.site_y_m.expect("a target")];
    let miss_m = (impact.position_m[0] - target[0]).hypot(impact.position_m[1] - target[1]);
    assert!(miss_m < 1.5, "down {miss_m:.2} m from the target {target:?}");
    println!(
        "aela-nowhere: search failed after {search_s:.1} s, safe crash at {:.1} s, impact {:.2} m/s, {miss_m:.2} m \
         from its target",
        impact.t_s, impact.speed_mps
    );
}

/// The landed state: in aela-crowded the emergency logic sees the ground
/// contact within 0.2 s (the estimate come down 3 cm through the site's
/// ground, 0.1 s at the touchdown speed), and from then to the end of the run the vehicle rests: no
/// torque or thrust demanded, the reference unchanged, the motors stopped,
/// and every loss estimate as it was before the contact. Before, the
/// touchdown waited for the thrust to fall, 2.5 s after the contact: the z
/// reference sank on to −0.75 m, the torque demands ramped to 0.23 N·m and
/// the detector, running on against the ground, latched a second fault of
/// 0.084 on rotor 1.
#[test]
fn a_landed_vehicle_rests_from_the_ground_contact_to_the_end_of_the_run() {
    let output = quadftc_sim::run(&preset("aela-crowded").expect("preset")).expect("run");
    let contact_s = output.summary.touchdowns.first().expect("aela-crowded touches down").t_s;
    let before = output.records.iter().rev().find(|r| r.truth.t_s < contact_s).expect("a record before the contact");
    let landed: Vec<&quadftc_sim::Record> =
        output.records.iter().filter(|r| codes(r).0 == Some(Phase::Landed)).collect();
    let first = landed.first().expect("aela-crowded lands");
    let end_s = output.records.last().expect("records").truth.t_s;
    println!(
        "ground contact at {contact_s:.3} s, landed at {:.2} s, resting for {:.2} s, {} records",
        first.truth.t_s,
        end_s - first.truth.t_s,
        landed.len()
    );
    assert!(
        first.truth.t_s - contact_s < 0.2,
        "the touchdown seen at {} s, the contact at {contact_s} s",
        first.truth.t_s
    );
    assert!(end_s - first.truth.t_s > 5.0, "too little rest to check: {end_s}");
    assert!(first.flight.ref_position_m[2] >= 0.0, "the resting reference is below the ground: {:?}", first.flight);
    for r in &landed {
        let t = r.truth.t_s;
        assert_eq!(r.flight.virtual_inputs, [0.0; 4], "{t} s: demand");
        assert_eq!(r.flight.ref_position_m, first.flight.ref_position_m, "{t} s: reference");
        assert_eq!(r.flight.ref_euler_rad, first.flight.ref_euler_rad, "{t} s: attitude reference");
        assert_eq!(r.flight.rotor_cmd_rpm, [0.0; 4], "{t} s: motors");
    }
    for r in output.records.iter().filter(|r| r.truth.t_s >= contact_s) {
        assert_eq!(r.flight.loss_estimate, before.flight.loss_estimate, "{} s: losses since the contact", r.truth.t_s);
    }
    assert!(!output.summary.fdi.second_fault, "a second fault latched: {:?}", output.summary.fdi);
}

/// Two opposite propellers gone (the same worlds, its own stream; in half
/// of them in the same period, in the other half one after the other): the
/// vehicle flies on the other two in relaxed hover. The target is
/// 90 % landed (docs/paper.md, section "Relaxed hover"): both lost in the
/// same period are identified together from the accelerometer's vertical
/// channel and the yaw rate, where their roll/pitch signatures cancel. No
/// motor is cut at altitude and none falls with its motors running. 6
/// worlds here; the 50 with `--ignored`.
#[test]
fn with_two_opposite_propellers_gone_no_motor_is_cut_at_altitude() {
    let outcomes =
        relaxed_hover_campaign("two opposite rotors gone", TWO_OPPOSITE, &(1..=6).collect::<Vec<u64>>(), 100);
    assert_losses_identified(&outcomes);
}

/// Every lost rotor is identified within 0.03 of its loss, the issue's
/// bound, in every world: rotors lost at one instant (a single rotor's
/// identification, or two opposite ones' in one period) and one after the
/// other (the single rotor's, then the second's). Prints each group's mean
/// and worst.
fn assert_losses_identified(outcomes: &[Outcome]) {
    for (group, in_one_period) in [("lost at one instant", true), ("lost one after the other", false)] {
        let worlds: Vec<&Outcome> = outcomes.iter().filter(|o| o.in_one_period == in_one_period).collect();
        if worlds.is_empty() {
            continue;
        }
        let worst = worlds.iter().map(|o| o.loss_error).fold(0.0, f64::max);
        let mean = worlds.iter().map(|o| o.loss_error).sum::<f64>() / worlds.len().max(1) as f64;
        println!("  {group}, {} worlds: |f̂ − f| of the faulty rotors mean {mean:.4}, worst {worst:.4}", worlds.len());
        for o in worlds.iter().filter(|o| o.loss_error > 0.03) {
            println!("  world {}: |f̂ − f| {:.4} ({})", o.world, o.loss_error, o.story);
        }
    }
    for o in outcomes {
        assert!(o.loss_error <= 0.03, "world {}: |f̂ − f| {:.4} ({})", o.world, o.loss_error, o.story);
    }
}

/// [`with_two_opposite_propellers_gone_no_motor_is_cut_at_altitude`] over 50 worlds.
#[test]
#[ignore = "long campaign: 50 worlds"]
fn two_opposite_propellers_gone_over_50_worlds() {
    let outcomes =
        relaxed_hover_campaign("two opposite rotors gone", TWO_OPPOSITE, &(1..=50).collect::<Vec<u64>>(), 94);
    assert_losses_identified(&outcomes);
}

/// The 450 worlds of the three campaigns (200 within the limit, 200
/// beyond it, 50 with two opposite propellers gone): no motor cut above
/// 2 m while the vehicle could still descend under control, and none hits
/// the ground faster than 1 m/s with its motors running (a fall nothing
/// decided). The test run checks the same over its 200 + 20 + 6 worlds.
#[test]
#[ignore = "long campaign: 450 worlds"]
fn across_450_worlds_no_motor_is_cut_at_altitude() {
    let campaigns = [(WITHIN_LIMIT, 200), (BEYOND_LIMIT, 200), (TWO_OPPOSITE, 50)];
    let mut worlds_flown = 0;
    let mut cut_heights_m = Vec::new();
    for (campaign, worlds) in campaigns {
        let outcomes = fly_campaign(campaign, &(1..=worlds).collect::<Vec<u64>>());
        assert_no_cut_at_altitude(&format!("{:?}", campaign.draw), &outcomes);
        assert_no_fall_with_motors_running(&format!("{:?}", campaign.draw), &outcomes);
        worlds_flown += outcomes.len();
        cut_heights_m.extend(outcomes.iter().filter_map(|o| o.cut).map(|c| c.height_m));
    }
    println!(
        "across {worlds_flown} worlds: no motor cut above 2 m while a controlled descent was possible ({} cuts, \
         heights {cut_heights_m:.2?} m), and no fall with the motors running",
        cut_heights_m.len()
    );
}
