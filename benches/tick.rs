//! The teleoperation tick with each renderer and retrieval, on the HIP stream of the
//! demo's scripted sessions (w = 2 mm, Omni), and the command limiter's step alone.
//! Baseline measured in the same run: one inverse kinematics call per tick. `limen bench` prints the latency distribution
//! (median, p99, p99.9, max); this gives criterion's mean per tick, and per gather of the
//! table against the kd-tree.
//!
//! Results: docs/BENCHMARKS.md.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use limen::arm::{feasible_configuration_near, ArmModel, LevelledArm};
use limen::haptics::{
    CloudRenderer, CommandLimiter, DevicePreset, ExactParams, ExactRenderer, Neighbourhood,
    ProxyParams, Teleoperator, TickConfig,
};
use limen::sampling::sample_boundary;
use limen::simulation::session_stream;

fn tick(c: &mut Criterion) {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.002).unwrap();
    let config = TickConfig::for_device(DevicePreset::OMNI);
    let mut exact = ExactRenderer::new(&arm, ExactParams::default());
    let stream = session_stream(&arm, &cloud, &config).unwrap();
    let mut g = c.benchmark_group("tick");
    g.warm_up_time(Duration::from_millis(600))
        .measurement_time(Duration::from_secs(3));
    let mut k = 0usize;
    let mut next = || {
        k = (k + 1) % stream.len();
        stream[k]
    };
    g.bench_function("baseline_ik_only", |b| {
        b.iter(|| {
            let p = config.mapping.robot_from_device(&next());
            black_box(arm.inverse(&p).is_ok())
        })
    });
    // The command limiter alone, following the proxy configurations of the same stream.
    let targets: Vec<_> = stream
        .iter()
        .map(|h| feasible_configuration_near(&arm, &config.mapping.robot_from_device(h)))
        .collect();
    let mut limiter = CommandLimiter::at_rest(&arm, &targets[0], config.period_s);
    let mut j = 0usize;
    g.bench_function("command_limiter_step", |b| {
        b.iter(|| {
            j = (j + 1) % targets.len();
            black_box(limiter.step_toward(&arm, &targets[j]))
        })
    });
    let mut t = Teleoperator::new(&arm, &mut exact, config.clone()).unwrap();
    g.bench_function("exact", |b| b.iter(|| black_box(t.tick(&next()))));
    for nb in [
        Neighbourhood::Table,
        Neighbourhood::Tree,
        Neighbourhood::KdTree,
    ] {
        let params = ProxyParams {
            neighbourhood: nb,
            ..ProxyParams::for_spacing(0.002)
        };
        let r = CloudRenderer::new(&arm, &cloud, params).unwrap();
        let mut t = Teleoperator::new(&arm, r, config.clone()).unwrap();
        g.bench_function(format!("cloud_{}", nb.name()), |b| {
            b.iter(|| black_box(t.tick(&next())))
        });
    }
    g.finish();
}

/// One gather (the renderer's local points round a proxy position) per neighbourhood, at
/// every tenth proxy position of the table renderer on the same stream: the table's
/// against the kd-tree's, in one run (`limen bench` prints the mean and p99 side by side).
fn gather(c: &mut Criterion) {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.002).unwrap();
    let config = TickConfig::for_device(DevicePreset::OMNI);
    let stream = session_stream(&arm, &cloud, &config).unwrap();
    let table = CloudRenderer::new(&arm, &cloud, ProxyParams::for_spacing(0.002)).unwrap();
    let mut t = Teleoperator::new(&arm, table, config.clone()).unwrap();
    let at: Vec<_> = stream
        .iter()
        .map(|h| {
            let out = t.tick(h);
            (out.proxy_in_robot, out.command.theta_rad[0])
        })
        .step_by(10)
        .collect();
    let mut g = c.benchmark_group("gather");
    g.warm_up_time(Duration::from_millis(600))
        .measurement_time(Duration::from_secs(3));
    for nb in [Neighbourhood::Table, Neighbourhood::KdTree] {
        let params = ProxyParams {
            neighbourhood: nb,
            ..ProxyParams::for_spacing(0.002)
        };
        let mut r = CloudRenderer::new(&arm, &cloud, params).unwrap();
        let at: Vec<_> = at
            .iter()
            .filter_map(|(p, base)| Some((*p, r.configuration_of(p, *base)?)))
            .collect();
        let mut k = 0usize;
        g.bench_function(nb.name(), |b| {
            b.iter(|| {
                k = (k + 1) % at.len();
                black_box(r.gather_at(&at[k].0, &at[k].1))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, tick, gather);
criterion_main!(benches);
