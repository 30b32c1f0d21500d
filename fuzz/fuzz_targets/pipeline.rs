//! Any text as a pipeline file: parsed or refused with an error, never a crash.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = gyrofuse::pipeline::Pipeline::parse(text, std::path::Path::new("fuzz.toml"));
    }
});
