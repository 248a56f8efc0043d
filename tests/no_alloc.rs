//! The retrieval query path does not allocate: IK, clamping, the window and walking its
//! points (table and tree) are checked with a counting global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use limen::arm::{ArmModel, LevelledArm};
use limen::retrieval::{LocalRetrieval, SampleTree};
use limen::sampling::sample_boundary;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only the measuring thread counts: the tests of this file run in parallel.
    static MEASURING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if MEASURING.with(|m| m.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn retrieval_allocates_nothing() {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.01).unwrap();
    let tree = SampleTree::build(&cloud);
    let retrieval = LocalRetrieval::new(&arm, &cloud, 0.02).unwrap();
    let d = std::f64::consts::PI / 180.0;
    let commands: Vec<_> = [
        [175.0, 30.0, 60.0],
        [-175.0, -70.0, 140.0],
        [0.0, 95.0, 10.0],
        [20.0, -70.0, 160.0],
        [10.0, 20.0, 30.0],
    ]
    .iter()
    .map(|q| arm.forward(&[q[0] * d, q[1] * d, q[2] * d]))
    .collect();
    MEASURING.with(|m| m.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut touched = 0.0;
    let mut windows = 0;
    for p in &commands {
        let local = retrieval.at_position(p).unwrap();
        windows += local.window_count();
        for i in local.points(&cloud) {
            touched += cloud.positions()[i][0];
        }
        for i in tree.points(&local) {
            touched -= cloud.positions()[i][0];
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(
        after - before,
        0,
        "the query path allocated {} times",
        after - before
    );
    assert!(windows >= 4 && touched.abs() < 1e-9, "{windows} {touched}");
    // The counter works.
    MEASURING.with(|m| m.set(true));
    let v = std::hint::black_box(vec![1u8; 16]);
    MEASURING.with(|m| m.set(false));
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > after, "{v:?}");
}

/// A servo tick allocates nothing with every renderer `limen serve` takes (the real-time
/// ones: the cloud through the table, and the exact one).
#[test]
fn a_tick_allocates_nothing() {
    use limen::haptics::{DevicePreset, ProxyParams, RendererChoice, Teleoperator, TickConfig};
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.005).unwrap();
    let config = TickConfig::for_device(DevicePreset::OMNI);
    let m = config.mapping.clone();
    let d = std::f64::consts::PI / 180.0;
    // A path that starts free, pushes through A1max and the workspace, and jumps.
    let mut path: Vec<nalgebra::Point3<f64>> = (0..1500)
        .map(|k| {
            let t = k as f64 / 1500.0;
            m.device_from_robot(&arm.forward(&[
                (150.0 + 40.0 * t) * d,
                40.0 * d,
                (60.0 - 70.0 * t) * d,
            ]))
        })
        .collect();
    path.push(nalgebra::Point3::new(f64::NAN, 0.0, 0.0));
    path.push(nalgebra::Point3::new(1.0, -1.0, 1.0));
    // Every renderer that `limen serve` takes (the real-time ones) allocates nothing; the
    // kd-tree baseline, which it refuses for allocating, does.
    for choice in RendererChoice::ALL {
        let renderer = choice
            .build(&arm, Some(&cloud), &ProxyParams::for_spacing(0.005))
            .unwrap();
        let mut t = Teleoperator::new(&arm, renderer, config.clone()).unwrap();
        // Warm up: the first tick places the proxy.
        t.tick(&path[0]);
        MEASURING.with(|m| m.set(true));
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let mut contact = 0;
        for (k, p) in path.iter().enumerate() {
            contact += usize::from(!t.tick(p).active.is_empty());
            // Now and then a hold (the bridge's watchdog): the command brakes.
            if k % 500 == 499 {
                for _ in 0..20 {
                    t.hold();
                }
            }
        }
        let allocations = ALLOCATIONS.load(Ordering::SeqCst) - before;
        MEASURING.with(|m| m.set(false));
        assert!(
            contact > 50,
            "{choice}: the path never touched a limit: {contact}"
        );
        if choice.is_real_time() {
            assert_eq!(
                allocations,
                0,
                "{choice}: {allocations} allocations in {} ticks",
                path.len()
            );
        } else if choice == RendererChoice::Cloud(limen::haptics::Neighbourhood::KdTree) {
            assert!(
                allocations > 0,
                "{choice} is refused for allocating, and did not"
            );
        }
    }
}

/// The whole-arm tick (the joint-space proxy on a 7-joint Panda and a 6-joint UR5)
/// allocates nothing: free motion, a push far beyond the reach, bad input, holds.
#[test]
fn a_whole_arm_tick_allocates_nothing() {
    use limen::arm::ArmFile;
    use limen::haptics::{
        DeviceMapping, DevicePreset, JointSpaceParams, TickConfig, WholeArmTeleoperator,
    };
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("arms");
    for file in ["panda-7dof.toml", "ur5-6dof.toml"] {
        let ArmFile::Whole(w) = ArmFile::from_file(&dir.join(file)).unwrap() else {
            panic!("{file} positions with all joints")
        };
        let mut config = TickConfig::for_device(DevicePreset::OMNI);
        config.mapping = DeviceMapping::from_defaults(&w.device).unwrap();
        let mut t = WholeArmTeleoperator::new(&w.arm, JointSpaceParams::default(), config).unwrap();
        let mut path: Vec<nalgebra::Point3<f64>> = (0..2000)
            .map(|k| nalgebra::Point3::new(0.0, 0.0, -0.15 * k as f64 / 2000.0))
            .collect();
        path.push(nalgebra::Point3::new(f64::NAN, 0.0, 0.0));
        path.push(nalgebra::Point3::new(1.7e308, 0.0, 0.0));
        t.tick(&path[0]);
        MEASURING.with(|m| m.set(true));
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let mut contact = 0;
        for (k, p) in path.iter().enumerate() {
            contact += usize::from(t.tick(p).state != limen::haptics::ProxyState::Free);
            if k % 500 == 499 {
                t.hold();
            }
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        MEASURING.with(|m| m.set(false));
        assert_eq!(after - before, 0, "{file}: {} allocations", after - before);
        assert!(
            contact > 100,
            "{file}: the path never reached a limit: {contact}"
        );
    }
}

/// The bridge's real-time loop allocates nothing per packet: measured on its own thread
/// between two points of a running session (start-up may allocate).
#[test]
fn the_bridge_allocates_nothing_per_packet() {
    use limen::bridge::client::DeviceClient;
    use limen::bridge::protocol::encode_stats_request;
    use limen::bridge::{run_monitored, Authenticator, BridgeConfig, Key, Monitor};
    use limen::haptics::{DevicePreset, ExactParams, ExactRenderer, Teleoperator, TickConfig};
    use std::net::UdpSocket;
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    use std::time::Duration;

    static ARM: std::sync::OnceLock<LevelledArm> = std::sync::OnceLock::new();
    let arm = ARM.get_or_init(LevelledArm::youbot);
    let key = || Key::from_hex(&"3c".repeat(32)).unwrap();
    static MONITOR: std::sync::OnceLock<Monitor> = std::sync::OnceLock::new();
    let monitor = MONITOR.get_or_init(Monitor::new);
    let reading = Arc::new(AtomicBool::new(true));
    let reader = {
        let reading = Arc::clone(&reading);
        std::thread::spawn(move || {
            let mut seen = 0u64;
            while reading.load(Ordering::Relaxed) {
                if let Some((count, _)) = monitor.latest() {
                    seen = seen.max(count);
                }
                std::thread::yield_now();
            }
            seen
        })
    };
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let server = socket.local_addr().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let rt = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            MEASURING.with(|m| m.set(true));
            let mut teleop = Teleoperator::new(
                arm,
                ExactRenderer::new(arm, ExactParams::default()),
                TickConfig::for_device(DevicePreset::OMNI),
            )
            .unwrap();
            // With a key: tagging and checking allocate nothing either.
            let config = BridgeConfig {
                key: Some(key()),
                ..BridgeConfig::default()
            };
            // And with the live view's monitor read from another thread all along.
            let stats = run_monitored(&socket, &mut teleop, &config, &stop, Some(monitor)).unwrap();
            MEASURING.with(|m| m.set(false));
            stats
        })
    };
    let mut device =
        DeviceClient::connect(server, Authenticator::new(&key()), Duration::from_secs(10)).unwrap();
    device
        .socket()
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    // A state and its reply; a lost datagram (loopback drops one now and then under load)
    // is sent again, as the next state.
    let mut exchange = |_: u32, z: f64| {
        for _ in 0..20 {
            let seq = device.send([0.01, 0.0, z], 0).unwrap();
            while let Some(r) = device.recv_reply() {
                if r.seq == seq {
                    return;
                }
            }
        }
        panic!("20 states in a row went unanswered");
    };
    let garbage = UdpSocket::bind("127.0.0.1:0").unwrap();
    for seq in 0..200 {
        exchange(seq, -0.08 * f64::from(seq) / 200.0);
    }
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(
        before > 0,
        "the counter sees the real-time thread's start-up allocations"
    );
    for seq in 200..5200 {
        // In and out of the workspace limit, with garbage and a stats request in between.
        exchange(seq, -0.08 * ((f64::from(seq) * 0.01).sin()).abs());
        if seq % 7 == 0 {
            garbage.send_to(b"garbage!", server).unwrap();
        }
        if seq % 997 == 0 {
            // (The stats reply goes to another socket: nobody reads it.)
            let ask = encode_stats_request(seq, 0, &Authenticator::new(&key()));
            garbage.send_to(&ask, server).unwrap();
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    stop.store(true, Ordering::Relaxed);
    let stats = rt.join().unwrap();
    assert_eq!(
        after - before,
        0,
        "the real-time loop allocated {} times in 5000 packets",
        after - before
    );
    reading.store(false, Ordering::Relaxed);
    assert!(reader.join().unwrap() >= 5000, "the monitor saw the ticks");
    assert!(stats.get("accepted") >= 5200);
    assert!(stats.get("drop_short") > 500);
}

/// The bridge's monitor, recording: queueing a tick for the recorder (and dropping one
/// when the queue is full) allocates nothing on the real-time thread.
#[test]
fn queueing_ticks_for_a_recording_allocates_nothing() {
    let (monitor, ticks) = limen::bridge::Monitor::recording(16);
    let out = limen::haptics::TickOutput {
        tick: 0,
        input_valid: true,
        hip_in_device: nalgebra::Point3::origin(),
        hip_in_robot: nalgebra::Point3::origin(),
        proxy_in_robot: nalgebra::Point3::origin(),
        force_in_device_n: nalgebra::Vector3::zeros(),
        force_scale: 1.0,
        command: limen::arm::JointAngles::default(),
        command_joints_rad: [0.0; limen::arm::MAX_CHAIN_JOINTS],
        command_velocity_rad_s: [0.0; 4],
        command_joints_velocity_rad_s: [0.0; limen::arm::MAX_CHAIN_JOINTS],
        lag_m: 0.0,
        active: limen::arm::SurfaceSet::EMPTY,
        state: limen::haptics::ProxyState::Free,
        penetration_m: 0.0,
        proxy_q_rad: [0.0; limen::arm::MAX_CHAIN_JOINTS],
        command_rad: [0.0; limen::arm::MAX_CHAIN_JOINTS],
        speed_limited: false,
        orientation_limited: false,
        orientation_error_rad: 0.0,
    };
    MEASURING.with(|m| m.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for count in 1..=100 {
        monitor.publish(count, &out);
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    MEASURING.with(|m| m.set(false));
    assert_eq!(
        after - before,
        0,
        "publishing allocated {} times",
        after - before
    );
    assert_eq!(ticks.try_iter().count(), 16);
    assert_eq!(monitor.dropped(), 84);
}
