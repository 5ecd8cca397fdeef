//! The simulated world against section 3 of the paper: hover equilibrium
//! with Table 1, the signs of eq. (7), the one-step rate jump of a partial
//! fault (eqs. 9-10, compared with Table 2), RK4 order, free fall, ground
//! contact and determinism.

use quadftc_sim::fault::Fault;
use quadftc_sim::math::Attitude;
use quadftc_sim::{ControllerConfig, RotorLayout, Scenario, preset, run, to_csv};
use quadftc_tests::{DEG_PER_RAD, max_position_deviation_m, record_at, run_preset_with};

fn open_loop(rotor_speeds_rpm: [f64; 4]) -> ControllerConfig {
    ControllerConfig::OpenLoop { rotor_speeds_rpm: Some(rotor_speeds_rpm), schedule: Vec::new() }
}

#[test]
fn hover_equilibrium_holds_position_within_a_millimetre() {
    // sqrt(W / 4b) = 3106 rpm with Table 1 (docs/paper.md); open loop at
    // that speed the vehicle must stay put, within 1 mm over 1 s.
    let output = run_preset_with("s500", |s| s.duration_s = 1.0);
    let hover_rpm = output.records[0].truth.rotor_speeds_rpm[0];
    assert!((hover_rpm - 3106.0).abs() < 0.5, "hover speed {hover_rpm} rpm");
    let deviation = max_position_deviation_m(&output.records, [0.0, 0.0, 10.0]);
    assert!(deviation < 1e-3, "drifted {deviation} m");
    assert_eq!(output.records.len(), 101, "one record per control period plus the initial one");
}

/// The sign each body-rate change must have when one rotor speeds up from
/// hover, read off eq. (7): u_φ = bl(Ω2² - Ω4²), u_θ = bl(Ω3² - Ω1²),
/// u_ψ = d(Ω1² + Ω3² - Ω2² - Ω4²).
const EQ7_SIGNS: [(usize, [f64; 3]); 4] =
    [(1, [0.0, -1.0, 1.0]), (2, [1.0, 0.0, -1.0]), (3, [0.0, 1.0, 1.0]), (4, [-1.0, 0.0, -1.0])];

#[test]
fn raising_each_rotor_alone_gives_the_signs_of_eq_7() {
    let hover_rpm = preset("s500").expect("s500").vehicle.hover_rotor_speed_rpm();
    for (rotor, expected_signs) in EQ7_SIGNS {
        let mut speeds = [hover_rpm; 4];
        speeds[rotor - 1] += 200.0;
        let output = run_preset_with("s500", |s| {
            s.duration_s = 0.05;
            s.controller = open_loop(speeds);
        });
        let rates = output.records.last().expect("records").truth.body_rates_radps;
        let largest = rates.iter().fold(0.0_f64, |m, r| m.max(r.abs()));
        for axis in 0..3 {
            let (rate, sign) = (rates[axis], expected_signs[axis]);
            if sign == 0.0 {
                // Not exactly zero: the gyroscopic and inertial coupling terms
                // of eq. (2) leak a little of the other axes' motion into it.
                assert!(rate.abs() < 0.01 * largest, "rotor {rotor} axis {axis}: {rate} should stay near 0");
            } else {
                assert!(rate * sign > 1e-4, "rotor {rotor} axis {axis}: {rate} should have sign {sign}");
            }
        }
    }
}

#[test]
fn yaw_reaction_follows_spin_direction_in_both_layouts() {
    // A rotor's drag torque turns the airframe against the rotor's spin, so
    // speeding up a clockwise rotor (spin -1) yaws the body counter-clockwise.
    for layout in [RotorLayout::Plus, RotorLayout::X] {
        let base = preset("s500").expect("s500");
        let rotors = layout.rotors(base.vehicle.arm_length_m);
        for (i, rotor) in rotors.iter().enumerate() {
            let mut speeds = [base.vehicle.hover_rotor_speed_rpm(); 4];
            speeds[i] += 200.0;
            let output = run_preset_with("s500", |s| {
                s.duration_s = 0.05;
                s.vehicle.layout = layout;
                s.controller = open_loop(speeds);
            });
            let yaw_rate = output.records.last().expect("records").truth.body_rates_radps[2];
            assert!(yaw_rate * -rotor.spin > 1e-4, "{layout:?} rotor {}: yaw rate {yaw_rate}", i + 1);
        }
    }
}

