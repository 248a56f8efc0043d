//! The proxy's configuration is continuous: theta1 never jumps across the 20 degree wedge
//! behind the youBot (between A1max at +170 and A1min at -170 degrees), nor anywhere
//! else, whatever the stylus does around the A1 axis. Both renderers, driven through the
//! teleoperation tick with stylus positions in the device frame.
//!
//! Before the fix the cloud renderer's proxy crossed the wedge next to the axis and its
//! theta1 flipped between +170 and -170 (340 degrees in a tick), and the exact renderer's
//! proxy, held on the axis, turned 46 degrees a tick once it came free. Both now turn
//! theta1 by at most their budget, 1 degree a tick by default.

mod common;
use common::youbot::{arm, circle, cloud, line, random_walk, AXIS_X_M};

use limen::arm::LevelledArm;
use limen::haptics::{
    command_violation, CloudRenderer, Contact, DevicePreset, ExactParams, ExactRenderer,
    ProxyParams, Renderer, Teleoperator, TickConfig,
};
use limen::sampling::sample_boundary;
use nalgebra::Point3;

const D: f64 = std::f64::consts::PI / 180.0;

/// Largest step of theta1 from one tick to the next, degrees. Both renderers keep it
/// within their budget (1 degree by default) by construction, and that is what they
/// measure on these paths; the cloud's bound has margin for its sampled surface, the
/// exact one's only for rounding.
const CLOUD_MAX_STEP_DEG: f64 = 2.0;
const EXACT_MAX_STEP_DEG: f64 = 1.0 + 1e-9;

/// A renderer that remembers its last answer, so that the test sees the proxy's own
/// configuration as well as the tick's command.
struct Recorder<R> {
    inner: R,
    last: Option<Contact>,
}

impl<R: Renderer> Renderer for Recorder<R> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn reset(&mut self, proxy_in_robot: &Point3<f64>) {
        self.inner.reset(proxy_in_robot)
    }

    fn update(&mut self, hip_in_robot: &Point3<f64>) -> Contact {
        let contact = self.inner.update(hip_in_robot);
        self.last = Some(contact);
        contact
    }
}

/// Drive `renderer` along `path` (robot frame, one point a tick) and check every tick:
/// theta1 of the command and of the proxy's configuration steps by at most `max_step_deg`
/// (no wrapping: +170 to -170 is a step of 340), the proxy's theta1 stays within its
/// range, and the command within every limit. Returns the largest step, degrees.
fn drive<R: Renderer>(name: &str, renderer: R, path: &[Point3<f64>], max_step_deg: f64) -> f64 {
    let arm = arm();
    let config = TickConfig::for_device(DevicePreset::OMNI);
    let mapping = config.mapping.clone();
    let kind = renderer.name();
    let recorder = Recorder {
        inner: renderer,
        last: None,
    };
    let mut teleop = Teleoperator::new(arm, recorder, config).unwrap();
    let (min, max) = (arm.joints()[0].min_rad, arm.joints()[0].max_rad);
    let mut last: Option<(f64, f64)> = None;
    let mut largest = 0.0f64;
    for (k, p) in path.iter().enumerate() {
        let out = teleop.tick(&mapping.device_from_robot(p));
        let command = out.command.theta_rad[0];
        let proxy = teleop.renderer().last.unwrap().proxy_angles.theta_rad[0];
        assert!(
            command_violation(arm, &out.command) <= 1e-9,
            "{kind}, {name}, tick {k}: command {:?} beyond a limit",
            out.command
        );
        assert!(
            (min - 1e-9..=max + 1e-9).contains(&proxy),
            "{kind}, {name}, tick {k}: proxy theta1 {} deg",
            proxy / D
        );
        if let Some((c, q)) = last {
            let step = ((command - c).abs().max((proxy - q).abs())) / D;
            assert!(
                step <= max_step_deg,
                "{kind}, {name}, tick {k}: theta1 stepped by {step} deg (command {} -> {}, \
                 proxy {} -> {}), HIP {p}, proxy at {}",
                c / D,
                command / D,
                q / D,
                proxy / D,
                out.proxy_in_robot
            );
            largest = largest.max(step);
        }
        last = Some((command, proxy));
    }
    eprintln!("{kind}, {name}: largest theta1 step {largest:.3} deg");
    largest
}

/// Both renderers along `path`: the cloud one on the 2 mm cloud with the default proxy
/// (the table neighbourhood), the exact one with its defaults.
fn both(name: &str, path: &[Point3<f64>]) {
    let arm = arm();
    let cloud_renderer = CloudRenderer::new(arm, cloud(), ProxyParams::for_spacing(0.002)).unwrap();
    drive(name, cloud_renderer, path, CLOUD_MAX_STEP_DEG);
    let exact = ExactRenderer::new(arm, ExactParams::default());
    drive(name, exact, path, EXACT_MAX_STEP_DEG);
}

