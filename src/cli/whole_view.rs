//! The live view of an arm positioned by all of its joints (`limen view --arm` and
//! `limen serve --view` with such an arm file): the same page, without a cloud (the
//! joint-space proxy samples nothing), the whole arm drawn from its chain, every joint's
//! value against its range, and the active joint limits by name.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Result;
use limen::arm::{LoadedWholeArm, WholeArm};
use limen::haptics::{
    DeviceMapping, DevicePreset, JointSpaceParams, TickConfig, TickOutput, WholeArmTeleoperator,
};
use limen::simulation::{whole_scripts, WholeClosedLoop};

use super::view::serve_statics;
use super::view_json::{point, range_deg, round, to_json, Frame, Meta};

/// `limen view --arm WHOLE.toml`: the whole arm's demo sessions at real time.
pub fn run(
    loaded: &'static LoadedWholeArm,
    bind: &str,
    port: u16,
    web: Option<PathBuf>,
    seconds: Option<f64>,
) -> Result<()> {
    let arm = &loaded.arm;
    let config = TickConfig::for_arm(DevicePreset::OMNI, &loaded.device)?;
    let deadline = seconds.map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
    let served = serve_statics(
        no_cloud(),
        meta_json(arm, &config.mapping),
        bind,
        port,
        web,
        deadline,
    )?;
    {
        let frame = Arc::clone(&served.frame);
        std::thread::Builder::new()
            .name("simulation".into())
            .spawn(move || simulate(arm, &config, &frame))?;
    }
    println!(
        "limen view: open http://{}/ in a browser ({}, all {} joints)",
        served.addr,
        arm.name(),
        arm.dof()
    );
    use std::io::Write;
    std::io::stdout().flush()?;
    served
        .accepting
        .join()
        .map_err(|_| anyhow::anyhow!("the view's server thread panicked"))
}

/// `limen serve --view PORT` with a whole arm: frames from the bridge's own ticks.
pub fn start(
    arm: &'static WholeArm,
    config: TickConfig,
    port: u16,
    monitor: &'static limen::bridge::Monitor,
    stop: Arc<AtomicBool>,
) -> Result<SocketAddr> {
    let meta = meta_json(arm, &config.mapping);
    let served = serve_statics(no_cloud(), meta, "127.0.0.1", port, None, None)?;
    super::view::follow_monitor(&served, monitor, stop, move |count, out| {
        frame_json(arm, &config, out, "bridge", count)
    })?;
    Ok(served.addr)
}

/// The scripted sessions, closed loop with a simulated hand, at real time; the latest
/// state as JSON in `frame`, about 60 times a second.
fn simulate(arm: &WholeArm, config: &TickConfig, frame: &Mutex<String>) {
    let params = JointSpaceParams {
        period_s: config.period_s,
        ..JointSpaceParams::default()
    };
    let Ok(mut teleop) = WholeArmTeleoperator::new(arm, params, config.clone()) else {
        return;
    };
    let sessions = whole_scripts(arm);
    let dt = config.period_s;
    let started = Instant::now();
    let mut ticks = 0u64;
    loop {
        for script in &sessions {
            let mut closed_loop = WholeClosedLoop::start(&mut teleop, &script.start_in_robot);
            let steps = (script.duration_s() / dt) as usize;
            for k in 0..steps {
                let (target, _) = script.target_at(k as f64 * dt);
                let out = closed_loop.step(&mut teleop, &target).to_tick_output();
                ticks += 1;
                if ticks % 16 == 0 {
                    let json = frame_json(arm, config, &out, &script.name, ticks);
                    if let Ok(mut f) = frame.lock() {
                        *f = json;
                    }
                    let due = started + Duration::from_secs_f64(ticks as f64 * dt);
                    if let Some(wait) = due.checked_duration_since(Instant::now()) {
                        std::thread::sleep(wait);
                    }
                }
            }
        }
    }
}

/// An empty `/cloud.bin`: no points.
fn no_cloud() -> Vec<u8> {
    0u32.to_le_bytes().to_vec()
}

/// `/meta.json`: the root frame, no surfaces, every joint's range (degrees, URDF values;
/// +-180 shown for a joint without one) and name.
fn meta_json(arm: &WholeArm, mapping: &DeviceMapping) -> String {
    to_json(&Meta {
        frame: &arm.chain().root_link,
        spacing_m: 0.0,
        points: 0,
        surfaces: Vec::new(),
        limits_deg: arm
            .joints()
            .iter()
            .map(|j| range_deg(j.lower_rad, j.upper_rad))
            .collect(),
        joint_names: arm.joints().iter().map(|j| j.name.as_str()).collect(),
        device_scale: mapping.scale,
    })
}

/// One frame: as the three-joint view's, with every joint of the arm, and the active
/// limits as the tick log names them (`joint:min` / `joint:max`, then `orientation`,
/// `speed`, or `reach` when the proxy is held back by none of those).
fn frame_json(
    arm: &WholeArm,
    config: &TickConfig,
    out: &TickOutput,
    session: &str,
    ticks: u64,
) -> String {
    let q = arm.from_driver_values(&out.command_joints_rad);
    let mut frame = Frame::of(out, config, session, ticks);
    frame.joints = arm
        .link_points(&q)
        .iter()
        .map(|p| point(&p.coords))
        .collect();
    frame.active = limen::simulation::label_words(&limen::simulation::limits_label(arm, out));
    frame.theta_deg = q[..arm.dof()]
        .iter()
        .map(|v| round(v.to_degrees(), 2))
        .collect();
    to_json(&frame)
}
