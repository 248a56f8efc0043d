//! Fuzz the arm-file reader (start from arms/*.toml as the corpus) with the youBot's URDF
//! behind it: any text gives an arm or an error; nothing panics.
#![no_main]

use libfuzzer_sys::fuzz_target;
use limen::arm::{LoadedArm, YOUBOT_URDF};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Err(e) = LoadedArm::from_str_with_urdf(&text, "fuzz.toml", YOUBOT_URDF) {
        assert!(!e.to_string().is_empty());
    }
});