/// Rate jump one control period after a sudden loss `f` from open-loop
/// hover: the rotor, its loss, the body axis that must move (0 = p, 1 = q)
/// and the expected change `[deg/s]`.
///
/// The prediction is l·f·(W/4)/I·Ts (docs/paper.md, figures checked by tests): 25.65·f deg/s on p for rotors 2/4
/// (Ixx) and 24.72·f deg/s on q for rotors 1/3 (Iyy). Table 2 lists 2.55,
/// 5.1, 7.66, 9.87, 12.62 deg/s for 10-50 %, between the two predictions;
/// its signs are the opposite of eq. (7)'s (docs/paper.md C4), and these
/// signs are eq. (7)'s: losing rotor 2 lowers u_φ = l(T2 - T4), so p falls.
fn expected_jumps() -> Vec<(u8, f64, usize, f64)> {
    let mut cases = Vec::new();
    for step in 1..=5 {
        let f = f64::from(step) / 10.0;
        cases.push((1, f, 1, 24.72 * f));
        cases.push((2, f, 0, -25.65 * f));
        cases.push((3, f, 1, -24.72 * f));
        cases.push((4, f, 0, 25.65 * f));
    }
    cases
}

#[test]
fn a_sudden_loss_changes_the_rate_by_the_predicted_jump_in_one_period() {
    for (rotor, loss, axis, expected_degps) in expected_jumps() {
        let output = run_preset_with("s500", |s| {
            s.duration_s = 1.5;
            s.faults = vec![Fault { rotor, loss, at_s: 1.0, ramp_s: 0.0 }];
        });
        let before = record_at(&output.records, 1.0);
        let after = record_at(&output.records, 1.01);
        let jump_degps = (after.truth.body_rates_radps[axis] - before.truth.body_rates_radps[axis]) * DEG_PER_RAD;
        let relative_error = (jump_degps - expected_degps).abs() / expected_degps.abs();
        eprintln!(
            "rotor {rotor}, loss {loss:.1}: one-period jump {jump_degps:+.3} deg/s (predicted {expected_degps:+.3})"
        );
        assert!(
            relative_error < 0.02,
            "rotor {rotor}, loss {loss}: jump {jump_degps:.3} deg/s, predicted {expected_degps:.3}"
        );
        let other_axis = 1 - axis;
        let cross_jump =
            (after.truth.body_rates_radps[other_axis] - before.truth.body_rates_radps[other_axis]) * DEG_PER_RAD;
        assert!(cross_jump.abs() < 0.01, "rotor {rotor}: cross-axis jump {cross_jump} deg/s");
        assert_eq!(after.rotor_losses[usize::from(rotor) - 1], loss, "loss column");
    }
}

/// A smooth open-loop maneuver (differential rotor commands from a moving,
/// rotating start) integrated with plant step `h`; returns the final
/// position and attitude as one vector for error comparisons.
fn maneuver_final_state(plant_step_s: f64) -> Vec<f64> {
    let mut scenario = preset("s500").expect("s500");
    scenario.duration_s = 1.0;
    scenario.plant_step_s = plant_step_s;
    scenario.initial.velocity_mps = [1.0, -0.5, 0.3];
    scenario.initial.body_rates_radps = [0.5, -0.3, 0.8];
    scenario.initial.euler_rad = [0.1, -0.05, 0.4];
    scenario.controller = open_loop([3300.0, 2900.0, 3150.0, 3050.0]);
    let output = run(&scenario).expect("valid maneuver");
    let last = output.records.last().expect("records");
    last.truth.position_m.iter().chain(&last.truth.euler_rad).chain(&last.truth.body_rates_radps).copied().collect()
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

#[test]
fn rk4_converges_at_fourth_order() {
    let reference = maneuver_final_state(0.01 / 160.0);
    let errors: Vec<f64> =
        [0.01, 0.005, 0.0025].iter().map(|h| distance(&maneuver_final_state(*h), &reference)).collect();
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        // Fourth order: halving the step divides the error by 2^4 = 16.
        assert!((13.0..19.0).contains(&ratio), "error ratio {ratio:.2} (errors {errors:?})");
        eprintln!("RK4 final-state error at h = 10, 5, 2.5 ms: {errors:?}, ratio {ratio:.2}");
    }
}

#[test]
fn free_fall_matches_the_closed_form_with_linear_drag() {
    // With the rotors stopped, eq. (1) reduces to m·z̈ = -m·g - k_z·ż, whose
    // solution from rest is z = z0 - (m g / k) t + (m² g / k²)(1 - e^(-k t / m)).
    let scenario = preset("free-fall").expect("free-fall");
    let (m, g, k) =
        (scenario.vehicle.mass_kg, scenario.vehicle.gravity_mps2, scenario.vehicle.translational_drag_nspm[2]);
    let z0 = scenario.initial.position_m[2];
    let output = run(&scenario).expect("free-fall");
    for record in output.records.iter().filter(|r| r.truth.t_s <= 2.0) {
        let t = record.truth.t_s;
        let closed_form = z0 - m * g / k * t + m * m * g / (k * k) * (1.0 - (-k * t / m).exp());
        assert!(
            (record.truth.position_m[2] - closed_form).abs() < 1e-6,
            "t = {t}: {} vs {closed_form}",
            record.truth.position_m[2]
        );
    }
}

