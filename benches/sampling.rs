//! Algorithm 1 on the whole youBot boundary at w = 1 mm and 5 mm. The baseline measured
//! in the same run is forward kinematics alone over as many configurations as the cloud
//! has samples: the least any sampler of this cloud must do.
//!
//! Results: docs/BENCHMARKS.md.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use limen::arm::{ArmModel, LevelledArm};
use limen::sampling::sample_boundary;

fn sampling(c: &mut Criterion) {
    let arm = LevelledArm::youbot();
    let mut g = c.benchmark_group("sample_boundary");
    g.warm_up_time(Duration::from_millis(600))
        .measurement_time(Duration::from_secs(6))
        .sample_size(10);
    for (name, w) in [("w_5mm", 0.005), ("w_1mm", 0.001)] {
        let n = sample_boundary(&arm, w).unwrap().len();
        g.bench_function(name, |b| {
            b.iter(|| black_box(sample_boundary(&arm, black_box(w)).unwrap().len()))
        });
        g.bench_function(format!("baseline_fk_only_{name}"), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for k in 0..n {
                    let t = k as f64 * 1e-6;
                    acc += arm.forward(&[t, 0.5 * t, 0.25 * t]).x;
                }
                black_box(acc)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, sampling);
criterion_main!(benches);
