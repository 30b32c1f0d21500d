//! Any byte string as a .mcap recording: read or refused, never a crash (see reader.rs).
#![no_main]

mod reader;

libfuzzer_sys::fuzz_target!(|data: &[u8]| reader::read_as("mcap", data));
