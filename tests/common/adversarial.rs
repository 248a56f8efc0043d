//! Stylus samples for property tests: sometimes sensible, sometimes garbage.

use proptest::prelude::*;

/// A stylus sample, device frame, metres: mostly within an Omni's reach, sometimes far,
/// sometimes NaN, infinite or huge.
pub fn hip() -> impl Strategy<Value = [f64; 3]> {
    let coordinate = prop_oneof![
        6 => -0.12f64..0.12,
        1 => -1.5f64..1.5,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
    ];
    [coordinate.clone(), coordinate.clone(), coordinate]
}
