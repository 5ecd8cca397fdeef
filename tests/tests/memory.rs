//! A run's memory does not grow with its duration: streamed through
//! `Simulation::run_to_end`, each record goes to the sink as it is made and
//! the summary is accumulated, so the peak heap of a run is the same for a
//! short and a long flight, and a scenario's duration reserves nothing up
//! front. Measured by counting every allocation of this test binary;
//! `cargo test -p quadftc-tests --test memory -- --nocapture` prints the
//! figures.

use peak_alloc::PeakAlloc;
use quadftc_sim::telemetry::TelemetryDigest;
use quadftc_sim::{Scenario, Simulation, preset};

#[global_allocator]
static ALLOCATOR: PeakAlloc = PeakAlloc;

/// Peak heap above the heap in use when it starts, of `work` `[bytes]`.
fn peak_bytes_of(work: impl FnOnce()) -> usize {
    let before = ALLOCATOR.current_usage();
    ALLOCATOR.reset_peak_usage();
    work();
    ALLOCATOR.peak_usage().saturating_sub(before)
}

/// Peak heap of running `scenario` to its end, streamed into a digest, and
/// how many records it made.
fn streamed_peak_bytes(scenario: &Scenario) -> (usize, u64) {
    let mut records = 0;
    let peak = peak_bytes_of(|| {
        let simulation = Simulation::new(scenario.clone()).expect("valid scenario");
        let mut digest = TelemetryDigest::new();
        let Ok(summary) = simulation.run_to_end(|record| {
            digest.push(record);
            records += 1;
            Ok::<(), std::convert::Infallible>(())
        });
        std::hint::black_box((summary, digest));
    });
    (peak, records)
}

/// One test function: the allocator counts the whole process, and the
/// harness would run other tests on other threads at the same time.
#[test]
fn a_streamed_run_peaks_at_the_same_heap_whatever_its_duration() {
    // A flight code hover, and a world with camera frames and a fault.
    for (name, short_s, long_s) in [("hover", 5.0, 60.0), ("aela-crowded", 8.0, 24.0)] {
        let with_duration = |duration_s: f64| {
            let mut scenario = preset(name).expect("preset");
            scenario.duration_s = duration_s;
            scenario
        };
        let (short, short_records) = streamed_peak_bytes(&with_duration(short_s));
        let (long, long_records) = streamed_peak_bytes(&with_duration(long_s));
        let kept = peak_bytes_of(|| {
            std::hint::black_box(quadftc_sim::run(&with_duration(long_s)).expect("valid"));
        });
        println!(
            "{name}: peak heap streamed {short} B over {short_records} records, {long} B over {long_records}; \
             {kept} B keeping the {long_records} records"
        );
        assert!(long_records > 2 * short_records);
        // The same peak: nothing kept per record (a record is 536 bytes).
        assert!(long <= short + 512, "{name}: {short} B for {short_s} s, {long} B for {long_s} s");
        assert!(kept > long + (long_records as usize - 1) * size_of::<quadftc_sim::Record>() / 2);
    }
    // Ten minutes at a 10 µs plant and control step: 60 million records,
    // 33.6 GB if reserved when the run is set up. Stepped a few times, it
    // holds what the one-second run does.
    let mut scenario = preset("hover").expect("preset");
    scenario.plant_step_s = 1e-5;
    scenario.control_period_s = 1e-5;
    let peak_of = |duration_s: f64| {
        let mut scenario = scenario.clone();
        scenario.duration_s = duration_s;
        peak_bytes_of(|| {
            let mut simulation = Simulation::new(scenario).expect("valid scenario");
            for _ in 0..100 {
                std::hint::black_box(simulation.step());
            }
        })
    };
    let (one_second, ten_minutes) = (peak_of(1.0), peak_of(600.0));
    println!("hover at a 10 µs step, 100 steps: peak heap {one_second} B for 1 s, {ten_minutes} B for 600 s");
    assert_eq!(one_second, ten_minutes);
}
