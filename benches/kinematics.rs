//! Forward and inverse kinematics of the youBot model, against the `k` crate's forward
//! kinematics on the same URDF as the baseline measured in the same run.
//!
//! Results (2-core shared machine, `cargo bench --bench kinematics`), 2026-12-13:
//! see docs/BENCHMARKS.md for the table; ratios are what carry over between machines.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use limen::arm::{ArmModel, LevelledArm};
use limen::sampling::gap::SplitMix64;

fn configs(n: usize) -> Vec<[f64; 3]> {
    let mut rng = SplitMix64::new(1);
    (0..n)
        .map(|_| {
            [
                rng.range(-2.9, 2.9),
                rng.range(-1.1, 1.5),
                rng.range(0.0, 2.6),
            ]
        })
        .collect()
}

fn kinematics(c: &mut Criterion) {
    let arm = LevelledArm::youbot();
    let qs = configs(1024);
    let points: Vec<_> = qs.iter().map(|q| arm.forward(q)).collect();
    let chain = k_chain();
    let driver: Vec<[f64; 5]> = qs
        .iter()
        .map(|q| arm.to_driver(&arm.angles(q)).q_rad)
        .collect();

    let mut g = c.benchmark_group("kinematics_1024");
    g.warm_up_time(Duration::from_millis(600))
        .measurement_time(Duration::from_secs(3));
    g.bench_function("fk", |b| {
        b.iter(|| {
            for q in &qs {
                black_box(arm.forward(black_box(q)));
            }
        })
    });
    g.bench_function("ik", |b| {
        b.iter(|| {
            for p in &points {
                let _ = black_box(arm.inverse(black_box(p)));
            }
        })
    });
    g.bench_function("baseline_k_fk", |b| {
        b.iter(|| {
            for q in &driver {
                chain.set_joint_positions_unchecked(black_box(q));
                black_box(chain.update_transforms());
            }
        })
    });
    g.finish();
}

fn k_chain() -> k::Chain<f64> {
    use k::{JointType, NodeBuilder, Translation3, UnitQuaternion, Vector3};
    let d = f64::to_radians;
    let joint = |name: &str, xyz: [f64; 3], rpy: [f64; 3], axis: Vector3<f64>| {
        NodeBuilder::new()
            .name(name)
            .translation(Translation3::new(xyz[0], xyz[1], xyz[2]))
            .rotation(UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]))
            .joint_type(JointType::Rotational {
                axis: k::nalgebra::Unit::new_normalize(axis),
            })
            .into_node()
    };
    let z = -Vector3::z();
    let y = Vector3::y();
    let nodes = [
        joint("a1", [0.024, 0.0, 0.096], [0.0, 0.0, d(170.0)], z),
        joint("a2", [0.033, 0.0, 0.019], [0.0, d(-65.0), 0.0], y),
        joint("a3", [0.0, 0.0, 0.155], [0.0, d(146.0), 0.0], y),
        joint("a4", [0.0, 0.0, 0.135], [0.0, d(-102.5), 0.0], y),
        joint("a5", [-0.002, 0.0, 0.130], [0.0, 0.0, d(167.5)], z),
    ];
    for w in nodes.windows(2) {
        w[1].set_parent(&w[0]);
    }
    k::Chain::from_root(nodes[0].clone())
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
