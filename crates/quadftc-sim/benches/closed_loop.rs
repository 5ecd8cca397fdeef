//! Criterion benchmark of the whole closed loop: a 60-simulated-second run with the default cascade controller
//! (plant at 1 kHz, sensors, EKF, FDI, cascade and mixer at 100 Hz, telemetry) and a 40 % fault on rotor 2, and one
//! step of the flight code alone; then the real-time factor of the run, measured here and printed as a plain line.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode};
use quadftc_flight::Cascade;
use quadftc_flight::math::Vec3;
use quadftc_flight::measurements::{GpsMeasurement, ImuMeasurement, SensorInputs};
use quadftc_sim::flight_settings::{CascadeSettings, TrajectoryConfig};
use quadftc_sim::{ControllerConfig, Scenario, Simulation};

/// The benchmarked scenario: one minute of the section 5 manoeuvre, rotor 2 losing 40 % at 10 s, noise on.
const SCENARIO_TOML: &str = r#"
duration_s = 60.0
seed = 6

[[faults]]
rotor = 2
loss = 0.4
at_s = 10.0

[controller]
kind = "cascade"

[controller.trajectory]
kind = "heading_rate"
target_m = [2.0, 2.0, 12.0]
move_start_s = 1.0
move_duration_s = 6.0
yaw_rate_radps = 0.05
"#;

/// The speed the closed loop must reach: simulated seconds per wall-clock second.
const TARGET_REAL_TIME_FACTOR: f64 = 2000.0;

/// Runs timed with `Instant` after criterion for the real-time factor line.
const TIMED_RUNS: u32 = 10;

fn scenario() -> Scenario {
    let scenario = Scenario::from_toml_str(SCENARIO_TOML).expect("the benchmark scenario parses");
    assert_eq!(scenario.control_period_s, 0.01, "the cascade runs at 100 Hz");
    assert_eq!(scenario.plant_step_s, 0.001, "the plant runs at 1 kHz");
    assert!(scenario.sensors.noise, "sensor noise is on");
    scenario
}

fn closed_loop(c: &mut Criterion) {
    let scenario = scenario();
    let mut group = c.benchmark_group("closed_loop");
    group.sample_size(10).sampling_mode(SamplingMode::Flat);
    group.warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    // `run`: the whole run with every telemetry record collected and the summary, as the CLI and the web page use it.
    group.bench_function("run_60s", |b| b.iter(|| quadftc_sim::run(black_box(&scenario)).expect("valid scenario")));
    // Stepping alone: the records are made but dropped, the summary not taken.
    group.bench_function("step_60s", |b| {
        b.iter(|| {
            let mut simulation = Simulation::new(black_box(scenario.clone())).expect("valid scenario");
            while let Some(record) = simulation.step() {
                black_box(record);
            }
        })
    });
    group.finish();
}

/// One control instant's samples at hover, level and heading north-up (yaw 0), at `position`: the IMU at every
/// step, the magnetometer and barometer at every 2nd, GPS at every 20th (100, 50 and 5 Hz at 100 Hz), no sonar
/// (out of range at 10 m).
fn hover_inputs(step: usize, position: Vec3, gravity_mps2: f32) -> SensorInputs {
    let every = |n: usize| step.is_multiple_of(n);
    SensorInputs {
        imu: Some(ImuMeasurement {
            angular_velocity_body_radps: Vec3::zeros(),
            specific_force_body_mps2: Vec3::new(0.0, 0.0, gravity_mps2),
        }),
        // The estimator's default world field, seen from a level body at yaw 0.
        magnetic_field_body_ut: every(2).then_some(Vec3::new(0.0, 21.0, -43.0)),
        gps: every(20).then_some(GpsMeasurement { position_world_m: position, velocity_world_mps: Vec3::zeros() }),
        sonar_range_m: None,
        barometer_altitude_m: every(2).then_some(position.z),
    }
}

fn flight_step(c: &mut Criterion) {
    let scenario = scenario();
    // The closed loop's gains, fault detection and estimator, but hovering where the synthetic samples put the
    // vehicle, so the state stays put over millions of steps.
    let ControllerConfig::Cascade(settings) = &scenario.controller else { panic!("the scenario flies the cascade") };
    let settings =
        CascadeSettings { trajectory: TrajectoryConfig::Hover { position_m: None, yaw_rad: None }, ..settings.clone() };
    let config = settings.to_flight(&scenario.vehicle, &scenario.initial, scenario.control_period_s);
    let [x, y, z] = scenario.initial.position_m.map(|a| a as f32);
    let inputs: [SensorInputs; 20] =
        core::array::from_fn(|i| hover_inputs(i, Vec3::new(x, y, z), scenario.vehicle.gravity_mps2 as f32));

    // As the simulation hands it to the flight code.
    let dt_s = scenario.control_period_s as f32;
    let mut cascade = Cascade::new(config).expect("valid vehicle");
    // Ten seconds first: aligned, engaged and with the covariance settled, as in flight.
    for step in 0..1000 {
        cascade.update(&inputs[step % inputs.len()], dt_s);
    }
    let mut step = 0;
    let mut group = c.benchmark_group("flight");
    group.warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(2));
    group.bench_function("cascade_update", |b| {
        b.iter(|| {
            let out = cascade.update(black_box(&inputs[step % inputs.len()]), dt_s);
            step += 1;
            out
        })
    });
    group.finish();
    assert!(cascade.update(&inputs[0], dt_s).rotor_speed_cmd_rpm.iter().all(|w| w.is_finite()));
}

/// True when criterion measures (`cargo bench`), not when it only checks that the benchmarks run (`cargo test
/// --benches`), lists them or profiles them.
fn measuring() -> bool {
    let args: Vec<String> = std::env::args().collect();
    let has = |flag: &str| args.iter().any(|a| a == flag);
    has("--bench") && !has("--test") && !has("--list") && !args.iter().any(|a| a.starts_with("--profile-time"))
}

/// The plain line the speed target is checked by: the mean of [`TIMED_RUNS`] runs after a warm-up one.
fn print_real_time_factor() {
    let scenario = scenario();
    black_box(quadftc_sim::run(&scenario).expect("valid scenario"));
    let start = Instant::now();
    for _ in 0..TIMED_RUNS {
        black_box(quadftc_sim::run(black_box(&scenario)).expect("valid scenario"));
    }
    let mean_s = start.elapsed().as_secs_f64() / f64::from(TIMED_RUNS);
    let factor = scenario.duration_s / mean_s;
    println!(
        "closed loop: {:.0} s simulated in {:.1} ms = {factor:.0}x real time (target >= {TARGET_REAL_TIME_FACTOR:.0}x), \
         mean of {TIMED_RUNS} runs",
        scenario.duration_s,
        mean_s * 1e3,
    );
}

fn main() {
    let mut criterion = Criterion::default().configure_from_args();
    closed_loop(&mut criterion);
    flight_step(&mut criterion);
    criterion.final_summary();
    if measuring() {
        print_real_time_factor();
    }
}
