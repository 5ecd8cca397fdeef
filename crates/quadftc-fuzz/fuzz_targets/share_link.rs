//! Fuzz target: any text given to the share-link decoder is refused in one
//! line, or its scenario links back to itself (see `quadftc_tests::fuzz::check_link`).

#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        quadftc_tests::fuzz::check_link(text);
    }
});