/// The path: 0.15 m round the axis, 0.2 m high, one turn in 0.5 s, 2 s and 8 s,
/// both ways round, and several turns.
#[test]
fn circling_the_a1_axis_never_crosses_the_wedge() {
    for ticks_per_turn in [500, 2000, 8000] {
        for sign in [1.0, -1.0] {
            let name = format!("r 0.15 m, 1 turn in {ticks_per_turn} ticks, sign {sign}");
            both(&name, &circle(0.15, 0.2, ticks_per_turn, 1.0, sign));
        }
    }
    for (ticks_per_turn, turns) in [(500, 4.0), (2000, 3.0)] {
        for sign in [1.0, -1.0] {
            let name =
                format!("r 0.15 m, {turns} turns in {ticks_per_turn} ticks each, sign {sign}");
            both(&name, &circle(0.15, 0.2, ticks_per_turn, turns, sign));
        }
    }
}

/// Tighter circles, below the A1 axis's reachable part (it is feasible from about
/// 0.27 m to 0.40 m up), through it and above it.
#[test]
fn small_circles_round_the_axis_keep_theta1_continuous() {
    for radius_m in [0.05, 0.02, 0.01] {
        for height_m in [0.15, 0.2, 0.3, 0.4] {
            for ticks_per_turn in [500, 2000] {
                let name = format!(
                    "r {radius_m} m, z {height_m} m, 2 turns in {ticks_per_turn} ticks each"
                );
                both(&name, &circle(radius_m, height_m, ticks_per_turn, 2.0, 1.0));
            }
        }
    }
}

/// Straight lines through the A1 axis and just behind it, across the wedge; and along the
/// wedge's middle (y = 0) from in front of the axis to behind it, and just beside it.
#[test]
fn a_path_through_the_axis_behind_the_robot_keeps_theta1_continuous() {
    for height_m in [0.2, 0.3] {
        for behind_m in [0.0, 0.002, 0.01] {
            for ticks in [200, 1000] {
                let x = AXIS_X_M - behind_m;
                let name = format!("across at {behind_m} m behind, z {height_m} m, {ticks} ticks");
                let path = line(
                    Point3::new(x, 0.1, height_m),
                    Point3::new(x, -0.1, height_m),
                    ticks,
                );
                both(&name, &path);
                let back: Vec<_> = path.iter().rev().copied().collect();
                both(&format!("{name}, back"), &back);
            }
        }
        for beside_m in [0.0, 0.001, -0.001] {
            let name = format!("along y = {beside_m} m, z {height_m} m");
            let path = line(
                Point3::new(AXIS_X_M + 0.1, beside_m, height_m),
                Point3::new(AXIS_X_M - 0.1, beside_m, height_m),
                1000,
            );
            both(&name, &path);
        }
    }
}

#[test]
fn a_random_walk_near_the_axis_keeps_theta1_continuous() {
    for seed in [1, 2, 3] {
        both(
            &format!("random walk, seed {seed}"),
            &random_walk(seed, 20_000),
        );
    }
}

/// The demo's sessions back to back through one teleoperator, the HIP jumping from the end
/// of one to the start of the next: the cloud proxy keeps following the HIP as the exact
/// one does. (A proxy resting on the cloud next to the A1 axis, whose step the theta1
/// budget shortened, was once swept against the points it rested on and never moved
/// again: 20,519 ticks more than 5 cm from the HIP, against the exact renderer's 4,192.)
#[test]
fn a_proxy_held_by_the_turn_budget_does_not_stick() {
    use limen::haptics::{Neighbourhood, RendererChoice};
    use limen::simulation::session_stream;
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.002).unwrap();
    let config = TickConfig::for_device(DevicePreset::OMNI);
    let stream = session_stream(&arm, &cloud, &config).unwrap();
    let mut far = Vec::new();
    for choice in [
        RendererChoice::Cloud(Neighbourhood::Table),
        RendererChoice::Exact,
    ] {
        // Without the jump limit: the stylus teleports between sessions, and the limit
        // (0.5 mm a tick beyond the HIP's motion) makes the proxy catch up slowly by design;
        // what is tested here is that it catches up at all.
        let params = ProxyParams {
            max_jump_m: f64::INFINITY,
            ..ProxyParams::for_spacing(0.002)
        };
        let renderer = choice.build(&arm, Some(&cloud), &params).unwrap();
        let mut teleop = Teleoperator::new(&arm, renderer, config.clone()).unwrap();
        let n = stream
            .iter()
            .filter(|h| {
                let out = teleop.tick(h);
                (out.proxy_in_robot - out.hip_in_robot).norm() > 0.05
            })
            .count();
        far.push(n);
    }
    assert!(
        far[0] as f64 <= 1.2 * far[1] as f64 + 500.0,
        "the cloud proxy was more than 5 cm from the HIP for {} ticks, the exact one for {}",
        far[0],
        far[1]
    );
}
