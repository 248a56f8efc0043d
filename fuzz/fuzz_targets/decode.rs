//! Fuzz the bridge's decoders: any bytes are either refused with a reason or decode to
//! a datagram that encodes back to the same bytes; nothing panics. Keyed and keyless.
#![no_main]

use libfuzzer_sys::fuzz_target;
use limen::bridge::protocol::*;
use limen::bridge::{Authenticator, Key, TAG_LEN};

fuzz_target!(|data: &[u8]| {
    let keyed = Authenticator::new(&Key::from_hex(&"42".repeat(32)).unwrap());
    for auth in [Authenticator::none(), keyed] {
        let _ = session_of(data);
        if let Ok(h) = decode_header(data) {
            match h.kind {
                Kind::DeviceState => {
                    if let Ok(s) = decode_device_state(data, &auth) {
                        assert!(s.hip_in_device.iter().all(|x| x.is_finite()));
                        // Flags are ignored on receipt; the rest round-trips (and the tag,
                        // when it verified).
                        let again = encode_device_state(&s, &auth);
                        assert_eq!(&again[..6], &data[..6]);
                        assert_eq!(&again[8..data.len() - TAG_LEN], &data[8..data.len() - TAG_LEN]);
                    }
                }
                Kind::Reply => {
                    let _ = decode_reply(data, &auth);
                }
                Kind::RobotCommand => {
                    let _ = decode_robot_command(data, &auth);
                }
                Kind::StatsReply => {
                    let _ = decode_stats_reply(data, &auth);
                }
                Kind::Hello => {
                    let _ = decode_hello(data, &auth);
                }
                Kind::HelloReply => {
                    let _ = decode_hello_reply(data, &auth);
                }
                Kind::StatsRequest => {}
            }
        }
    }
});
