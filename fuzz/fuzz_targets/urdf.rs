//! Fuzz the URDF chain reader (start from arms/urdf/*.urdf as the corpus): any text gives
//! a chain or an error that names the element; nothing panics.
#![no_main]

use libfuzzer_sys::fuzz_target;
use limen::arm::Chain;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Err(e) = Chain::from_urdf_str(&text, "fuzz.urdf", "arm_link_0", "arm_link_5") {
        assert!(!e.to_string().is_empty());
    }
});
