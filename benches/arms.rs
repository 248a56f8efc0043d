//! Every shipped arm in one run: the tick with the cloud renderer (constant-time table) and
//! the exact one, on each arm's own demo sessions (w = 2 mm, Omni, the arm file's device
//! mapping), and sampling at w = 10 mm. The analytic youBot (`LevelledArm`) is the
//! baseline measured in the same run. `limen bench --arms` prints the latency
//! distributions; this gives criterion's mean per tick.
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

criterion_group!(benches, arms);
criterion_main!(benches);
