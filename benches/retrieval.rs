//! Algorithm 2: local retrieval for commands beyond the limits, w = 2 mm, rho = 10 mm.
//! The constant-time table and the paper's tree return the same points; the global
//! kd-tree radius query is the Cartesian baseline (which returns the wrong surfaces where
//! they overlap, see tests/retrieval.rs). Each iteration retrieves the local cloud and
//! sums its positions, as a renderer would touch them.
//!
//! Results: docs/BENCHMARKS.md.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use limen::arm::{ArmModel, LevelledArm};
use limen::retrieval::{GlobalKdTree, LocalRetrieval, SampleTree};
use limen::sampling::{gap::SplitMix64, sample_boundary};
use nalgebra::Point3;

fn retrieval(c: &mut Criterion) {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.002).unwrap();
    let rho = 0.01;
    let local = LocalRetrieval::new(&arm, &cloud, rho).unwrap();
    let tree = SampleTree::build(&cloud);
    let kd = GlobalKdTree::build(&cloud).unwrap();
    let mut rng = SplitMix64::new(5);
    let mut commands: Vec<Point3<f64>> = Vec::new();
    while commands.len() < 256 {
        let q = [
            rng.range(-3.1, 3.1),
            rng.range(-1.4, 1.8),
            rng.range(0.0, 2.8),
        ];
        let p = arm.forward(&q);
        if !arm.inverse(&p).unwrap().is_reachable() {
            commands.push(p);
        }
    }
    let sum = |cloud: &limen::sampling::JointLimitCloud, it: &mut dyn Iterator<Item = usize>| {
        it.map(|i| cloud.positions()[i][0]).sum::<f64>()
    };
    let (mut in_windows, mut in_ball) = (0usize, 0usize);
    for p in &commands {
        in_windows += local.at_position(p).unwrap().points(&cloud).count();
        in_ball += kd.within(p, rho).len();
    }
    eprintln!(
        "points per command: table/tree windows {:.0}, kd-tree ball {:.0}",
        in_windows as f64 / commands.len() as f64,
        in_ball as f64 / commands.len() as f64
    );
    let mut g = c.benchmark_group("local_retrieval_256_commands");
    g.warm_up_time(Duration::from_millis(600))
        .measurement_time(Duration::from_secs(3));
    g.bench_function("table", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for p in &commands {
                let l = local.at_position(black_box(p)).unwrap();
                acc += sum(&cloud, &mut l.points(&cloud));
            }
            black_box(acc)
        })
    });
    g.bench_function("table_windows_only", |b| {
        b.iter(|| {
            let mut acc = 0usize;
            for p in &commands {
                acc += local.at_position(black_box(p)).unwrap().window_count();
            }
            black_box(acc)
        })
    });
    g.bench_function("tree", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for p in &commands {
                let l = local.at_position(black_box(p)).unwrap();
                acc += sum(&cloud, &mut tree.points(&l));
            }
            black_box(acc)
        })
    });
    g.bench_function("baseline_kdtree_within", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for p in &commands {
                acc += sum(&cloud, &mut kd.within(black_box(p), rho).into_iter());
            }
            black_box(acc)
        })
    });
    g.finish();
}

criterion_group!(benches, retrieval);
criterion_main!(benches);
