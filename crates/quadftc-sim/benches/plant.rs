//! Criterion benchmark of the plant: one RK4 plant step (still air, and
//! with every aerodynamic term, a wind and moderate turbulence, the wind
//! field's own step included and the aerodynamic wrench held over two
//! steps as the simulation holds it), and one simulated second of an open-loop run
//! (1000 plant steps, sensors, telemetry).

use criterion::{Criterion, criterion_group, criterion_main};
use quadftc_sim::aero::AeroSettings;
use quadftc_sim::dynamics::{HeldAir, PlantModel, PlantState};
use quadftc_sim::math::{Attitude, Quaternion, Vec3};
use quadftc_sim::wind::{TurbulenceLevel, WindField, WindSettings};
use quadftc_sim::{Simulation, VehicleParams, preset};
use std::hint::black_box;

fn plant_step(c: &mut Criterion) {
    let vehicle = VehicleParams::s500();
    let model = PlantModel::new(&vehicle);
    let state = PlantState {
        position_world_m: Vec3::new(0.0, 0.0, 10.0),
        velocity_world_mps: Vec3::new(1.0, -0.5, 0.2),
        attitude: Quaternion::from_euler(quadftc_sim::math::EulerAngles {
            roll_rad: 0.1,
            pitch_rad: -0.05,
            yaw_rad: 0.3,
        }),
        angular_velocity_body_radps: Vec3::new(0.2, -0.1, 0.05),
        rotor_speed_rpm: [3100.0, 3050.0, 3150.0, 3120.0],
    };
    let command_rpm = [3200.0, 3000.0, 3100.0, 3150.0];
    c.bench_function("plant/rk4_step", |b| {
        b.iter(|| model.rk4_step(black_box(&state), black_box(&command_rpm), 1.0, 0.001, |_| [0.0, 0.4, 0.0, 0.0]))
    });
    let in_air = PlantModel::new(&vehicle).with_aero(&AeroSettings::all_on(), &vehicle);
    let settings = WindSettings { speed_mps: 5.0, turbulence: TurbulenceLevel::Moderate, ..WindSettings::default() };
    let mut wind = WindField::new(&settings, 7, 0.001);
    let mut t_s = 0.0;
    let mut held = HeldAir::default();
    c.bench_function("plant/rk4_step_aero_wind_turbulence", |b| {
        b.iter(|| {
            t_s += 0.001;
            let wind_mps = wind.update(t_s, state.position_world_m, state.velocity_world_mps);
            in_air.rk4_step_held(
                black_box(&state),
                black_box(&command_rpm),
                1.0,
                0.001,
                |_| [0.0, 0.4, 0.0, 0.0],
                wind_mps,
                &mut held,
            )
        })
    });
}

fn simulated_second(c: &mut Criterion) {
    let mut scenario = preset("s500").expect("preset s500");
    scenario.duration_s = 1.0;
    c.bench_function("plant/one_simulated_second_open_loop", |b| {
        b.iter(|| {
            let mut simulation = Simulation::new(black_box(scenario.clone())).expect("valid scenario");
            while let Some(record) = simulation.step() {
                black_box(record);
            }
        })
    });
}

// criterion's macro defines an undocumented `benches` function.
#[allow(missing_docs)]
mod group {
    use super::*;
    criterion_group!(benches, plant_step, simulated_second);
}
use group::benches;

criterion_main!(benches);
