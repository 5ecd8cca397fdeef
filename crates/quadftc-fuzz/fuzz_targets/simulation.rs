//! Fuzz target: a preset with fuzzed numeric leaves, when accepted, runs with
//! every record and the summary finite (see `quadftc_tests::fuzz::check_simulation`).

#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    quadftc_tests::fuzz::check_simulation(data);
});