#[test]
fn an_impact_from_twenty_metres_is_reported_as_a_crash() {
    let output = run(&preset("free-fall").expect("free-fall")).expect("run");
    let summary = &output.summary;
    assert!(summary.crashed);
    let impact = summary.touchdowns.last().expect("a touchdown");
    // sqrt(2 g h) = 19.81 m/s from 20 m, barely reduced by drag.
    assert!((impact.speed_mps - 19.81).abs() < 0.05, "impact speed {}", impact.speed_mps);
    assert!(!impact.safe);
    assert!((summary.duration_s - 2.02).abs() < 0.011, "crash time {}", summary.duration_s);
    assert!(
        output.records.iter().all(|r| r.truth.position_m.iter().chain(&r.truth.velocity_mps).all(|x| x.is_finite()))
    );
}

#[test]
fn a_slow_descent_touches_down_safely_and_rests() {
    let output = run(&preset("touchdown").expect("touchdown")).expect("run");
    let summary = &output.summary;
    assert!(!summary.crashed);
    assert_eq!(summary.touchdowns.len(), 1, "{:?}", summary.touchdowns);
    let touchdown = summary.touchdowns[0];
    assert!(touchdown.safe && (touchdown.speed_mps - 0.3).abs() < 0.01, "{touchdown:?}");
    // 1 m at 0.3 m/s: contact after 3.33 s.
    assert!((touchdown.t_s - 1.0 / 0.3).abs() < 0.01, "{touchdown:?}");
    assert!(summary.final_state.on_ground);
    assert_eq!(summary.final_state.truth.position_m[2], 0.0);
}

#[test]
fn a_ground_start_lifts_off_only_when_thrust_exceeds_weight() {
    let output = run(&preset("takeoff").expect("takeoff")).expect("run");
    // Motors stopped until 1 s, then spinning up to 3300 rpm: the vehicle
    // leaves the ground once thrust passes weight, and never touches down.
    assert!(output.records.iter().filter(|r| r.truth.t_s <= 1.0).all(|r| r.truth.position_m[2] == 0.0));
    assert!(record_at(&output.records, 2.0).truth.position_m[2] > 0.1);
    assert!(output.summary.touchdowns.is_empty(), "{:?}", output.summary.touchdowns);
    assert!(!output.summary.final_state.on_ground);
}

#[test]
fn a_ramped_fault_grows_linearly() {
    let output = run(&preset("open-loop-ramped-loss").expect("preset")).expect("run");
    assert_eq!(record_at(&output.records, 1.0).rotor_losses[0], 0.0);
    assert!((record_at(&output.records, 1.25).rotor_losses[0] - 0.15).abs() < 1e-9);
    assert_eq!(record_at(&output.records, 1.5).rotor_losses[0], 0.3);
}

#[test]
fn the_same_scenario_and_seed_give_byte_identical_csv() {
    for name in ["open-loop-rotor2-loss", "takeoff", "x-layout-hover"] {
        let scenario: Scenario = preset(name).expect("preset");
        let first = to_csv(&run(&scenario).expect("run").records);
        let second = to_csv(&run(&scenario.clone()).expect("run").records);
        assert_eq!(first, second, "{name}");
    }
}

#[test]
fn imu_columns_read_the_truth_without_noise() {
    let output = run_preset_with("open-loop-rotor2-loss", |s| s.sensors.noise = false);
    for record in &output.records {
        assert_eq!(record.gyro_radps, record.truth.body_rates_radps, "t = {}", record.truth.t_s);
    }
    // At hover before the fault the accelerometer feels thrust/m = g along body z.
    let hover = record_at(&output.records, 0.5);
    assert!((hover.accel_mps2[2] - 9.81).abs() < 1e-9 && hover.accel_mps2[0].abs() < 1e-12, "{:?}", hover.accel_mps2);
}

