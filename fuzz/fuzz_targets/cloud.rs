//! Fuzz the point-cloud readers: any bytes, in each format, give samples or an error with
//! a message; nothing panics.
#![no_main]

use libfuzzer_sys::fuzz_target;
use limen::io::{parse_samples, CloudFormat};

fuzz_target!(|data: &[u8]| {
    for format in [CloudFormat::Ply, CloudFormat::Pcd, CloudFormat::Csv] {
        if let Err(e) = parse_samples(data, format, std::path::Path::new("fuzz")) {
            assert!(!e.to_string().is_empty());
        }
    }
});
