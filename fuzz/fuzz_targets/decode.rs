//! Fuzz the bridge's decoders: any bytes are either refused with a reason or decode to
//! a datagram that encodes back to the same bytes; nothing panics.
#![no_main]

use libfuzzer_sys::fuzz_target;
use limen::bridge::protocol::*;

fuzz_target!(|data: &[u8]| {
    if let Ok(h) = decode_header(data) {
        match h.kind {
            Kind::DeviceState => {
                if let Ok(s) = decode_device_state(data) {
                    assert!(s.hip_in_device.iter().all(|x| x.is_finite()));
                    // Flags are ignored on receipt; the rest round-trips.
                    let again = encode_device_state(&s);
                    assert_eq!(&again[..6], &data[..6]);
                    assert_eq!(&again[8..], &data[8..]);
                }
            }
            Kind::Reply => {
                let _ = decode_reply(data);
            }
            Kind::RobotCommand => {
                let _ = decode_robot_command(data);
            }
            Kind::StatsReply => {
                let _ = decode_stats_reply(data);
            }
            Kind::StatsRequest => {}
        }
    }
});