#[test]
fn imu_noise_has_the_documented_spread_and_follows_the_seed() {
    use quadftc_sim::sensors::{GYRO_BIAS_RADPS, GYRO_NOISE_RADPS};
    let noisy = |seed| run_preset_with("s500", |s| s.seed = seed);
    let first = noisy(11);
    let errors: Vec<f64> = first.records.iter().map(|r| r.gyro_radps[0] - r.truth.body_rates_radps[0]).collect();
    let n = errors.len() as f64;
    let mean = errors.iter().sum::<f64>() / n;
    let sd = (errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n).sqrt();
    // 1001 samples: the spread is within 10 % of the figure, the mean is this seed's bias.
    assert!((sd - GYRO_NOISE_RADPS).abs() < 0.1 * GYRO_NOISE_RADPS, "sd {sd}");
    assert!(mean.abs() < 4.0 * GYRO_BIAS_RADPS, "bias {mean}");
    let second = noisy(12);
    let truth = |o: &quadftc_sim::RunOutput| o.records.iter().map(|r| r.truth.position_m).collect::<Vec<_>>();
    assert_eq!(truth(&first), truth(&second), "open loop, the seed changes only the sensors");
    assert_ne!(to_csv(&first.records), to_csv(&second.records));
}

#[test]
fn a_slow_but_tilted_touchdown_is_a_crash() {
    // 2 cm above the ground, rolled 23° with the motors stopped: it lands at
    // sqrt(2 g h) = 0.63 m/s, within the gear's 1 m/s, but past its 15° tilt.
    let output = run_preset_with("free-fall", |s| {
        s.initial.position_m = [0.0, 0.0, 0.02];
        s.initial.euler_rad = [0.4, 0.0, 0.0];
    });
    let impact = output.summary.touchdowns.last().copied().expect("a touchdown");
    assert!(impact.speed_mps < 1.0 && impact.tilt_deg > 15.0, "{impact:?}");
    assert!(output.summary.crashed && !impact.safe);
}

#[test]
fn a_tumbling_vehicle_stays_finite_until_it_hits_the_ground() {
    // Rotor 2 gone entirely, open loop, 200 m up: the vehicle flips over and
    // over through pitch ±90° (where eq. 4 would divide by zero) and falls.
    let output = run_preset_with("s500", |s| {
        s.duration_s = 60.0;
        s.initial.position_m = [0.0, 0.0, 200.0];
        s.faults = vec![Fault { rotor: 2, loss: 1.0, at_s: 0.5, ramp_s: 0.0 }];
    });
    let all_finite = output.records.iter().all(|r| {
        let t = &r.truth;
        [t.position_m, t.velocity_mps, t.euler_rad, t.body_rates_radps, r.gyro_radps, r.accel_mps2]
            .iter()
            .flatten()
            .all(|x| x.is_finite())
    });
    assert!(all_finite);
    let largest_tilt = output.records.iter().map(|r| r.truth.euler_rad[0].abs()).fold(0.0, f64::max);
    assert!(largest_tilt > 3.0, "it should have rolled over, got {largest_tilt} rad");
    assert!(output.summary.crashed, "{:?}", output.summary.end_reason);
}

#[test]
fn torque_free_tumbling_conserves_angular_momentum_and_energy() {
    // Rotors stopped and rotational drag removed: eq. (2) reduces to Euler's
    // torque-free equations, whose coupling terms ((Iyy - Izz)·q·r, ...) must
    // keep the world-frame angular momentum and the rotational energy constant.
    let output = run_preset_with("free-fall", |s| {
        s.duration_s = 2.0;
        s.initial.position_m = [0.0, 0.0, 100.0];
        s.initial.body_rates_radps = [1.0, 2.0, 3.0];
        s.vehicle.rotational_drag_nmsprad2 = [0.0; 3];
    });
    let inertia = preset("free-fall").expect("preset").vehicle.inertia_kgm2;
    let invariants = |r: &quadftc_sim::Record| {
        let w = r.truth.body_rates_radps;
        let energy: f64 = (0..3).map(|i| 0.5 * inertia[i] * w[i] * w[i]).sum();
        let momentum_body = quadftc_sim::math::Vec3::new(inertia[0] * w[0], inertia[1] * w[1], inertia[2] * w[2]);
        let attitude =
            quadftc_sim::math::Quaternion::from_euler(quadftc_sim::math::EulerAngles::from_array(r.truth.euler_rad));
        (energy, attitude.rotate_body_to_world(momentum_body))
    };
    let (energy0, momentum0) = invariants(&output.records[0]);
    for record in &output.records {
        let (energy, momentum) = invariants(record);
        assert!(((energy - energy0) / energy0).abs() < 1e-9, "t = {}: energy {energy} vs {energy0}", record.truth.t_s);
        assert!((momentum - momentum0).norm() / momentum0.norm() < 1e-9, "t = {}: momentum drifted", record.truth.t_s);
    }
}
