//! Every shipped arm in one run: the tick with the cloud renderer (constant-time table) and
//! the exact one, on each arm's own demo sessions (w = 2 mm, Omni, the arm file's device
//! mapping), and sampling at w = 10 mm. The analytic youBot (`LevelledArm`) is the
//! baseline measured in the same run. `limen bench --arms` prints the latency
//! distributions; this gives criterion's mean per tick.
//!
//! The arms positioned by all of their joints (`arms/panda-7dof.toml`, `arms/ur5-6dof.toml`):
//! the joint-space proxy's tick against one pose-and-Jacobian evaluation.
//!
//! Results: docs/BENCHMARKS.md.

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use limen::arm::{ArmModel, LevelledArm, LoadedArm};
use limen::haptics::{
    CloudRenderer, DeviceMapping, DevicePreset, ExactParams, ExactRenderer, ProxyParams,
    Teleoperator, TickConfig,
};
use limen::sampling::sample_boundary;
use limen::simulation::session_stream;

fn ticks<A: ArmModel + ?Sized>(c: &mut Criterion, label: &str, arm: &A, mapping: DeviceMapping) {
    let cloud = sample_boundary(arm, 0.002).unwrap();
    let mut config = TickConfig::for_device(DevicePreset::OMNI);
    config.mapping = mapping;
    let stream = session_stream(arm, &cloud, &config).unwrap();
    let mut g = c.benchmark_group(format!("arm_{label}"));
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20);
    let mut k = 0usize;
    let mut next = || {
        k = (k + 1) % stream.len();
        stream[k]
    };
    let cloud_renderer = CloudRenderer::new(arm, &cloud, ProxyParams::for_spacing(0.002)).unwrap();
    let mut t = Teleoperator::new(arm, cloud_renderer, config.clone()).unwrap();
    g.bench_function("tick_cloud_table", |b| {
        b.iter(|| black_box(t.tick(&next())))
    });
    let mut t =
        Teleoperator::new(arm, ExactRenderer::new(arm, ExactParams::default()), config).unwrap();
    g.bench_function("tick_exact", |b| b.iter(|| black_box(t.tick(&next()))));
    g.bench_function("sample_10mm", |b| {
        b.iter(|| black_box(sample_boundary(arm, 0.010).unwrap().len()))
    });
    g.finish();
}

fn arms(c: &mut Criterion) {
    let youbot = LevelledArm::youbot();
    ticks(c, "youbot_analytic", &youbot, DeviceMapping::default());
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("arms");
    for name in ["youbot", "ur5", "so101", "panda"] {
        let loaded = LoadedArm::from_file(&dir.join(format!("{name}.toml"))).unwrap();
        let mapping = DeviceMapping::from_defaults(&loaded.device).unwrap();
        ticks(c, name, &loaded.arm, mapping);
    }
}

/// The arms positioned by all of their joints: the joint-space proxy's tick on its demo
/// sessions' stylus stream, against one pose-and-Jacobian evaluation (the baseline).
fn whole_arms(c: &mut Criterion) {
    use limen::arm::{ArmFile, MAX_CHAIN_JOINTS};
    use limen::haptics::{JointSpaceParams, WholeArmTeleoperator};
    use limen::simulation::{run_whole, whole_scripts};
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("arms");
    for name in ["panda-7dof", "ur5-6dof"] {
        let ArmFile::Whole(w) = ArmFile::from_file(&dir.join(format!("{name}.toml"))).unwrap()
        else {
            panic!("{name} positions with all joints")
        };
        let arm = &w.arm;
        let mut config = TickConfig::for_device(DevicePreset::OMNI);
        config.mapping = DeviceMapping::from_defaults(&w.device).unwrap();
        let params = JointSpaceParams::default();
        let mut stream = Vec::new();
        for script in whole_scripts(arm) {
            let mut t = WholeArmTeleoperator::new(arm, params.clone(), config.clone()).unwrap();
            stream.extend(run_whole(&mut t, &script).0.iter().map(|o| o.hip_in_device));
        }
        let mut g = c.benchmark_group(format!("whole_{name}"));
        g.warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(2))
            .sample_size(20);
        let mut k = 0usize;
        let mut jacobian = [[0.0; 6]; MAX_CHAIN_JOINTS];
        let mut q = *arm.home();
        g.bench_function("baseline_pose_and_jacobian", |b| {
            b.iter(|| {
                k = (k + 1) % stream.len();
                q[0] = stream[k].x * 1e-9;
                black_box(arm.jacobian(&q, &mut jacobian))
            })
        });
        let mut t = WholeArmTeleoperator::new(arm, params, config).unwrap();
        g.bench_function("tick_joint_space", |b| {
            b.iter(|| {
                k = (k + 1) % stream.len();
                black_box(t.tick(&stream[k]))
            })
        });
        g.finish();
    }
}

criterion_group!(benches, arms, whole_arms);
criterion_main!(benches);
