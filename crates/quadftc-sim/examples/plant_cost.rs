//! The plant step's cost in instructions, for callgrind (load-independent,
//! unlike the criterion benchmark's nanoseconds under a shared machine):
//! `STEPS` RK4 plant steps of `plant/rk4_step` (`still`) or
//! `plant/rk4_step_aero_wind_turbulence` (`air`: every aerodynamic term, a
//! 5 m/s wind and moderate turbulence, the wind field's step included, the
//! aerodynamic wrench held over two steps as the simulation holds it), the
//! same states as `benches/plant.rs`.
//! `valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/plant_cost air 100000`
//! prints the instructions of 100000 steps (docs/paper.md, "plant cost", subtracts a run of 0 steps).

use std::hint::black_box;

use quadftc_sim::VehicleParams;
use quadftc_sim::aero::AeroSettings;
use quadftc_sim::dynamics::{HeldAir, PlantModel, PlantState};
use quadftc_sim::math::{Attitude, EulerAngles, Quaternion, Vec3};
use quadftc_sim::wind::{TurbulenceLevel, WindField, WindSettings};

fn main() {
    let mut args = std::env::args().skip(1);
    let variant = args.next().unwrap_or_default();
    let steps: u32 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let vehicle = VehicleParams::s500();
    let state = PlantState {
        position_world_m: Vec3::new(0.0, 0.0, 10.0),
        velocity_world_mps: Vec3::new(1.0, -0.5, 0.2),
        attitude: Quaternion::from_euler(EulerAngles { roll_rad: 0.1, pitch_rad: -0.05, yaw_rad: 0.3 }),
        angular_velocity_body_radps: Vec3::new(0.2, -0.1, 0.05),
        rotor_speed_rpm: [3100.0, 3050.0, 3150.0, 3120.0],
    };
    let command_rpm = [3200.0, 3000.0, 3100.0, 3150.0];
    let losses = |_: f64| [0.0, 0.4, 0.0, 0.0];
    match variant.as_str() {
        "still" => {
            let model = PlantModel::new(&vehicle);
            for _ in 0..steps {
                black_box(model.rk4_step(black_box(&state), black_box(&command_rpm), 1.0, 0.001, losses));
            }
        }
        "air" => {
            let model = PlantModel::new(&vehicle).with_aero(&AeroSettings::all_on(), &vehicle);
            let settings =
                WindSettings { speed_mps: 5.0, turbulence: TurbulenceLevel::Moderate, ..WindSettings::default() };
            let mut wind = WindField::new(&settings, 7, 0.001);
            let mut held = HeldAir::default();
            for k in 0..steps {
                let t_s = f64::from(k + 1) * 0.001;
                let wind_mps = wind.update(t_s, state.position_world_m, state.velocity_world_mps);
                black_box(model.rk4_step_held(
                    black_box(&state),
                    black_box(&command_rpm),
                    1.0,
                    0.001,
                    losses,
                    wind_mps,
                    &mut held,
                ));
            }
        }
        other => panic!("expected `still` or `air` and a step count, got `{other}`"),
    }
}
