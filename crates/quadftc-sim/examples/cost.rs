//! What the scenario's count limits bound, measured: the camera's cost per
//! pixel over a crowded map and the closed loop's cost per plant step, the
//! figures behind `MAX_CAMERA_PIXELS_PER_S` and `MAX_PLANT_STEPS`.
//! `cargo run --release --example cost -p quadftc-sim`

use std::time::Instant;

use quadftc_sim::{preset, run};

fn main() {
    for (side_px, rate_hz) in [(64u32, 1.0), (128, 10.0), (256, 2.5)] {
        let mut scenario = preset("aela-crowded").expect("preset");
        scenario.duration_s = 10.0;
        let world = scenario.world.as_mut().expect("aela-crowded has a world");
        world.camera.resolution_px = side_px;
        world.camera.rate_hz = rate_hz;
        let start = Instant::now();
        run(&scenario).expect("accepted");
        let elapsed_s = start.elapsed().as_secs_f64();
        let pixels = 10.0 * rate_hz * f64::from(side_px * side_px);
        println!(
            "aela-crowded, {side_px}² px at {rate_hz} Hz: {:.3} s of work per simulated second, {:.2} µs per pixel",
            elapsed_s / 10.0,
            elapsed_s * 1e6 / pixels
        );
    }
    let scenario = preset("hover").expect("preset");
    let start = Instant::now();
    run(&scenario).expect("accepted");
    let plant_steps = scenario.duration_s / scenario.plant_step_s;
    println!("hover: {:.2} µs per plant step (cascade at 100 Hz)", start.elapsed().as_secs_f64() * 1e6 / plant_steps);
}
