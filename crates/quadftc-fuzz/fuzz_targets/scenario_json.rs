//! Fuzz target: any text read as a JSON scenario is refused in one line or
//! accepted valid (see `quadftc_tests::fuzz::check_json`).

#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        quadftc_tests::fuzz::check_json(text);
    }
});
